"""Sweeps for real: the same table from 1 or 2 local workers and from a Dask cluster, resume after a
SIGKILL of the whole sweep, failed, crashed and timed-out runs as rows, bad input before any run."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from analysis.load import load_results
from cosim.errors import InputError
from cosim.experiment.executors import RUN_LOG_FILE
from cosim.experiment.scenario import SCENARIO_DIR
from cosim.experiment.store import read_json, write_json
from cosim.experiment.sweep import MANIFEST_FILE, RUNS_FOLDER, load_experiment, sweep
from cosim.sumo.netbuild import net_file
from sweep_support import TINY, TINY_RUNS, cosim_command, run_processes_of, summaries


def comparable(table: pd.DataFrame) -> pd.DataFrame:
    """Every column but the wall time, rows sorted by key."""
    return table.drop(columns=["wall_s"]).sort_values("key").reset_index(drop=True)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("experiment") / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def reference_folder(tiny: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The results folder of the tiny grid swept once with one local worker (do not modify)."""
    folder = tmp_path_factory.mktemp("reference")
    sweep(load_experiment(tiny), folder, workers=1, progress=lambda _: None)
    return folder


@pytest.fixture(scope="module")
def reference(reference_folder: Path) -> pd.DataFrame:
    return pd.read_parquet(reference_folder / "summary.parquet")


@pytest.mark.sumo
def test_same_table_when_run_again_and_with_two_workers(tiny: Path, reference: pd.DataFrame, tmp_path: Path) -> None:
    assert len(reference) == TINY_RUNS and (reference["status"] == "ok").all(), reference["error"].tolist()
    assert reference["key"].is_unique
    # common random numbers: both planners on the same seeds
    assert sorted(reference.groupby("planner")["seed"].apply(sorted).tolist()) == [[1, 2, 3], [1, 2, 3]]
    again = sweep(load_experiment(tiny), tmp_path / "again", workers=1, progress=lambda _: None)
    parallel = sweep(load_experiment(tiny), tmp_path / "parallel", workers=2, progress=lambda _: None)
    pd.testing.assert_frame_equal(comparable(again), comparable(reference))
    pd.testing.assert_frame_equal(comparable(parallel), comparable(reference))
    # the summary table on disk is the returned one, and the report's loader accepts it
    on_disk = pd.read_parquet(tmp_path / "parallel" / "summary.parquet")
    pd.testing.assert_frame_equal(comparable(on_disk), comparable(parallel))
    assert len(load_results(tmp_path / "parallel").ok) == TINY_RUNS
    assert run_processes_of(os.getpid()) == []  # no run process outlives its sweep


@pytest.mark.sumo
def test_rerun_skips_finished_runs_and_redoes_failed_ones(tiny: Path, reference_folder: Path,
                                                         reference: pd.DataFrame, tmp_path: Path) -> None:
    experiment = load_experiment(tiny)
    out = tmp_path / "resume"
    shutil.copytree(reference_folder, out)
    redo = experiment.keys[2]
    summary_path = out / RUNS_FOLDER / redo / "summary.json"
    write_json(summary_path, {**read_json(summary_path), "status": "failed", "error": "marked failed by the test"})
    before = summaries(out)
    lines: list[str] = []
    table = sweep(experiment, out, workers=2, progress=lines.append)
    assert lines[0].startswith(f"tiny: {TINY_RUNS} runs, {TINY_RUNS - 1} already done, 1 to run")
    after = summaries(out)
    assert {key for key in before if before[key] != after[key]} == {redo}
    assert read_json(summary_path)["status"] == "ok"
    pd.testing.assert_frame_equal(comparable(table), comparable(reference))


