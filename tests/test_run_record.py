"""A run's complete record (issue 16): every effective setting in ``resolved.json`` and a SUMO configuration
that replays its HDV traffic."""

from __future__ import annotations

import json
import re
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


def test_reading_a_folder_without_a_record_is_one_clear_error(tmp_path: Path) -> None:
    from cosim.errors import InputError
    with pytest.raises(InputError, match="resolved.json"):
        read_resolved(tmp_path)
