"""Measures are recomputed from stored logs without SUMO (issue 16): ``cosim sweep --resummarise``, and a
sweep that finds summaries made by other measure code refreshes them instead of rerunning the runs."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

import cosim.experiment.run_summary as run_summary
import cosim.experiment.sweep as sweep_module
from cosim.experiment.store import read_json
from cosim.experiment.sweep import RUNS_FOLDER, SUMMARY_CODE_FILE, load_experiment, resummarise, sweep
from cosim.sumo.libsumo_kernel import LibsumoKernel
from sweep_support import TINY, TINY_RUNS

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("resummarise")
    experiment = root / "tiny.toml"
    experiment.write_text(TINY, encoding="utf-8")
    sweep(load_experiment(experiment), root / "results", workers=1, progress=lambda _: None)
    return experiment, root / "results"


@pytest.fixture
def no_sumo(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_: object, **__: object) -> None:
        raise AssertionError("SUMO was started")
    monkeypatch.setattr(LibsumoKernel, "start", refuse)


def with_new_measure(monkeypatch: pytest.MonkeyPatch) -> None:
    """A measure added to the summary: the ego's number of logged steps."""
    original = run_summary.summarise_run

    def summarise(ego, neighbours, events):  # type: ignore[no-untyped-def]
        summary = original(ego, neighbours, events)
        summary["ego_steps_logged"] = int(len(ego))
        return summary
    monkeypatch.setattr(run_summary, "summarise_run", summarise)


def test_resummarise_adds_a_new_measure_to_every_row_without_starting_sumo(
        swept: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, no_sumo: None) -> None:
    experiment, results = swept
    copy = tmp_path / "results"
    shutil.copytree(results, copy)
    before = pd.read_parquet(copy / "summary.parquet")
    assert "ego_steps_logged" not in before
    with_new_measure(monkeypatch)
    table = resummarise(load_experiment(experiment), copy, progress=lambda _: None)
    assert len(table) == TINY_RUNS and (table["ego_steps_logged"] > 0).all()
    on_disk = pd.read_parquet(copy / "summary.parquet")
    assert on_disk["ego_steps_logged"].tolist() == table["ego_steps_logged"].tolist()
    for key in table["key"]:
        assert read_json(copy / RUNS_FOLDER / key / "summary.json")["ego_steps_logged"] > 0
    # every other column is what the runs computed
    shared = [c for c in before.columns if c != "wall_s"]
    pd.testing.assert_frame_equal(on_disk[shared], before[shared], check_dtype=False)


def test_a_sweep_refreshes_summaries_made_by_other_measure_code_instead_of_rerunning(
        swept: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, no_sumo: None) -> None:
    experiment, results = swept
    copy = tmp_path / "results"
    shutil.copytree(results, copy)
    markers = list((copy / RUNS_FOLDER).glob(f"*/{SUMMARY_CODE_FILE}"))
    assert len(markers) == TINY_RUNS  # every run recorded the summary code it was summarised with
    with_new_measure(monkeypatch)
    monkeypatch.setattr(sweep_module, "summary_fingerprint", lambda: "other-measure-code")
    table = sweep(load_experiment(experiment), copy, workers=1, progress=lambda _: None)  # SUMO must not start
    assert len(table) == TINY_RUNS and (table["ego_steps_logged"] > 0).all()
    assert all(m.read_text().strip() == "other-measure-code" for m in markers)


def test_run_keys_cover_the_simulation_code_and_not_the_measure_code(monkeypatch: pytest.MonkeyPatch,
                                                                     swept: tuple[Path, Path]) -> None:
    experiment, _ = swept
    keys = load_experiment(experiment).keys

    def keys_without(prefix: str) -> tuple[str, ...]:
        sweep_module.code_fingerprint.cache_clear()
        monkeypatch.setattr(sweep_module, "NOT_SIMULATION_CODE", sweep_module.NOT_SIMULATION_CODE + (prefix,))
        try:
            return load_experiment(experiment).keys
        finally:
            monkeypatch.undo()
            sweep_module.code_fingerprint.cache_clear()
    assert keys_without("planning/") != keys   # the planners' code is in every key
    assert keys_without("control/") != keys    # and the controller's
    assert keys_without("measures/") == keys   # the measures' code is not: changing it keeps the runs
    sweep_module.code_fingerprint.cache_clear()
    monkeypatch.setattr(sweep_module, "SHARED_WITH_CONTROL", ())
    try:   # ... except the outline geometry the controller's TTC check shares with the measures
        assert load_experiment(experiment).keys != keys
    finally:
        monkeypatch.undo()
        sweep_module.code_fingerprint.cache_clear()
