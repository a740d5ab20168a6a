"""The plans of the bundled cases, pinned; and why the TTC threshold cannot change Scenario 1's plan.

The pins were taken from the planner before the speed work of issue 13 (the search's leaner per-duration
evaluation, the shared timing matrices, the safety floor in the branch and bound, DAQP as the inner QP
solver): the speed work must not change any plan. They are not a statement that these plans are right;
tests/test_planner_decides.py says what a right plan is.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.planning import make_planner
from cosim.planning import search
from cosim.planning.cases import consecutive, half_lane, lane_change_jerk, overtaking_case
from cosim.planning.trajectory import PiecewisePolynomial


CONFIGS = ("baseline", "conservative-ttc", "aggressive-ttc", "large-safe-distance", "fast-lane-change")  # section 6.3


def bundled_cases() -> dict[str, object]:
    cases = {}
    for config in CONFIGS:
        cases[f"consecutive/{config}"] = consecutive(config)
        cases[f"overtaking/{config}"] = overtaking_case(config)
    for case in lane_change_jerk():
        cases[f"lane-change-jerk/{case.config}"] = case
    cases["half-lane/paper"] = half_lane()
    return cases


# (case, TTC model): (delays [s], durations [s], target speeds [m/s], junction ratios, status, total cost)
PINNED = {
    ("consecutive/baseline", "clearance"): ((1.0, 0.0), (3.9, 3.0), (9.0, 9.0), (None, 0.65), "closed_form,bounded", 18.5473529),
    ("overtaking/baseline", "clearance"): ((0.0, 0.0), (3.0, 3.0), (20.0, 20.0), (0.35, 0.65), "optimal,bounded", 12.5722993),
    ("consecutive/conservative-ttc", "clearance"): ((1.0, 0.0), (3.9, 3.0), (9.0, 9.0), (None, 0.65), "closed_form,bounded", 18.5473529),
    ("overtaking/conservative-ttc", "clearance"): ((0.0, 0.0), (3.0, 3.0), (20.0, 20.0), (0.35, 0.65), "optimal,bounded", 13.7501283),
    ("consecutive/aggressive-ttc", "clearance"): ((1.0, 0.0), (3.9, 3.0), (9.0, 9.0), (None, 0.65), "closed_form,bounded", 18.5473529),
    ("overtaking/aggressive-ttc", "clearance"): ((0.0, 0.0), (3.0, 3.0), (20.0, 20.0), (0.65, 0.65), "bounded", 12.199985),
    ("consecutive/large-safe-distance", "clearance"): ((1.5, 0.0), (3.3, 3.0), (9.0, 9.0), (None, 0.65), "closed_form,bounded", 19.454525),
    ("overtaking/large-safe-distance", "clearance"): ((0.0, 0.0), (3.0, 3.0), (20.0, 20.0), (0.35, 0.65), "optimal,bounded", 12.5722993),
    ("consecutive/fast-lane-change", "clearance"): ((1.5, 0.0), (3.0, 3.0), (9.0, 9.0), (0.65, 0.65), "bounded", 22.9708596),
    ("overtaking/fast-lane-change", "clearance"): ((0.0, 0.0), (3.0, 3.0), (20.0, 20.0), (0.35, 0.65), "optimal,bounded", 15.6620592),
    ("lane-change-jerk/free-duration", "clearance"): ((0.0,), (6.0,), (18.0,), (None,), "closed_form", 6.40187757),
    ("lane-change-jerk/fixed-T5", "clearance"): ((0.0,), (5.0,), (18.0,), (None,), "closed_form", 6),
    ("half-lane/paper", "clearance"): ((2.0,), (3.6,), (8.0,), (None,), "closed_form", 13.4090403),
    ("consecutive/baseline", "euclidean"): ((1.0, 0.0), (3.9, 3.0), (9.0, 9.0), (None, 0.65), "closed_form,bounded", 18.5473529),
    ("overtaking/baseline", "euclidean"): ((0.0, 0.0), (3.0, 3.0), (20.0, 20.0), (0.35, 0.65), "converged,bounded", 12.572043),
    ("consecutive/conservative-ttc", "euclidean"): ((1.0, 0.0), (3.9, 3.0), (9.0, 9.0), (None, 0.65), "closed_form,bounded", 18.5473529),
    ("overtaking/conservative-ttc", "euclidean"): ((0.0, 0.0), (3.0, 3.0), (20.0, 20.0), (0.35, 0.65), "converged,bounded", 13.747913),
    ("consecutive/aggressive-ttc", "euclidean"): ((1.0, 0.0), (3.9, 3.0), (9.0, 9.0), (None, 0.65), "closed_form,bounded", 18.5473529),
    ("overtaking/aggressive-ttc", "euclidean"): ((0.0, 0.0), (3.0, 3.0), (20.0, 20.0), (0.65, 0.65), "bounded", 12.199985),
    ("consecutive/large-safe-distance", "euclidean"): ((1.5, 0.0), (3.3, 3.0), (9.0, 9.0), (None, 0.65), "closed_form,bounded", 19.454525),
    ("overtaking/large-safe-distance", "euclidean"): ((0.0, 0.0), (3.0, 3.0), (20.0, 20.0), (0.35, 0.65), "converged,bounded", 12.572043),
    ("consecutive/fast-lane-change", "euclidean"): ((1.5, 0.0), (3.0, 3.0), (9.0, 9.0), (0.65, 0.65), "bounded", 22.9708596),
    ("overtaking/fast-lane-change", "euclidean"): ((0.0, 0.0), (3.0, 3.0), (20.0, 20.0), (0.35, 0.65), "converged,bounded", 15.6617726),
    ("lane-change-jerk/free-duration", "euclidean"): ((0.0,), (6.0,), (18.0,), (None,), "closed_form", 6.40187757),
    ("lane-change-jerk/fixed-T5", "euclidean"): ((0.0,), (5.0,), (18.0,), (None,), "closed_form", 6),
    ("half-lane/paper", "euclidean"): ((2.0,), (3.6,), (8.0,), (None,), "closed_form", 13.4090403),
}


@pytest.mark.parametrize("model", ["clearance", "euclidean"])
def test_bundled_cases_keep_their_pinned_plans(model: str) -> None:
    for label, case in bundled_cases().items():
        report = make_planner("ttc-double-quintic", case.parameters.replace(ttc_model=model)).plan(case.request).report
        delays, durations, speeds, ratios, status, cost = PINNED[(label, model)]
        assert report.delays_s == pytest.approx(delays, abs=1e-9), label
        assert report.durations_s == pytest.approx(durations, abs=1e-9), label
        assert report.target_speeds_m_s == pytest.approx(speeds, abs=1e-9), label
        assert tuple(None if math.isnan(r) else round(r, 2) for r in report.junction_ratios) == ratios, label
        assert report.status == status, label
        assert report.cost == pytest.approx(cost, rel=1e-8), label


def test_the_safety_floor_prunes_without_changing_the_plan(monkeypatch) -> None:
    """The branch and bound's tighter bound (the shortfall no lateral shape avoids: before the delay ends and
    after the motion ends) evaluates fewer candidates than the plain one and finds the same minimiser."""
    case = bundled_cases()["half-lane/paper"]
    floored = make_planner("ttc-double-quintic", case.parameters).plan(case.request).report
    plain_floor = search.SpeedPlanTerms.floor
    monkeypatch.setattr(search.SpeedPlanTerms, "floor", lambda self, shifts, end: 0.0 * plain_floor(self, shifts, end))
    plain = make_planner("ttc-double-quintic", case.parameters).plan(case.request).report
    assert floored.candidates_evaluated < plain.candidates_evaluated
    assert (floored.delays_s, floored.durations_s, floored.target_speeds_m_s) == \
        (plain.delays_s, plain.durations_s, plain.target_speeds_m_s)
    assert floored.cost == pytest.approx(plain.cost, rel=1e-12)


def candidate_ttcs(case) -> list[tuple[int, int, float]]:  # noqa: ANN001
    """Every candidate (delay x duration x speed change, comfort aside) of every transition the search of
    ``case`` looks at: (transition, collision-free?, predicted car-following min TTC [s])."""
    found: list[tuple[int, int, float]] = []
    choose = search.TransitionSearch.choose

    def enumerating(self, spec):  # noqa: ANN001, ANN202
        window = self.window(spec)
        changes = self.speed_changes(spec)
        tau = window.times - spec.speed_start_s
        s = np.array([c.evaluate(tau) for c in changes])
        vs = np.array([c.evaluate(tau, 1) for c in changes])
        transition = len({f[0] for f in found})
        for duration in self.durations(spec):
            pieces = self.shape(spec.lateral, spec.target_d, duration)
            for delay in self.delays(spec):
                held = [(delay, np.array([spec.lateral[0]]))] if delay > 0 else []
                lateral = PiecewisePolynomial.from_pieces(spec.start_s, held + pieces)
                d = np.repeat(lateral.evaluate(window.times)[None], len(changes), axis=0)
                vd = np.repeat(lateral.evaluate(window.times, 1)[None], len(changes), axis=0)
                result = search.evaluate(window, self.parameters, self.ego_length, self.ego_width, s, d, vs, vd)
                found.extend((transition, int(contact < 0), float(ttc))
                             for contact, ttc in zip(result.first_contact, result.min_ttc))
        return choose(self, spec)

    search.TransitionSearch.choose = enumerating
    try:
        make_planner("ttc-double-quintic", case.parameters).plan(case.request)
    finally:
        search.TransitionSearch.choose = choose
    return found


def test_in_scenario_1_no_collision_free_candidate_closes_in_on_a_car_so_the_ttc_threshold_cannot_act() -> None:
    """Why the three TTC thresholds of the ablation give one plan in Scenario 1 (section 6.3): the ego starts
    with HDV2's body beside it, 3 m ahead in the target lane, and ends behind HDV3 (10 m/s), the slowest car.
    Every candidate that closes in on a car it overlaps laterally (faster than HDV2 into its lane, or than
    HDV3 into its lane, with the speed held to the end of the window) reaches it inside the window and is
    excluded as a collision; every collision-free one has no closing overlapping pair, TTC = infinity
    throughout. The TTC shortfall is then zero on the whole feasible set for every T_safe, the three
    objectives coincide there, and the exact minimiser is the same plan. The safe distance (5 m vs 8 m) and
    the phase time (3 s vs 2 s) do act, so those configurations differ."""
    found = candidate_ttcs(consecutive("baseline"))
    free = [ttc for _, ok, ttc in found if ok]
    assert len(found) > 1000 and len(free) > 300
    assert all(math.isinf(ttc) for ttc in free)
    assert any(math.isfinite(ttc) for _, ok, ttc in found if not ok)  # the closing ones all collide
    reports = {config: make_planner("ttc-double-quintic", consecutive(config).parameters)
               .plan(consecutive(config).request).report for config in CONFIGS}
    plan = (lambda r: (r.delays_s, r.durations_s, r.target_speeds_m_s, r.cost))  # noqa: E731
    assert plan(reports["conservative-ttc"]) == plan(reports["baseline"]) == plan(reports["aggressive-ttc"])
    assert plan(reports["large-safe-distance"]) != plan(reports["baseline"])
    assert plan(reports["fast-lane-change"]) != plan(reports["baseline"])
    assert math.isinf(reports["baseline"].min_ttc_s) and reports["baseline"].term("shortfall_s") > 0.0
