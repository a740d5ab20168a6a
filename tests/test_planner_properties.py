"""Property-based tests (hypothesis) of every planner in ``cosim.planning.PLANNERS`` (issue 8).

For random feasible requests (ego lateral state near rest, speed 1-40 m/s, lane offsets -7..7 m, durations
2-8 s, 0-6 obstacles, some right next to or overlapping the ego) every planner either

* returns a trajectory that meets its boundary conditions (start state, rest at the target at the end,
  C2 at every break, the documented end time) with a finite motion everywhere on a fine time grid, and,
  for ``ttc-double-quintic``, meets its comfort bounds; or
* raises :class:`cosim.errors.PlanningError` for a reason we can check independently (a hold phase that
  needs a lateral state at rest, or, for the optimiser, no closed-form quintic on its duration grid is
  admissible) and never any other exception.

Mirror symmetry (d -> -d for the ego, target and obstacles mirrors the plan) is a physics oracle for all
five planners. Invalid inputs raise the errors the code documents (see the test docstrings).

Frames and units as in :mod:`cosim.planning.trajectory`: ``s`` [m] along the start lane, ``d`` [m] left
of its centre, ``t`` [s] plan time. Runs are reproducible (``derandomize=True``) and write no example
database (``database=None``), so nothing lands in ``.hypothesis/``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cosim.errors import InputError, PlanningError
from cosim.planning import (PLANNERS, EgoState, ObstacleState, PlannerParameters, PlanRequest, PlanResult,
                            consecutive_lane_change, half_lane_change, lane_change, make_planner)
from cosim.planning.manoeuvres import Phase
from cosim.planning.polynomials import derivative_row, quintic_coefficients
from cosim.planning.trajectory import PiecewisePolynomial, longitudinal_profile

OPTIMISER = "ttc-double-quintic"
PLANNER_NAMES = sorted(PLANNERS)
DEFAULTS = PlannerParameters()  # what make_planner(name) uses

# Boundary conditions are linear algebra on normalised coefficients (|basis| <= 7!/5! = 42): measured
# rounding errors are <= 1e-13 of the motion's size (5e-13 for the Bezier's Bernstein-to-power step), so
# 1e-9 relative to it leaves over three orders of margin while a 1e-7 m defect still fails.
RELATIVE_TOLERANCE = 1e-9
FINE_SAMPLES = 1601          # time samples of a plan on [0, T_end] (plus every break)
STRICTLY_ADMISSIBLE = 1e-7   # [m/s2, m/s3] margin by which a closed form must meet a bound to be "admissible"
MIN_CURVATURE_SPEED = 0.1    # [m/s] the optimiser bounds curvature as |d''| <= kappa_max max(v, 0.1)^2
REST_TOLERANCE = 1e-9        # [m/s, m/s2] base.require_rest: a hold phase accepts |d'|, |d''| up to this

SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


# --- strategies ------------------------------------------------------------------------------------------

def small(limit: float) -> st.SearchStrategy[float]:
    """0 exactly (the rest state every hold phase needs) or a value in [-limit, limit]."""
    return st.one_of(st.just(0.0), st.floats(-limit, limit))


@st.composite
def obstacles_near(draw: st.DrawFn, ego: EgoState) -> ObstacleState:
    """An obstacle anywhere within 80 m, or right next to (even overlapping) the ego."""
    if draw(st.booleans()):
        s = ego.s + draw(st.one_of(st.just(0.0), st.floats(-7.0, 7.0)))
        d = ego.d + draw(st.one_of(st.just(0.0), st.floats(-2.6, 2.6)))
    else:
        s = ego.s + draw(st.floats(-80.0, 80.0))
        d = draw(st.floats(-8.0, 8.0))
    return ObstacleState(s=s, d=d, speed=draw(st.floats(0.0, 45.0)),
                         acceleration=draw(small(4.0)), lateral_speed=draw(small(1.0)),
                         length=draw(st.floats(2.0, 16.0)), width=draw(st.floats(1.2, 2.8)))


SPEEDS = st.floats(1.0, 40.0)  # [m/s]
LOW_SPEEDS = st.one_of(st.floats(1.0, 40.0), st.floats(1.0, 8.0))  # the curvature bound binds below ~5 m/s


@st.composite
def plan_requests(draw: st.DrawFn, *, longitudinal_acceleration: bool = True,
                  speeds: st.SearchStrategy[float] = SPEEDS) -> PlanRequest:
    """A feasible-looking lane change: small start lateral state, 1-40 m/s, offset -7..7 m, 2-8 s.

    One request in four starts with a hold (``start_delay``), which needs a lateral state at rest.
    """
    ego = EgoState(s=draw(st.floats(-100.0, 100.0)), d=draw(small(1.0)), speed=draw(speeds),
                   acceleration=draw(small(1.5)) if longitudinal_acceleration else 0.0,
                   lateral_speed=draw(small(1.0)), lateral_acceleration=draw(small(1.0)),
                   length=draw(st.floats(3.0, 6.0)), width=draw(st.floats(1.5, 2.2)))
    offset = draw(st.one_of(st.sampled_from([0.0, 3.5, -3.5, 7.0, -7.0]), st.floats(-7.0, 7.0)))
    duration = draw(st.floats(2.0, 8.0))
    delay = draw(st.floats(0.1, 2.0)) if draw(st.integers(0, 3)) == 0 else 0.0
    obstacles = tuple(draw(st.lists(obstacles_near(ego), min_size=0, max_size=6)))
    return PlanRequest(ego, lane_change(offset, duration, start_delay=delay), obstacles)


# --- helpers ---------------------------------------------------------------------------------------------

def request_shape(request: PlanRequest) -> tuple[float, float, float]:
    """(start delay [s], nominal transition duration [s], target offset [m]) of a lane-change request."""
    phases = request.manoeuvre.phases
    delay = phases[0].duration if phases[0].kind == "hold" else 0.0
    return delay, phases[-1].duration, phases[-1].target_d


def motion_scale(request: PlanRequest, duration: float) -> float:
    """[m] the size of the lateral motion: the displacement, or how far the start state would carry it."""
    ego = request.ego
    return max(1.0, abs(ego.d), abs(request_shape(request)[2]), abs(ego.lateral_speed) * duration,
               abs(ego.lateral_acceleration) * duration ** 2)


def piece_state(poly: PiecewisePolynomial, piece: int, u: float) -> np.ndarray:
    """(d, d', d'') of one piece at its normalised time u in [0, 1], from that piece's coefficients only."""
    h = poly.breaks[piece + 1] - poly.breaks[piece]
    c = poly.coefficients[piece]
    return np.array([derivative_row(u, m, c.size - 1, h) @ c for m in range(3)])


def fine_times(poly: PiecewisePolynomial) -> np.ndarray:
    return np.unique(np.concatenate([np.linspace(poly.start_time, poly.end_time, FINE_SAMPLES), poly.breaks]))


def at_rest(ego: EgoState) -> bool:
    return abs(ego.lateral_speed) <= REST_TOLERANCE and abs(ego.lateral_acceleration) <= REST_TOLERANCE


def closed_form_is_admissible(parameters: PlannerParameters, request: PlanRequest, duration: float,
                              start_time: float) -> bool:
    """Does the quintic over ``duration`` meet the optimiser's bounds strictly on a fine grid?

    The grid (40 k + 1 points, k = samples_per_segment - 1) contains the optimiser's collocation points at
    T_s = T/2, so "strictly admissible here" implies "admissible to the optimiser".
    """
    ego = request.ego
    q = quintic_coefficients(ego.lateral_state, (request_shape(request)[2], 0.0, 0.0), duration)
    poly = PiecewisePolynomial.from_pieces(0.0, [(duration, q)])
    t = np.linspace(0.0, duration, 40 * (parameters.samples_per_segment - 1) + 1)
    speed = longitudinal_profile(ego.s, ego.speed, ego.acceleration, horizon_s=start_time + duration + 1.0,
                                 max_speed=request.max_speed).evaluate(start_time + t, 1)
    acc_limit = np.minimum(parameters.max_lat_acc_m_s2,
                           parameters.max_curvature_1_m * np.maximum(speed, MIN_CURVATURE_SPEED) ** 2)
    return bool(np.all(np.abs(poly.evaluate(t, 2)) <= acc_limit - STRICTLY_ADMISSIBLE)
                and np.all(np.abs(poly.evaluate(t, 3)) <= parameters.max_lat_jerk_m_s3 - STRICTLY_ADMISSIBLE))


def check_refusal(name: str, parameters: PlannerParameters, request: PlanRequest,
                  error: PlanningError) -> None:
    """A PlanningError must have a reason we can verify without the planner."""
    delay, nominal, _ = request_shape(request)
    if delay > 0 and not at_rest(request.ego):
        assert "hold phase" in str(error)
        return
    assert name == OPTIMISER, f"{name} refused a plain lane change: {error}"
    assert "comfort bounds" in str(error)
    durations = sorted({round(scale * nominal, 9) for scale in parameters.duration_scales})
    admissible = [T for T in durations if closed_form_is_admissible(parameters, request, T, delay)]
    assert not admissible, f"refused although the closed form at T = {admissible} s meets the bounds"


def check_boundary_conditions(name: str, parameters: PlannerParameters, request: PlanRequest,
                              result: PlanResult) -> None:
    ego, lateral = request.ego, result.trajectory.lateral
    delay, nominal, target = request_shape(request)
    if name == OPTIMISER:
        (duration,) = result.report.durations_s
        assert any(duration == round(scale * nominal, 9) for scale in parameters.duration_scales)
        (searched_delay,) = result.report.delays_s  # the search may wait, by one of its delays, at rest only
        assert any(abs(searched_delay - d) < 1e-9 for d in {round(x / parameters.sample_dt_s) * parameters.sample_dt_s
                                                            for x in parameters.start_delays_s})
        assert searched_delay == 0.0 or (delay > 0 or at_rest(ego))
        delay += searched_delay
    else:
        duration = nominal
        assert result.report.durations_s == (nominal,)
    assert lateral.start_time == 0.0
    assert lateral.end_time == pytest.approx(delay + duration, rel=1e-12)
    scale = motion_scale(request, duration)
    tolerance = RELATIVE_TOLERANCE * scale / np.array([1.0, duration, duration ** 2])  # [m, m/s, m/s2]
    start = np.array(lateral.state(0.0))
    start_tolerance = tolerance.copy()
    if delay > 0:  # a hold phase starts "at rest" to within REST_TOLERANCE
        start_tolerance[1:] = np.maximum(start_tolerance[1:], REST_TOLERANCE)
    end = np.array(lateral.state(lateral.end_time))
    assert np.all(np.abs(start - np.array(ego.lateral_state)) <= start_tolerance), (start, ego.lateral_state)
    assert np.all(np.abs(end - np.array([target, 0.0, 0.0])) <= tolerance), (end, target)
    for piece in range(len(lateral.breaks) - 2):  # C2 at every internal break
        left, right = piece_state(lateral, piece, 1.0), piece_state(lateral, piece + 1, 0.0)
        allowed = start_tolerance if piece == 0 else tolerance  # hold -> transition: "at rest" as above
        assert np.all(np.abs(left - right) <= allowed), (lateral.breaks[piece + 1], left, right)
    # the speed plan: starts at the ego state, never reverses, never exceeds its clip
    longitudinal = result.trajectory.longitudinal
    if name == OPTIMISER:  # a searched speed change starts at the ego's acceleration too
        assert longitudinal.state(0.0)[2] == pytest.approx(ego.acceleration, rel=1e-12, abs=1e-12)
    assert longitudinal.end_time == pytest.approx(lateral.end_time, rel=1e-12)
    assert longitudinal.state(0.0)[:2] == pytest.approx((ego.s, ego.speed), rel=1e-12, abs=1e-12)
    speed = longitudinal.evaluate(fine_times(longitudinal), 1)
    assert np.all(speed >= -1e-12) and np.all(speed <= request.max_speed * (1 + 1e-12))


def check_finite(result: PlanResult) -> None:
    """Position and three derivatives, s(t), x, y, heading, curvature: finite on a fine grid and beyond."""
    trajectory = result.trajectory
    t = np.concatenate([fine_times(trajectory.lateral), [-0.5, trajectory.end_time + 0.5]])
    samples = trajectory.sample(times=t)
    fields = ("s", "s_dot", "s_ddot", "d", "d_dot", "d_ddot", "d_dddot", "x", "y", "heading", "curvature")
    for field in fields:
        assert np.all(np.isfinite(getattr(samples, field))), field
    assert all(np.all(np.isfinite(trajectory.d(t, order))) for order in (4, 5))


def check_comfort_bounds(parameters: PlannerParameters, request: PlanRequest, result: PlanResult) -> None:
    """The optimiser's bounds |d''| <= min(a_max, kappa_max v^2), |d'''| <= j_max, |kappa| <= kappa_max.

    They are imposed at collocation points spaced h = (segment duration) / (k - 1) apart. Between two
    points where g <= 0, g(t) <= h^2/8 max(-g'') (linear interpolation error), so on the fine grid we
    allow h^2/8 max|d''''| (+ 2 kappa_max a_s^2 for the speed-dependent limit kappa_max v(t)^2) for the
    acceleration and h^2/8 max|d'''''| for the jerk. The true curvature of the (s, d) path is
    (v d'' - d' a_s) / (v^2 + d'^2)^1.5, so |kappa| <= |d''| / v^2 + |d'| |a_s| / v^3 where v >= 0.1 m/s.
    """
    trajectory, report = result.trajectory, result.report
    (duration,) = report.durations_s
    (ratio,) = report.junction_ratios
    longest_segment = duration * (0.5 if math.isnan(ratio) else max(ratio, 1.0 - ratio))
    h = longest_segment / (parameters.samples_per_segment - 1)
    t = fine_times(trajectory.lateral)
    samples = trajectory.sample(times=t)
    a_s = np.abs(samples.s_ddot)
    speed = np.maximum(samples.s_dot, MIN_CURVATURE_SPEED)
    slack = RELATIVE_TOLERANCE * motion_scale(request, duration) / duration ** 2
    acc_tolerance = h ** 2 / 8 * (np.max(np.abs(trajectory.d(t, 4)))
                                  + 2 * parameters.max_curvature_1_m * np.max(a_s) ** 2) + slack
    jerk_tolerance = h ** 2 / 8 * np.max(np.abs(trajectory.d(t, 5))) + slack / duration
    acc_limit = np.minimum(parameters.max_lat_acc_m_s2, parameters.max_curvature_1_m * speed ** 2)
    assert np.max(np.abs(samples.d_ddot) - acc_limit) <= acc_tolerance
    assert np.max(np.abs(samples.d_dddot)) <= parameters.max_lat_jerk_m_s3 + jerk_tolerance
    moving = samples.s_dot >= MIN_CURVATURE_SPEED
    curvature_limit = (parameters.max_curvature_1_m + acc_tolerance / samples.s_dot ** 2
                       + np.abs(samples.d_dot) * a_s / samples.s_dot ** 3)
    assert np.all(np.abs(samples.curvature[moving]) <= curvature_limit[moving] * (1 + 1e-12))


# --- properties ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", PLANNER_NAMES)
@settings(max_examples=150, **SETTINGS)
@given(request=plan_requests())
def test_plan_meets_its_boundary_conditions_or_raises_planning_error(name: str,
                                                                     request: PlanRequest) -> None:
    planner = make_planner(name)
    try:
        result = planner.plan(request)
    except PlanningError as error:  # any other exception type fails the test
        event("refused")
        check_refusal(name, DEFAULTS, request, error)
        return
    event(f"planned: {result.report.status}")
    delay, _, _ = request_shape(request)
    assert delay == 0.0 or at_rest(request.ego), "a hold phase was planned from a moving lateral state"
    check_boundary_conditions(name, DEFAULTS, request, result)
    check_finite(result)
    if name == OPTIMISER:
        check_comfort_bounds(DEFAULTS, request, result)


@st.composite
def comfort_parameters(draw: st.DrawFn) -> PlannerParameters:
    """Random comfort bounds, penalty weight and TTC model: each bound is sometimes the active one."""
    return PlannerParameters(max_lat_acc_m_s2=draw(st.floats(0.5, 4.0)),
                             max_lat_jerk_m_s3=draw(st.floats(0.5, 10.0)),
                             max_curvature_1_m=draw(st.floats(0.01, 0.3)),
                             lambda_ttc=draw(st.sampled_from([0.0, 5.0, 500.0])),
                             ttc_model=draw(st.sampled_from(["clearance", "euclidean"])))


@settings(max_examples=250, **SETTINGS)
@given(parameters=comfort_parameters(),
       request=plan_requests(longitudinal_acceleration=False, speeds=LOW_SPEEDS))
def test_optimiser_meets_random_comfort_bounds_at_constant_speed(parameters: PlannerParameters,
                                                                  request: PlanRequest) -> None:
    """The paper's setting (constant speed): every plan is admissible, and a refusal is justified."""
    try:
        result = make_planner(OPTIMISER, parameters).plan(request)
    except PlanningError as error:
        event("refused")
        check_refusal(OPTIMISER, parameters, request, error)
        return
    event(f"planned: {result.report.status}")
    check_boundary_conditions(OPTIMISER, parameters, request, result)
    check_finite(result)
    check_comfort_bounds(parameters, request, result)


def mirrored(request: PlanRequest) -> PlanRequest:
    """The same request reflected in the start lane's centre line (d -> -d)."""
    ego = request.ego
    ego_m = replace(ego, d=-ego.d, lateral_speed=-ego.lateral_speed,
                    lateral_acceleration=-ego.lateral_acceleration)
    delay, nominal, target = request_shape(request)
    obstacles = tuple(replace(o, d=-o.d, lateral_speed=-o.lateral_speed) for o in request.obstacles)
    return PlanRequest(ego_m, lane_change(-target, nominal, start_delay=delay), obstacles, request.max_speed)


@pytest.mark.parametrize("name", PLANNER_NAMES)
@settings(max_examples=60, **SETTINGS)
@given(request=plan_requests())
def test_mirrored_request_gives_the_mirrored_plan(name: str, request: PlanRequest) -> None:
    """Reflection symmetry of the road: nothing in the planners prefers left over right."""
    planner = make_planner(name)
    outcomes = []
    for case in (request, mirrored(request)):
        try:
            outcomes.append(planner.plan(case))
        except PlanningError:
            outcomes.append(None)
    original, reflected = outcomes
    assert (original is None) == (reflected is None)
    if original is None:
        return
    lateral, lateral_m = original.trajectory.lateral, reflected.trajectory.lateral
    assert np.array_equal(lateral.breaks, lateral_m.breaks)
    scale = motion_scale(request, lateral.end_time)
    assert np.max(np.abs(lateral.coefficients + lateral_m.coefficients)) <= 1e-9 * scale


# --- invalid inputs --------------------------------------------------------------------------------------

NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])
OBSTACLE_FIELDS = ("s", "d", "speed", "acceleration", "lateral_speed", "length", "width", "max_speed")
EGO_FIELDS = ("s", "d", "speed", "acceleration", "lateral_speed", "lateral_acceleration", "length", "width")


