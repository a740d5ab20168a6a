"""The sweep's ETA learns run times per scenario and density (issue 16: it said 28 s with 137 s left)."""

from __future__ import annotations

import math

import pytest

from cosim.experiment.progress import EtaModel


def cell(density: float, scenario: str = "ramp") -> dict:
    return {"scenario": scenario, "density_veh_h_lane": density}


def wall(density: float) -> float:
    """A synthetic run time [s] growing with density, as SUMO's work does."""
    return 1.0 + density / 400.0


def test_eta_extrapolates_over_density_where_a_run_count_rate_would_not() -> None:
    densities = [400.0, 800.0, 1200.0, 1600.0, 2000.0]
    runs = [cell(d) for d in densities for _ in range(4)]      # grid order: low densities first
    model, workers = EtaModel(), 2.0
    finished = runs[:8]                                        # 400 and 800 done
    for labels in finished:
        model.add(labels, wall(labels["density_veh_h_lane"]))
    elapsed = sum(wall(r["density_veh_h_lane"]) for r in finished) / workers
    remaining = runs[8:]
    truth = sum(wall(r["density_veh_h_lane"]) for r in remaining) / workers
    eta = model.eta_s(remaining, elapsed)
    naive = len(remaining) / (len(finished) / elapsed)         # remaining runs / finished-run rate
    assert eta == pytest.approx(truth, rel=1e-9)               # linear in density: exact
    assert naive < 0.7 * truth                                 # the count-based estimate was far too short


def test_a_cell_seen_before_uses_its_own_mean_and_unknown_scenarios_the_overall_mean() -> None:
    model = EtaModel()
    model.add(cell(500.0), 2.0)
    model.add(cell(500.0), 4.0)
    model.add(cell(500.0, "highway"), 9.0)
    assert model.predict(cell(500.0)) == 3.0
    assert model.predict(cell(500.0, "intersection")) == pytest.approx(5.0)  # mean of every finished run
    assert model.predict(cell(900.0)) == 3.0  # one density of the scenario only: its mean, no line yet


def test_no_finished_run_gives_no_estimate_and_nothing_left_gives_zero() -> None:
    model = EtaModel()
    assert math.isnan(model.eta_s([cell(400.0)], 10.0))
    model.add(cell(400.0), 2.0)
    assert model.eta_s([], 10.0) == 0.0
