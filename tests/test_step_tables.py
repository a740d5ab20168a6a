"""Per-step tables name their run (issue 16): every row of ``runs/*/ego_steps.parquet`` and
``runs/*/neighbour_steps.parquet`` carries the run's key, scenario, planner, config, density and seed
(``cosim.schema.RUN_ID_COLUMNS``), so a sweep's tables concatenate without parsing folder names."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from cosim.experiment.runner import RESOLVED_FILE, read_resolved, run, spec_key
from cosim.experiment.store import EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE
from cosim.experiment.sweep import RUNS_FOLDER, load_experiment, sweep
from cosim.schema import EGO_RUNNER_COLUMNS, EGO_STEP_COLUMNS, EGO_STYLE_COLUMNS, NEIGHBOUR_STEP_COLUMNS, RUN_ID_COLUMNS
from sweep_support import TINY, TINY_RUNS

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, pd.DataFrame, object]:
    root = tmp_path_factory.mktemp("steps")
    (root / "tiny.toml").write_text(TINY)
    experiment = load_experiment(root / "tiny.toml")
    table = sweep(experiment, root / "out", workers=1, progress=lambda _: None)
    assert len(table) == TINY_RUNS and (table["status"] == "ok").all(), table["error"].tolist()
    return root / "out", table, experiment


@pytest.mark.parametrize(("name", "own_columns"), [(EGO_STEPS_FILE, EGO_STEP_COLUMNS + EGO_STYLE_COLUMNS + EGO_RUNNER_COLUMNS),
                                                   (NEIGHBOUR_STEPS_FILE, NEIGHBOUR_STEP_COLUMNS)])
def test_a_sweeps_per_step_tables_concatenate_by_run(tiny_sweep, name: str, own_columns: tuple[str, ...]) -> None:
    out, table, _ = tiny_sweep
    paths = sorted((out / RUNS_FOLDER).glob(f"*/{name}"))
    assert len(paths) == TINY_RUNS
    frames = [pd.read_parquet(path) for path in paths]
    for path, frame in zip(paths, frames):
        assert tuple(frame.columns) == own_columns + RUN_ID_COLUMNS and len(frame) > 0
        assert set(frame["key"]) == {path.parent.name}  # the key is the sweep's: its folder name
    steps = pd.concat(frames, ignore_index=True)
    assert steps["density_veh_h_lane"].dtype == "float64" and steps["seed"].dtype == "int64"
    identities = steps[list(RUN_ID_COLUMNS)].drop_duplicates().sort_values("key").reset_index(drop=True)
    expected = table[list(RUN_ID_COLUMNS)].sort_values("key").reset_index(drop=True)
    pd.testing.assert_frame_equal(identities, expected, check_dtype=False)
    assert (steps.groupby("key").size() == pd.Series({p.parent.name: len(f) for p, f in zip(paths, frames)})).all()


def test_a_run_outside_a_sweep_carries_the_key_a_sweep_gives_its_spec(tiny_sweep, tmp_path: Path) -> None:
    out, _, experiment = tiny_sweep
    planned = experiment.runs[0]
    assert spec_key(planned.spec) == planned.key
    result = run(planned.spec, tmp_path / "alone")
    assert set(result.ego_steps["key"]) == {planned.key} and set(result.neighbour_steps["key"]) == {planned.key}
    assert read_resolved(tmp_path / "alone")["key"] == planned.key
    assert read_resolved(out / RUNS_FOLDER / planned.key)["key"] == planned.key
    assert (tmp_path / "alone" / RESOLVED_FILE).is_file()
