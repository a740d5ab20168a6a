"""Progress of long work (issue 16): ``cosim run``, ``cosim animate`` and ``cosim report`` print progress lines
on stderr while stdout holds only the result (``--json`` stays parseable)."""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.experiment.progress import ProgressLine

COSIM = [sys.executable, "-m", "cosim.cli"]
RUN_LINE = re.compile(r"^ramp ttc-double-quintic seed 2: ([\d.]+)/75 s simulated \((\d+) %\), \d+ s elapsed")


def cosim(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*COSIM, *args], capture_output=True, text=True, timeout=600)


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_progress_line_each_interval_and_one_at_the_end() -> None:
    stream, clock = io.StringIO(), Clock()
    line = ProgressLine("ramp quintic seed 1", 180.0, "s simulated", 18.0, stream=stream, clock=clock)
    for step in range(1, 1801):  # 0.1 s steps, 0.01 s of wall time each
        clock.now += 0.01
        line.update(round(step * 0.1, 1))
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10
    assert lines[0] == "ramp quintic seed 1: 18/180 s simulated (10 %), 2 s elapsed, about 16 s to go"
    assert lines[-1] == "ramp quintic seed 1: 180/180 s simulated (100 %), 18 s elapsed"
    line.update(180.0)
    assert len(stream.getvalue().splitlines()) == 10  # nothing after the end
    with pytest.raises(ValueError, match="interval"):
        ProgressLine("x", 1.0, "frames", 0.0)


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[subprocess.CompletedProcess[str], Path]:
    out = tmp_path_factory.mktemp("progress") / "run"
    return cosim("run", "ramp", "--seed", "2", "--duration", "75", "--json", "-o", str(out)), out


@pytest.mark.sumo
def test_cosim_run_prints_progress_on_stderr_and_only_json_on_stdout(cli_run) -> None:
    done, _ = cli_run
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads(done.stdout)  # the whole of stdout is the summary
    assert summary["status"] == "ok"
    progress = [RUN_LINE.match(line) for line in done.stderr.splitlines() if RUN_LINE.match(line)]
    simulated = [float(match.group(1)) for match in progress]
    assert len(simulated) >= 5 and simulated == sorted(simulated) and simulated[-1] == 75.0, done.stderr
    assert progress[-1].group(2) == "100"
    assert not any(RUN_LINE.match(line) for line in done.stdout.splitlines())
    assert done.stderr.splitlines()[0] == f"running ramp with ttc-double-quintic (seed 2) into {cli_run[1]}/ ..."


def test_a_duration_within_the_warm_up_is_one_error_line_before_anything_runs(tmp_path: Path) -> None:
    """The input check of a run comes before its first progress line: stderr is the error alone."""
    done = cosim("run", "ramp", "--duration", "30", "-o", str(tmp_path / "run"))
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        "cosim: error: duration: expected a duration above the scenario's warm-up of 60.0 s, got 30.0"]
    assert not (tmp_path / "run").exists()


@pytest.mark.sumo
def test_cosim_animate_prints_frame_progress_on_stderr(cli_run, tmp_path: Path) -> None:
    _, run_dir = cli_run
    done = cosim("animate", str(run_dir), "-o", str(tmp_path / "clip.gif"), "--start-s", "62", "--end-s", "66")
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == f"animation written to {tmp_path / 'clip.gif'}"
    frames = [re.match(r"^animate clip\.gif: (\d+)/(\d+) frames", line) for line in done.stderr.splitlines()]
    frames = [match for match in frames if match]
    assert frames and frames[-1].group(1) == frames[-1].group(2), done.stderr
    assert "animate clip.gif: encoding" in done.stderr


def test_cosim_report_prints_its_stages_on_stderr(tmp_path: Path) -> None:
    from analysis.synthetic import SyntheticSpec, synthetic_runs, write_results

    results = write_results(tmp_path / "results", synthetic_runs(SyntheticSpec(
        planners=("quintic", "ttc-double-quintic"), densities=(800.0,), seeds=(0, 1, 2), scenario="ramp")))
    done = cosim("report", str(results), "-o", str(tmp_path / "r.html"))
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith(f"report written to {tmp_path / 'r.html'}") and len(done.stdout.splitlines()) == 1
    stages = [line for line in done.stderr.splitlines() if line.startswith("report: ")]
    assert [line.split(" (")[0] for line in stages] == [
        "report: statistics of 6 runs", "report: paired comparisons and outcomes against quintic",
        "report: figures of scenario ramp", f"report: writing {tmp_path / 'r.html'} and its tables"], stages
