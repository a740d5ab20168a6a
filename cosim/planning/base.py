"""The planner interface: a request (ego state, manoeuvre, obstacles, desired speed) in, a result out.

Every planner supplies the *shape* of one transition (:meth:`Planner.transition`: pieces of d(t) from a
lateral state to rest at a target offset over a duration); the phase loop is written once, here:

* **fixed timing** (the baselines by default, the paper's comparison): each transition over its nominal
  duration, the longitudinal motion at the ego's constant acceleration;
* **searched** (``ttc-double-quintic``, and the baselines with ``baseline_search``): for each transition
  in turn, the start delay, duration and speed change are chosen by :class:`cosim.planning.search.
  TransitionSearch` (collisions excluded, TTC shortfall penalised) from where the previous one ended;
  :meth:`Planner.refine` may then improve the chosen lateral (the TTC-penalised double quintic's SCP over
  its junction state).

Either way the result reports whether the plan is collision-free (``report.feasible``), its cost terms by
name and its predicted minimum TTC over the plan.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, replace

import numpy as np

from cosim.errors import PlanningError
from cosim.planning.manoeuvres import Manoeuvre
from cosim.planning.obstacles import ObstacleState
from cosim.planning.parameters import PlannerParameters
from cosim.planning.candidate_safety import evaluate, make_window, own_followers
from cosim.planning.search import Choice, CostTerms, TransitionSearch, TransitionSpec
from cosim.planning.speed_profiles import SpeedChange, profile_from_segments
from cosim.planning.trajectory import PiecewisePolynomial, Trajectory, longitudinal_profile

LateralState = tuple[float, float, float]  # (d [m], d' [m/s], d'' [m/s2])
Piece = tuple[float, np.ndarray]           # (duration [s], normalised coefficients)


@dataclass(frozen=True)
class EgoState:
    """Ego state at plan time 0 in the planning lane frame (centre position)."""

    s: float = 0.0                   # [m]
    d: float = 0.0                   # [m]
    speed: float = 15.0              # [m/s] longitudinal
    acceleration: float = 0.0        # [m/s2] longitudinal, held over the horizon (speed clipped at 0)
    lateral_speed: float = 0.0       # [m/s]
    lateral_acceleration: float = 0.0  # [m/s2]
    length: float = 4.5              # [m]
    width: float = 1.8               # [m]

    def __post_init__(self) -> None:
        for name in ("s", "d", "speed", "acceleration", "lateral_speed", "lateral_acceleration",
                     "length", "width"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise PlanningError(f"ego {name} must be a finite number, got {value!r}")
        if self.speed <= 0:
            raise PlanningError(f"ego speed must be > 0 m/s for lateral planning, got {self.speed!r}")
        if self.length <= 0 or self.width <= 0:
            raise PlanningError("ego length and width must be > 0 m")

    @property
    def lateral_state(self) -> LateralState:
        return (self.d, self.lateral_speed, self.lateral_acceleration)


@dataclass(frozen=True)
class PlanRequest:
    ego: EgoState
    manoeuvre: Manoeuvre
    obstacles: tuple[ObstacleState, ...] = ()
    max_speed: float = 70.0  # [m/s] clip of the ego's speed plan
    desired_speed: float | None = None  # [m/s] the speed the ego wants to drive (None: its current speed);
                                        # a searched plan's lost time is counted against it


@dataclass(frozen=True)
class PlanReport:
    """How a plan was found: solver status, iterations, cost history, chosen timing."""

    planner: str
    status: str                        # "closed_form", "optimal", "converged", "max_iterations", ...
    iterations: int = 0
    cost: float = math.nan
    cost_history: tuple[tuple[float, ...], ...] = ()  # per transition: true cost after each accepted step
    durations_s: tuple[float, ...] = ()        # chosen duration of each transition
    start_delay_s: float = 0.0                 # chosen delay before the first transition
    junction_ratios: tuple[float, ...] = ()    # chosen T_s / T of each transition (NaN = single piece)
    junction_states: tuple[tuple[float, float, float], ...] = ()
    solve_ms: float = 0.0
    qp_solves: int = 0
    feasible: bool = True                      # no predicted collision anywhere on the plan
    min_ttc_s: float = math.inf                # predicted car-following TTC minimum over the plan [s]
    cost_terms: tuple[tuple[str, float], ...] = ()  # (name, value): jerk, safety, time, longitudinal, total,
                                                    # shortfall_s (searched plans; summed over transitions)
    delays_s: tuple[float, ...] = ()           # chosen delay of each transition [s]
    target_speeds_m_s: tuple[float, ...] = ()  # speed each transition's speed change aims at [m/s]
    candidates_evaluated: int = 0              # candidates whose safety the search evaluated

    def term(self, name: str) -> float:
        """One cost term by name (NaN when the plan has none)."""
        return dict(self.cost_terms).get(name, math.nan)


@dataclass(frozen=True)
class PlanResult:
    trajectory: Trajectory
    report: PlanReport


class Planner(ABC):
    """Base class: builds d(t) phase by phase; subclasses supply :meth:`transition`."""

    name: str = "planner"
    bounded_shapes: bool = False  # a two-piece transition shape is a comfort-bounded double quintic

    def __init__(self, parameters: PlannerParameters | None = None) -> None:
        self.parameters = parameters or PlannerParameters()

    @abstractmethod
    def transition(self, start: LateralState, target_d: float, duration: float) -> list[Piece]:
        """Pieces of d(t) from ``start`` to rest at ``target_d`` over ``duration`` [s]."""

    @property
    def searches(self) -> bool:
        """Whether :meth:`plan` searches timing and speed (else fixed nominal timing)."""
        return self.parameters.baseline_search

    @property
    def bound_transition(self):  # noqa: ANN201 (a ShapeFunction)
        """A shape function whose jerk integral bounds :meth:`transition`'s from below (default: itself)."""
        return self.transition

    @property
    def bound_limit_m_s2(self) -> float | None:
        """[m/s2] :meth:`transition` is :attr:`bound_transition` wherever that meets |d''| <= this and the jerk
        bound at its comfort points (the search evaluates such durations all at once); None: only where the
        two are the same."""
        return None

    def refine(self, search: TransitionSearch, spec: TransitionSpec, choice: Choice,
               segments: list[tuple[float, SpeedChange]], ego: EgoState) -> Choice:
        """Improve a searched transition's lateral at the same timing (default: keep it)."""
        return choice

    def plan(self, request: PlanRequest) -> PlanResult:
        started = time.perf_counter()
        if self.searches:
            trajectory, report = self._plan_searched(request)
        else:
            pieces, durations = self._pieces(request)
            trajectory = build_trajectory(request, pieces)
            feasible, min_ttc = plan_safety(trajectory, request, self.parameters)
            report = PlanReport(planner=self.name, status="closed_form", durations_s=tuple(durations),
                                feasible=feasible, min_ttc_s=min_ttc,
                                delays_s=tuple(0.0 for _ in durations))
        check_finite(trajectory, self.name)
        return PlanResult(trajectory, replace(report, solve_ms=1e3 * (time.perf_counter() - started)))

    def _pieces(self, request: PlanRequest) -> tuple[list[Piece], list[float]]:
        state: LateralState = request.ego.lateral_state
        pieces: list[Piece] = []
        durations: list[float] = []
        for phase in request.manoeuvre.phases:
            if phase.kind == "hold":
                require_rest(state, self.name)
                pieces.append((phase.duration, np.array([state[0]])))
            else:
                new = self.transition(state, phase.target_d, phase.duration)
                pieces.extend(new)
                durations.append(phase.duration)
                state = (phase.target_d, 0.0, 0.0)
        return pieces, durations

    def _plan_searched(self, request: PlanRequest) -> tuple[Trajectory, PlanReport]:
        """The searched phase loop (module docstring): transitions in order, each from where the last ended."""
        ego, p = request.ego, self.parameters
        obstacles = nearest_obstacles(ego, request.obstacles, p.max_obstacles)
        search = TransitionSearch(p, self.transition, obstacles, ego.length, ego.width, request.max_speed,
                                  shape_is_bounded=self.bounded_shapes, bound_shape=self.bound_transition,
                                  bound_limit_m_s2=self.bound_limit_m_s2,
                                  unavoidable=own_followers(obstacles, ego.s, ego.d, ego.width))
        desired = request.desired_speed if request.desired_speed is not None else ego.speed
        phases = request.manoeuvre.phases
        state: LateralState = ego.lateral_state
        pieces: list[Piece] = []
        segments: list[tuple[float, SpeedChange]] = []
        choices: list[Choice] = []
        clock, speed_start, speed_state = 0.0, 0.0, (ego.s, ego.speed, ego.acceleration)
        for index, phase in enumerate(phases):
            if phase.kind == "hold":
                require_rest(state, self.name)
                pieces.append((phase.duration, np.array([state[0]])))
                clock += phase.duration
                continue
            following = phases[index + 1] if index + 1 < len(phases) else None
            tail = max(p.tail_s, following.duration if following is not None and following.kind == "hold" else 0.0)
            spec = TransitionSpec(clock, state, phase.target_d, phase.duration, speed_start, speed_state,
                                  desired, tail)
            choice = self.refine(search, spec, search.choose(spec), segments, ego)
            if choice.delay > 0:
                pieces.append((choice.delay, np.array([state[0]])))
            pieces.extend(choice.pieces)
            segments.append((speed_start, choice.speed))
            choices.append(choice)
            clock += choice.delay + choice.duration
            speed_state = tuple(float(choice.speed.evaluate(np.array(clock - speed_start), m))  # type: ignore
                                for m in range(3))
            speed_start = clock
            state = (phase.target_d, 0.0, 0.0)
        if not segments:  # holds only: keep the speed
            segments = [(0.0, SpeedChange(ego.s, ego.speed, 0.0, ego.speed, 1.0))]
        lateral = PiecewisePolynomial.from_pieces(0.0, pieces)
        trajectory = Trajectory(lateral, profile_from_segments(segments, lateral.end_time))
        terms = sum((c.terms for c in choices), CostTerms())
        statuses = [c.status for c in choices]
        feasible = all(c.feasible for c in choices)
        report = PlanReport(
            planner=self.name,
            status=statuses[0] if len(set(statuses)) == 1 else ",".join(statuses),
            iterations=sum(c.iterations for c in choices),
            cost=terms.total,
            cost_history=tuple(tuple(c.cost_history) for c in choices),
            durations_s=tuple(c.duration for c in choices),
            start_delay_s=choices[0].delay if choices else 0.0,
            junction_ratios=tuple(c.junction_ratio for c in choices),
            junction_states=tuple(c.junction_state for c in choices),
            qp_solves=sum(c.qp_solves for c in choices),
            feasible=feasible,
            min_ttc_s=min((c.min_ttc_s for c in choices), default=math.inf),
            cost_terms=tuple(terms.as_dict().items()),
            delays_s=tuple(c.delay for c in choices),
            target_speeds_m_s=tuple(c.speed.v1 for c in choices),
            candidates_evaluated=sum(c.evaluated for c in choices),
        )
        return trajectory, report


