"""The planner decides when, how long and how fast, and never plans through a car (issue 13).

Oracles: independent body overlap of oriented rectangles (``cosim.measures.geometry``) at 0.01 s, the
car-following TTC of ``cosim.planning.safety``, closed forms of the quartic speed change, the minimum-jerk
invariant of DESIGN 3, and an exhaustive search over the same candidate set.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from cosim.measures.geometry import rectangles_overlap
from cosim.planning import (EgoState, ObstacleState, PlannerParameters, PlanRequest, lane_change, make_planner,
                            predict)
from cosim.planning import safety, search
from cosim.planning.cases import consecutive, overtaking_case
from cosim.planning.polynomials import quintic_coefficients
from cosim.planning.speed_profiles import LongitudinalBounds, SpeedChange, speed_change

PAPER_FINAL_GAPS_M = {"HDV1": 10.0, "HDV2": 20.0, "HDV3": 50.0}  # Scenario 1: "over" these at the end


def body_traces(result, request, dt: float = 0.01):
    """Per obstacle: (overlap of the turned bodies, car-following TTC, bumper gap) at every ``dt``."""
    samples = result.trajectory.sample(dt)
    ego = request.ego
    heading = np.arctan2(samples.d_dot, samples.s_dot)
    out = {}
    for obstacle in request.obstacles:
        m = predict(obstacle, samples.t)
        overlap = rectangles_overlap(samples.s, samples.d, heading, ego.length, ego.width,
                                     m.s, m.d, np.arctan2(m.vd, m.vs), obstacle.length, obstacle.width)
        ttc = safety.car_following_ttc(samples.s, samples.d, samples.s_dot, m.s, m.d, m.vs, ego_length=ego.length,
                                       ego_width=ego.width, obs_length=obstacle.length, obs_width=obstacle.width)
        gap = safety.bumper_gap(samples.s, m.s, ego.length, obstacle.length)
        out[obstacle.name] = (overlap, ttc, gap)
    return samples, out


def test_scenario_1_never_overlaps_a_car_and_keeps_ttc_at_or_above_t_safe(capsys) -> None:
    case = consecutive()
    result = make_planner("ttc-double-quintic", case.parameters).plan(case.request)
    assert result.report.feasible
    samples, traces = body_traces(result, case.request)
    for name, (overlap, ttc, _) in traces.items():
        assert not overlap.any(), f"body overlap with {name} at t = {samples.t[overlap][:3]}"
        assert ttc.min() >= case.parameters.t_safe_s, (name, ttc.min())
    with capsys.disabled():  # the gaps at the end beside the paper's (Table 3 scenario, section 6.1)
        for name, (_, _, gap) in traces.items():
            print(f"\nScenario 1 final bumper gap to {name}: {gap[-1]:.1f} m (paper: over {PAPER_FINAL_GAPS_M[name]:.0f} m)")
    # the naive plan (the closed-form quintic on the paper's timing) drives through HDV2
    quintic = make_planner("quintic", case.parameters).plan(case.request)
    assert not quintic.report.feasible
    assert body_traces(quintic, case.request)[1]["HDV2"][0].any()


def test_collisions_are_constraints_even_without_a_ttc_penalty() -> None:
    case = consecutive()
    parameters = case.parameters.replace(lambda_ttc=0.0, safe_distance_m=0.0)
    result = make_planner("ttc-double-quintic", parameters).plan(case.request)
    assert result.report.feasible and result.report.term("safety") == 0.0
    _, traces = body_traces(result, case.request)
    assert not any(overlap.any() for overlap, _, _ in traces.values())


def test_no_collision_free_candidate_is_an_explicit_infeasible_result() -> None:
    """A truck beside the ego in the target lane at its speed, the whole horizon: every change collides."""
    truck = ObstacleState(s=0.0, d=3.5, speed=20.0, length=40.0, width=2.5, name="truck")
    request = PlanRequest(EgoState(speed=20.0), lane_change(3.5, 4.0), (truck,))
    parameters = PlannerParameters(speed_changes_m_s=(0.0,), start_delays_s=(0.0, 1.0))
    result = make_planner("ttc-double-quintic", parameters).plan(request)
    assert not result.report.feasible
    assert result.report.status == "infeasible"
    # with room to change speed and wait, the same planner finds a collision-free plan around the truck
    result = make_planner("ttc-double-quintic").plan(request)
    assert result.report.feasible and result.report.delays_s[0] > 0.0
    assert result.report.target_speeds_m_s[0] != 20.0
    _, traces = body_traces(result, request)
    assert not traces["truck"][0].any()


def test_without_obstacles_the_plan_is_the_quintic_at_nominal_timing_and_speed() -> None:
    """DESIGN 3 invariant: no penalty and no active bound -> the closed form at T_nom, no delay, no speed change."""
    request = PlanRequest(EgoState(speed=20.0), lane_change(3.5, 4.0))
    result = make_planner("ttc-double-quintic").plan(request)
    report = result.report
    assert report.durations_s == (4.0,) and report.delays_s == (0.0,) and report.target_speeds_m_s == (20.0,)
    q = quintic_coefficients((0.0, 0.0, 0.0), (3.5, 0.0, 0.0), 4.0)
    assert np.allclose(result.trajectory.lateral.coefficients[0], q, atol=1e-12)
    assert report.term("jerk") == pytest.approx(1.0, rel=1e-9)   # normalised by J_nom = 720 D^2 / T_nom^5
    assert report.term("time") == pytest.approx(5.0, rel=1e-9)   # lambda_T (T / T_nom) with lambda_T = 5
    assert report.term("safety") == 0.0 and report.term("longitudinal") == 0.0
    assert np.allclose(result.trajectory.s(np.linspace(0, 4, 41), 1), 20.0)


def test_raising_lambda2_never_raises_the_ttc_shortfall_and_changes_the_plan(capsys) -> None:
    """Exact minimiser over one candidate set: the shortfall term is non-increasing in its weight."""
    case = overtaking_case()
    shortfalls, plans = [], []
    for weight in (0.0, 1.0, 5.0, 50.0):
        result = make_planner("ttc-double-quintic", case.parameters.replace(lambda_ttc=weight)).plan(case.request)
        shortfalls.append(result.report.term("shortfall_s"))
        plans.append(result.trajectory)
        with capsys.disabled():
            print(f"\nlambda2 = {weight:4.0f}: shortfall {shortfalls[-1]:.4f} s, min TTC {result.report.min_ttc_s:.2f} s, "
                  f"target speeds {result.report.target_speeds_m_s}")
    assert all(later <= earlier + 1e-12 for earlier, later in zip(shortfalls, shortfalls[1:]))
    assert shortfalls[0] > 0.0 and shortfalls[-1] < shortfalls[0]
    t = np.linspace(0.0, 6.0, 61)
    moved = np.max(np.abs(plans[2].d(t) - plans[0].d(t))) + np.max(np.abs(plans[2].s(t) - plans[0].s(t)))
    assert moved > 1e-3, "the TTC term at lambda2 = 5 left the plan of lambda2 = 0 unchanged"


def test_branch_and_bound_returns_the_exhaustive_minimum(monkeypatch) -> None:
    """The durations whose closed form breaks a comfort bound need a bounded double quintic (a QP per
    junction ratio): the branch and bound makes fewer of them than the exhaustive search and finds the same
    minimiser (the closed-form durations are evaluated all at once either way)."""
    from cosim.planning import ttc_double_quintic

    made: list[tuple] = []
    bounded = ttc_double_quintic.TTCDoubleQuinticPlanner._bounded
    monkeypatch.setattr(ttc_double_quintic.TTCDoubleQuinticPlanner, "_bounded",
                        lambda self, *args: made.append(args) or bounded(self, *args))
    case = overtaking_case()
    tight = PlanRequest(EgoState(speed=20.0), lane_change(3.5, 3.2),
                        (ObstacleState(s=30.0, d=0.0, speed=16.0), ObstacleState(s=-20.0, d=3.5, speed=21.0)))
    for request, parameters in ((case.request, case.parameters.replace(junction_ratios=(0.5,))),
                                (tight, PlannerParameters())):
        made.clear()
        pruned = make_planner("ttc-double-quintic", parameters).plan(request).report
        pruned_shapes = len(made)
        monkeypatch.setattr(search, "PRUNE", False)  # every duration's shape made and evaluated
        made.clear()
        exhaustive = make_planner("ttc-double-quintic", parameters).plan(request).report
        monkeypatch.setattr(search, "PRUNE", True)
        assert len(made) > pruned_shapes
        assert exhaustive.candidates_evaluated >= pruned.candidates_evaluated
        assert pruned.cost == pytest.approx(exhaustive.cost, rel=1e-12)
        assert (pruned.delays_s, pruned.durations_s, pruned.target_speeds_m_s) == \
            (exhaustive.delays_s, exhaustive.durations_s, exhaustive.target_speeds_m_s)


def test_a_car_alongside_makes_the_planner_wait_or_slow_down_instead() -> None:
    """A car just ahead in the target lane, slightly faster: changing now collides; later or slower does not."""
    neighbour = ObstacleState(s=3.0, d=3.5, speed=21.0, name="alongside")
    request = PlanRequest(EgoState(speed=20.0), lane_change(3.5, 4.0), (neighbour,))
    result = make_planner("ttc-double-quintic").plan(request)
    report = result.report
    assert report.feasible
    assert report.delays_s[0] > 0.0 or report.target_speeds_m_s[0] < 20.0
    _, traces = body_traces(result, request)
    overlap, ttc, _ = traces["alongside"]
    assert not overlap.any() and ttc.min() > 0.0


def test_baselines_with_the_search_keep_their_own_curve() -> None:
    case = consecutive()
    parameters = case.parameters.replace(baseline_search=True)
    result = make_planner("quintic", parameters).plan(case.request)
    assert result.report.feasible
    _, traces = body_traces(result, case.request)
    assert not any(overlap.any() for overlap, _, _ in traces.values())
    # each transition is still one closed-form quintic from rest to rest (after its hold, if delayed)
    lateral = result.trajectory.lateral
    for start, end, coefficients in zip(lateral.breaks[:-1], lateral.breaks[1:], lateral.coefficients):
        d0 = coefficients[0]
        if np.count_nonzero(np.abs(coefficients[1:]) > 1e-12):
            target = float(np.sum(coefficients))
            assert np.allclose(coefficients[:6], quintic_coefficients((d0, 0.0, 0.0), (target, 0.0, 0.0), end - start))


@pytest.mark.parametrize("dv", [-6.0, -2.0, 3.0])
def test_speed_change_meets_its_closed_forms_and_bounds(dv: float) -> None:
    duration = 2.5
    change = SpeedChange(10.0, 20.0, 0.0, 20.0 + dv, duration)
    tau = np.linspace(0.0, duration, 2001)
    assert change.evaluate(np.array([0.0]))[0] == 10.0
    assert change.evaluate(np.array([duration]), 1)[0] == pytest.approx(20.0 + dv, abs=1e-12)
    assert change.evaluate(np.array([duration]), 2)[0] == pytest.approx(0.0, abs=1e-12)
    assert np.max(np.abs(change.evaluate(tau, 2))) == pytest.approx(1.5 * abs(dv) / duration, rel=1e-6)
    assert np.max(np.abs(change.evaluate(tau, 3))) == pytest.approx(6.0 * abs(dv) / duration ** 2, rel=1e-9)
    assert change.jerk_integral() == pytest.approx(12.0 * dv ** 2 / duration ** 3, rel=1e-12)
    assert change.evaluate(np.array([duration + 3.0]), 1)[0] == pytest.approx(20.0 + dv)  # cruise after
    bounds = LongitudinalBounds(max_accel_m_s2=1.0, max_decel_m_s2=2.0, max_jerk_m_s3=3.0)
    shortest = speed_change(0.0, 20.0, -1.5, 20.0 + dv, bounds)  # a non-zero start acceleration: sampled check
    assert shortest is not None
    tau = np.linspace(0.0, shortest.duration, 4001)
    assert np.all(shortest.evaluate(tau, 2) <= 1.0 + 1e-6) and np.all(shortest.evaluate(tau, 2) >= -2.0 - 1e-6)
    assert np.all(np.abs(shortest.evaluate(tau, 3)) <= 3.0 + 1e-6)


def test_cost_terms_are_reported_by_name_and_add_up() -> None:
    case = overtaking_case()
    report = make_planner("ttc-double-quintic", case.parameters).plan(case.request).report
    terms = dict(report.cost_terms)
    assert set(terms) == {"jerk", "safety", "time", "longitudinal", "total", "shortfall_s"}
    assert terms["total"] == pytest.approx(terms["jerk"] + terms["safety"] + terms["time"] + terms["longitudinal"])
    assert terms["safety"] == pytest.approx(case.parameters.lambda_ttc * terms["shortfall_s"])
    assert report.cost == pytest.approx(terms["total"])
    assert math.isfinite(report.min_ttc_s)


def test_fixed_duration_cannot_beat_the_minimum_jerk_bound() -> None:
    """Table 6 at T = 5 s: RMS lateral jerk >= sqrt(720 D^2 / T^5 / T) = 3.86 m/s3 for D = 18 m, any planner."""
    parameters = PlannerParameters(t_safe_s=2.5, duration_scales=(1.0,), start_delays_s=(0.0,),
                                   speed_changes_m_s=(0.0,), max_lat_acc_m_s2=5.0, max_lat_jerk_m_s3=10.0)
    request = PlanRequest(EgoState(speed=18.0), lane_change(18.0, 5.0), (ObstacleState(40.0, 0.0, 12.0),))
    for name in ("ttc-double-quintic", "quintic", "double-quintic", "bezier", "bspline"):
        samples = make_planner(name, parameters).plan(request).trajectory.sample(0.001)
        rms = math.sqrt(np.mean(samples.d_dddot ** 2))
        assert rms >= math.sqrt(720.0 * 18.0 ** 2 / 5.0 ** 5 / 5.0) * (1 - 1e-3), name


def test_deterministic_and_mirror_symmetric_with_the_search() -> None:
    case = consecutive()
    first = make_planner("ttc-double-quintic", case.parameters).plan(case.request)
    again = make_planner("ttc-double-quintic", case.parameters).plan(case.request)
    assert np.array_equal(first.trajectory.lateral.coefficients, again.trajectory.lateral.coefficients)
    assert np.array_equal(first.trajectory.longitudinal.coefficients, again.trajectory.longitudinal.coefficients)
    mirrored = dataclasses.replace(case.request, obstacles=tuple(dataclasses.replace(o, d=-o.d) for o in case.request.obstacles),
                                   manoeuvre=dataclasses.replace(case.request.manoeuvre, phases=tuple(
                                       dataclasses.replace(p, target_d=-p.target_d) for p in case.request.manoeuvre.phases)))
    reflected = make_planner("ttc-double-quintic", case.parameters).plan(mirrored)
    assert np.allclose(reflected.trajectory.lateral.coefficients, -first.trajectory.lateral.coefficients, atol=1e-9)


def ablation_rows(builder) -> dict[str, dict]:
    """Per configuration of section 6.3: the plan's measures (``cosim plan``'s row) and its trajectory."""
    from cosim.planning.study import measure
    rows = {}
    for config in ("baseline", "conservative-ttc", "aggressive-ttc", "large-safe-distance", "fast-lane-change"):
        row, result = measure(builder(config), "ttc-double-quintic")
        row["total_s"] = float(sum(result.report.delays_s) + sum(result.report.durations_s))
        row["trajectory"] = result.trajectory
        rows[config] = row
    return rows


@pytest.mark.parametrize("builder", [consecutive, overtaking_case], ids=["scenario-1", "scenario-2"])
def test_ablation_orderings_of_section_6_3(builder) -> None:
    """Each ordering the paper names, on its measure (ties allowed: a term that is not active in either plan
    cannot separate them, e.g. the TTC threshold where no car closes in)."""
    rows = ablation_rows(builder)
    base, tol = rows["baseline"], 1e-9
    assert rows["conservative-ttc"]["min_ttc_s"] >= base["min_ttc_s"] - tol
    assert rows["conservative-ttc"]["total_s"] >= base["total_s"] - tol
    assert rows["aggressive-ttc"]["total_s"] <= base["total_s"] + tol
    fast = rows["fast-lane-change"]
    assert all(fast["duration_s"] <= row["duration_s"] + tol for row in rows.values())
    assert all(fast["max_curvature_1_m"] >= row["max_curvature_1_m"] - 1e-6 for row in rows.values())
    assert rows["large-safe-distance"]["min_gap_m"] >= base["min_gap_m"] - tol
    for row in rows.values():  # and every configuration stays collision-free
        assert row["feasible"]


def test_ttc_threshold_changes_the_plan_where_a_car_closes_in() -> None:
    """Scenario 2 (closing on the slower HDV): the three TTC thresholds give three different trajectories."""
    rows = ablation_rows(overtaking_case)
    t = np.linspace(0.0, 9.0, 91)
    configs = ("baseline", "conservative-ttc", "aggressive-ttc")
    for i, first in enumerate(configs):
        for second in configs[i + 1:]:
            a, b = rows[first]["trajectory"], rows[second]["trajectory"]
            assert np.max(np.abs(a.d(t) - b.d(t))) + np.max(np.abs(a.s(t) - b.s(t))) > 1e-4, (first, second)


def test_scenario_2_no_sample_below_t_safe_means_not_overtaking(capsys) -> None:
    """Scenario 2 (Table 4, 4.5 m bodies): bumper gap 25.5 m, closing 8 m/s, T_safe 3 s. At the paper's
    constant speed the TTC (25.5 - 8 t) / 8 is below 3 s from t = 0.1875 s, while the ego, starting at rest
    laterally with |j| <= 6 m/s3, has moved at most j t^3 / 6 = 0.008 m by t = 0.2 s (still overlapping):
    no lateral plan at constant speed avoids samples below T_safe. A -4 m/s speed change keeps the TTC
    >= 3 s (on a 1 ms grid too), but the manoeuvre's fixed phases (3 s out, 3 s beside, 3 s back) then
    bring the ego back into the lane behind the HDV: it has not overtaken. The planner at lambda2 = 5
    keeps its speed, has samples below T_safe and ends 42 m ahead of the HDV, at a lower cost."""
    assert (25.5 - 8.0 * 0.2) / 8.0 < 3.0 and 6.0 * 0.2 ** 3 / 6.0 < 0.01
    case = overtaking_case()
    constant = make_planner("ttc-double-quintic", case.parameters.replace(speed_changes_m_s=(0.0,))).plan(case.request)
    braking = make_planner("ttc-double-quintic", case.parameters.replace(speed_changes_m_s=(-4.0,))).plan(case.request)
    chosen = make_planner("ttc-double-quintic", case.parameters).plan(case.request)

    def samples_below(result) -> int:
        _, traces = body_traces(result, case.request, dt=case.parameters.sample_dt_s)
        return int(np.sum(np.min([ttc for _, ttc, _ in traces.values()], axis=0) < 3.0 - 1e-9))

    def ahead_at_end_m(result) -> float:   # [m] ego centre minus the HDV's at the plan's end
        end = result.trajectory.end_time
        return float(result.trajectory.s(end) - predict(case.request.obstacles[0], np.array([end])).s[0])

    fine = float(np.min(body_traces(braking, case.request, dt=0.001)[1]["HDV1"][1]))
    with capsys.disabled():
        print(f"\nScenario 2: constant speed {samples_below(constant)} samples below T_safe; -4 m/s "
              f"{samples_below(braking)} (1 ms grid min TTC {fine:.3f} s), ends {ahead_at_end_m(braking):.1f} m ahead, "
              f"cost {braking.report.cost:.2f}; chosen {samples_below(chosen)}, ends {ahead_at_end_m(chosen):.1f} m "
              f"ahead, cost {chosen.report.cost:.2f}")
    assert samples_below(constant) > 0
    assert braking.report.feasible and samples_below(braking) == 0 and fine >= 3.0
    assert ahead_at_end_m(braking) < 0.0 < ahead_at_end_m(chosen)
    assert samples_below(chosen) > 0 and chosen.report.cost < braking.report.cost
