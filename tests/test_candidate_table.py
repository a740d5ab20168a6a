"""The search evaluates every candidate at once and still returns the exact minimiser of its definitions.

Oracles: a brute-force enumeration of every (duration, delay, speed change) candidate with the definitions
written out sample by sample (``search.evaluate`` for the shortfall, the lane-frame boxes at the plans'
lowest speed for contacts, the cost of the module docstring of ``cosim.planning.search``); the one-shape
samplers (``Shape``, ``comfort_values``) for the batched ones, bit for bit; and the rest-to-rest scaling
argument behind the planner's memory of durations without a bounded shape.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.planning import EgoState, ObstacleState, PlannerParameters, PlanRequest, lane_change, make_planner
from cosim.planning import candidate_safety, search, ttc_double_quintic
from cosim.planning.convex_step import TRUST_RADIUS_UNBOUNDED, ActiveSetStep
from cosim.planning.polynomials import quintic_coefficients
from cosim.planning.sampled_shapes import Shape, ShapeBatch, batch_comfort, comfort_times, comfort_values
from cosim.planning.trajectory import PiecewisePolynomial
from cosim.planning.transition_problem import TransitionProblem


def random_request(rng: np.random.Generator) -> PlanRequest:
    """A lane change among cars on their lanes and cars changing lanes, from rest or mid-motion, at highway
    or low speed (where the curvature bound is tighter than a_max for the slower speed plans)."""
    speed = float(rng.choice([rng.uniform(3.0, 9.0), rng.uniform(12.0, 30.0)]))
    direction = float(rng.choice([-1.0, 1.0]))
    obstacles = []
    for k in range(int(rng.integers(1, 7))):
        lane = float(rng.choice([0.0, 3.5 * direction, 1.75 * direction]))
        obstacles.append(ObstacleState(s=rng.uniform(-45.0, 45.0), d=lane, speed=max(0.0, speed + rng.normal(0.0, 4.0)),
                                       acceleration=rng.normal(0.0, 0.6),
                                       lateral_speed=float(rng.choice([0.0, 0.0, 0.5, -0.4])), name=f"car{k}"))
    moving = rng.uniform() < 0.3
    ego = EgoState(speed=speed, d=rng.uniform(-0.2, 0.2), lateral_speed=0.3 * direction if moving else 0.0,
                   lateral_acceleration=0.1 if moving else 0.0, acceleration=float(rng.choice([0.0, 0.4])))
    return PlanRequest(ego, lane_change(3.5 * direction, rng.uniform(3.0, 6.0)), tuple(obstacles))


def brute_force(finder: search.TransitionSearch, spec: search.TransitionSpec):  # noqa: ANN201
    """((cost, duration, delay, speed change target) of the cheapest admissible collision-free candidate or
    None, the same of the admissible candidate with the fewest contact samples and then the lowest cost),
    every candidate written out on the window grid."""
    p = finder.parameters
    window = finder.window(spec)
    times = window.times
    changes = finder.speed_changes(spec)
    tau = times - spec.speed_start_s
    plans_s = np.array([c.evaluate(tau) for c in changes])
    plans_v = np.array([c.evaluate(tau, 1) for c in changes])
    lowest = plans_v.min(axis=0)
    along = candidate_safety._longitudinal_terms(window, p, finder.ego_length, finder.ego_width, plans_s, plans_v)[2]
    j_nom = search.nominal_jerk(spec.target_d - spec.lateral[0], spec.nominal_s)
    desired = max(spec.desired_speed_m_s, search.MIN_CURVATURE_SPEED)
    best = fewest = None
    for duration in finder.durations(spec):
        pieces = finder.shape(spec.lateral, spec.target_d, duration)
        acc, jerk = comfort_values(pieces)
        if not ((acc <= p.max_lat_acc_m_s2 + 1e-6).all() and (jerk <= p.max_lat_jerk_m_s3 + 1e-6).all()):
            continue
        for delay in finder.delays(spec):
            held = [(delay, np.array([spec.lateral[0]]))] if delay > 0 else []
            lateral = PiecewisePolynomial.from_pieces(spec.start_s, held + pieces)
            d, vd = lateral.evaluate(times), lateral.evaluate(times, 1)
            across = candidate_safety._lateral_terms(window, p, finder.ego_length, finder.ego_width, d[None], vd[None],
                                                     lowest[None])[1][0]
            for ci, change in enumerate(changes):
                if p.max_curvature_1_m * max(float(plans_v[ci].min()), 0.1) ** 2 < p.max_lat_acc_m_s2:
                    local = spec.start_s - spec.speed_start_s + delay + comfort_times(pieces)
                    speed = np.maximum(change.evaluate(local, 1), 0.1)
                    if not (acc <= p.max_curvature_1_m * speed ** 2).all():
                        continue
                contacts = float((across * along[ci]).sum())
                shortfall = float(search.evaluate(window, p, finder.ego_length, finder.ego_width, plans_s[ci][None],
                                                  d[None], plans_v[ci][None], vd[None]).shortfall[0])
                lag = 1.0 - np.minimum(plans_v[ci], desired) / desired
                lost = p.sample_dt_s * (lag.sum() - 0.5 * (lag[0] + lag[-1]))
                cost = (p.lambda_jerk * search.jerk_integral(pieces) / j_nom
                        + p.lambda_longitudinal * change.jerk_integral() / j_nom
                        + (search.time_weight(p) * (delay + duration) + p.lambda_progress * lost) / spec.nominal_s
                        + p.lambda_ttc * shortfall)
                if contacts == 0.0 and (best is None or cost < best[0]):
                    best = (cost, duration, delay, change.v1)
                if fewest is None or (contacts, cost) < fewest[0]:
                    fewest = ((contacts, cost), duration, delay, change.v1)
    return best, fewest


PLANNERS = [("ttc-double-quintic", PlannerParameters()),
            ("ttc-double-quintic", PlannerParameters(safe_distance_m=8.0, t_safe_s=4.5)),
            ("quintic", PlannerParameters(baseline_search=True)),
            ("bspline", PlannerParameters(baseline_search=True))]


@pytest.mark.parametrize("name,parameters", PLANNERS, ids=["ttc", "ttc-distance", "quintic-search", "bspline-search"])
def test_the_search_returns_the_brute_force_minimiser(name: str, parameters: PlannerParameters, monkeypatch) -> None:
    """On random lane changes (cars on their lanes and changing lanes, starts at rest and mid-motion, low
    and highway speeds) the chosen candidate is the cheapest collision-free one of the enumeration, at
    the same cost; the search reports infeasible exactly when the enumeration finds none, and then shows
    the candidate with the fewest contact samples, then the lowest cost."""
    rng = np.random.default_rng(2024)
    found: list[tuple[object, object]] = []
    choose = search.TransitionSearch.choose

    def checked(self, spec):  # noqa: ANN001, ANN202
        choice = choose(self, spec)
        found.append((choice, brute_force(self, spec)))
        return choice

    monkeypatch.setattr(search.TransitionSearch, "choose", checked)
    planner = make_planner(name, parameters)
    # at 3 m/s the curvature bound (0.9 m/s2) is tighter than a_max: some closed forms meet a_max and j_max
    # but not it, and the planner's shape is a bounded double quintic there
    crawling = PlanRequest(EgoState(speed=3.0), lane_change(3.5, 4.0), (ObstacleState(s=12.0, d=0.0, speed=2.0),))
    for request in [crawling] + [random_request(rng) for _ in range(25)]:
        try:
            planner.plan(request)
        except Exception as error:  # noqa: BLE001 (a request no duration can serve raises; the oracle must agree)
            assert "comfort bounds" in str(error), error
    feasible = infeasible = 0
    for choice, (reference, fewest) in found:
        if reference is None:
            infeasible += 1
            assert not choice.feasible
            assert choice.terms.total == pytest.approx(fewest[0][1], rel=1e-9, abs=1e-12)
            assert (choice.duration, choice.delay, choice.speed.v1) == pytest.approx(fewest[1:], abs=1e-9)
            continue
        feasible += 1
        assert choice.feasible
        assert choice.terms.total == pytest.approx(reference[0], rel=1e-9, abs=1e-12)
        assert (choice.duration, choice.delay, choice.speed.v1) == pytest.approx(reference[1:], abs=1e-9)
    assert feasible >= 10 and infeasible >= 1


def test_among_equal_costs_the_first_duration_in_the_search_order_wins(monkeypatch) -> None:
    """lambda1 = 0 (so lambda_T = 0): every admissible candidate of an empty road with no delay and no speed
    change costs 0, and every duration has the same lower bound, so the order is the durations' own: the
    first admissible one wins, here 3.0 s, the first with a bounded double quintic (2.4 and 2.7 s have none),
    although the closed-form 3.3 s and longer, judged earlier all at once, cost 0 too."""
    request = PlanRequest(EgoState(speed=20.0), lane_change(3.5, 3.0), ())
    for prune in (True, False):
        monkeypatch.setattr(search, "PRUNE", prune)
        report = make_planner("ttc-double-quintic", PlannerParameters(lambda_jerk=0.0)).plan(request).report
        assert report.cost == 0.0
        assert (report.durations_s, report.delays_s, report.status) == ((3.0,), (0.0,), "bounded")


def test_lane_keeping_runs_match_the_sample_by_sample_shortfall() -> None:
    """A shape that crosses an obstacle's lane twice (overlap in two runs of its samples), delayed by several
    shifts, with cars on their lanes and one changing lanes: the prefix-sum runs give the dense sums."""
    p = PlannerParameters()
    obstacles = (ObstacleState(s=15.0, d=0.0, speed=14.0), ObstacleState(s=-10.0, d=3.5, speed=22.0),
                 ObstacleState(s=25.0, d=3.5, speed=15.0, lateral_speed=-0.6), ObstacleState(s=5.0, d=1.8, speed=17.0))
    window = candidate_safety.make_window(obstacles, 0.0, 12.0, p.sample_dt_s)
    n = window.times.size
    tau = window.times
    s = np.array([18.0 * tau, 18.0 * tau - 0.2 * tau ** 2, 18.0 * tau + 0.3 * tau ** 2])
    v = np.array([np.full(n, 18.0), 18.0 - 0.4 * tau, 18.0 + 0.6 * tau])
    terms = candidate_safety.SpeedPlanTerms.of(window, p, 4.5, 1.8, s, v, 0.0, 3.5)
    shifts = [0, 7, 20]
    out_and_back = [(2.0, quintic_coefficients((0.0, 0.0, 0.0), (3.5, 0.0, 0.0), 2.0)),
                    (2.5, quintic_coefficients((3.5, 0.0, 0.0), (0.2, 0.0, 0.0), 2.5))]
    shapes = [[(4.0, quintic_coefficients((0.0, 0.0, 0.0), (3.5, 0.0, 0.0), 4.0))], out_and_back]
    batch = ShapeBatch.of(shapes, n, p.sample_dt_s, shifts)
    table = terms.shortfall(batch)
    for b, pieces in enumerate(shapes):
        for k, shift in enumerate(shifts):
            delay = shift * p.sample_dt_s
            held = [(delay, np.array([0.0]))] if shift else []
            lateral = PiecewisePolynomial.from_pieces(0.0, held + pieces)
            d, vd = lateral.evaluate(window.times), lateral.evaluate(window.times, 1)
            for plan in range(3):
                dense = search.evaluate(window, p, 4.5, 1.8, s[plan][None], d[None], v[plan][None], vd[None])
                assert table[b, k, plan] == pytest.approx(dense.shortfall[0], rel=1e-12, abs=1e-15)
    assert table.max() > 0.1   # the case has shortfall to sum


def test_batched_shapes_and_comfort_values_are_the_single_shape_ones_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    pieces = [[(duration, quintic_coefficients((rng.normal(0, 0.3), rng.normal(0, 0.5), rng.normal(0, 0.3)),
                                               (3.5, 0.0, 0.0), duration))] for duration in rng.uniform(2.0, 9.0, 8)]
    shifts = [0, 5, 10, 30]
    batch = ShapeBatch.of(pieces, 161, 0.1, shifts)
    times, acc, jerk = batch_comfort(pieces)
    for row, shape in enumerate(pieces):
        single = Shape.of(shape, 161, 0.1, shifts)
        assert np.array_equal(batch.d[row], single.d) and np.array_equal(batch.vd[row], single.vd)
        assert np.array_equal(times[row], comfort_times(shape))
        reference = comfort_values(shape)
        assert np.array_equal(acc[row], reference[0]) and np.array_equal(jerk[row], reference[1])
    samples = np.array([0, 3, 40, 160])
    rows = batch.rows_of(samples, np.array([2, 5]), np.array([1, 3]))
    assert np.array_equal(rows[0][1], batch.d[5][np.maximum(samples - 30, 0)])
    assert np.array_equal(rows[1][0], batch.vd[2][np.maximum(samples - 5, 0)])


def test_a_duration_without_a_bounded_shape_rules_out_longer_shifts_and_shorter_durations(monkeypatch) -> None:
    """Rest-to-rest scaling: if no junction state meets the bounds for a shift D over T, none does for D' >= D
    over T' <= T. The planner remembers such pairs: later ones are answered without a QP, and the answers
    are the ones the QPs give."""
    planner = ttc_double_quintic.TTCDoubleQuinticPlanner()
    solves = []
    scp = ttc_double_quintic.sequential_convex
    monkeypatch.setattr(ttc_double_quintic, "sequential_convex",
                        lambda problem, cache: solves.append(1) or scp(problem, cache))
    assert planner._bounded((0.0, 0.0, 0.0), 3.5, 2.8, 20.0) is None       # jerk 60 D / T^3 = 9.6 > 6: no shape
    assert planner._bounded((1.0, 0.0, 0.0), 4.6, 2.6, 20.0) is None       # D 3.6 >= 3.5, T 2.6 <= 2.8
    assert planner._bounded((0.0, 0.0, 0.0), -3.5, 2.7, 20.0) is None      # the mirror image
    assert len(solves) == 3                                                  # one QP per junction ratio, once
    assert planner._bounded((0.0, 0.0, 0.0), 3.5, 3.1, 20.0) is not None   # longer: a shape exists
    fresh = ttc_double_quintic.TTCDoubleQuinticPlanner()
    for start, target, duration in [((1.0, 0.0, 0.0), 4.6, 2.6), ((0.0, 0.0, 0.0), 3.3, 2.6)]:
        remembered = planner._bounded(start, target, duration, 20.0)
        solved = fresh._bounded(start, target, duration, 20.0)
        fresh._no_bounded_shape.clear()
        assert (remembered is None) == (solved is None)
    moving = planner._bounded((0.0, 1.2, 0.0), 3.5, 2.7, 20.0)  # not from rest: solved (there is one)
    assert moving is not None and len(moving) == 2
    slow = ttc_double_quintic.TTCDoubleQuinticPlanner()          # remembered per acceleration bound:
    assert slow._bounded((0.0, 0.0, 0.0), 3.5, 4.0, 3.0) is None  # 0.9 m/s2 at 3 m/s rules out (3.5 m, 4 s)
    assert slow._bounded((0.0, 0.0, 0.0), 3.5, 3.1, 20.0) is not None  # but not at 20 m/s (3 m/s2)


def test_the_unbounded_trust_region_left_out_gives_the_same_step() -> None:
    """ActiveSetStep drops the trust-region rows when the radius is unbounded and puts them back only if the
    step leaves the region: the same minimiser as with them (a radius just below the bound keeps them)."""
    p = PlannerParameters().replace(lambda_ttc=5.0 / 2.5 ** 2)
    obstacles = (ObstacleState(s=12.0, d=3.5, speed=15.0), ObstacleState(s=-8.0, d=3.5, speed=24.0))
    from cosim.planning.trajectory import longitudinal_profile
    longitudinal = longitudinal_profile(0.0, 20.0, horizon_s=6.0)
    problem = TransitionProblem(p, EgoState(speed=20.0), longitudinal, obstacles, (0.0, 0.0, 0.0), 3.5, 0.0, 4.0, 0.5)
    step = ActiveSetStep()
    step.load(problem)
    z = problem.closed_form_z
    model = problem.linearise(z)
    left_out = step.solve(problem, z, TRUST_RADIUS_UNBOUNDED, model)
    kept = step.solve(problem, z, TRUST_RADIUS_UNBOUNDED * (1.0 - 1e-12), model)
    assert left_out.z is not None and kept.z is not None
    assert np.allclose(left_out.z, kept.z, rtol=1e-12, atol=1e-12)
    assert not np.allclose(left_out.z, z)   # the step moves
    assert math.isfinite(problem.cost(left_out.z))


def test_a_step_that_leaves_the_left_out_region_is_solved_again_with_it(monkeypatch) -> None:
    """With "unbounded" set to 1 cm the step found without the trust-region rows leaves the region, so the
    region's rows go back in: the result is the step inside the 1 cm region."""
    from cosim.planning import convex_step
    from cosim.planning.trajectory import longitudinal_profile
    p = PlannerParameters().replace(lambda_ttc=5.0 / 2.5 ** 2)
    obstacles = (ObstacleState(s=12.0, d=3.5, speed=15.0), ObstacleState(s=-8.0, d=3.5, speed=24.0))
    problem = TransitionProblem(p, EgoState(speed=20.0), longitudinal_profile(0.0, 20.0, horizon_s=6.0), obstacles,
                                (0.0, 0.0, 0.0), 3.5, 0.0, 4.0, 0.5)
    step = ActiveSetStep()
    step.load(problem)
    z = problem.closed_form_z
    model = problem.linearise(z)
    inside = step.solve(problem, z, 0.01 * (1.0 - 1e-12), model)
    monkeypatch.setattr(convex_step, "TRUST_RADIUS_UNBOUNDED", 0.01)
    again = step.solve(problem, z, 0.01, model)
    assert inside.z is not None and again.z is not None
    moved = np.max(np.abs(problem.basis_z[0] @ (again.z - z)))
    assert moved == pytest.approx(0.01, rel=1e-6)       # on the region's boundary: the region binds
    assert np.allclose(again.z, inside.z, rtol=1e-9, atol=1e-12)
