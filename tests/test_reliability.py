"""The fault table of docs/reliability.md, one test per row not covered elsewhere: bad input is one
``cosim: error:`` line and exit code 2, a fault inside a run is a run with a status and a reason whose
logs are kept, an interrupted sweep writes what it finished and resumes, and no partially written file is
ever read as a result. What the user sees is checked through the CLI (``cosim.cli.main`` in this process,
or ``python -m cosim.cli`` in a subprocess where signals are involved).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import random
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pandas as pd
import pytest

from cosim.cli import main
from cosim.errors import PlanningError
from cosim.experiment.executors import RUN_LOG_FILE
from cosim.experiment.run_summary import RUN_FILE
from cosim.experiment.scenario import SCENARIO_DIR
from cosim.experiment.store import EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE, SUMMARY_FILE, read_json
from cosim.experiment.sweep import MANIFEST_FILE, RUNS_FOLDER, SweepInterrupted, load_experiment, sweep
from cosim.sumo.libsumo_kernel import LibsumoKernel
from cosim.sumo.netbuild import net_file
from sweep_support import TINY, TINY_RUNS, cosim_command, run_processes_of, summaries

SIGNAL_WAIT_S = 120.0   # [s] generous bound on waiting for a subprocess sweep on a loaded 2-core machine
EGO_REMOVED_AT_S = 70.0  # [s] simulation time at which a test removes the ego (it departs at the 60 s warm-up)


# --- helpers ----------------------------------------------------------------------------------------------

def call_cli(argv: list[str]) -> tuple[int, str, str]:
    """``cosim.cli.main(argv)`` in this process; (exit code, stdout, stderr of Python's streams)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def only_error_line(stderr: str) -> str:
    """The one line of ``stderr``, which must start with ``cosim: error:``."""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cosim: error: "), stderr
    return lines[0]


def ramp_scenario(folder: Path, name: str, *, substitutions: dict[str, str] | None = None,
                  before_mission: str = "") -> Path:
    """A copy of the bundled ramp scenario named ``name``: regex ``substitutions`` (whole lines), then
    ``before_mission`` inserted before its ``[mission]`` table; the network by absolute path."""
    text = (SCENARIO_DIR / "ramp.toml").read_text().replace('name = "ramp"', f'name = "{name}"')
    text = text.replace('network = "ramp"', f'network = "{net_file("ramp")}"')
    for pattern, replacement in (substitutions or {}).items():
        text, count = re.subn(rf"(?m)^{pattern}.*$", replacement, text, count=1)
        assert count == 1, pattern
    text = text.replace("[mission]", f"{before_mission}\n[mission]", 1)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def run_folders(folder: Path) -> set[str]:
    return {path.name for path in (folder / RUNS_FOLDER).glob("*") if path.is_dir()}


def wait_for(condition: Any, what: str, process: subprocess.Popen[bytes] | None = None) -> None:
    deadline = time.monotonic() + SIGNAL_WAIT_S
    while not condition():
        assert process is None or process.poll() is None, f"the sweep ended before {what}"
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


@contextlib.contextmanager
def background_sweep(experiment: Path, out: Path, log: Path, *extra: str) -> Iterator[subprocess.Popen[bytes]]:
    """``cosim sweep EXPERIMENT --workers 1 --out OUT`` in its own process group (as a shell job),
    stderr to ``log``; killed with its group if the test leaves it running."""
    with log.open("wb") as handle:
        process = subprocess.Popen(cosim_command("sweep", str(experiment), "--workers", "1", "--out", str(out),
                                                 *extra), stdout=handle, stderr=handle, start_new_session=True)
        try:
            yield process
        finally:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def short_then_endless(folder: Path) -> Path:
    """An experiment of two runs, in this order: the ramp for 70 s (about 0.5 s of wall time), then the
    ramp for 100000 s (many minutes)."""
    ramp_scenario(folder, "short", substitutions={"duration_s = ": "duration_s = 70.0"})
    ramp_scenario(folder, "endless", substitutions={"duration_s = ": "duration_s = 100000.0"})
    path = folder / "short_then_endless.toml"
    path.write_text('name = "endless"\nscenarios = ["short.toml", "endless.toml"]\n'
                    'densities_veh_h_lane = [600.0]\nplanners = ["sumo"]\nseeds = 1\n')
    return path


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


# --- interrupted sweeps -----------------------------------------------------------------------------------

@pytest.mark.sumo
def test_ctrl_c_lets_the_running_run_finish_writes_what_finished_and_a_rerun_resumes(tiny: Path,
                                                                                      tmp_path: Path) -> None:
    out, log = tmp_path / "out", tmp_path / "first.log"
    with background_sweep(tiny, out, log) as first:
        wait_for(lambda: len(summaries(out)) >= 1, "the first finished run", first)
        os.killpg(first.pid, signal.SIGINT)  # Ctrl-C: the terminal signals every process of the job
        first.wait(timeout=SIGNAL_WAIT_S)
    stderr = log.read_text()
    assert first.returncode == 130, stderr
    assert "Traceback" not in stderr
    last = stderr.strip().splitlines()[-1]
    found = re.fullmatch(rf"cosim: error: interrupted by SIGINT: (\d) of {TINY_RUNS} runs finished, their table "
                         rf"and the manifest are in {re.escape(str(out))}; rerun the same command to resume", last)
    assert found, last
    finished = summaries(out)
    assert int(found.group(1)) == len(finished) < TINY_RUNS
    assert run_folders(out) == set(finished)  # the run going on at the signal finished: nothing abandoned
    table = pd.read_parquet(out / "summary.parquet")
    assert set(table["key"]) == set(finished) and (table["status"] == "ok").all()
    assert pd.read_csv(out / "summary.csv")["key"].tolist() == table["key"].tolist()
    assert read_json(out / MANIFEST_FILE)["interrupted"] == {"signal": "SIGINT", "finished": len(finished),
                                                             "unfinished": TINY_RUNS - len(finished)}
    time.sleep(0.05)  # so that a rewritten summary.json would get a later mtime
    second = subprocess.run(cosim_command("sweep", str(tiny), "--workers", "1", "--out", str(out)),
                            capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    assert (f"{TINY_RUNS} runs, {len(finished)} already done, {TINY_RUNS - len(finished)} to run"
            in second.stderr), second.stderr
    after = summaries(out)
    assert {key: after[key] for key in finished} == finished  # not one finished run was redone
    table = pd.read_parquet(out / "summary.parquet")
    assert len(table) == TINY_RUNS and (table["status"] == "ok").all()
    assert read_json(out / MANIFEST_FILE, null=None)["interrupted"] is None  # null: not interrupted


@pytest.mark.sumo
def test_second_sigterm_abandons_the_running_run_without_a_result(tmp_path: Path) -> None:
    experiment_file = short_then_endless(tmp_path)
    short_key, endless_key = load_experiment(experiment_file).keys
    out, log = tmp_path / "out", tmp_path / "sweep.log"
    with background_sweep(experiment_file, out, log) as process:
        endless = out / RUNS_FOLDER / endless_key
        wait_for(lambda: (endless / RUN_LOG_FILE).exists(), "the endless run to start", process)
        run_processes = run_processes_of(process.pid)
        process.send_signal(signal.SIGTERM)  # as `kill PID` or a batch system's job end
        wait_for(lambda: "cosim: SIGTERM: " in log.read_text(), "the sweep to answer SIGTERM", process)
        time.sleep(0.5)
        assert process.poll() is None, "the first SIGTERM did not wait for the running run"
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=SIGNAL_WAIT_S)
    stderr = log.read_text()
    assert process.returncode == 143, stderr
    assert "Traceback" not in stderr and "1 running run(s) may finish within 30 s" in stderr
    assert stderr.strip().splitlines()[-1].startswith("cosim: error: interrupted by SIGTERM: 1 of 2 runs finished")
    assert set(summaries(out)) == {short_key}
    assert not (endless / SUMMARY_FILE).exists() and not list(endless.glob(".*.tmp"))
    assert pd.read_parquet(out / "summary.parquet")["key"].tolist() == [short_key]
    assert read_json(out / MANIFEST_FILE)["interrupted"] == {"signal": "SIGTERM", "finished": 1, "unfinished": 1}
    assert run_processes and not any(Path(f"/proc/{pid}").exists() for pid in run_processes)


@pytest.mark.sumo
def test_running_run_past_the_grace_period_is_abandoned(tmp_path: Path) -> None:
    experiment = load_experiment(short_then_endless(tmp_path))
    short_key, endless_key = experiment.keys
    endless = tmp_path / "out" / RUNS_FOLDER / endless_key

    def stop_this_process() -> None:  # once the endless run has started (the sweep's handlers are in place)
        deadline = time.monotonic() + SIGNAL_WAIT_S
        while not (endless / RUN_LOG_FILE).exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        # to this thread, not the main one: the kernel may hand a process-directed signal to any thread that
        # does not block it, and the main thread, blocked waiting for the run, then does not wake by itself
        signal.pthread_kill(threading.get_ident(), signal.SIGTERM)

    def not_for_the_test(*_: object) -> None:
        raise AssertionError("SIGTERM reached the test instead of the sweep")

    previous = signal.signal(signal.SIGTERM, not_for_the_test)
    lines: list[str] = []
    sender = threading.Thread(target=stop_this_process)
    try:
        sender.start()
        with pytest.raises(SweepInterrupted) as raised:
            sweep(experiment, tmp_path / "out", workers=1, grace_s=1.0, progress=lines.append)
        sender.join()
        assert signal.getsignal(signal.SIGTERM) is not_for_the_test  # the sweep restored the handler
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert raised.value.exit_code == 143
    assert "cosim: running runs did not finish within 1 s: abandoning them" in lines
    assert raised.value.table["key"].tolist() == [short_key]
    assert not (endless / SUMMARY_FILE).exists() and (endless / RUN_LOG_FILE).exists()  # its log is kept
    assert run_processes_of(os.getpid()) == []


# --- no partially written file is read as a result --------------------------------------------------------

WRITER = """
import sys
import numpy as np
import pandas as pd
from cosim.experiment.store import write_json, write_parquet
folder, rows, version = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
first = version
while True:
    table = pd.DataFrame({"version": np.full(rows, version), "value": np.arange(rows) * float(version)})
    write_parquet(folder + "/table.parquet", table)
    write_json(folder + "/summary.json", {"version": version, "values": list(range(rows // 4))})
    if version == first:
        print("written", flush=True)
    version += 1
"""
WRITER_ROWS = 1_000_000  # a 16 MB table and a 5 MB JSON file: each write takes tens of milliseconds
WRITER_KILLS = 6          # kills checked at least; more until one has landed mid-write (timing varies)
WRITER_MAX_KILLS = 30


def test_writer_killed_mid_write_leaves_the_previous_or_the_new_complete_file(tmp_path: Path) -> None:
    """SIGKILL a process that rewrites a large Parquet table and a large JSON file in a loop at random
    moments: afterwards each file is a complete version (all rows, one version throughout), and the
    killed writes are left as temporary files only, which no reader opens."""
    rng = random.Random(8)
    leftovers = 0
    for kill in range(WRITER_MAX_KILLS):
        if kill >= WRITER_KILLS and leftovers:
            break
        writer = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path), str(WRITER_ROWS), str(1000 * kill)],
                                  stdout=subprocess.PIPE)
        assert writer.stdout is not None and writer.stdout.readline() == b"written\n"
        time.sleep(rng.uniform(0.02, 0.4))
        writer.kill()
        writer.wait()
        table = pd.read_parquet(tmp_path / "table.parquet")
        (version,) = table["version"].unique()
        assert len(table) == WRITER_ROWS and 1000 * kill <= version
        np.testing.assert_array_equal(table["value"].to_numpy(), np.arange(WRITER_ROWS) * float(version))
        summary = read_json(tmp_path / "summary.json")
        assert 1000 * kill <= summary["version"] and summary["values"] == list(range(WRITER_ROWS // 4))
        temporary = list(tmp_path.glob(".*.tmp"))
        leftovers += len(temporary)
        for path in temporary:
            path.unlink()
    assert leftovers >= 1, "no kill landed in the middle of a write"


@pytest.mark.sumo
def test_sweep_redoes_a_run_whose_summary_is_half_written_or_missing(tmp_path: Path) -> None:
    path = tmp_path / "three.toml"
    path.write_text(TINY.replace('["ttc-double-quintic", "sumo"]', '["sumo"]').replace("duration_s = 80.0",
                                                                                       "duration_s = 70.0"))
    experiment = load_experiment(path)
    out = tmp_path / "out"
    reference = sweep(experiment, out, workers=1, progress=lambda _: None)
    intact, half, missing = experiment.keys
    half_summary = out / RUNS_FOLDER / half / SUMMARY_FILE
    text = half_summary.read_bytes()
    half_summary.write_bytes(text[: len(text) // 2])  # as a writer that is not atomic leaves it
    (out / RUNS_FOLDER / missing / SUMMARY_FILE).unlink()  # killed after its tables, before its summary
    (out / RUNS_FOLDER / missing / f".{SUMMARY_FILE}.x1y2.tmp").write_text('{"status": "ok"')
    before = summaries(out)
    lines: list[str] = []
    table = sweep(experiment, out, workers=1, progress=lines.append)
    assert lines[0].startswith("tiny: 3 runs, 1 already done, 2 to run")
    after = summaries(out)
    assert after[intact] == before[intact] and after[half] != before[half] and missing in after
    assert all(read_json(out / RUNS_FOLDER / key / SUMMARY_FILE)["status"] == "ok" for key in experiment.keys)
    assert not list((out / RUNS_FOLDER / missing).glob(".*.tmp"))  # a run starts by removing leftovers
    columns = [c for c in reference.columns if c != "wall_s"]
    pd.testing.assert_frame_equal(table[columns], reference[columns])  # redone runs give the same rows


# --- bad input: one line, exit code 2, nothing run ----------------------------------------------------------

@pytest.fixture
def sumo_must_not_start(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(self: LibsumoKernel, *args: Any, **kwargs: Any) -> None:
        raise AssertionError("SUMO was started for bad input")
    monkeypatch.setattr(LibsumoKernel, "start", refuse)


SCENARIO_INPUTS = {  # case: (substitutions, text before [mission], words the error line must contain)
    "wrong-type": ({"duration_s = ": 'duration_s = "long"'}, "", ("run.duration_s", "expected a number", "'long'")),
    "duration-0": ({"duration_s = ": "duration_s = 0.0"}, "", ("duration_s", "expected a positive number", "0.0")),
    "negative-density": ({"density_veh_h_lane = ": "density_veh_h_lane = -5.0"}, "",
                         ("density_veh_h_lane", "expected a density >= 0", "-5.0")),
    "negative-depart-speed": ({"depart_speed_m_s = ": "depart_speed_m_s = -3.0"}, "", ("depart", ">= 0")),
    "t-safe-0": ({}, "[controller.planner]\nt_safe_s = 0.0\n",
                 ("controller.planner", "t_safe_s must be a positive finite number, got 0.0")),
    "lambda-negative": ({}, "[controller.planner]\nlambda_ttc = -1.0\n",
                        ("controller.planner", "lambda_ttc must be a finite number >= 0, got -1.0")),
    "unknown-planner-key": ({}, "[controller.planner]\nt_save_s = 2.0\n",
                            ("controller.planner.t_save_s", "unknown key")),
}


@pytest.mark.parametrize("case", list(SCENARIO_INPUTS))
def test_bad_scenario_file_is_one_error_line(case: str, tmp_path: Path, sumo_must_not_start: None) -> None:
    substitutions, before_mission, words = SCENARIO_INPUTS[case]
    scenario = ramp_scenario(tmp_path, "bad", substitutions=substitutions, before_mission=before_mission)
    code, stdout, stderr = call_cli(["run", str(scenario), "--out", str(tmp_path / "out")])
    line = only_error_line(stderr)
    assert code == 2 and stdout == "" and "bad.toml: " in line, line
    assert all(word in line for word in words), f"{line!r} does not name all of {words}"
    assert not (tmp_path / "out").exists()


EXPERIMENT_INPUTS = {  # case: (replaced, replacement, words the error line must contain)
    "unknown-key": ("seeds = 3", "seeds = 3\ncolour = 1", ("colour", "unknown key")),
    "wrong-type": ("seeds = 3", 'seeds = "three"', ("seeds", "'three'")),
    "negative-density": ("[1200.0]", "[-600.0]", ("densities_veh_h_lane", "expected densities >= 0")),
    "duration-0": ("duration_s = 80.0", "duration_s = 0.0", ("duration_s", "expected a duration > 0 s")),
    "t-safe-negative": ("duration_s = 80.0", "duration_s = 80.0\n[configs.bad]\nt_safe_s = -1.0",
                        ("configs.bad", "t_safe_s must be a positive finite number, got -1.0")),
    "lambda-negative": ("duration_s = 80.0", "duration_s = 80.0\n[configs.bad]\nlambda_jerk = -2.0",
                        ("configs.bad", "lambda_jerk must be a finite number >= 0")),
    "unknown-planner": ('"sumo"]', '"warp"]', ("planners", "unknown planner 'warp'")),
    "not-toml": ("seeds = 3", "seeds = = 3", ("not valid TOML", "line 5")),
}


@pytest.mark.parametrize("case", list(EXPERIMENT_INPUTS))
def test_bad_experiment_file_is_one_error_line(case: str, tmp_path: Path, sumo_must_not_start: None) -> None:
    replaced, replacement, words = EXPERIMENT_INPUTS[case]
    assert replaced in TINY
    (tmp_path / "bad.toml").write_text(TINY.replace(replaced, replacement, 1))
    code, _stdout, stderr = call_cli(["sweep", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "out")])
    line = only_error_line(stderr)
    assert code == 2 and "bad.toml: " in line, line
    assert all(word in line for word in words), f"{line!r} does not name all of {words}"
    assert not (tmp_path / "out").exists()


CLI_INPUTS = {  # case: (arguments, words the error line must contain)
    "workers-0": (["sweep", "EXPERIMENT", "--workers", "0"], ("--workers", "at least 1 worker, got 0")),
    "workers-not-int": (["sweep", "EXPERIMENT", "--workers", "two"], ("--workers", "invalid int value: 'two'")),
    "timeout-0": (["sweep", "EXPERIMENT", "--timeout-s", "0"], ("--timeout-s", "> 0 s")),
    "retries-negative": (["sweep", "EXPERIMENT", "--retries", "-1"], ("--retries", ">= 0, got -1")),
    "no-experiment": (["sweep"], ("required: EXPERIMENT", "cosim sweep --help")),
    "experiment-missing": (["sweep", "nowhere.toml"], ("nowhere.toml", "file not found")),
    "seed-negative": (["run", "ramp", "--seed", "-1"], ("seed", ">= 0, got -1")),
    "duration-0": (["run", "ramp", "--duration", "0"], ("duration", "> 0 s, got 0.0")),
    "protected-sumo-option": (["run", "ramp", "--sumo-arg", "seed=3"],
                              ("--sumo-arg", "'seed'", "cannot be overridden")),
    "unknown-option": (["run", "ramp", "--frobnicate"], ("unrecognized arguments: --frobnicate",)),
    "style-unknown": (["run", "ramp", "--style", "sporty"], ("--style", "unknown style 'sporty'", "'adaptive'")),
}


@pytest.mark.parametrize("case", list(CLI_INPUTS))
def test_bad_cli_argument_is_one_error_line(case: str, tiny: Path, tmp_path: Path, sumo_must_not_start: None) -> None:
    arguments, words = CLI_INPUTS[case]
    arguments = [str(tiny) if argument == "EXPERIMENT" else argument for argument in arguments]
    code, _stdout, stderr = call_cli([*arguments, "--out", str(tmp_path / "out")])
    line = only_error_line(stderr)
    assert code == 2 and all(word in line for word in words), line
    assert not (tmp_path / "out").exists()


# --- network and route files ------------------------------------------------------------------------------

def network_scenario(folder: Path, name: str, network_text: str) -> Path:
    (folder / f"{name}.net.xml").write_text(network_text)
    text = (SCENARIO_DIR / "ramp.toml").read_text().replace('network = "ramp"', f'network = "{name}.net.xml"')
    path = folder / f"{name}.toml"
    path.write_text(text.replace('name = "ramp"', f'name = "{name}"'))
    return path


@pytest.mark.sumo
def test_network_labelled_with_an_old_sumo_version_runs_as_the_original(tmp_path: Path) -> None:
    """SUMO reads a network by its content; the ``version`` attribute only switches compatibility
    behaviour for old files. Relabelled ``0.13``, the bundled ramp gives the very same run."""
    original = net_file("ramp").read_text()
    relabelled, count = re.subn(r'<net version="[^"]+"', '<net version="0.13"', original, count=1)
    assert count == 1
    scenario = network_scenario(tmp_path, "old", relabelled)
    code_old, _, _ = call_cli(["run", str(scenario), "--duration", "80", "--json", "--out", str(tmp_path / "a")])
    code_new, _, _ = call_cli(["run", "ramp", "--duration", "80", "--json", "--out", str(tmp_path / "b")])
    assert code_old == code_new == 0
    old, new = (pd.Series(read_json(tmp_path / folder / SUMMARY_FILE)).drop(["wall_s", "scenario"])
                for folder in ("a", "b"))
    pd.testing.assert_series_equal(old, new)  # NaN equals NaN here


def test_file_that_is_not_a_network_is_one_error_line(tmp_path: Path, sumo_must_not_start: None) -> None:
    scenario = network_scenario(tmp_path, "routes", '<routes>\n  <vType id="car"/>\n</routes>\n')
    code, _stdout, stderr = call_cli(["run", str(scenario), "--out", str(tmp_path / "out")])
    line = only_error_line(stderr)
    assert code == 2 and "routes.net.xml" in line, line


def test_network_sumolib_cannot_read_is_one_error_line(tmp_path: Path, sumo_must_not_start: None) -> None:
    text, count = re.subn(r'(<connection from="ramp_in" to="merge" fromLane="0" toLane=")\d+"', r'\g<1>7"',
                          net_file("ramp").read_text(), count=1)
    assert count == 1
    scenario = network_scenario(tmp_path, "badlane", text)
    code, _stdout, stderr = call_cli(["run", str(scenario), "--out", str(tmp_path / "out")])
    line = only_error_line(stderr)
    assert code == 2 and "badlane.net.xml" in line, line


@pytest.mark.sumo
def test_network_sumo_refuses_is_a_failed_run_with_sumo_s_message(tmp_path: Path,
                                                                   capfd: pytest.CaptureFixture[str]) -> None:
    """sumolib reads it (so the scenario loads), SUMO does not: a failed run, and SUMO's own error (on the
    terminal, or in ``run.log`` in a sweep) says why."""
    text = net_file("ramp").read_text().replace('type="priority"', 'type="warp"', 1)
    scenario = network_scenario(tmp_path, "badtype", text)
    code = main(["run", str(scenario), "--duration", "80", "--out", str(tmp_path / "out")])
    captured = capfd.readouterr()
    assert code == 1 and "Traceback" not in captured.err
    assert captured.err.strip().splitlines()[-1].startswith("cosim: run failed: SimulationError: SUMO did not start")
    assert "Error: Attribute 'type' in definition of junction 'accel_end' is not a valid node type." in captured.err
    summary = read_json(tmp_path / "out" / SUMMARY_FILE)
    assert summary["status"] == "failed" and summary["error"].startswith("SimulationError: SUMO did not start")


def sumocfg_scenario(folder: Path, routes: str) -> Path:
    (folder / "user.rou.xml").write_text(routes)
    (folder / "user.sumocfg").write_text(f'<configuration><input><net-file value="{net_file("highway")}"/>'
                                         '<route-files value="user.rou.xml"/></input></configuration>\n')
    path = folder / "user.toml"
    path.write_text('network = "user.sumocfg"\n[run]\nduration_s = 60.0\nwarmup_s = 40.0\n'
                    '[ego]\nroute = ["hw_in", "hw_mid", "hw_out"]\n[mission]\nkind = "lane"\nlane = 1\n')
    return path


ROUTES_NOT_CLOSED = ('<routes>\n  <route id="r" edges="hw_in hw_mid hw_out"/>\n'
                     '  <flow id="f" route="r" begin="0" end="60" vehsPerHour="900"\n</routes>\n')
ROUTES_UNKNOWN_EDGE = ('<routes>\n  <route id="r" edges="hw_in nowhere hw_out"/>\n'
                       '  <flow id="f" route="r" begin="0" end="60" vehsPerHour="900"/>\n</routes>\n')


def test_route_file_of_a_sumocfg_that_does_not_parse_is_bad_input(tmp_path: Path) -> None:
    """Found when the scenario loads (exit 2, one line naming the file and line), before SUMO starts."""
    code, _stdout, stderr = call_cli(["run", str(sumocfg_scenario(tmp_path, ROUTES_NOT_CLOSED)),
                                      "--out", str(tmp_path / "out")])
    assert code == 2 and "Traceback" not in stderr
    assert re.fullmatch(r"cosim: error: .*user\.rou\.xml: XML does not parse at line 4, column 0.*", stderr.strip())
    assert not (tmp_path / "out").exists()


@pytest.mark.sumo
def test_route_over_an_edge_sumo_does_not_know_is_a_failed_run_naming_it(tmp_path: Path) -> None:
    code, _stdout, stderr = call_cli(["run", str(sumocfg_scenario(tmp_path, ROUTES_UNKNOWN_EDGE)),
                                      "--out", str(tmp_path / "out")])
    assert code == 1 and "Traceback" not in stderr
    reason = r"SimulationError: SUMO did not start .*The edge 'nowhere' within the route 'r' is not known"
    lines = [line for line in stderr.splitlines() if line.startswith("cosim: run failed:")]
    assert len(lines) == 1 and re.search(reason, lines[0]), stderr  # SUMO's multi-line message on one line
    assert read_json(tmp_path / "out" / SUMMARY_FILE)["status"] == "failed"


# --- faults inside a run ----------------------------------------------------------------------------------

def assert_failed_run_kept_its_logs(out: Path, code: int, stderr: str, reason: str) -> dict[str, Any]:
    """``cosim run`` said the run failed with ``reason`` (regex) and wrote its summary and logs."""
    assert code == 1 and "Traceback" not in stderr
    assert re.fullmatch(rf"cosim: run failed: {reason}", stderr.strip().splitlines()[-1]), stderr
    summary = read_json(out / SUMMARY_FILE)
    assert summary["status"] == "failed" and re.fullmatch(reason, summary["error"])
    assert all((out / name).is_file() for name in (EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE, RUN_FILE))
    return summary


@pytest.mark.sumo
def test_blocked_ego_entry_fails_the_run_after_the_stated_wait(tmp_path: Path) -> None:
    """A stalled scripted vehicle stands where the ego is to depart: the ego waits ``ego_insert_timeout_s``."""
    stalled = ('[[vehicles]]\nid = "stalled"\nroute = ["ramp_in", "merge", "hw_out"]\ndepart_pos_m = 12.0\n'
               "depart_speed_m_s = 0.0\nmax_speed_m_s = 0.0\nkeep_lane = true\n")
    scenario = ramp_scenario(tmp_path, "blocked", before_mission=stalled,
                             substitutions={"warmup_s = ": "warmup_s = 60.0\nego_insert_timeout_s = 3.0"})
    code, _stdout, stderr = call_cli(["run", str(scenario), "--duration", "80", "--out", str(tmp_path / "out")])
    reason = r"SimulationError: the ego could not be inserted within 3 s \(entry 'ramp_in' blocked\)"
    summary = assert_failed_run_kept_its_logs(tmp_path / "out", code, stderr, reason)
    assert summary["sim_s"] == pytest.approx(60.0 + 3.0 + 0.1)  # gave up one step after the wait


@pytest.mark.sumo
def test_ego_removed_mid_run_ends_it_with_a_reason_and_keeps_its_steps(tmp_path: Path,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    step = LibsumoKernel.step

    def step_then_remove_the_ego(self: LibsumoKernel) -> None:  # as SUMO does to a vehicle it cannot place
        step(self)
        if abs(self.time_s - EGO_REMOVED_AT_S) < 1e-6:
            self.api.vehicle.remove("ego")

    monkeypatch.setattr(LibsumoKernel, "step", step_then_remove_the_ego)
    code, _stdout, stderr = call_cli(["run", "ramp", "--duration", "80", "--out", str(tmp_path / "out")])
    assert_failed_run_kept_its_logs(tmp_path / "out", code, stderr, r"SimulationError: the ego left the network at t = [0-9.]+ s without arriving \(removed by SUMO or TraCI\)")
    steps = pd.read_parquet(tmp_path / "out" / EGO_STEPS_FILE)
    assert steps["time_s"].max() == pytest.approx(EGO_REMOVED_AT_S - 0.1)  # every step until the removal


@pytest.mark.sumo
def test_sumo_error_mid_run_ends_it_with_a_reason_and_keeps_its_steps(tmp_path: Path,
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    import libsumo

    simulation_step = libsumo.simulationStep

    def failing_step(*args: Any) -> Any:
        if libsumo.simulation.getTime() >= EGO_REMOVED_AT_S - 1e-6:
            raise libsumo.TraCIException("simulated SUMO failure")
        return simulation_step(*args)

    monkeypatch.setattr(libsumo, "simulationStep", failing_step)
    code, _stdout, stderr = call_cli(["run", "ramp", "--duration", "80", "--out", str(tmp_path / "out")])
    assert_failed_run_kept_its_logs(tmp_path / "out", code, stderr,
                                    r"SimulationError: SUMO: step: simulated SUMO failure")
    assert pd.read_parquet(tmp_path / "out" / EGO_STEPS_FILE)["time_s"].max() == pytest.approx(EGO_REMOVED_AT_S)


def failing_run(folder: Path, scenario: str, *, quintic_too: bool) -> tuple[int, dict[str, Any], pd.DataFrame, int]:
    """``cosim run SCENARIO`` (140 s) whose ttc-double-quintic planner raises PlanningError on every call (a
    solver failure), and with ``quintic_too`` the closed-form quintic as well (the controller's stand-in at
    a lane end), with SUMO's ``time-to-teleport`` at 5 s: (exit code, summary, ego steps, failed calls)."""
    from cosim.planning.baselines import QuinticPlanner
    from cosim.planning.ttc_double_quintic import TTCDoubleQuinticPlanner

    calls = [0]

    def solver_fails(self: object, request: object) -> None:
        calls[0] += 1
        raise PlanningError("the QP solver failed (test)")

    out = folder / "run"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(TTCDoubleQuinticPlanner, "plan", solver_fails)
        if quintic_too:
            patch.setattr(QuinticPlanner, "plan", solver_fails)
        code, _stdout, _stderr = call_cli(["run", scenario, "--duration", "140", "--sumo-arg", "time-to-teleport=5",
                                           "--json", "--out", str(out)])
    return code, read_json(out / SUMMARY_FILE), pd.read_parquet(out / EGO_STEPS_FILE), calls[0]


@pytest.fixture(scope="module")
def planner_always_failing(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict[str, Any], pd.DataFrame, int]:
    """The ramp with every planner failing (the stand-in included): the ego cannot leave its lane."""
    return failing_run(tmp_path_factory.mktemp("failing_planner"), "ramp", quintic_too=True)


@pytest.mark.sumo
def test_a_planner_failing_at_a_lane_end_is_replaced_by_the_quintic_and_counted(tmp_path: Path) -> None:
    """The searching planner failing on every call on the ramp: out of the ending lane the controller's
    closed-form quintic stands in (what no plan can do within the comfort bounds there, creeping or at
    rest, it does time-stretched), so the ego still merges; every step that used the stand-in is a
    counted fallback, in the summary and in the step table alike."""
    code, summary, steps, calls = failing_run(tmp_path, "ramp", quintic_too=False)
    assert code == 0 and summary["status"] == "ok" and summary["mission_success"] and calls > 0
    assert summary["planner_fallbacks"] == steps["planner_fallback"].sum() > 0


@pytest.mark.sumo
def test_planner_failure_keeps_the_lane_and_is_counted(
        planner_always_failing: tuple[int, dict[str, Any], pd.DataFrame, int]) -> None:
    code, summary, steps, calls = planner_always_failing
    assert code == 0 and summary["status"] == "ok"
    # every attempt out of the ending lane asks the searching planner, then its stand-in: two failed calls
    assert summary["planner_fallbacks"] == steps["planner_fallback"].sum() > 0
    assert calls == 2 * summary["planner_fallbacks"]
    assert (steps["planner_state"] == "keep").all() and steps["route_d_m"].abs().max() < 1e-9


@pytest.mark.sumo
def test_ego_teleported_by_sumo_is_counted_and_the_run_goes_on(
        planner_always_failing: tuple[int, dict[str, Any], pd.DataFrame, int]) -> None:
    """The ego that never merges is stuck at the end of the acceleration lane; SUMO teleports it."""
    code, summary, steps, _calls = planner_always_failing
    assert code == 0 and summary["status"] == "ok" and summary["ego_teleports"] >= 1
    merge_rows = steps[steps["edge_id"] == "merge"]
    assert (merge_rows["lane_index"] == 0).all() and merge_rows["speed_m_s"].min() < 0.1  # it stood at the end


@pytest.mark.sumo
def test_non_finite_planner_output_falls_back_and_is_counted(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from cosim.planning.baselines import QuinticPlanner

    calls = [0]

    def not_a_number(self: QuinticPlanner, start: object, target_d: float, duration: float) -> list:
        calls[0] += 1
        return [(duration, np.full(6, np.nan))]

    monkeypatch.setattr(QuinticPlanner, "transition", not_a_number)
    code, _stdout, stderr = call_cli(["run", "ramp", "--planner", "quintic", "--duration", "100", "--json",
                                      "--out", str(tmp_path / "out")])
    assert code == 0, stderr
    summary = read_json(tmp_path / "out" / SUMMARY_FILE)
    steps = pd.read_parquet(tmp_path / "out" / EGO_STEPS_FILE)
    assert summary["status"] == "ok" and calls[0] > 0
    assert summary["planner_fallbacks"] == steps["planner_fallback"].sum() > 0
    assert steps["route_d_m"].abs().max() < 1e-9


@pytest.mark.sumo
def test_neighbour_with_non_finite_state_is_dropped_in_a_real_run(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    neighbours = LibsumoKernel.neighbours
    corrupted = [0]

    def first_one_corrupted(self: LibsumoKernel, ego_id: str, radius_m: float) -> tuple:
        found = neighbours(self, ego_id, radius_m)
        if not found:
            return found
        corrupted[0] += 1
        return (replace(found[0], rel_vs_m_s=math.nan, accel_m_s2=math.inf), *found[1:])

    monkeypatch.setattr(LibsumoKernel, "neighbours", first_one_corrupted)
    code, _stdout, stderr = call_cli(["run", "ramp", "--duration", "100", "--json", "--out", str(tmp_path / "out")])
    summary = read_json(tmp_path / "out" / SUMMARY_FILE)
    assert code == 0 and summary["status"] == "ok", stderr
    assert summary["neighbours_dropped"] == corrupted[0] > 0
    assert all(math.isfinite(summary[name]) for name in ("min_ttc_s", "min_gap_m", "max_lat_jerk_m_s3"))