@settings(max_examples=40, **SETTINGS)
@given(field=st.sampled_from(OBSTACLE_FIELDS), value=NON_FINITE)
def test_non_finite_obstacle_state_is_rejected(field: str, value: float) -> None:
    """ObstacleState documents ValueError (InputError is a ValueError, so either passes)."""
    state = dict(s=10.0, d=0.0, speed=10.0)
    state[field] = value
    with pytest.raises(ValueError, match=field):
        ObstacleState(**state)


@settings(max_examples=30, **SETTINGS)
@given(speed=st.floats(max_value=-1e-9, allow_nan=False, allow_infinity=False),
       length=st.floats(max_value=0.0, allow_nan=False, allow_infinity=False))
def test_negative_obstacle_speed_or_non_positive_size_is_rejected(speed: float, length: float) -> None:
    with pytest.raises(ValueError):
        ObstacleState(10.0, 0.0, speed)
    with pytest.raises(ValueError):
        ObstacleState(10.0, 0.0, 10.0, length=length)
    with pytest.raises(ValueError):
        ObstacleState(10.0, 0.0, 10.0, width=length)


@settings(max_examples=40, **SETTINGS)
@given(field=st.sampled_from(EGO_FIELDS), value=NON_FINITE)
def test_non_finite_ego_state_is_rejected(field: str, value: float) -> None:
    """EgoState raises PlanningError today (cosim/planning/base.py); InputError would also be accepted."""
    with pytest.raises((PlanningError, InputError), match=field):
        EgoState(**{field: value})