def nearest_obstacles(ego: EgoState, obstacles: tuple[ObstacleState, ...], limit: int) -> tuple[ObstacleState, ...]:
    """The ``limit`` obstacles nearest to the ego at plan time 0 (centre distance)."""
    ranked = sorted(obstacles, key=lambda o: math.hypot(o.s - ego.s, o.d - ego.d))
    return tuple(ranked[:limit])


def plan_safety(trajectory: Trajectory, request: PlanRequest, parameters: PlannerParameters) -> tuple[bool, float]:
    """(collision-free, minimum car-following TTC [s]) of a finished plan, with the search's definitions, from
    plan time 0 to its end plus ``tail_s``."""
    end = trajectory.end_time + parameters.tail_s
    window = make_window(request.obstacles, 0.0, end, parameters.sample_dt_s,
                         own_followers(request.obstacles, request.ego.s, request.ego.d, request.ego.width))
    t = window.times
    row = (trajectory.s(t), trajectory.d(t), trajectory.s(t, 1), trajectory.d(t, 1))
    result = evaluate(window, parameters, request.ego.length, request.ego.width, *(np.atleast_2d(r) for r in row))
    return bool(result.first_contact[0] < 0), float(result.min_ttc[0])


def require_rest(state: LateralState, planner: str) -> None:
    if abs(state[1]) > 1e-9 or abs(state[2]) > 1e-9:
        raise PlanningError(f"{planner}: a hold phase needs a lateral state at rest, got d'={state[1]:.3g}, "
                            f"d''={state[2]:.3g}; start the manoeuvre with a transition instead")


