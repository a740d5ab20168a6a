"""Mathematical oracles for the polynomial core and every planner's boundary conditions."""

from __future__ import annotations

import contextlib
import itertools

import numpy as np
import pytest

from cosim.errors import PlanningError
from cosim.planning import active_set_qp
from cosim.planning.active_set_qp import (kkt_residual, solve_hinge_qp, solve_least_squares_qp,
                                          solve_least_squares_qp_daqp)
from cosim.planning import (PLANNERS, EgoState, ObstacleState, PlannerParameters, PlanRequest,
                            consecutive_lane_change, half_lane_change, lane_change, make_planner,
                            overtaking)
from cosim.planning.comfort import comfort
from cosim.planning.polynomials import jerk_gram, quintic_coefficients, rest_to_rest_oracles
from cosim.planning.trajectory import PiecewisePolynomial


@pytest.mark.parametrize("displacement,duration", [(3.5, 4.0), (18.0, 5.0), (-3.2, 2.5), (1.75, 6.0)])
def test_rest_to_rest_quintic_matches_closed_form_oracles(displacement: float, duration: float) -> None:
    q = quintic_coefficients((0.0, 0.0, 0.0), (displacement, 0.0, 0.0), duration)
    poly = PiecewisePolynomial.from_pieces(0.0, [(duration, q)])
    t = np.linspace(0.0, duration, 20001)
    oracle = rest_to_rest_oracles(displacement, duration)
    assert np.max(np.abs(poly.evaluate(t, 3))) == pytest.approx(oracle["peak_jerk"], rel=1e-9)
    assert np.max(np.abs(poly.evaluate(t, 2))) == pytest.approx(oracle["peak_acceleration"], rel=1e-6)
    assert float(q @ jerk_gram(duration) @ q) == pytest.approx(oracle["jerk_integral"], rel=1e-12)
    assert 60.0 * abs(displacement) / duration ** 3 == pytest.approx(oracle["peak_jerk"])
    assert oracle["peak_acceleration"] == pytest.approx(5.7735 * abs(displacement) / duration ** 2, rel=1e-4)
    assert oracle["jerk_integral"] == pytest.approx(720 * displacement ** 2 / duration ** 5)


def test_jerk_gram_matches_numerical_quadrature() -> None:
    rng = np.random.default_rng(3)
    p = rng.normal(size=6)
    h = 2.7
    poly = PiecewisePolynomial.from_pieces(0.0, [(h, p)])
    t = np.linspace(0.0, h, 200001)
    numeric = np.trapezoid(poly.evaluate(t, 3) ** 2, t)
    assert float(p @ jerk_gram(h) @ p) == pytest.approx(numeric, rel=1e-8)


def test_derivatives_are_exact_against_finite_differences() -> None:
    q = quintic_coefficients((0.3, -0.2, 0.1), (3.5, 0.0, 0.0), 4.0)
    poly = PiecewisePolynomial.from_pieces(1.0, [(4.0, q)])
    t, h = 2.3, 1e-5
    for order in range(3):
        numeric = (poly.evaluate(t + h, order) - poly.evaluate(t - h, order)) / (2 * h)
        assert float(poly.evaluate(t, order + 1)) == pytest.approx(float(numeric), rel=1e-6, abs=1e-8)


START_STATES = [(0.0, 0.0, 0.0), (0.4, 0.6, -0.3), (-0.2, -0.5, 0.8)]


@pytest.mark.parametrize("planner", sorted(PLANNERS))
@pytest.mark.parametrize("start", START_STATES)
def test_every_planner_meets_its_boundary_conditions(planner: str, start: tuple[float, float, float]) -> None:
    ego = EgoState(d=start[0], lateral_speed=start[1], lateral_acceleration=start[2], speed=20.0)
    request = PlanRequest(ego, lane_change(3.5, 4.0), (ObstacleState(25.0, 0.0, 14.0),))
    trajectory = make_planner(planner).plan(request).trajectory
    lateral = trajectory.lateral
    assert lateral.state(lateral.start_time) == pytest.approx(start, abs=1e-9)
    assert lateral.state(lateral.end_time) == pytest.approx((3.5, 0.0, 0.0), abs=1e-9)
    # continuity up to acceleration at every internal break (C2)
    for knot in lateral.breaks[1:-1]:
        for order in range(3):
            left = lateral.evaluate(knot - 1e-12, order)
            right = lateral.evaluate(knot + 1e-12, order)
            assert float(left) == pytest.approx(float(right), abs=1e-6)