@settings(max_examples=30, **SETTINGS)
@given(speed=st.floats(max_value=0.0, allow_nan=False, allow_infinity=False))
def test_zero_or_negative_ego_speed_is_rejected(speed: float) -> None:
    with pytest.raises((PlanningError, InputError), match="speed"):
        EgoState(speed=speed)


BAD_DURATIONS = st.one_of(st.floats(max_value=0.0, allow_nan=False), NON_FINITE)


@settings(max_examples=40, **SETTINGS)
@given(duration=BAD_DURATIONS, offset=st.floats(-7.0, 7.0))
def test_non_positive_or_non_finite_duration_is_rejected(duration: float, offset: float) -> None:
    """Phase (cosim/planning/manoeuvres.py) documents ValueError for every manoeuvre builder."""
    with pytest.raises(ValueError, match="duration"):
        lane_change(offset, duration)
    with pytest.raises(ValueError, match="duration"):
        half_lane_change(offset, duration)
    with pytest.raises(ValueError, match="duration"):
        consecutive_lane_change(offset, 2 * offset, 3.0, duration)
    with pytest.raises(ValueError, match="duration"):
        Phase("hold", duration)


@pytest.mark.parametrize("name", PLANNER_NAMES)
@settings(max_examples=20, **SETTINGS)
@given(duration=BAD_DURATIONS)
def test_transition_rejects_a_bad_duration_with_planning_error(name: str, duration: float) -> None:
    with pytest.raises(PlanningError, match="duration"):
        make_planner(name).transition((0.0, 0.0, 0.0), 3.5, duration)


@pytest.mark.parametrize("target", [math.nan, math.inf, -math.inf])
def test_non_finite_target_offset_is_rejected_or_refused(target: float) -> None:
    """Either the manoeuvre is rejected at construction (ValueError/InputError) or every planner refuses."""
    try:
        manoeuvre = lane_change(target, 4.0)
    except ValueError:
        return
    for name in PLANNER_NAMES:
        with pytest.raises(PlanningError):
            make_planner(name).plan(PlanRequest(EgoState(speed=20.0), manoeuvre))