def build_trajectory(request: PlanRequest, pieces: list[Piece]) -> Trajectory:
    if not all(math.isfinite(duration) and np.all(np.isfinite(coefficients)) for duration, coefficients in pieces):
        raise PlanningError("planner produced a non-finite trajectory (NaN or infinite duration or coefficient)")
    lateral = PiecewisePolynomial.from_pieces(0.0, pieces)
    ego = request.ego
    longitudinal = longitudinal_profile(ego.s, ego.speed, ego.acceleration,
                                        horizon_s=lateral.end_time, max_speed=request.max_speed)
    return Trajectory(lateral, longitudinal)


def check_duration(duration: float, planner: str) -> None:
    """A transition duration must be a positive finite number of seconds (PlanningError otherwise)."""
    if not (duration > 0 and math.isfinite(duration)):
        raise PlanningError(f"{planner}: transition duration must be a positive number of seconds, got {duration!r}")


def check_finite(trajectory: Trajectory, planner: str) -> None:
    if not np.all(np.isfinite(trajectory.lateral.coefficients)):
        raise PlanningError(f"{planner}: produced a non-finite trajectory")


__all__ = ["EgoState", "LateralState", "Piece", "PlanReport", "PlanRequest", "PlanResult", "Planner",
           "build_trajectory", "check_finite", "nearest_obstacles", "plan_safety", "require_rest"]