@pytest.mark.parametrize("planner", sorted(PLANNERS))
def test_multi_phase_manoeuvres_reach_each_target(planner: str) -> None:
    ego = EgoState(speed=20.0)
    cases = [
        (consecutive_lane_change(3.5, 7.0, 3.0, 3.0, hold=1.0), [(3.0, 3.5), (7.0, 7.0)]),
        (overtaking(3.5, 1.0, 4.0, 7.0, 10.0), [(1.0, 0.0), (4.0, 3.5), (7.0, 3.5), (10.0, 0.0)]),
        (half_lane_change(3.5, 3.0), [(3.0, 1.75)]),
    ]
    for manoeuvre, checkpoints in cases:
        # bounds loose enough that the nominal durations are admissible, so the checkpoints hold exactly
        loose = PlannerParameters(max_lat_acc_m_s2=10.0, max_lat_jerk_m_s3=30.0)
        trajectory = make_planner(planner, loose).plan(PlanRequest(ego, manoeuvre)).trajectory
        for t, target in checkpoints:
            assert float(trajectory.d(t)) == pytest.approx(target, abs=1e-9)
            assert float(trajectory.d(t, 1)) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("planner", ["double-quintic", "bezier", "bspline"])
def test_baselines_are_genuinely_different_from_the_quintic(planner: str) -> None:
    request = PlanRequest(EgoState(speed=20.0), lane_change(3.5, 4.0))
    quintic = make_planner("quintic").plan(request).trajectory.sample(0.01)
    other = make_planner(planner).plan(request).trajectory.sample(0.01)
    assert np.max(np.abs(other.d - quintic.d)) > 0.02          # [m] a visibly different path
    # the quintic is the minimum-jerk motion: every other C2 rest-to-rest curve has more jerk
    assert np.trapezoid(other.d_dddot ** 2, other.t) > 1.01 * np.trapezoid(quintic.d_dddot ** 2, quintic.t)


def test_trajectory_conversion_to_xy_heading_and_curvature() -> None:
    request = PlanRequest(EgoState(speed=18.0), lane_change(18.0, 5.0))
    samples = make_planner("quintic").plan(request).trajectory.sample(0.1)
    assert np.allclose(samples.x, 18.0 * samples.t)
    assert np.allclose(samples.y, samples.d)
    assert np.allclose(np.tan(samples.heading), samples.d_dot / 18.0)
    expected = samples.d_ddot * 18.0 / (18.0 ** 2 + samples.d_dot ** 2) ** 1.5
    assert np.allclose(samples.curvature, expected)


def test_table6_traditional_column_is_reproduced_to_three_figures() -> None:
    """Paper Table 6, traditional quintic: peak jerk 8.64, RMS jerk 4.02 (0.1 s), peak curvature 0.0123."""
    request = PlanRequest(EgoState(speed=18.0), lane_change(18.0, 5.0), (ObstacleState(40.0, 0.0, 12.0),))
    measures = comfort(make_planner("quintic").plan(request).trajectory.sample(0.1))
    assert float(f"{measures.max_lat_jerk_m_s3:.3g}") == 8.64
    assert float(f"{measures.rms_lat_jerk_m_s3:.3g}") == 4.02
    # 0.012360 1/m: the paper prints it truncated as 0.0123
    assert 0.0123 <= measures.max_curvature_1_m < 0.0124
    assert measures.max_curvature_1_m == pytest.approx(0.012360, rel=1e-4)


# --- the dense convex-step solver (cosim.planning.active_set_qp) against independent oracles -----------

