"""Example traces of one seed per scenario: which run is chosen, what is drawn from its per-step tables."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

from analysis.figures import planner_colours
from analysis.load import validate_runs
from analysis.measures import TTC_CAP_S
from analysis.report import build_report
from analysis.stats import SummaryOptions
from analysis.synthetic import (
    SYNTHETIC_T_SAFE_S, SyntheticSpec, SyntheticTrace, quintic_share, synthetic_ego_steps, synthetic_runs,
    write_ego_steps, write_resolved,
)
from analysis.traces import EXPOSURE_TAU_S, TIME_LABEL, choose_example, lateral_displacement, scenario_example
from cosim.schema import EGO_RUNNER_COLUMNS

PLANNERS = ("quintic", "sumo", "ttc-double-quintic")
DENSITIES = (600.0, 1200.0, 1800.0)
SEEDS = tuple(range(4))


def _runs(failed: set[tuple[str, float, int]]) -> pd.DataFrame:
    spec = SyntheticSpec(planners=PLANNERS, densities=DENSITIES, seeds=SEEDS, failed=frozenset(failed))
    return validate_runs(synthetic_runs(spec), Path("synthetic"))


def _trace(planner: str, seed: int) -> SyntheticTrace:
    """Each run's lane change starts at its own time, so a drawn line tells which run's table was read."""
    return SyntheticTrace(lane_change_start_s=66.0 + seed + 0.5 * PLANNERS.index(planner))


def _results(tmp_path: Path, failed: set[tuple[str, float, int]], density: float = 1800.0) -> tuple[Path, pd.DataFrame]:
    """A results folder with the summary, the per-step tables and the resolved settings of every ok run at
    ``density``."""
    runs = _runs(failed)
    runs.to_parquet(tmp_path / "summary.parquet")
    for row in runs[(runs["status"] == "ok") & (runs["density_veh_h_lane"] == density)].itertuples():
        write_ego_steps(tmp_path, row.key, synthetic_ego_steps(_trace(row.planner, row.seed)))
        write_resolved(tmp_path, row.key)
    return tmp_path, runs


def _thresholds(axis) -> dict[str, float]:
    return {str(line.get_label()): float(line.get_ydata()[0]) for line in axis.get_lines()
            if line.get_label() not in PLANNERS}


def _planner_lines(axis) -> dict[str, object]:
    return {str(line.get_label()): line for line in axis.get_lines() if line.get_label() in PLANNERS}


@pytest.mark.parametrize("direction", [1, -1])
@pytest.mark.parametrize("step_s", [0.1, 0.5])
def test_lateral_displacement_follows_the_lane_change_through_resets_and_junctions(direction: int, step_s: float) -> None:
    trace = SyntheticTrace(direction=direction, step_s=step_s)
    steps = synthetic_ego_steps(trace)
    assert steps["route_d_m"].iloc[-1] == pytest.approx(0.0) and steps["route_d_m"].isna().any()  # reset, junction
    displacement = lateral_displacement(steps)
    expected = direction * trace.lane_width_m * quintic_share(trace, steps["time_s"].to_numpy())
    np.testing.assert_allclose(displacement, expected, atol=1e-9)
    assert displacement[-1] == pytest.approx(direction * trace.lane_width_m)


def test_choice_is_the_highest_density_and_lowest_seed_with_every_planner_ok() -> None:
    choice = choose_example(_runs({("sumo", 1800.0, 0), ("quintic", 1800.0, 1)}))
    assert choice is not None
    assert (choice.density_veh_h_lane, choice.seed, choice.missing) == (1800.0, 2, ())
    assert sorted(choice.runs["planner"]) == list(PLANNERS)
    assert set(choice.runs["seed"]) == {2} and set(choice.runs["density_veh_h_lane"]) == {1800.0}
    no_sumo_at_1800 = choose_example(_runs({("sumo", 1800.0, seed) for seed in SEEDS}))
    assert no_sumo_at_1800 is not None and (no_sumo_at_1800.density_veh_h_lane, no_sumo_at_1800.seed) == (1200.0, 0)


def test_without_a_complete_seed_the_most_planners_are_shown_and_the_missing_named() -> None:
    failed = {("sumo", density, seed) for density in DENSITIES for seed in SEEDS} | {("quintic", 1800.0, 0)}
    choice = choose_example(_runs(failed))
    assert choice is not None
    assert (choice.density_veh_h_lane, choice.seed, choice.missing) == (1800.0, 1, ("sumo",))
    everything = {(planner, density, seed) for planner in PLANNERS for density in DENSITIES for seed in SEEDS}
    assert choose_example(_runs(everything)) is None


def test_figure_draws_one_line_per_planner_from_the_chosen_runs(tmp_path: Path) -> None:
    results_dir, runs = _results(tmp_path, {("sumo", 1800.0, 0)})
    colours = planner_colours(runs["planner"])
    example = scenario_example(results_dir, runs, colours)
    assert example.choice is not None and (example.choice.density_veh_h_lane, example.choice.seed) == (1800.0, 1)
    assert isinstance(example.figure, Figure)
    lateral, ttc, ttc_2d, gap = example.figure.axes
    assert gap.get_xlabel() == TIME_LABEL
    for axis, unit in ((lateral, "[m]"), (ttc, "[s]"), (ttc_2d, "[s]"), (gap, "[m]")):
        assert unit in axis.get_ylabel()
        lines = _planner_lines(axis)
        assert sorted(lines) == list(PLANNERS)
        for planner, line in lines.items():
            assert to_hex(line.get_color()) == colours[planner]
            np.testing.assert_allclose(line.get_xdata(), synthetic_ego_steps(_trace(planner, 1))["time_s"])
    assert len(lateral.get_lines()) == len(PLANNERS)
    for planner, line in _planner_lines(lateral).items():
        trace = _trace(planner, 1)  # seed 1: seed 0 lacks an ok sumo run
        expected = trace.lane_width_m * quintic_share(trace, np.asarray(line.get_xdata()))
        np.testing.assert_allclose(line.get_ydata(), expected, atol=1e-9)
    trace = SyntheticTrace()
    for planner, line in _planner_lines(ttc).items():
        values = np.asarray(line.get_ydata(), dtype=float)
        assert np.isfinite(values).all() and values.max() == TTC_CAP_S  # inf = no conflict drawn at the cap
        assert values.min() == pytest.approx(trace.min_ttc_s)
        raw = synthetic_ego_steps(_trace(planner, 1))["min_ttc_s"].to_numpy()
        np.testing.assert_array_equal(values, np.minimum(raw, TTC_CAP_S))
    assert sorted(_thresholds(ttc).values()) == [SYNTHETIC_T_SAFE_S, EXPOSURE_TAU_S]
    assert any("every step" in text.get_text() for text in ttc_2d.texts)
    assert not any("every step" in text.get_text() for text in ttc.texts)
    junction_steps = int(synthetic_ego_steps(trace)["route_d_m"].isna().sum())
    for line in _planner_lines(gap).values():
        values = np.asarray(line.get_ydata(), dtype=float)
        assert int(np.isnan(values).sum()) == junction_steps and np.nanmax(values) == trace.gap_m
    chosen = runs[(runs["density_veh_h_lane"] == 1800.0) & (runs["seed"] == 1)]
    assert all(key in example.caption for key in chosen["key"]) and "every planner ran ok" in example.caption


def test_missing_or_old_per_step_tables_are_stated_not_fatal(tmp_path: Path) -> None:
    runs = _runs(set())
    colours = planner_colours(runs["planner"])
    bare = scenario_example(tmp_path, runs, colours)  # no runs/ folder at all
    assert bare.figure is None and "no per-step tables" in bare.caption and "\n" not in bare.caption
    choice = choose_example(runs)
    assert choice is not None
    keys = dict(zip(choice.runs["planner"], choice.runs["key"]))
    write_ego_steps(tmp_path, keys["quintic"], synthetic_ego_steps().drop(columns=list(EGO_RUNNER_COLUMNS)))
    write_ego_steps(tmp_path, keys["ttc-double-quintic"], synthetic_ego_steps().drop(columns=list(EGO_RUNNER_COLUMNS)))
    partial = scenario_example(tmp_path, runs, colours)
    assert partial.figure is not None and "Not drawn: sumo: no per-step table" in partial.caption
    lateral, ttc, _, gap = partial.figure.axes
    assert sorted(_planner_lines(lateral)) == ["quintic", "ttc-double-quintic"]
    assert not _planner_lines(ttc) and any("not logged" in text.get_text() for text in ttc.texts)
    assert not _planner_lines(gap) and any("not logged" in text.get_text() for text in gap.texts)


def test_report_embeds_the_example_and_records_its_runs(tmp_path: Path) -> None:
    (tmp_path / "results").mkdir()
    results_dir, runs = _results(tmp_path / "results", set())
    html_path = build_report(results_dir, tmp_path / "out" / "report.html", "quintic", ("min_ttc_s",),
                             SummaryOptions(n_resamples=199))
    page = html_path.read_text(encoding="utf-8")
    assert len(re.findall(r'src="data:image/png;base64,', page)) == 7
    assert 'alt="Example run: lateral offset, TTC and gap over time"' in page
    document = json.loads((html_path.parent / "summary.json").read_text(encoding="utf-8"))
    chosen = runs[(runs["density_veh_h_lane"] == 1800.0) & (runs["seed"] == 0)]
    example = document["example_runs"]["onramp"]
    assert (example["density_veh_h_lane"], example["seed"], example["drawn"]) == (1800.0, 0, True)
    assert sorted(example["keys"]) == sorted(chosen["key"])


def test_an_ablation_runs_t_safe_is_read_from_its_resolved_settings(tmp_path: Path) -> None:
    """Every drawn run's T_safe comes from its own ``resolved.json``: one 4.5 s line when all runs have 4.5 s,
    one line per value (naming the runs) when they differ, none (and a caption note) without the file."""
    results_dir, runs = _results(tmp_path, set())
    choice = choose_example(runs)
    assert choice is not None
    keys = dict(zip(choice.runs["planner"], choice.runs["key"]))
    colours = planner_colours(runs["planner"])
    for key in keys.values():
        write_resolved(results_dir, key, 4.5)
    example = scenario_example(results_dir, runs, colours)
    for axis in example.figure.axes[1:3]:
        assert _thresholds(axis) == {"T_safe 4.5 s": 4.5, f"TET/TIT threshold {EXPOSURE_TAU_S:g} s": EXPOSURE_TAU_S}
    write_resolved(results_dir, keys["quintic"], 2.0)
    mixed = _thresholds(scenario_example(results_dir, runs, colours).figure.axes[1])
    assert mixed["T_safe 2 s (quintic)"] == 2.0 and mixed["T_safe 4.5 s (sumo, ttc-double-quintic)"] == 4.5
    (results_dir / "runs" / keys["sumo"] / "resolved.json").unlink()
    (results_dir / "runs" / keys["quintic"] / "resolved.json").write_text("{not json", encoding="utf-8")
    partial = scenario_example(results_dir, runs, colours)
    assert [label for label in _thresholds(partial.figure.axes[1]) if label.startswith("T_safe")] == ["T_safe 4.5 s"]
    assert "T_safe not marked for quintic: resolved.json unreadable; sumo: no resolved.json." in partial.caption
