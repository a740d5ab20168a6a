"""A run's complete record (issue 16): every effective setting in ``resolved.json`` and a SUMO configuration
that replays its HDV traffic."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from cosim.experiment.runner import RunSpec, read_resolved, run
from cosim.sumo.netbuild import find_sumo_binary

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def ablation_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("record") / "run"
    run(RunSpec("ramp", planner="quintic", density_veh_h_lane=600.0, seed=3, duration_s=75.0,
                config="strict", planner_overrides={"t_safe_s": 4.0}), out)
    return out


def test_resolved_settings_carry_the_overrides_and_the_run_identity(ablation_run: Path) -> None:
    resolved = read_resolved(ablation_run)
    assert resolved["planner"] == "quintic" and resolved["config"] == "strict" and resolved["seed"] == 3
    assert resolved["density_veh_h_lane"] == 600.0 and resolved["duration_s"] == 75.0
    planner = resolved["settings"]["controller"]["planner"]
    assert planner["t_safe_s"] == 4.0  # the override, not the scenario's 2.5
    assert resolved["settings"]["run"]["duration_s"] == 75.0
    assert resolved["sumo_command"][0].endswith("sumo") and "--seed" in resolved["sumo_command"]
    events = json.loads((ablation_run / "run.json").read_text(encoding="utf-8"))
    assert events["sumo_command"] == resolved["sumo_command"]   # run.json carries the command line too


def test_the_replay_configuration_runs_the_same_hdv_demand(ablation_run: Path) -> None:
    folder = ablation_run / "sumo"
    config = folder / "run.sumocfg"
    before = {path.name: path.read_bytes() for path in folder.iterdir() if path.is_file()}
    done = subprocess.run([str(find_sumo_binary("sumo")), "-c", str(config), "--duration-log.statistics", "true",
                           "--no-step-log", "true"], capture_output=True, text=True, timeout=300, cwd=folder)
    assert done.returncode == 0, done.stderr[-2000:]
    inserted = int(re.search(r"Inserted:\s*(\d+)", done.stdout).group(1))
    summary = json.loads((ablation_run / "summary.json").read_text())
    assert inserted == summary["inserted"]  # the ego (inserted over TraCI) is not in the replay nor in "inserted"
    # the replay's outputs are new "replay." files: the run's own SUMO outputs are untouched
    after = {path.name: path.read_bytes() for path in folder.iterdir() if path.is_file()}
    assert {name: after[name] for name in before} == before
    assert any(name.startswith("replay.") for name in set(after) - set(before))


def test_a_run_into_a_relative_folder_replays_from_any_folder(tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """``cosim run ramp -o out``: SUMO reads a configuration's relative paths from the configuration's own
    folder, so the recorded command line and ``run.sumocfg`` name the run's files by absolute paths."""
    monkeypatch.chdir(tmp_path)
    run(RunSpec("ramp", planner="sumo", density_veh_h_lane=600.0, seed=2, duration_s=65.0), "out")
    command = read_resolved(tmp_path / "out")["sumo_command"]
    for flag in ("-n", "-r", "-a"):
        files = command[command.index(flag) + 1].split(",")
        assert all(Path(name).is_absolute() and Path(name).is_file() for name in files), (flag, files)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    done = subprocess.run([str(find_sumo_binary("sumo")), "-c", str(tmp_path / "out" / "sumo" / "run.sumocfg"),
                           "--duration-log.statistics", "true"], capture_output=True, text=True, timeout=300,
                          cwd=elsewhere)
    assert done.returncode == 0, done.stderr[-2000:]
    inserted = int(re.search(r"Inserted:\s*(\d+)", done.stdout).group(1))
    assert inserted == json.loads((tmp_path / "out" / "summary.json").read_text())["inserted"] > 0


def test_reading_a_folder_without_a_record_is_one_clear_error(tmp_path: Path) -> None:
    from cosim.errors import InputError
    with pytest.raises(InputError, match="resolved.json"):
        read_resolved(tmp_path)


def test_the_example_trace_of_an_ablation_run_draws_its_own_t_safe(ablation_run: Path, tmp_path: Path) -> None:
    """The report's trace figure of a real run with ``t_safe_s`` overridden to 4 s marks T_safe at 4 s, read
    from the run's ``resolved.json`` in the sweep layout (``runs/<key>/``), not the planner's 2.5 s default."""
    import pandas as pd

    from analysis.figures import planner_colours
    from analysis.load import validate_runs
    from analysis.traces import scenario_example
    from cosim.experiment.store import read_json

    key = "ablation0000000"
    shutil.copytree(ablation_run, tmp_path / "runs" / key)
    runs = validate_runs(pd.DataFrame([{**read_json(ablation_run / "summary.json"), "key": key}]), tmp_path)
    example = scenario_example(tmp_path, runs, planner_colours(runs["planner"]))
    assert example.figure is not None, example.caption
    marked = {str(line.get_label()): float(line.get_ydata()[0]) for line in example.figure.axes[1].get_lines()
              if str(line.get_label()).startswith("T_safe")}
    assert marked == {"T_safe 4 s": 4.0}
    assert "T_safe not marked" not in example.caption
