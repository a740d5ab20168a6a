"""The improved planner: the TTC-penalised double quintic that decides when, how long and how fast.

For every transition of the manoeuvre, in order (:mod:`cosim.planning.search`, DESIGN 3):

1. **search**: the start delay, the duration T and a quartic speed change are chosen exactly: the
   durations whose closed-form quintic meets the comfort bounds all at once, the others (which need the
   bounded double quintic) by branch and bound over the closed forms' costs (the unconstrained jerk
   optimum for each T, so its jerk term is a lower bound for any lateral at that timing). Candidates whose
   bodies would come near an obstacle's are excluded; the normalised cost (jerk, TTC shortfall, time,
   longitudinal) ranks the rest. No collision-free candidate: the transition is reported ``infeasible``.
2. **refinement**: when the chosen candidate still has a TTC shortfall, sequential convex programming over
   the free junction state (d_s, d'_s, d''_s) at each junction ratio T_s / T (the double quintic of the
   paper, :class:`~cosim.planning.transition_problem.TransitionProblem`): linearise the safety residuals at
   the current iterate, solve the convex QP inside a trust region (:mod:`cosim.planning.convex_step`),
   accept the step only if the true cost decreases, otherwise shrink the trust region. The SCP's weights
   are the search's, scaled to its units (lambda1 / J_nom on the jerk integral, lambda2 / T_safe^2 on the
   squared TTC shortfall in seconds). A refined lateral replaces the closed form only if it is
   collision-free and lowers the search's exact cost on the same window.

With no TTC shortfall and no active bound the result is the closed-form quintic at the nominal duration,
no delay and no speed change: the invariant of DESIGN 3 (the double quintic with a free junction and no
penalty *is* the quintic).

The QP is solved by the dense active-set method (``solver = "ACTIVE_SET"``, the default) or, selectable, by
cvxpy on the DPP problem built once (``CLARABEL`` / ``OSQP``); tests check that the two give the same step.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from cosim.planning.base import EgoState, LateralState, Piece, Planner, PlanRequest, PlanResult, check_duration
from cosim.planning.convex_step import SHARED_CACHE, TRUST_RADIUS_UNBOUNDED, ConvexStepCache
from cosim.planning.parameters import PlannerParameters
from cosim.planning.polynomials import quintic_coefficients
from cosim.planning.sampled_shapes import COMFORT_TOLERANCE, comfort_values
from cosim.planning.search import Choice, TransitionSearch, TransitionSpec, nominal_jerk
from cosim.planning.speed_profiles import SpeedChange, profile_from_segments
from cosim.planning.trajectory import longitudinal_profile
from cosim.planning.transition_problem import TransitionProblem

MIN_TRUST_RADIUS = 1e-3  # [m]
MIN_SHAPE_SPEED_M_S = 0.1  # [m/s] the curvature bound reads |d''| <= kappa_max max(v, 0.1)^2
SHAPE_CACHE_SIZE = 512   # transition shapes remembered per planner (the closed loop asks for similar ones)
BOUND_TOLERANCE = COMFORT_TOLERANCE  # [m/s2, m/s3] a shape meets a bound to within this (the convex step's)
STEP_TOLERANCE = 1e-9    # [m] largest change of d(t_k) that counts as no step
NO_SHAPE_MEMORY = 64     # (shift, duration) pairs without a bounded shape remembered per acceleration bound


@dataclass
class ScpOutcome:
    z: np.ndarray
    cost: float
    feasible: bool
    status: str
    iterations: int
    qp_solves: int
    history: list[float]
    rejected: int = 0   # steps whose true cost did not decrease (the trust region shrank)


def sequential_convex(problem: TransitionProblem, cache: ConvexStepCache) -> ScpOutcome:
    """Trust-region SCP from the closed form (see module docstring). Returns the best iterate."""
    params = problem.parameters
    rows = len(problem.obstacles) * problem.times.size
    step = cache.get(problem.times.size, rows, params.solver)
    step.load(problem)
    z = problem.closed_form_z
    feasible = problem.bound_violation(z) <= 1e-9
    cost = problem.cost(z)
    history = [cost] if feasible else []  # costs of feasible iterates only
    exact_model = params.ttc_model == "clearance"
    radius = TRUST_RADIUS_UNBOUNDED if (exact_model or not feasible) else params.trust_radius_m
    status, solves, iterations, rejected = "max_iterations", 0, 0, 0
    for iterations in range(1, params.max_iterations + 1):
        model = problem.linearise(z) if rows else None
        result = step.solve(problem, z, radius, model)
        solves += 1
        if result.z is None:
            if radius < TRUST_RADIUS_UNBOUNDED:
                radius = min(4.0 * radius, TRUST_RADIUS_UNBOUNDED)
                continue
            status = f"qp_{result.status}"
            break
        if feasible and np.max(np.abs(problem.basis_z[0] @ (result.z - z))) <= STEP_TOLERANCE:
            status = "converged"  # the convex model's optimum is the current iterate: a stationary point
            break
        candidate_cost = problem.cost(result.z)
        if not feasible or candidate_cost < cost:
            decrease = cost - candidate_cost
            z, feasible = result.z, problem.bound_violation(result.z) <= 1e-6
            cost = candidate_cost
            history.append(cost)
            if feasible and abs(decrease) <= params.tolerance * max(1.0, abs(cost)):
                status = "converged"
                break
            if exact_model and feasible:
                status = "optimal"  # the convex model is exact and unbounded: this QP optimum is the answer
                break
            radius = min(2.0 * radius, TRUST_RADIUS_UNBOUNDED)
        else:
            rejected += 1
            if exact_model:
                status = "converged"  # the convex model is exact: no better point exists
                break
            radius *= 0.5
            if radius < MIN_TRUST_RADIUS:
                status = "converged"
                break
    return ScpOutcome(z, cost, feasible, status, iterations, solves, history, rejected)


class TTCDoubleQuinticPlanner(Planner):
    """The improved TTC-penalised double-quintic planner (see module docstring)."""

    name = "ttc-double-quintic"
    bounded_shapes = True

    def __init__(self, parameters: PlannerParameters | None = None,
                 cache: ConvexStepCache | None = None) -> None:
        super().__init__(parameters)
        self.cache = cache or SHARED_CACHE
        self._shapes: dict[tuple[LateralState, float, float, float], list[Piece]] = {}
        # per acceleration bound: (shift D [m], duration T [s]) from rest for which no junction state meets the
        # bounds at any junction ratio; then none does for any D' >= D and T' <= T either (a motion that met
        # them there, scaled by D / D' and stretched to T, would meet them at (D, T): its acceleration scales
        # by (D / D') (T' / T)^2 <= 1 and its jerk by (D / D') (T' / T)^3 <= 1 at the same collocation points)
        self._no_bounded_shape: dict[float, list[tuple[float, float]]] = {}
        self._shape_speed = MIN_SHAPE_SPEED_M_S

    @property
    def searches(self) -> bool:
        return True

    def transition(self, start: LateralState, target_d: float, duration: float) -> list[Piece]:
        """The closed-form quintic (the double quintic's optimum when no penalty or bound is active) when it
        meets the lateral acceleration and jerk bounds; otherwise the least-jerk double quintic that meets
        them, found by the convex step over the junction state at each junction ratio (the free junction
        lowers the peak jerk below the quintic's 60 D / T^3, and its peak acceleration below 5.77 D / T^2).
        The acceleration bound is min(a_max, kappa_max v^2) at the request's start speed v (curvature, at low
        speed); the search checks every candidate again at its own speed plan. Returns the closed form if no
        junction state meets the bounds either."""
        check_duration(duration, self.name)
        closed = [(duration, quintic_coefficients(start, (target_d, 0.0, 0.0), duration))]
        speed = round(self._shape_speed, 3)
        key = (start, target_d, duration, speed)
        if key not in self._shapes:
            bounded = closed if _within_bounds(closed, self.parameters, speed) else \
                self._bounded(start, target_d, duration, speed)
            self._shapes[key] = bounded or closed
            if len(self._shapes) > SHAPE_CACHE_SIZE:
                self._shapes.pop(next(iter(self._shapes)))
        return self._shapes[key]

    @property
    def bound_transition(self):  # noqa: ANN201 (a ShapeFunction)
        """The closed-form quintic: the least jerk integral of any lateral motion over the same duration."""
        return self._closed_form

    def _closed_form(self, start: LateralState, target_d: float, duration: float) -> list[Piece]:
        return [(duration, quintic_coefficients(start, (target_d, 0.0, 0.0), duration))]

    @property
    def bound_limit_m_s2(self) -> float:
        """The closed form is the shape wherever it meets min(a_max, kappa_max v^2) (and j_max) at the speed the
        shapes are made for (:meth:`transition`'s first test)."""
        return _acc_limit(self.parameters, round(self._shape_speed, 3))

    def plan(self, request: PlanRequest) -> PlanResult:
        self._shape_speed = max(request.ego.speed, MIN_SHAPE_SPEED_M_S)  # the speed bounded shapes are made for
        return super().plan(request)

    def _bounded(self, start: LateralState, target_d: float, duration: float, speed: float) -> list[Piece] | None:
        parameters = self.parameters.replace(lambda_ttc=0.0)
        at_rest = start[1] == 0.0 and start[2] == 0.0
        shift = abs(target_d - start[0])
        known = self._no_bounded_shape.setdefault(_acc_limit(parameters, speed), [])
        if at_rest and any(s <= shift and t >= duration for s, t in known):
            return None
        ego = EgoState(speed=speed)
        longitudinal = longitudinal_profile(0.0, speed, horizon_s=duration + 1.0)
        best: tuple[float, list[Piece]] | None = None
        problems = TransitionProblem.batch(parameters, ego, longitudinal, (), start, target_d,
                                           [(0.0, duration, ratio) for ratio in parameters.junction_ratios])
        any_feasible = False
        for problem in problems:
            outcome = sequential_convex(problem, self.cache)
            any_feasible |= outcome.feasible
            pieces = problem.pieces(outcome.z)
            if outcome.feasible and _within_bounds(pieces, self.parameters, speed) and \
                    (best is None or outcome.cost < best[0]):
                best = (outcome.cost, pieces)
        if at_rest and not any_feasible and len(known) < NO_SHAPE_MEMORY:
            known.append((shift, duration))
        return best[1] if best is not None else None

    def refine(self, search: TransitionSearch, spec: TransitionSpec, choice: Choice,
               segments: list[tuple[float, SpeedChange]], ego: EgoState) -> Choice:
        """SCP over the junction state at the chosen timing (module docstring, step 2)."""
        if not choice.feasible or choice.terms.shortfall_s <= 0.0 or not search.obstacles:
            return choice
        p = self.parameters
        j_nom = nominal_jerk(spec.target_d - spec.lateral[0], spec.nominal_s)
        scaled = p.replace(lambda_jerk=p.lambda_jerk / j_nom, lambda_ttc=p.lambda_ttc / p.t_safe_s ** 2)
        start_time = spec.start_s + choice.delay
        longitudinal = profile_from_segments(segments + [(choice.speed_start_s, choice.speed)],
                                             start_time + choice.duration + p.tail_s)
        best, solves = choice, 0
        problems = TransitionProblem.batch(scaled, ego, longitudinal, search.obstacles, spec.lateral, spec.target_d,
                                           [(start_time, choice.duration, ratio) for ratio in p.junction_ratios])
        for ratio, problem in zip(p.junction_ratios, problems):
            outcome = sequential_convex(problem, self.cache)
            solves += outcome.qp_solves
            if not outcome.feasible:
                continue
            pieces = problem.pieces(outcome.z)
            terms, collision_free, min_ttc = search.evaluate_pieces(spec, choice.delay, choice.duration, pieces,
                                                                    choice.speed, choice)
            if collision_free and terms.total < best.terms.total * (1.0 - 1e-12):
                best = replace(choice, pieces=pieces, terms=terms, min_ttc_s=min_ttc, status=outcome.status,
                               iterations=outcome.iterations, junction_ratio=ratio,
                               junction_state=problem.junction_state(outcome.z),
                               cost_history=[choice.terms.total, terms.total])
        return replace(best, qp_solves=solves)


def _within_bounds(pieces: list[Piece], parameters: PlannerParameters, speed_m_s: float) -> bool:
    """Whether the shape meets min(a_max, kappa_max v^2) at ``speed_m_s`` and j_max at the search's comfort
    points (and at every break)."""
    acc, jerk = comfort_values(pieces)
    limit = _acc_limit(parameters, speed_m_s)
    return bool((acc <= limit + BOUND_TOLERANCE).all() and (jerk <= parameters.max_lat_jerk_m_s3 + BOUND_TOLERANCE).all())


def _acc_limit(parameters: PlannerParameters, speed_m_s: float) -> float:
    """[m/s2] min(a_max, kappa_max v^2): the lateral acceleration bound at ``speed_m_s``."""
    return min(parameters.max_lat_acc_m_s2, parameters.max_curvature_1_m * speed_m_s ** 2)


__all__ = ["TTCDoubleQuinticPlanner", "sequential_convex"]