@pytest.mark.sumo
def test_sigkilled_sweep_resumes_without_redoing_finished_runs(tiny: Path, reference: pd.DataFrame,
                                                               tmp_path: Path) -> None:
    out = tmp_path / "killed"
    log = (tmp_path / "first.log").open("w")
    first = subprocess.Popen(cosim_command("sweep", str(tiny), "--workers", "1", "--out", str(out)),
                             stdout=log, stderr=log, start_new_session=True)
    deadline = time.monotonic() + 120.0  # [s] generous: imports and the first runs on a loaded machine
    while len(summaries(out)) < 2 and first.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(first.pid, signal.SIGKILL)  # the sweep and its run processes
    first.wait()
    finished = summaries(out)
    assert 2 <= len(finished) < TINY_RUNS, f"could not interrupt the sweep mid-way ({len(finished)} runs done)"
    assert all(read_json(out / RUNS_FOLDER / key / "summary.json")["status"] == "ok" for key in finished)
    assert not (out / "summary.parquet").exists()
    time.sleep(0.05)  # so that a rewritten summary.json would get a later mtime
    second = subprocess.run(cosim_command("sweep", str(tiny), "--workers", "2", "--out", str(out)),
                            capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    assert (f"{TINY_RUNS} runs, {len(finished)} already done, {TINY_RUNS - len(finished)} to run"
            in second.stderr), second.stderr
    after = summaries(out)
    assert {key: after[key] for key in finished} == finished  # not one finished run was redone
    assert len(after) == TINY_RUNS
    assert all(after[key][0] > max(mtime for mtime, _ in finished.values()) for key in set(after) - set(finished))
    table = pd.read_parquet(out / "summary.parquet")
    pd.testing.assert_frame_equal(comparable(table), comparable(reference))


def _broken_network_scenario(folder: Path) -> Path:
    """The bundled ramp scenario on a copy of its network cut off mid-file (not valid XML)."""
    text = net_file("ramp").read_text()
    (folder / "broken.net.xml").write_text(text[: len(text) // 2])
    scenario = (SCENARIO_DIR / "ramp.toml").read_text()
    scenario = scenario.replace('name = "ramp"', 'name = "broken"').replace('network = "ramp"',
                                                                            'network = "broken.net.xml"')
    path = folder / "broken.toml"
    path.write_text(scenario)
    return path


@pytest.mark.sumo
def test_run_on_a_corrupt_network_is_a_failed_row_and_the_other_runs_finish(tmp_path: Path) -> None:
    _broken_network_scenario(tmp_path)
    (tmp_path / "mixed.toml").write_text(TINY.replace('["ramp"]', '["ramp", "broken.toml"]')
                                         .replace("seeds = 3", "seeds = 1"))
    experiment = load_experiment(tmp_path / "mixed.toml")
    lines: list[str] = []
    table = sweep(experiment, tmp_path / "out", workers=2, retries=1, progress=lines.append)
    assert len(table) == 4
    ok, failed = table[table["scenario"] == "ramp"], table[table["scenario"] == "broken"]
    assert (ok["status"] == "ok").all() and (failed["status"] == "failed").all()
    for error in failed["error"]:  # the parser's message, naming the file
        assert "broken.net.xml" in error and "parse" in error.lower(), error
    retried = [line for line in lines if "after 2 attempts" in line]
    assert len(retried) == 2 and all("broken" in line for line in retried)  # only failed runs are retried
    manifest = read_json(tmp_path / "out" / MANIFEST_FILE)
    assert "broken.net.xml" in manifest["scenarios"]["broken.toml"]["network_error"]
    results = load_results(tmp_path / "out")  # the report reads a table with failed rows
    assert len(results.ok) == 2 and set(results.failed["scenario"]) == {"broken"}


def _ramp_scenario(folder: Path, name: str, duration_s: float) -> None:
    scenario = (SCENARIO_DIR / "ramp.toml").read_text().replace('name = "ramp"', f'name = "{name}"')
    scenario = re.sub(r"(?m)^duration_s = [0-9.]+", f"duration_s = {duration_s}", scenario, count=1)
    (folder / f"{name}.toml").write_text(scenario.replace('network = "ramp"', f'network = "{net_file("ramp")}"'))


def _endless_experiment(folder: Path) -> Path:
    """An experiment of two runs: first the ramp for 100000 simulated seconds (minutes of wall time), then
    the ramp for 70 s (about 0.5 s of wall time); no duration_s, so each keeps its scenario's."""
    _ramp_scenario(folder, "endless", 100000.0)
    _ramp_scenario(folder, "short", 70.0)
    path = folder / "endless_then_short.toml"
    path.write_text('name = "endless"\nscenarios = ["endless.toml", "short.toml"]\n'
                    'densities_veh_h_lane = [600.0]\nplanners = ["sumo"]\nseeds = 1\n')
    return path


@pytest.mark.sumo
def test_run_whose_process_dies_is_a_failed_row_and_the_sweep_goes_on(tmp_path: Path) -> None:
    experiment = load_experiment(_endless_experiment(tmp_path))
    endless = tmp_path / "out" / RUNS_FOLDER / experiment.keys[0]

    def kill_the_endless_run() -> None:  # as a segfault or the out-of-memory killer would
        deadline = time.monotonic() + 120.0
        while not (endless / RUN_LOG_FILE).exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        for pid in run_processes_of(os.getpid()):
            os.kill(pid, signal.SIGKILL)

    killer = threading.Thread(target=kill_the_endless_run)
    killer.start()
    table = sweep(experiment, tmp_path / "out", workers=1, progress=lambda _: None)
    killer.join()
    rows = table.set_index("scenario")
    assert rows.loc["endless", "status"] == "failed"
    assert rows.loc["endless", "error"].startswith("the run process died during the run (signal SIGKILL")
    assert rows.loc["short", "status"] == "ok"  # in a fresh run process
    assert read_json(endless / "summary.json")["status"] == "failed"


@pytest.mark.sumo
def test_run_over_its_time_limit_is_a_failed_row_and_the_sweep_goes_on(tmp_path: Path) -> None:
    table = sweep(load_experiment(_endless_experiment(tmp_path)), tmp_path / "out", workers=1, timeout_s=4.0,
                  progress=lambda _: None)
    rows = table.set_index("scenario")
    assert rows.loc["endless", "status"] == "failed"
    assert rows.loc["endless", "error"] == "timed out after 4 s"
    assert rows.loc["short", "status"] == "ok"  # ran after the killed one, in a fresh run process
    endless = tmp_path / "out" / RUNS_FOLDER / table.loc[table["scenario"] == "endless", "key"].item()
    assert read_json(endless / "summary.json")["status"] == "failed"
    assert not (endless / "ego_steps.parquet").exists() and not list(endless.glob(".*.tmp"))
    assert run_processes_of(os.getpid()) == []


def test_bad_scenario_file_stops_the_sweep_before_any_run(tmp_path: Path) -> None:
    scenario = (SCENARIO_DIR / "ramp.toml").read_text().replace("[mission]", "[mission]\nspeed_kmh = 3")
    (tmp_path / "typo.toml").write_text(scenario)
    (tmp_path / "bad.toml").write_text(TINY.replace('["ramp"]', '["ramp", "typo.toml"]'))
    with pytest.raises(InputError, match=r"typo\.toml.*speed_kmh"):
        load_experiment(tmp_path / "bad.toml")
    (tmp_path / "short.toml").write_text(TINY.replace("duration_s = 80.0", "duration_s = 50.0"))
    with pytest.raises(InputError, match=r"short\.toml: duration_s: .*warm-up of scenario 'ramp' \(60 s\)"):
        load_experiment(tmp_path / "short.toml")
    (tmp_path / "twice.toml").write_text(TINY.replace('["ramp"]', '["ramp", "ramp"]'))
    with pytest.raises(InputError, match="scenarios"):
        load_experiment(tmp_path / "twice.toml")
    (tmp_path / "ok.toml").write_text(TINY)
    for option, value in (("--timeout-s", {"timeout_s": 0.0}), ("--retries", {"retries": -1}),
                          ("--workers", {"workers": 0})):
        with pytest.raises(InputError, match=option):
            sweep(load_experiment(tmp_path / "ok.toml"), tmp_path / "never", **value)
    assert not (tmp_path / "never").exists()


def test_run_keys_follow_file_contents_not_paths(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    first = tmp_path / "first"
    first.mkdir()
    (first / "road.net.xml").write_bytes(net_file("ramp").read_bytes())
    scenario = (SCENARIO_DIR / "ramp.toml").read_text().replace('network = "ramp"', 'network = "road.net.xml"')
    (first / "copy.toml").write_text(scenario.replace('name = "ramp"', 'name = "copy"'))
    (first / "study.toml").write_text(TINY.replace('["ramp"]', '["copy.toml"]'))
    monkeypatch.chdir(tmp_path)
    keys = load_experiment("first/study.toml").keys
    assert len(set(keys)) == TINY_RUNS
    monkeypatch.chdir(first)
    assert load_experiment("study.toml").keys == keys  # the same runs from another working directory
    second = shutil.copytree(first, tmp_path / "second")
    assert load_experiment(second / "study.toml").keys == keys  # ... or another place (a cluster node)
    with (second / "road.net.xml").open("a") as network:
        network.write("<!-- edited -->\n")
    assert not set(load_experiment(second / "study.toml").keys) & set(keys)  # other network bytes: other runs


@pytest.mark.sumo
@pytest.mark.parametrize("workers, threads", [(2, 1), (1, 2)])
def test_dask_cluster_gives_the_local_table(tiny: Path, reference: pd.DataFrame, tmp_path: Path, workers: int,
                                            threads: int) -> None:
    """Also with two threads in one Dask worker: each thread's runs execute in its own run process."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=workers, threads_per_worker=threads, processes=True,
                                  dashboard_address=None, silence_logs=40) as cluster:
        lines: list[str] = []
        table = sweep(load_experiment(tiny), tmp_path / "dask", scheduler=cluster.scheduler_address,
                      progress=lines.append)
    assert "Dask scheduler" in lines[0] and "2 worker thread(s)" in lines[0]
    pd.testing.assert_frame_equal(comparable(table), comparable(reference))
    assert all((tmp_path / "dask" / RUNS_FOLDER / key / RUN_LOG_FILE).is_file() for key in table["key"])
