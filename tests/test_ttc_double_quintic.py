"""The improved planner: invariants (DESIGN 3), safety effect, dense vs cvxpy vs scipy, convergence, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from cosim.errors import PlanningError
from cosim.planning import (EgoState, ObstacleState, PlannerParameters, PlanRequest, lane_change,
                            make_planner, overtaking, predict)
from cosim.planning import safety
from cosim.planning.convex_step import SHARED_CACHE, TRUST_RADIUS_UNBOUNDED, ActiveSetStep, ConvexStepCache
from cosim.planning.trajectory import longitudinal_profile
from cosim.planning.transition_problem import TransitionProblem
from cosim.planning.ttc_double_quintic import TTCDoubleQuinticPlanner, sequential_convex


SOLVERS = ["ACTIVE_SET", "CLARABEL"]  # the dense default and the cvxpy DPP problem


def car_following_violations(result, request, t_safe: float) -> int:
    samples = result.trajectory.sample(0.1)
    ttc = []
    for obstacle in request.obstacles:
        motion = predict(obstacle, samples.t)
        ttc.append(safety.car_following_ttc(samples.s, samples.d, samples.s_dot, motion.s, motion.d, motion.vs,
                                            ego_length=request.ego.length, ego_width=request.ego.width,
                                            obs_length=obstacle.length, obs_width=obstacle.width))
    return safety.ttc_violations(np.array(ttc), t_safe)


def test_penalty_off_gives_exactly_the_closed_form_quintic() -> None:
    """Euler-Lagrange: with no active penalty or bound, the free-junction optimum is the quintic."""
    parameters = PlannerParameters(lambda_ttc=0.0)
    request = PlanRequest(EgoState(speed=20.0), lane_change(3.5, 4.0), (ObstacleState(12.0, 0.0, 10.0),))
    improved = make_planner("ttc-double-quintic", parameters).plan(request)
    quintic = make_planner("quintic", parameters).plan(request)
    t = np.linspace(0, 4.0, 401)
    assert improved.report.durations_s == (4.0,)
    for order in range(4):
        assert np.allclose(improved.trajectory.d(t, order), quintic.trajectory.d(t, order), atol=1e-9)


@pytest.mark.parametrize("solver", SOLVERS)
def test_free_junction_sqp_from_any_timing_returns_to_the_quintic_without_penalty(solver: str) -> None:
    """The other direction: forcing the SCP at T_s != T/2 with no penalty keeps the closed form."""
    parameters = PlannerParameters(lambda_ttc=0.0, solver=solver)
    ego = EgoState(speed=20.0)
    longitudinal = longitudinal_profile(0.0, 20.0, horizon_s=10.0)
    problem = TransitionProblem(parameters, ego, longitudinal, (), (0.0, 0.0, 0.0), 3.5, 0.0, 4.0, 0.35)
    outcome = sequential_convex(problem, SHARED_CACHE)
    assert outcome.cost == pytest.approx(720 * 3.5 ** 2 / 4.0 ** 5, rel=1e-6)
    assert np.allclose(problem.lateral(outcome.z), problem.lateral(problem.closed_form_z), atol=1e-5)


def overtaking_request() -> PlanRequest:
    return PlanRequest(EgoState(speed=20.0), overtaking(3.5, 0.0, 3.0, 6.0, 9.0), (ObstacleState(30.0, 0.0, 12.0),))


def test_penalty_on_with_obstacle_in_the_way_gives_fewer_violations_than_the_closed_form() -> None:
    # Loose comfort bounds, so the closed form is admissible and only the penalty drives the change; with
    # the paper's lambda2 = 5 the TTC term is two orders of magnitude below the jerk term of a 3 s lane
    # change (it shifts the path but not the violation count), so the penalty is weighted up here.
    request = overtaking_request()
    parameters = PlannerParameters(lambda_ttc=1000.0, max_lat_jerk_m_s3=10.0, max_lat_acc_m_s2=4.0)
    improved = make_planner("ttc-double-quintic", parameters).plan(request)
    closed = make_planner("quintic", parameters).plan(request)
    improved_v = car_following_violations(improved, request, parameters.t_safe_s)
    closed_v = car_following_violations(closed, request, parameters.t_safe_s)
    assert closed_v > 0
    assert improved_v < closed_v
    assert improved.report.feasible


def test_scp_with_the_euclidean_model_iterates_rejects_a_step_and_only_ever_descends() -> None:
    """A case (found by a seeded search) where the linearised Euclidean TTC misleads the first steps: the
    trust region must reject at least one step, and every accepted iterate lowers the true cost."""
    speed = 20.38679834095676
    parameters = PlannerParameters(ttc_model="euclidean", lambda_ttc=50.0, max_lat_jerk_m_s3=10.0,
                                   max_lat_acc_m_s2=4.0)
    obstacles = (ObstacleState(8.223113799119066, 0.0, 14.596285187740207),
                 ObstacleState(-18.42656731167814, 3.5, 22.579286432665683))
    longitudinal = longitudinal_profile(0.0, speed, horizon_s=12.0)
    problem = TransitionProblem(parameters, EgoState(speed=speed), longitudinal, obstacles, (0.0, 0.0, 0.0), 3.5,
                                0.0, 5.422268343123884, 0.5)
    outcome = sequential_convex(problem, SHARED_CACHE)
    assert outcome.feasible and outcome.iterations >= 2 and outcome.rejected >= 1
    assert len(outcome.history) >= 3
    assert all(later < earlier for earlier, later in zip(outcome.history, outcome.history[1:]))
    assert outcome.cost == pytest.approx(problem.cost(outcome.z)) and outcome.cost < problem.cost(problem.closed_form_z)


def test_euclidean_ttc_against_a_hand_computed_encounter() -> None:
    """Ego at the origin, 20 m/s along s; obstacle 30 m ahead, 4 m to the left, 10 m/s along s and 1 m/s
    towards the ego: p = (30, 4), w = (-10, -1), p.w = -304, |p|^2 = 916, TTC = 916 / 304 = 3.0132 s."""
    ttc = safety.euclidean_ttc(np.array([0.0]), np.array([0.0]), np.array([20.0]), np.array([0.0]),
                               np.array([30.0]), np.array([4.0]), np.array([10.0]), np.array([-1.0]))
    assert ttc[0] == pytest.approx(916.0 / 304.0, rel=1e-12)
    # moving apart (obstacle faster and drifting away): no collision course, infinite TTC
    apart = safety.euclidean_ttc(np.array([0.0]), np.array([0.0]), np.array([20.0]), np.array([0.0]),
                                 np.array([30.0]), np.array([4.0]), np.array([25.0]), np.array([1.0]))
    assert apart[0] == np.inf


def test_comfort_bound_is_met_and_closed_form_would_violate_it() -> None:
    """Table 6 case: a_y <= 3 m/s2 rules out the T = 5 s quintic (4.16 m/s2); the planner stretches T."""
    request = PlanRequest(EgoState(speed=18.0), lane_change(18.0, 5.0), (ObstacleState(40.0, 0.0, 12.0),))
    result = make_planner("ttc-double-quintic").plan(request)
    samples = result.trajectory.sample(0.01)
    assert np.max(np.abs(samples.d_ddot)) <= 3.0 + 1e-6
    assert np.max(np.abs(samples.d_dddot)) <= 6.0 + 1e-6
    assert result.report.durations_s[0] > 5.0


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("model", ["euclidean", "clearance"])
def test_scp_matches_scipy_on_the_same_problem(model: str, solver: str) -> None:
    parameters = PlannerParameters(ttc_model=model, max_lat_jerk_m_s3=8.0, max_lat_acc_m_s2=4.0, solver=solver)
    ego = EgoState(speed=20.0)
    obstacles = (ObstacleState(30.0, 0.0, 12.0), ObstacleState(-15.0, 3.5, 24.0))
    longitudinal = longitudinal_profile(0.0, 20.0, horizon_s=12.0)
    problem = TransitionProblem(parameters, ego, longitudinal, obstacles, (0.0, 0.0, 0.0), 3.5, 0.0, 3.0, 0.5)
    assert problem.safety_penalty(problem.closed_form_z) > 0  # the penalty is active
    outcome = sequential_convex(problem, SHARED_CACHE)
    assert outcome.feasible

    bounds = [{"type": "ineq", "fun": lambda z: problem.acc_limit - np.abs(problem.lateral(z, 2))},
              {"type": "ineq", "fun": lambda z: problem.jerk_limit - np.abs(problem.lateral(z, 3))}]
    reference = minimize(problem.cost, problem.closed_form_z, method="SLSQP", constraints=bounds,
                         options={"ftol": 1e-12, "maxiter": 500})
    assert reference.success
    # same problem, same start: the two land on the same cost (SCP at least as good, within tolerance)
    assert outcome.cost == pytest.approx(reference.fun, rel=2e-3)
    assert outcome.cost < problem.cost(problem.closed_form_z)


@pytest.mark.parametrize("kwargs", [{"speed": 0.0}, {"speed": -3.0}, {"d": float("nan")}])
def test_bad_ego_state_raises_planning_error(kwargs: dict) -> None:
    with pytest.raises(PlanningError):
        EgoState(**kwargs)


def test_bad_duration_and_obstacle_raise_clear_errors() -> None:
    with pytest.raises(ValueError, match="duration"):
        lane_change(3.5, -1.0)
    with pytest.raises(ValueError, match="finite"):
        ObstacleState(float("nan"), 0.0, 10.0)
    with pytest.raises(ValueError, match="t_safe_s"):
        PlannerParameters(t_safe_s=0.0)
    with pytest.raises(ValueError, match="lambda_ttc"):
        PlannerParameters(lambda_ttc=-1.0)


def test_infeasible_comfort_bounds_raise_planning_error() -> None:
    parameters = PlannerParameters(max_lat_acc_m_s2=0.05, duration_scales=(1.0,))
    request = PlanRequest(EgoState(speed=20.0), lane_change(3.5, 3.0))
    with pytest.raises(PlanningError, match="comfort bounds"):
        make_planner("ttc-double-quintic", parameters).plan(request)


def random_transition(rng: np.random.Generator, model: str) -> TransitionProblem:
    """A random fixed-timing problem with two obstacles near the path and tight comfort bounds."""
    speed = rng.uniform(12.0, 30.0)
    parameters = PlannerParameters(ttc_model=model, lambda_ttc=rng.choice([5.0, 200.0]),
                                   max_lat_acc_m_s2=rng.uniform(1.0, 3.0), max_lat_jerk_m_s3=rng.uniform(2.0, 6.0))
    obstacles = (ObstacleState(rng.uniform(5.0, 40.0), 0.0, speed - rng.uniform(2.0, 8.0)),
                 ObstacleState(rng.uniform(-40.0, -5.0), 3.5, speed + rng.uniform(2.0, 8.0)))
    longitudinal = longitudinal_profile(0.0, speed, horizon_s=12.0)
    start = (0.0, rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3))
    return TransitionProblem(parameters, EgoState(speed=speed), longitudinal, obstacles, start, 3.5, 0.0,
                             rng.uniform(3.0, 6.0), rng.choice([0.35, 0.5, 0.65]))


@pytest.mark.parametrize("model", ["euclidean", "clearance"])
def test_dense_step_and_cvxpy_step_solve_the_same_qp(model: str) -> None:
    """Same convex step (linearised at a random point, random trust region): same optimum or both infeasible."""
    rng = np.random.default_rng(5 if model == "clearance" else 6)
    dense = ActiveSetStep()
    agreed = bounded = 0
    for _ in range(25):
        problem = random_transition(rng, model)
        cvxpy_step = SHARED_CACHE.get(problem.times.size, 2 * problem.times.size, "CLARABEL")
        centre = problem.closed_form_z + rng.normal(scale=0.3, size=3)
        radius = float(rng.choice([0.05, 0.5, TRUST_RADIUS_UNBOUNDED]))
        model_rows = problem.linearise(centre)
        results = []
        for step in (dense, cvxpy_step):
            step.load(problem)
            results.append(step.solve(problem, centre, radius, model_rows))
        ours, reference = results
        assert (ours.z is None) == (reference.z is None), (ours.status, reference.status)
        if ours.z is None:
            continue

        def objective(z: np.ndarray) -> float:
            return float(np.sum((problem.jerk_factor_z @ z + problem.jerk_factor_offset) ** 2)
                         + np.sum(np.maximum(model_rows.gradient @ z + model_rows.offset, 0.0) ** 2))
        # the dense solution is exact: never worse than the interior-point one, and equal within its accuracy
        assert objective(ours.z) <= objective(reference.z) * (1.0 + 1e-9)
        assert objective(ours.z) == pytest.approx(objective(reference.z), rel=1e-6)
        assert np.max(np.abs(problem.lateral(ours.z) - problem.lateral(reference.z))) < 1e-3  # [m]
        assert problem.bound_violation(ours.z) <= 1e-9
        agreed += 1
        bounded += problem.bound_violation(ours.z) > -1e-6  # a comfort bound is active at the optimum
    assert agreed >= 15 and bounded >= 5


def test_default_and_cvxpy_planners_choose_the_same_plan() -> None:
    requests = [overtaking_request(),
                PlanRequest(EgoState(speed=18.0), lane_change(18.0, 5.0), (ObstacleState(40.0, 0.0, 12.0),)),
                PlanRequest(EgoState(speed=25.0), lane_change(-3.5, 3.5),
                            (ObstacleState(15.0, 0.0, 20.0), ObstacleState(-20.0, -3.5, 29.0)))]
    compared = 0
    for request in requests:
        dense = make_planner("ttc-double-quintic", PlannerParameters()).plan(request)
        cvxpy = make_planner("ttc-double-quintic", PlannerParameters(solver="CLARABEL")).plan(request)
        assert dense.report.durations_s == cvxpy.report.durations_s
        assert dense.report.cost <= cvxpy.report.cost * (1.0 + 1e-9)
        assert dense.report.cost == pytest.approx(cvxpy.report.cost, rel=1e-7)
        if dense.report.junction_ratios != cvxpy.report.junction_ratios:
            continue  # a tie (the overtaking's return change at T_s/T = 0.35 and 0.65): equal cost, other path
        t = np.linspace(0.0, dense.trajectory.lateral.end_time, 301)
        assert np.max(np.abs(dense.trajectory.d(t) - cvxpy.trajectory.d(t))) < 1e-3  # [m]
        compared += 1
    assert compared >= 2


def test_plans_are_deterministic() -> None:
    """Same request, fresh planners and caches: bit-identical trajectories and reports (timing aside)."""
    request = PlanRequest(EgoState(speed=25.0), lane_change(-3.5, 3.5),
                          (ObstacleState(15.0, 0.0, 20.0), ObstacleState(-20.0, -3.5, 29.0)))
    planners = [TTCDoubleQuinticPlanner(PlannerParameters(), ConvexStepCache()) for _ in range(2)]
    first, second = (planner.plan(request) for planner in planners)
    again = planners[0].plan(request)
    assert first.report.qp_solves > 0  # the optimiser ran
    for other in (second, again):
        assert np.array_equal(first.trajectory.lateral.coefficients, other.trajectory.lateral.coefficients)
        assert first.report.cost == other.report.cost
        assert first.report.junction_states == other.report.junction_states


def test_unknown_solver_is_rejected() -> None:
    with pytest.raises(ValueError, match="ACTIVE_SET"):
        PlannerParameters(solver="GUROBI")


def test_batched_sampling_builds_the_same_problems_as_one_at_a_time() -> None:
    parameters = PlannerParameters()
    ego = EgoState(speed=22.0)
    obstacles = (ObstacleState(20.0, 0.0, 15.0, acceleration=-2.0), ObstacleState(-25.0, 3.5, 27.0))
    longitudinal = longitudinal_profile(0.0, 22.0, acceleration=0.5, horizon_s=12.0)
    timings = [(0.0, 3.0, 0.5), (0.7, 4.5, 0.35), (1.5, 6.0, 0.65)]
    batched = TransitionProblem.batch(parameters, ego, longitudinal, obstacles, (0.0, 0.0, 0.0), 3.5, timings)
    for problem, (start_time, duration, ratio) in zip(batched, timings):
        single = TransitionProblem(parameters, ego, longitudinal, obstacles, (0.0, 0.0, 0.0), 3.5,
                                   start_time, duration, ratio)
        for name in ("ego_s", "ego_vs", "obstacle_s", "obstacle_d", "obstacle_vs", "obstacle_vd"):
            assert np.array_equal(getattr(problem.motion, name), getattr(single.motion, name))
        assert problem.cost_of(problem.closed_form) == single.cost_of(single.closed_form)
    assert batched[0].safety_penalty_of(batched[0].closed_form) > 0  # the obstacles matter in this case