def kkt_point_by_enumeration(factor: np.ndarray, offset: np.ndarray, matrix: np.ndarray,
                             bound: np.ndarray) -> np.ndarray | None:
    """The optimum of min ||K z + k||^2 s.t. A z <= b (K full column rank, z in R^3) by brute force.

    A strictly convex QP has exactly one KKT point; try every set of at most 3 rows as equalities, solve
    the KKT system, and return the first point that is feasible with non-negative multipliers.
    """
    hessian, linear = 2.0 * factor.T @ factor, 2.0 * factor.T @ offset
    for size in range(4):
        for rows in itertools.combinations(range(matrix.shape[0]), size):
            active = matrix[list(rows)]
            kkt = np.block([[hessian, active.T], [active, np.zeros((size, size))]])
            try:
                solution = np.linalg.solve(kkt, np.concatenate([-linear, bound[list(rows)]]))
            except np.linalg.LinAlgError:
                continue
            z, multipliers = solution[:3], solution[3:]
            if np.all(multipliers >= -1e-9) and np.all(matrix @ z <= bound + 1e-9):
                return z
    return None


def daqp_or_skip():  # noqa: ANN201
    return pytest.importorskip("daqp", reason="daqp (optional, not a dependency) is not installed")


LEAST_SQUARES_SOLVERS = [pytest.param(solve_least_squares_qp, id="goldfarb-idnani"),
                         pytest.param(solve_least_squares_qp_daqp, id="daqp")]


@pytest.mark.parametrize("solver", LEAST_SQUARES_SOLVERS)
def test_dense_qp_equals_the_kkt_point_found_by_enumerating_active_sets(solver) -> None:
    if solver is solve_least_squares_qp_daqp:
        daqp_or_skip()
    rng = np.random.default_rng(11)
    solved = infeasible = constrained = 0
    for _ in range(150):
        factor, offset = rng.normal(size=(5, 3)), 3.0 * rng.normal(size=5)
        matrix = rng.normal(size=(7, 3))
        bound = matrix @ rng.normal(size=3) + rng.uniform(-0.4, 1.0, size=7)  # sometimes infeasible
        expected = kkt_point_by_enumeration(factor, offset, matrix, bound)
        result = solver(factor, offset, matrix, bound)
        if expected is None:
            assert result.z is None and result.status == "infeasible"
            infeasible += 1
            continue
        assert result.status == "optimal"
        assert np.allclose(result.z, expected, atol=1e-8)
        solved += 1
        constrained += bool(np.any(result.multipliers > 0))
    assert solved > 50 and infeasible > 5 and constrained > 30  # every branch was exercised


