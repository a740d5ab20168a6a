"""cosim plan intersection-avoidance: the paper's section 6.4 levels, their measures and an independent check."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cosim.cli import main
from cosim.planning import intersection as ia
from cosim.planning.parameters import PlannerParameters
from cosim.planning.registry import make_planner

LEVEL_NAMES = [name for name, _ in ia.LEVELS]



def test_json_has_every_measure_beside_the_paper_and_levels_ordered_by_peak(capsys):
    assert main(["plan", "intersection-avoidance", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["case"] == "intersection-avoidance" and doc["steps"] == 84 and doc["notes"]
    rows = doc["levels"]
    assert [(r["exit"], r["level"]) for r in rows] == [(e, lv) for e in ia.EXITS for lv in LEVEL_NAMES]
    for row in rows:
        for key in ("min_distance_m", "mean_distance_m", "ttc_below_3s_pct", "ttc_below_2s_pct",
                    "ttc_below_1s_pct", "critical_ttc_s", "mean_curvature_1_m", "peak_lateral_m"):
            assert key in row, key
        assert set(row["paper"]) == set(ia.MEASURES)
        assert row["ttc_below_3s_pct"] >= row["ttc_below_2s_pct"] >= row["ttc_below_1s_pct"] >= 0
    for exit_name in ia.EXITS:
        peaks = [r["peak_lateral_m"] for r in rows if r["exit"] == exit_name]
        assert peaks == sorted(peaks) and len(set(peaks)) == 4  # Normal < Light < Moderate < Emergency
        assert peaks[0] == 0 and peaks[1:] == pytest.approx([5.0, 15.0, 25.0], rel=1e-3)  # at the 0.1 s samples
    # the paper's values are carried as given (section 6.4, Figs. 18-23)
    right = {r["level"]: r for r in rows if r["exit"] == "right"}
    assert right["Normal"]["paper"]["min_distance_m"] == 8.75
    assert right["Emergency"]["paper"]["mean_curvature_1_m"] == 0.1050
    upper = {r["level"]: r for r in rows if r["exit"] == "upper"}
    assert upper["Normal"]["paper"]["mean_distance_m"] == 19.30


def test_text_table_prints_ours_beside_the_paper(capsys):
    assert main(["plan", "intersection-avoidance", "--planner", "quintic"]) == 0
    out = capsys.readouterr().out
    assert "(8.75)" in out and "(19.53)" in out and "note:" in out


def test_unknown_planner_is_a_one_line_error(capsys):
    assert main(["plan", "intersection-avoidance", "--planner", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown planner 'nope'" in err[0]


def _plans():
    planner = make_planner(ia.DEFAULT_PLANNER, PlannerParameters().replace(**ia.FIXED_TIMING))
    return [(exit_name, level, peak, planner.plan(request).trajectory)
            for exit_name, level, peak, request in ia.intersection_avoidance()]


def test_boundary_conditions_of_every_path():
    """Each path leaves y = 0 at rest at x = -20, is at its peak at rest at x = 0, is back at rest at x = 20
    (x measured along the reference path from the start at -60 m)."""
    v = ia.EGO_SPEED_M_S
    for exit_name, level, peak, trajectory in _plans():
        for x, d_expected in ((-60.0, 0.0), (-20.0, 0.0), (0.0, peak), (20.0, 0.0), (100.0, 0.0)):
            t = min((x + 60.0) / v, trajectory.end_time)
            assert float(trajectory.s(t)) == pytest.approx(x + 60.0, abs=1e-6)
            assert float(trajectory.d(t)) == pytest.approx(d_expected, abs=1e-6), (exit_name, level, x)
            for order in (1, 2):
                assert float(trajectory.d(t, order)) == pytest.approx(0.0, abs=1e-6), (exit_name, level, x, order)


def test_distances_ttc_and_curvature_recomputed_independently():
    """Right exit (a straight reference, so world = plan frame): the centre distances and the eq. (21) TTC
    recomputed sample by sample with math.hypot and a finite-difference closing rate, and the mean curvature
    from the planner's exact derivatives, agree with the study's measures."""
    rows = {(r["exit"], r["level"]): r for r in ia.study()[0]}
    dt = ia.SAMPLE_DT_S
    for exit_name, level, _peak, trajectory in _plans():
        if exit_name != "right":
            continue
        distances, ttcs = [], []
        for k in range(84):
            t = k * dt
            def r(time: float) -> float:
                return math.hypot(-60.0 + float(trajectory.s(time)) - 0.0,
                                  float(trajectory.d(time)) - (-40.0 + ia.OBSTACLE_SPEED_M_S * time))
            distances.append(r(t))
            rate = (r(t + 1e-6) - r(t - 1e-6)) / 2e-6
            ttcs.append(r(t) / -rate if rate < 0 else math.inf)
        row = rows[(exit_name, level)]
        assert row["min_distance_m"] == pytest.approx(min(distances), rel=1e-9)
        assert row["mean_distance_m"] == pytest.approx(sum(distances) / 84, rel=1e-9)
        assert row["critical_ttc_s"] == pytest.approx(min(ttcs), rel=1e-4)
        for threshold in (3, 2, 1):
            assert row[f"ttc_below_{threshold}s_pct"] == pytest.approx(
                100 * sum(x < threshold for x in ttcs) / 84)
        exact = trajectory.sample(times=np.arange(0.0, ia.HORIZON_S + 1e-9, ia.CURVATURE_DT_S)[1:-1])
        assert row["mean_curvature_1_m"] == pytest.approx(float(np.mean(np.abs(exact.curvature))), rel=2e-3,
                                                          abs=1e-6)


def test_upper_exit_reference_path_is_a_continuous_left_turn_at_constant_speed():
    path = ia.ReferencePath("upper")
    s = np.linspace(0.0, 160.0, 16001)
    x, y, vx, vy = path.world(s, np.zeros_like(s), np.full_like(s, 10.0), np.zeros_like(s))
    assert np.max(np.hypot(np.diff(x), np.diff(y))) == pytest.approx(0.01, rel=1e-3)  # no jump, unit speed
    assert np.hypot(vx, vy) == pytest.approx(10.0)
    assert (x[0], y[0]) == (-60.0, 0.0)
    assert x[-1] == pytest.approx(0.0) and y[-1] == pytest.approx(20.0 + 160.0 - 40.0 - 10.0 * math.pi)
    # a point d to the left of the arc is nearer the turn centre (-20, 20) by d
    xa, ya, _, _ = path.world(np.array([40.0 + 5.0 * math.pi]), np.array([3.0]), np.ones(1), np.zeros(1))
    assert math.hypot(xa[0] + 20.0, ya[0] - 20.0) == pytest.approx(17.0)