@pytest.mark.parametrize("inner", ["goldfarb-idnani", "daqp"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hinge_qp_returns_a_kkt_point_even_with_badly_scaled_rows(seed: int, inner: str) -> None:
    """KKT of a convex problem = global optimum: stationarity, feasibility, dual sign, complementarity."""
    if inner == "daqp":
        daqp_or_skip()
    rng = np.random.default_rng(seed)
    for _ in range(60):
        jerk, jerk_offset = rng.normal(size=(6, 3)), 3.0 * rng.normal(size=6)
        hinge = rng.normal(size=(40, 3)) * 10.0 ** rng.integers(0, 8 if seed == 2 else 2, size=(40, 1))
        hinge_offset = rng.normal(size=40) * np.abs(hinge).max(axis=1)
        matrix = rng.normal(size=(30, 3))
        feasible_point = rng.normal(size=3)
        bound = matrix @ feasible_point + rng.uniform(0.0, 1.0, size=30)
        result = solve_hinge_qp(jerk, jerk_offset, hinge, hinge_offset, matrix, bound, rng.normal(size=3),
                                inner=inner)
        assert result.status == "optimal"
        residual = kkt_residual(result, jerk, jerk_offset, hinge, hinge_offset, matrix, bound)
        scale = 1.0 + np.abs(hinge).max() ** 2 + np.abs(result.multipliers).max()
        assert residual["primal"] <= 1e-8 and residual["dual"] == 0.0
        assert residual["stationarity"] <= 1e-8 * scale
        assert residual["complementarity"] <= 1e-8 * scale

        def objective(z: np.ndarray) -> float:
            return float(np.sum((jerk @ z + jerk_offset) ** 2)
                         + np.sum(np.maximum(hinge @ z + hinge_offset, 0.0) ** 2))
        assert objective(result.z) <= objective(feasible_point) * (1.0 + 1e-12)


def captured_inner_qps(monkeypatch) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """The frozen-hinge-set QPs the planner solves on real plans (both TTC models, the bundled cases and
    a few random lane changes of the benchmark's kind), captured as (K, k, A, b)."""
    from cosim.planning.cases import consecutive, half_lane, lane_change_jerk, overtaking_case

    captured = []
    solve = active_set_qp._inner_solver("goldfarb-idnani")

    def recording(factor, offset, matrix, bound, **options):  # noqa: ANN001, ANN202
        captured.append((factor.copy(), offset.copy(), matrix.copy(), bound.copy()))
        return solve(factor, offset, matrix, bound, **options)

    monkeypatch.setattr(active_set_qp, "_inner_solver", lambda name: recording)
    rng = np.random.default_rng(5)
    requests = [(case.request, case.parameters) for case in
                [consecutive(), overtaking_case(), half_lane(), *lane_change_jerk()]]
    for _ in range(12):  # as benchmarks/plan_speed.py draws them
        speed, side = rng.uniform(12.0, 30.0), rng.choice([-1.0, 1.0])
        obstacles = tuple(ObstacleState(s=rng.uniform(-60.0, 60.0), d=rng.choice([0.0, 3.5 * side]),
                                        speed=max(0.0, speed + rng.normal(0.0, 4.0)))
                          for _ in range(rng.integers(1, 7)))
        requests.append((PlanRequest(EgoState(speed=speed), lane_change(3.5 * side, rng.uniform(3.0, 6.0)), obstacles),
                         PlannerParameters()))
    for model in ("clearance", "euclidean"):
        for request, parameters in requests:
            with contextlib.suppress(PlanningError):  # a plan the search cannot make still solved its QPs
                make_planner("ttc-double-quintic", parameters.replace(ttc_model=model)).plan(request)
    return captured


def test_the_planners_own_qps_are_solved_to_their_kkt_conditions(monkeypatch) -> None:
    """The hand-written Goldfarb-Idnani inner solver on the QPs of real plans: optimal points meet the KKT
    conditions of min ||K z + k||^2 s.t. A z <= b; infeasible ones have no point within the bounds' reach."""
    qps = captured_inner_qps(monkeypatch)
    statuses = {"optimal": 0, "infeasible": 0}
    for factor, offset, matrix, bound in qps:
        result = solve_least_squares_qp(factor, offset, matrix, bound)
        statuses[result.status] += 1
        if result.z is None:
            continue
        empty = np.zeros((0, factor.shape[1]))
        residual = kkt_residual(result, factor, offset, empty, np.zeros(0), matrix, bound)
        scale = 1.0 + np.abs(factor).max() ** 2 * (1.0 + np.abs(result.z).max()) + np.abs(result.multipliers).max()
        assert residual["primal"] <= 1e-8 * (1.0 + np.abs(bound[np.isfinite(bound)]).max())
        assert residual["dual"] == 0.0
        assert residual["stationarity"] <= 1e-8 * scale and residual["complementarity"] <= 1e-8 * scale
    assert len(qps) > 100 and min(statuses.values()) > 10  # both outcomes occur on real plans


def test_daqp_and_the_hand_written_solver_agree_on_the_planners_own_qps(monkeypatch) -> None:
    """DAQP (optional, solve_hinge_qp(..., inner="daqp")) against the hand-written Goldfarb-Idnani method on
    the QPs of real plans: the same status, the same minimiser and multipliers (to 1e-9 relative)."""
    daqp_or_skip()
    qps = captured_inner_qps(monkeypatch)
    statuses = set()
    for factor, offset, matrix, bound in qps:
        reference = solve_least_squares_qp(factor, offset, matrix, bound)
        result = solve_least_squares_qp_daqp(factor, offset, matrix, bound)
        assert result.status == reference.status
        statuses.add(result.status)
        if reference.z is None:
            continue
        scale = 1.0 + np.max(np.abs(reference.z))
        assert np.max(np.abs(result.z - reference.z)) <= 1e-9 * scale
        assert np.max(np.abs(result.multipliers - reference.multipliers)) <= \
            1e-9 * (1.0 + np.max(np.abs(reference.multipliers)))
    assert len(qps) > 100 and statuses == {"optimal", "infeasible"}  # both outcomes were compared


def test_unknown_inner_solver_is_rejected() -> None:
    with pytest.raises(ValueError, match="inner QP solver"):
        solve_hinge_qp(np.eye(3), np.zeros(3), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), np.zeros(0),
                       np.zeros(3), inner="simplex")
