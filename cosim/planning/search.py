"""The timing and speed search of one lane-change transition: when, how long and how fast (DESIGN 3).

A *candidate* is (start delay delta, duration T, speed change): the lateral motion holds its start offset
for delta seconds, then follows the planner's transition shape over T (the closed-form quintic for the
TTC-penalised double quintic, the planner's own curve for a baseline); the longitudinal motion is a
quartic speed change (:mod:`cosim.planning.speed_profiles`) towards ``v0 + dv`` for each dv of
``PlannerParameters.speed_changes_m_s``. Every candidate is judged exactly on one time grid (step
``sample_dt_s``) over a window from the transition's start to ``max delay + max T + tail`` (the same
window for all candidates of a transition, so their costs compare like with like).

**Constraints (a candidate that breaks one is not a plan).**

* Comfort: |d''| <= min(a_max, kappa_max v^2) and |d'''| <= j_max on 41 points per transition; the speed
  change within the longitudinal bounds (:class:`~cosim.planning.speed_profiles.LongitudinalBounds`).
* No collision: at no sample may the ego's body come near an obstacle's. Each body is covered by the
  lane-frame box of its turned rectangle (half-length L/2 |cos a| + W/2 |sin a|, half-width
  L/2 |sin a| + W/2 |cos a|, a its heading from its velocity), grown by ``collision_margin_m`` along the
  lane and ``lateral_margin_m`` across it, and by half the distance the two move relative to each other
  in one sample step (so nothing passes unseen between samples). A transition with no collision-free
  candidate gives an *infeasible* choice (``feasible = False``): the candidate whose first predicted
  contact comes latest, for display only; the controller must not drive it.

**Cost (dimensionless; every term reported by name).** With D the lateral displacement, T_nom the nominal
duration and J_nom = 720 D^2 / T_nom^5 the jerk integral of the nominal closed-form lane change:

    jerk          lambda1 * int (d''')^2 dt / J_nom
    safety        lambda2 * sum_i int shortfall_i(t)^2 dt      [1 s of full shortfall = lambda2]
                  shortfall_i = max((1 - TTC_i / T_safe)_+, (1 - gap_i / d_safe)_+) for car-following
                  TTC (lateral overlap, closing) and bumper gap to laterally overlapping obstacle i
                  (the distance part only when ``safe_distance_m`` > 0)
    time          lambda_T * (delta + T + t_lost) / T_nom, t_lost = the seconds of progress lost against
                  driving the window at the desired speed (negative when faster)
    longitudinal  lambda_lon * int (s''')^2 dt / J_nom

so lambda2 / lambda1 = 5 reads "one second of full TTC violation costs as much as five nominal lane
changes" (the paper's recommendation, section 5), and the default lambda_T = 5 lambda1 makes T_nom the
optimal duration when nothing else is active (d/dT (T_nom/T)^5 = -5 / T_nom at T_nom).

**Search.** Jerk, time and longitudinal terms are known without looking at any obstacle and the safety
term is >= 0, so they are an exact *lower bound*; candidates are evaluated in batches (one duration at a
time) in order of it and the search stops when the next bound reaches the best cost found (branch and
bound). A tighter bound prunes within that order: the part of the safety term that no lateral shape avoids
(the samples at the start offset before the delay ends and at the target offset after the motion ends,
where the ego's offset is known; cumulative sums per speed plan), so a duration whose every candidate is
already too dear is skipped before its shape is made. The result is the exact minimiser over the candidate
set.

**Cost of the evaluation.** Only the (obstacle, sample) pairs where some speed plan has a shortfall or a
contact along the lane are kept for the lateral part (elsewhere every candidate contributes exactly zero),
so one duration's (delay, speed plan) table is two small matrix products over those pairs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import numpy as np

from cosim.errors import PlanningError
from cosim.planning.obstacles import ObstacleState, predict_many
from cosim.planning.parameters import PlannerParameters
from cosim.planning.polynomials import jerk_gram
from cosim.planning.speed_profiles import LongitudinalBounds, SpeedChange, evaluate_changes, speed_change

LateralState = tuple[float, float, float]
Piece = tuple[float, np.ndarray]
ShapeFunction = Callable[[LateralState, float, float], list[Piece]]

MIN_DISPLACEMENT_M = 0.5     # [m] floor of D in J_nom (a re-centring of a few cm is not "free")
COMFORT_POINTS = 41          # points per transition at which the comfort bounds are checked
MIN_CURVATURE_SPEED = 0.1    # [m/s] the curvature bound reads |d''| <= kappa_max max(v, 0.1)^2
PRUNE = True                 # branch and bound (False: evaluate every candidate; for tests)
REST = 1e-9                  # [m/s, m/s2] a lateral state this close to rest may be delayed
OVERLAP_MARGIN_M = 1e-6      # [m] a shape's end points count as overlapping an obstacle only this far inside
FLOOR_TOLERANCE = 1e-9       # relative: a pruning bound is lowered by this much against rounding


@dataclass(frozen=True)
class CostTerms:
    """The weighted cost terms of a plan (dimensionless, module docstring) and the raw shortfall [s]."""

    jerk: float = 0.0
    safety: float = 0.0
    time: float = 0.0
    longitudinal: float = 0.0
    shortfall_s: float = 0.0   # sum_i int shortfall_i^2 dt, unweighted [s]

    @property
    def total(self) -> float:
        return self.jerk + self.safety + self.time + self.longitudinal

    def __add__(self, other: "CostTerms") -> "CostTerms":
        return CostTerms(self.jerk + other.jerk, self.safety + other.safety, self.time + other.time,
                         self.longitudinal + other.longitudinal, self.shortfall_s + other.shortfall_s)

    def as_dict(self) -> dict[str, float]:
        return {"jerk": self.jerk, "safety": self.safety, "time": self.time, "longitudinal": self.longitudinal,
                "total": self.total, "shortfall_s": self.shortfall_s}


@dataclass
class Choice:
    """The chosen candidate of one transition."""

    delay: float                 # [s]
    duration: float              # [s]
    pieces: list[Piece]          # lateral pieces of the transition (after the delay)
    speed: SpeedChange           # longitudinal change, starting at ``speed_start_s``
    speed_start_s: float         # [s] plan time the speed change starts
    terms: CostTerms
    feasible: bool               # collision-free
    min_ttc_s: float             # [s] over the window
    evaluated: int               # candidates whose safety was evaluated
    status: str = "closed_form"
    iterations: int = 0
    qp_solves: int = 0
    junction_ratio: float = math.nan
    junction_state: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    cost_history: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class Window:
    """The evaluation grid of one transition and the obstacles' predicted motion on it."""

    times: np.ndarray            # [s] plan times, step dt
    dt: float
    obstacle_s: np.ndarray       # (m, n) [m]
    obstacle_d: np.ndarray
    obstacle_vs: np.ndarray      # [m/s]
    obstacle_vd: np.ndarray
    half_length: np.ndarray      # (m, n) [m] covering box of each obstacle
    half_width: np.ndarray
    lengths: np.ndarray          # (m,) [m]
    widths: np.ndarray
    avoidable: np.ndarray        # (m,) 1.0 where a contact excludes a plan; 0.0 for the ego's own follower


def own_followers(obstacles: tuple[ObstacleState, ...], ego_s: float, ego_d: float, ego_width: float) -> np.ndarray:
    """(m,) True for each obstacle behind the ego's centre whose body overlaps the ego's laterally at plan time
    0: the follower in the ego's own lane. No lateral plan of the ego can keep it away (it is that driver's
    to keep its distance; the controller's TTC check leaves it out too), so a predicted contact with it
    does not exclude a plan; its TTC still counts in the safety term."""
    return np.array([o.s < ego_s and abs(o.d - ego_d) < 0.5 * (ego_width + o.width) for o in obstacles], dtype=bool)


def make_window(obstacles: tuple[ObstacleState, ...], start_s: float, span_s: float, dt: float,
                unavoidable: np.ndarray | None = None) -> Window:
    count = int(math.ceil(span_s / dt - 1e-9)) + 1
    times = start_s + dt * np.arange(count)
    m = len(obstacles)
    os_, od, ovs, ovd = predict_many(obstacles, times)
    lengths = np.array([o.length for o in obstacles]).reshape(m)
    widths = np.array([o.width for o in obstacles]).reshape(m)
    if ovd.any():
        heading = np.arctan2(ovd, np.maximum(ovs, 1e-9))
        cos_h, sin_h = np.abs(np.cos(heading)), np.abs(np.sin(heading))
    else:  # every obstacle moves along the lane: heading 0, whose cosine is exactly 1 and sine exactly 0
        cos_h, sin_h = np.ones_like(ovd), np.zeros_like(ovd)
    half_length = 0.5 * (lengths[:, None] * cos_h + widths[:, None] * sin_h)
    half_width = 0.5 * (lengths[:, None] * sin_h + widths[:, None] * cos_h)
    avoidable = np.ones(m) if unavoidable is None else 1.0 - np.asarray(unavoidable, dtype=float)
    return Window(times, dt, os_, od, ovs, ovd, half_length, half_width, lengths, widths, avoidable)


@dataclass(frozen=True)
class Evaluation:
    """Per candidate of a batch: shortfall integral [s], minimum TTC [s], first contact index (-1: none)."""

    shortfall: np.ndarray
    min_ttc: np.ndarray
    first_contact: np.ndarray


def _longitudinal_terms(window: Window, parameters: PlannerParameters, ego_length: float, ego_width: float,
                        s: np.ndarray, vs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What depends on the ego's speed plans only, for plans given as (P, n) arrays of centre s [m] and speed
    [m/s]: (car-following TTC if the bodies overlap laterally [s], squared shortfall times the trapezoid
    weight [s], 1.0 where the covering boxes overlap along the lane), each of shape (P, m, n)."""
    ds = window.obstacle_s[None] - s[:, None]
    gap = np.abs(ds) - 0.5 * (ego_length + window.lengths[None, :, None])
    closing = np.where(ds >= 0.0, vs[:, None] - window.obstacle_vs[None], window.obstacle_vs[None] - vs[:, None])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ttc = np.where(closing > 0.0, np.maximum(gap, 0.0) / closing, np.inf)
    ttc = np.where(gap <= 0.0, 0.0, ttc)
    shortfall = np.maximum(1.0 - ttc / parameters.t_safe_s, 0.0)
    if parameters.safe_distance_m > 0.0:
        shortfall = np.maximum(shortfall, np.maximum(1.0 - np.maximum(gap, 0.0) / parameters.safe_distance_m, 0.0))
    weights = np.full(s.shape[1], window.dt)
    weights[0] = weights[-1] = 0.5 * window.dt
    # along the lane the turned body is covered by its half-diagonal, whatever its heading
    half_diagonal = 0.5 * math.hypot(ego_length, ego_width)
    sweep = 0.5 * window.dt * np.abs(window.obstacle_vs[None] - vs[:, None])
    contact = np.abs(ds) < half_diagonal + window.half_length[None] + parameters.collision_margin_m + sweep
    return ttc, shortfall ** 2 * weights, contact * window.avoidable[None, :, None]


def _lateral_terms(window: Window, parameters: PlannerParameters, ego_length: float, ego_width: float,
                   d: np.ndarray, vd: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What depends on the lateral motion, for (D, n) arrays of centre offset d [m] and lateral speed [m/s] at
    longitudinal speed ``speed`` [m/s] (n,) or (D, n) (the lowest of the speed plans: the largest heading):
    (1.0 where the bodies overlap laterally, centre +- W/2; 1.0 where the covering boxes overlap across the
    lane), each of shape (D, m, n)."""
    dd = window.obstacle_d[None] - d[:, None]
    overlap = np.abs(dd) < 0.5 * (ego_width + window.widths[None, :, None])
    half_width = body_half_width(ego_length, ego_width, vd, speed)
    sweep = 0.5 * window.dt * np.abs(window.obstacle_vd[None] - vd[:, None])
    contact = np.abs(dd) < half_width[:, None] + window.half_width[None] + parameters.lateral_margin_m + sweep
    return overlap.astype(float), contact.astype(float)


def body_half_width(length: float, width: float, lateral_speed: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """[m] Half-width across the lane of the lane-frame box covering a body of ``length`` x ``width`` [m]
    heading along its velocity (``speed`` along the lane, ``lateral_speed`` across, [m/s]):
    (L sin a + W cos a) / 2 with a = atan2(|vd|, max(v, 1e-9)), written without the trigonometry."""
    across, along = np.abs(lateral_speed), np.maximum(speed, 1e-9)
    return 0.5 * (length * across + width * along) / np.sqrt(across * across + along * along)


def evaluate(window: Window, parameters: PlannerParameters, ego_length: float, ego_width: float,
             s: np.ndarray, d: np.ndarray, vs: np.ndarray, vd: np.ndarray) -> Evaluation:
    """Safety and collision of candidates given as (C, n) arrays of ego centre s, d [m] and speeds [m/s]
    (the same definitions as the search's, for given pairs of speed plan and lateral motion)."""
    count = s.shape[0]
    if window.obstacle_s.shape[0] == 0:
        return Evaluation(np.zeros(count), np.full(count, np.inf), np.full(count, -1))
    longitudinal = _longitudinal_terms(window, parameters, ego_length, ego_width, s, vs)
    return _evaluate_lateral(window, parameters, ego_length, ego_width, longitudinal, d, vs, vd)


def _evaluate_lateral(window: Window, parameters: PlannerParameters, ego_length: float, ego_width: float,
                      longitudinal: tuple[np.ndarray, np.ndarray, np.ndarray], d: np.ndarray, vs: np.ndarray,
                      vd: np.ndarray) -> Evaluation:
    """:func:`evaluate` given the speed plans' part (:func:`_longitudinal_terms` of ``vs`` and its s)."""
    ttc, weighted, contact_long = longitudinal
    overlap, contact_lat = _lateral_terms(window, parameters, ego_length, ego_width, d, vd, vs)
    integral = np.einsum("cmn,cmn->c", overlap, weighted)
    min_ttc = np.where(overlap > 0.0, ttc, np.inf).min(axis=(1, 2))
    any_contact = (contact_lat * contact_long).max(axis=1) > 0.0          # (C, n)
    first = np.where(any_contact.any(axis=1), np.argmax(any_contact, axis=1), -1)
    return Evaluation(integral, min_ttc, first)


@dataclass(frozen=True)
class _Longitudinal:
    """The speed-plan part of every candidate of a transition (P plans on the window), kept only at the
    (obstacle, sample) pairs where some plan has a shortfall or a contact along the lane: everywhere else
    every candidate's contribution is exactly zero, whatever its lateral motion."""

    weighted: np.ndarray      # (P, K) squared shortfall x quadrature weight (counts where laterally overlapping)
    contact: np.ndarray       # (P, K) 1.0 where the boxes overlap along the lane
    lowest_speed: np.ndarray  # (K,) [m/s] lowest speed of the plans (largest heading of a lateral motion)
    samples: np.ndarray       # (K,) sample index of each kept pair
    obstacle_d: np.ndarray    # (K,) [m] the obstacle's lateral offset there
    obstacle_vd: np.ndarray   # (K,) [m/s] its lateral speed
    half_width: np.ndarray    # (K,) [m] half-width of its covering box
    width: np.ndarray         # (K,) [m] its body's width
    before: np.ndarray        # (P, n) shortfall integral [s] over samples 0..k while the ego is at its start offset
    after: np.ndarray         # (P, n + 1) ... over samples k..n-1 while it is at its target offset
    ttc: np.ndarray           # (P, m, n) [s] car-following TTC if the bodies overlap laterally, at every pair
    reach: np.ndarray         # (K,) [m] (ego width + its width) / 2: the bodies overlap laterally closer than this
    along_width: np.ndarray   # (K,) [m^2/s] ego width x max(lowest speed, 1e-9) (of body_half_width)
    along_squared: np.ndarray  # (K,) [m^2/s^2] max(lowest speed, 1e-9)^2

    @classmethod
    def of(cls, window: Window, parameters: PlannerParameters, ego_length: float, ego_width: float,
           s: np.ndarray, vs: np.ndarray, start_d: float, target_d: float) -> "_Longitudinal":
        m, n = window.obstacle_s.shape
        plans = s.shape[0]
        if m == 0:
            empty = np.zeros((plans, 0))
            return cls(empty, empty, *(np.zeros(0) for _ in range(6)), np.zeros((plans, n)),
                       np.zeros((plans, n + 1)), np.zeros((plans, 0, n)), *(np.zeros(0) for _ in range(3)))
        ttc, weighted, contact = _longitudinal_terms(window, parameters, ego_length, ego_width, s, vs)
        # the part of the shortfall every lateral motion of the transition has: at its start offset before it
        # starts, at its target offset after it ends (overlap judged OVERLAP_MARGIN_M inside the bodies' width,
        # so that a shape's end points, exact to rounding, overlap wherever these do)
        reach = 0.5 * (ego_width + window.widths)[:, None] - OVERLAP_MARGIN_M
        at_start = np.einsum("pmn,mn->pn", weighted, np.abs(window.obstacle_d - start_d) < reach)
        at_target = np.einsum("pmn,mn->pn", weighted, np.abs(window.obstacle_d - target_d) < reach)
        after = np.zeros((plans, n + 1))
        after[:, :n] = np.cumsum(at_target[:, ::-1], axis=1)[:, ::-1]
        weighted, contact = weighted.reshape(plans, m * n), contact.reshape(plans, m * n)
        kept = np.flatnonzero(np.any(weighted > 0.0, axis=0) | np.any(contact > 0.0, axis=0))
        samples = kept % n
        lowest, width = vs.min(axis=0)[samples], window.widths[kept // n]
        along = np.maximum(lowest, 1e-9)
        return cls(weighted[:, kept], contact[:, kept], lowest, samples,
                   window.obstacle_d.ravel()[kept], window.obstacle_vd.ravel()[kept],
                   window.half_width.ravel()[kept], width, np.cumsum(at_start, axis=1), after,
                   ttc, 0.5 * (ego_width + width), ego_width * along, along * along)

    def min_ttc(self, window: Window, ego_width: float, plan: int, d: np.ndarray) -> float:
        """[s] Minimum car-following TTC of speed plan ``plan`` with the lateral motion ``d`` (n,) [m] over the
        window (the :func:`evaluate` value, from the TTC already computed for every pair)."""
        if self.ttc.shape[1] == 0:
            return math.inf
        overlap = np.abs(window.obstacle_d - d[None]) < 0.5 * (ego_width + window.widths[:, None])
        return float(np.where(overlap, self.ttc[plan], np.inf).min())

    def floor(self, shifts: np.ndarray, end_index: np.ndarray) -> np.ndarray:
        """(durations, D, P) lower bound of the shortfall integral [s] of each (delay, speed plan) pair of the
        transitions whose lateral motion is at rest at its target from sample ``end_index`` (one per duration)
        on (undelayed): the samples before the delay ends and after the motion ends, where the ego's offset
        is known whatever the shape."""
        ends = np.minimum(shifts[None, :] + np.asarray(end_index)[:, None], self.before.shape[1])   # (T, D)
        return self.before[:, shifts].T[None] + np.moveaxis(self.after[:, ends], 0, -1)

    def combine(self, window: Window, parameters: PlannerParameters, ego_length: float, ego_width: float,
                shape: "_Shape") -> tuple[np.ndarray, np.ndarray]:
        """(shortfall integral [s], contact samples) of every (delay, speed plan) pair, each (D, P): the
        definitions of :func:`_lateral_terms` at the kept pairs."""
        count = (shape.shifts.size, self.weighted.shape[0])
        if self.samples.size == 0:
            return np.zeros(count), np.zeros(count)
        d, vd = shape.rows(self.samples)   # (D, K)
        dd = np.abs(self.obstacle_d[None] - d)
        overlap = dd < self.reach[None]
        # body_half_width(ego_length, ego_width, vd, self.lowest_speed[None]), its per-pair part made once
        across = np.abs(vd)
        half_width = 0.5 * (ego_length * across + self.along_width[None]) / np.sqrt(across * across
                                                                                  + self.along_squared[None])
        sweep = 0.5 * window.dt * np.abs(self.obstacle_vd[None] - vd)
        contact = dd < half_width + self.half_width[None] + parameters.lateral_margin_m + sweep
        return overlap.astype(float) @ self.weighted.T, contact.astype(float) @ self.contact.T


def nominal_jerk(displacement: float, nominal_s: float) -> float:
    """J_nom = 720 D^2 / T_nom^5 [m^2/s^5] with D floored at MIN_DISPLACEMENT_M."""
    return 720.0 * max(abs(displacement), MIN_DISPLACEMENT_M) ** 2 / nominal_s ** 5


def jerk_integral(pieces: list[Piece]) -> float:
    """Exact int (d''')^2 dt of polynomial pieces (any degree)."""
    total = 0.0
    for duration, c in pieces:
        if c.size > 3:
            total += float(c @ _unit_jerk_gram(c.size - 1) @ c) / duration ** 5
    return total


@lru_cache(maxsize=16)
def _unit_jerk_gram(degree: int) -> np.ndarray:
    return jerk_gram(1.0, degree)


def time_weight(parameters: PlannerParameters) -> float:
    """lambda_T of the normalised cost: the given one, or 5 lambda1 (T_nom optimal when nothing is active)."""
    return parameters.lambda_time if parameters.lambda_time is not None else 5.0 * parameters.lambda_jerk


@dataclass(frozen=True)
class TransitionSpec:
    """What one transition's search needs (plan times [s], lateral state, speed state at ``speed_start_s``)."""

    start_s: float                    # plan time the transition may start (its delay counts from here)
    lateral: LateralState
    target_d: float
    nominal_s: float
    speed_start_s: float              # plan time the speed change starts (<= start_s)
    speed_state: tuple[float, float, float]  # (s [m], v [m/s], a [m/s2]) at speed_start_s
    desired_speed_m_s: float
    tail_s: float                     # [s] the window reaches this far past the longest candidate
    allow_delay: bool = True


class TransitionSearch:
    """Branch-and-bound search over (delay, duration, speed change) for one transition (module docstring)."""

    def __init__(self, parameters: PlannerParameters, shape: ShapeFunction, obstacles: tuple[ObstacleState, ...],
                 ego_length: float, ego_width: float, max_speed: float, *, shape_is_bounded: bool = False,
                 bound_shape: ShapeFunction | None = None, unavoidable: np.ndarray | None = None) -> None:
        """``shape_is_bounded``: a two-piece shape is a bounded double quintic (reported as status "bounded").
        ``bound_shape``: a cheaper shape whose jerk integral is a lower bound of ``shape``'s for every duration
        (the closed-form quintic, the minimum-jerk motion), used to order and prune candidates.
        ``unavoidable``: (m,) obstacles whose predicted contact does not exclude a plan (:func:`own_followers`)."""
        self.parameters = parameters
        self.shape = shape
        self.bound_shape = bound_shape or shape
        self.unavoidable = unavoidable
        self._windows: dict[TransitionSpec, Window] = {}  # the window of each transition searched
        self._speed_terms: dict = {}  # (spec, speed change) -> its speed plan's terms, for evaluate_pieces
        self.shape_is_bounded = shape_is_bounded
        self.obstacles = obstacles
        self.ego_length, self.ego_width = ego_length, ego_width
        self.bounds = LongitudinalBounds(parameters.max_long_accel_m_s2, parameters.max_long_decel_m_s2,
                                         parameters.max_long_jerk_m_s3, max_speed)

    # --- the candidate set ------------------------------------------------------------------------------------
    def delays(self, spec: TransitionSpec) -> list[float]:
        dt = self.parameters.sample_dt_s
        at_rest = abs(spec.lateral[1]) <= REST and abs(spec.lateral[2]) <= REST
        if not (spec.allow_delay and at_rest):
            return [0.0]
        return sorted({round(d / dt) * dt for d in self.parameters.start_delays_s})

    def durations(self, spec: TransitionSpec) -> list[float]:
        return sorted({round(scale * spec.nominal_s, 9) for scale in self.parameters.duration_scales})

    def speed_changes(self, spec: TransitionSpec) -> list[SpeedChange]:
        s0, v0, a0 = spec.speed_state
        targets = []
        for change in self.parameters.speed_changes_m_s:
            target = min(max(v0 + change, 0.0), self.bounds.max_speed_m_s)
            if all(abs(target - other) > 1e-9 for other in targets):
                targets.append(target)
        found = [speed_change(s0, v0, a0, v1, self.bounds) for v1 in targets]
        return [c for c in found if c is not None]

    # --- the search ---------------------------------------------------------------------------------------------
    def choose(self, spec: TransitionSpec) -> Choice:
        p = self.parameters
        dt = p.sample_dt_s
        delays, durations, changes = self.delays(spec), self.durations(spec), self.speed_changes(spec)
        if not changes:
            raise PlanningError("no speed change within the longitudinal bounds is reachable from the ego's state")
        window = self.window(spec)
        n = window.times.size
        tau = window.times - spec.speed_start_s
        speed_s, speed_v = evaluate_changes(changes, tau)                    # (P, n)
        longitudinal = _Longitudinal.of(window, p, self.ego_length, self.ego_width, speed_s, speed_v,
                                        spec.lateral[0], spec.target_d)
        j_nom = nominal_jerk(spec.target_d - spec.lateral[0], spec.nominal_s)
        desired = max(spec.desired_speed_m_s, MIN_CURVATURE_SPEED)
        # progress lost over the window against the desired speed (driving faster than it earns nothing)
        lag = 1.0 - np.minimum(speed_v, desired) / desired                   # (P, n)
        lost = dt * (lag.sum(axis=1) - 0.5 * (lag[:, 0] + lag[:, -1]))
        lon_terms = np.array([p.lambda_longitudinal * c.jerk_integral() / j_nom for c in changes])
        # lower bounds from the cheap shapes; the planner's own shape only for the durations evaluated
        pieces = [self.bound_shape(spec.lateral, spec.target_d, T) for T in durations]
        jerk_terms = np.array([p.lambda_jerk * jerk_integral(ps) / j_nom for ps in pieces])
        delay_values, duration_values = np.array(delays), np.array(durations)
        # lower bounds (every term but the safety term, which is >= 0): (durations, delays, changes)
        bounds = jerk_terms[:, None, None] + lon_terms[None, None, :] \
            + (time_weight(p) * (delay_values[None, :, None] + duration_values[:, None, None])
               + p.lambda_progress * lost[None, None, :]) / spec.nominal_s
        shifts = [int(round(d / dt)) for d in delays]
        # tighter lower bounds (pruning only): the safety term's part that no lateral shape avoids
        ends = np.floor(duration_values / dt + 1e-6).astype(int) + 1
        floors = bounds + (1.0 - FLOOR_TOLERANCE) * p.lambda_ttc * longitudinal.floor(np.array(shifts), ends)
        # the speed plans whose lowest speed makes the curvature bound tighter than a_max somewhere
        lowest = speed_v.min(axis=1)
        tight = np.flatnonzero(p.max_curvature_1_m * np.maximum(lowest, MIN_CURVATURE_SPEED) ** 2
                               < p.max_lat_acc_m_s2)
        ordered = np.argsort(bounds.reshape(len(durations), -1).min(axis=1), kind="stable")
        best: tuple[float, int, int, int, float] | None = None   # (cost, duration, delay, change, shortfall)
        fallback: tuple[float, float, int, int, int, float] | None = None  # fewest contacts, then cost
        evaluated = admissible = 0
        shapes: dict[int, _Shape] = {}   # the evaluated durations' shapes on the window, by duration index
        for ti in ordered:
            if best is not None and float(bounds[ti].min()) >= best[0] and PRUNE:
                break
            if best is not None and float(floors[ti].min()) >= best[0] and PRUNE:
                continue   # no candidate of this duration can beat the best (its shape is not even made)
            if self.bound_shape != self.shape:
                pieces[ti] = self.shape(spec.lateral, spec.target_d, durations[ti])
                jerk_term = p.lambda_jerk * jerk_integral(pieces[ti]) / j_nom
                bounds[ti] = bounds[ti] + (jerk_term - jerk_terms[ti])
                floors[ti] = floors[ti] + (jerk_term - jerk_terms[ti])
                jerk_terms[ti] = jerk_term
            comfort = _Comfort.of(pieces[ti], p)
            ok = np.full((len(delays), len(changes)), comfort.within_bounds)   # (delays, changes)
            if comfort.within_bounds:
                for ci in tight:
                    ok[:, ci] = self._comfortable(comfort, delays, spec, changes[ci], float(lowest[ci]))
            if best is not None and PRUNE:
                ok &= floors[ti] < best[0]
            if not ok.any():
                continue
            admissible += int(ok.sum())
            shape = shapes[ti] = _Shape.of(pieces[ti], n, dt, shifts)
            shortfall, contacts = longitudinal.combine(window, p, self.ego_length, self.ego_width, shape)
            evaluated += int(ok.sum())
            totals = bounds[ti] + p.lambda_ttc * shortfall
            free = ok & (contacts == 0)
            if free.any():
                di, ci = np.unravel_index(int(np.argmin(np.where(free, totals, np.inf))), totals.shape)
                if best is None or totals[di, ci] < best[0]:
                    best = (float(totals[di, ci]), ti, int(di), int(ci), float(shortfall[di, ci]))
            blocked = ok & (contacts > 0)
            if best is None and blocked.any():
                key = np.where(blocked, contacts + totals / (1.0 + np.abs(totals).max()), np.inf)
                di, ci = np.unravel_index(int(np.argmin(key)), key.shape)
                candidate = (float(contacts[di, ci]), float(totals[di, ci]), ti, int(di), int(ci),
                             float(shortfall[di, ci]))
                if fallback is None or candidate[:2] < fallback[:2]:
                    fallback = candidate
        if admissible == 0:
            raise PlanningError(
                f"no duration in {durations[0]:.2f}-{durations[-1]:.2f} s meets the comfort bounds "
                f"(a_y <= {p.max_lat_acc_m_s2} m/s2, jerk <= {p.max_lat_jerk_m_s3} m/s3, "
                f"curvature <= {p.max_curvature_1_m} 1/m) for a {abs(spec.target_d - spec.lateral[0]):.2f} m shift")
        feasible = best is not None
        if best is not None:
            _, ti, di, ci, shortfall_value = best
        else:
            assert fallback is not None
            _, _, ti, di, ci, shortfall_value = fallback
        time_term = float(bounds[ti][di, ci] - jerk_terms[ti] - lon_terms[ci])
        terms = CostTerms(float(jerk_terms[ti]), p.lambda_ttc * shortfall_value, time_term, float(lon_terms[ci]),
                          shortfall_value)
        chosen = pieces[ti]
        chosen_d = shapes[ti].d[np.maximum(np.arange(n) - shifts[di], 0)]   # its lateral offset, delayed
        min_ttc = longitudinal.min_ttc(window, self.ego_width, ci, chosen_d)
        two = len(chosen) == 2
        status = ("bounded" if two and self.shape_is_bounded else "closed_form") if feasible else "infeasible"
        return Choice(delays[di], durations[ti], chosen, changes[ci], spec.speed_start_s, terms, feasible,
                      min_ttc, evaluated, status=status, cost_history=[terms.total],
                      junction_ratio=chosen[0][0] / durations[ti] if two else math.nan)

    def window(self, spec: TransitionSpec) -> Window:
        """The evaluation grid of a transition (from its start to the longest delay and duration plus the
        tail) with the obstacles predicted on it; made once per transition."""
        if spec not in self._windows:
            span = max(self.delays(spec)) + max(self.durations(spec)) + spec.tail_s
            self._windows[spec] = make_window(self.obstacles, spec.start_s, span, self.parameters.sample_dt_s,
                                              self.unavoidable)
        return self._windows[spec]

    def evaluate_pieces(self, spec: TransitionSpec, delay: float, duration: float, pieces: list[Piece],
                        change: SpeedChange, reference: Choice) -> tuple[CostTerms, bool, float]:
        """Exact cost terms, collision-freedom and min TTC of one given lateral (e.g. an SCP refinement) on the
        same window as :meth:`choose` used (the time and longitudinal terms are those of ``reference``)."""
        p = self.parameters
        dt = p.sample_dt_s
        window = self.window(spec)
        shape = _Shape.of(pieces, window.times.size, dt, [int(round(delay / dt))])
        key = (spec, change)
        if key not in self._speed_terms:  # the refinements of one choice share its speed plan
            tau = window.times - spec.speed_start_s
            s, vs = change.evaluate(tau)[None], change.evaluate(tau, 1)[None]
            terms = _longitudinal_terms(window, p, self.ego_length, self.ego_width, s, vs) \
                if window.obstacle_s.shape[0] else None
            self._speed_terms = {key: (vs, terms)}
        vs, speed_terms = self._speed_terms[key]
        if speed_terms is None:
            result = Evaluation(np.zeros(1), np.full(1, np.inf), np.full(1, -1))
        else:
            result = _evaluate_lateral(window, p, self.ego_length, self.ego_width, speed_terms, shape.delayed_d, vs,
                                       shape.delayed_vd)
        j_nom = nominal_jerk(spec.target_d - spec.lateral[0], spec.nominal_s)
        shortfall = float(result.shortfall[0])
        terms = CostTerms(p.lambda_jerk * jerk_integral(pieces) / j_nom, p.lambda_ttc * shortfall, reference.terms.time,
                          reference.terms.longitudinal, shortfall)
        return terms, bool(result.first_contact[0] < 0), float(result.min_ttc[0])

    # --- helpers --------------------------------------------------------------------------------------------
    def _comfortable(self, shape: "_Comfort", delays: list[float], spec: TransitionSpec,
                     change: SpeedChange, min_speed: float) -> np.ndarray:
        """Per delay: does the shape meet the lateral comfort bounds at the speeds of ``change``?
        ``min_speed`` [m/s]: the change's lowest speed over the window (a shortcut at highway speeds)."""
        p = self.parameters
        if not shape.within_bounds:
            return np.zeros(len(delays), dtype=bool)
        if p.max_curvature_1_m * max(min_speed, MIN_CURVATURE_SPEED) ** 2 >= p.max_lat_acc_m_s2:
            return np.ones(len(delays), dtype=bool)  # the curvature bound is looser than a_max everywhere
        tau = (spec.start_s - spec.speed_start_s) + np.asarray(delays)[:, None] + shape.times[None, :]
        speed = np.maximum(change.evaluate(tau, 1), MIN_CURVATURE_SPEED)
        return (shape.acc[None, :] <= p.max_curvature_1_m * speed ** 2).all(axis=1)


def _evaluate_pieces(pieces: list[Piece], times: np.ndarray, orders: tuple[int, ...],
                     sorted_times: bool = False) -> list[np.ndarray]:
    """Derivatives of consecutive pieces starting at 0 at ``times`` [s] (held after the end: position kept,
    derivatives 0), as :meth:`PiecewisePolynomial.evaluate` but without its generality: one power matrix per
    piece and one product per order (the search calls this for every duration it evaluates).
    ``sorted_times``: the times increase, so each piece's samples are a slice (found by bisection) rather
    than a mask; the same samples either way."""
    out = [np.zeros(times.shape) for _ in orders]
    start = 0.0
    count = len(pieces)
    for index, (duration, c) in enumerate(pieces):
        end = start + duration
        last = index == count - 1
        if sorted_times:
            first = 0 if count == 1 else int(np.searchsorted(times, start, side="left"))
            stop = int(np.searchsorted(times, end, side="right" if last else "left"))
            inside: slice | np.ndarray = slice(first, stop)
        elif count == 1:
            inside = times <= end
        else:
            inside = (times >= start) & ((times <= end) if last else (times < end))
        u = (times[inside] - start) / duration
        powers = np.vander(u, c.size, increasing=True)   # u^0 .. u^(size-1), by repeated products
        for slot, order in enumerate(orders):
            if order < c.size:
                out[slot][inside] = powers[:, : c.size - order] @ (c[order:] * _DERIVATIVE_FACTORS[order, order: c.size]) \
                    / duration ** order
        start = end
    if 0 in orders:
        after = slice(int(np.searchsorted(times, start, side="right")), None) if sorted_times else times > start
        if times[after].size:
            out[orders.index(0)][after] = float(np.sum(pieces[-1][1]))
    return out


_MAX_SIZE = 16  # coefficients of the highest-degree piece any planner makes (degree 15)
_DERIVATIVE_FACTORS = np.array([[math.perm(i, order) for i in range(_MAX_SIZE)] for order in range(4)], dtype=float)


@dataclass(frozen=True)
class _Comfort:
    """A transition shape's lateral acceleration at its comfort points, and whether its acceleration and
    jerk meet a_max and j_max there."""

    times: np.ndarray       # [s] from the transition's start
    acc: np.ndarray         # [m/s2] absolute values
    within_bounds: bool

    @classmethod
    def of(cls, pieces: list[Piece], parameters: PlannerParameters) -> "_Comfort":
        times = comfort_times(pieces)
        acc, jerk = comfort_values(pieces)
        tolerance = 1e-6  # [m/s2, m/s3] the convex step meets a bound to within this
        within = bool((acc <= parameters.max_lat_acc_m_s2 + tolerance).all()
                      and (jerk <= parameters.max_lat_jerk_m_s3 + tolerance).all())
        return cls(times, acc, within)


def comfort_times(pieces: list[Piece]) -> np.ndarray:
    """[s] COMFORT_POINTS equally spaced over the pieces, and every break: where comfort bounds are checked."""
    return _comfort_times(tuple(duration for duration, _ in pieces))


@lru_cache(maxsize=256)
def _comfort_times(durations: tuple[float, ...]) -> np.ndarray:
    breaks = [0.0]
    for duration in durations:
        breaks.append(breaks[-1] + duration)
    total = breaks[-1]
    # np.linspace(0, total, COMFORT_POINTS) exactly (its arange * step, last point set to the end), without its
    # overhead: this runs for every shape the search checks
    times = _COMFORT_STEPS * (total / (COMFORT_POINTS - 1))
    times[-1] = total
    inner = breaks[1:-1]
    if len(inner) == 1:  # a double quintic: insert its junction unless it is a point already
        index = int(np.searchsorted(times, inner[0]))
        return times if index < times.size and times[index] == inner[0] else np.insert(times, index, inner[0])
    return np.unique(np.concatenate([times, breaks])) if inner else times


_COMFORT_STEPS = np.arange(float(COMFORT_POINTS))


def comfort_values(pieces: list[Piece], times: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Absolute lateral acceleration [m/s2] and jerk [m/s3] of the pieces at ``times`` (default:
    :func:`comfort_times`); at a break, of the piece that starts there. The default-time values are
    remembered per shape (read-only arrays): a planner's shape check and the search's comfort check ask for
    the same shape one after the other."""
    if times is not None:
        acc, jerk = _evaluate_pieces(pieces, times, (2, 3))
        return np.abs(acc), np.abs(jerk)
    key = tuple((duration, c.tobytes()) for duration, c in pieces)
    found = _COMFORT_VALUES.get(key)
    if found is None:
        acc, jerk = _evaluate_pieces(pieces, comfort_times(pieces), (2, 3), sorted_times=True)
        found = (np.abs(acc), np.abs(jerk))
        for array in found:
            array.flags.writeable = False
        _COMFORT_VALUES[key] = found
        if len(_COMFORT_VALUES) > COMFORT_CACHE_SIZE:
            _COMFORT_VALUES.pop(next(iter(_COMFORT_VALUES)))
    return found


COMFORT_CACHE_SIZE = 512
_COMFORT_VALUES: dict[tuple[tuple[float, bytes], ...], tuple[np.ndarray, np.ndarray]] = {}


@dataclass(frozen=True)
class _Shape:
    """One transition shape sampled on the window grid, delayed by each of the candidate shifts (rows); the
    delayed rows are made only where they are read (:meth:`rows`), or whole (:attr:`delayed_d`)."""

    d: np.ndarray            # (n,) [m] undelayed
    vd: np.ndarray           # (n,) [m/s]
    shifts: np.ndarray       # (delays,) samples

    @classmethod
    def of(cls, pieces: list[Piece], n: int, dt: float, shifts: list[int]) -> "_Shape":
        d, vd = _evaluate_pieces(pieces, dt * np.arange(n), (0, 1), sorted_times=True)
        return cls(d, vd, np.asarray(shifts))

    def rows(self, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d, vd) of every delayed row at the given sample indices, each (delays, len(samples)). A delayed
        shape starts at rest (only rest states are delayed), so repeating sample 0 is exact."""
        index = np.maximum(samples[None, :] - self.shifts[:, None], 0)
        return self.d[index], self.vd[index]

    @property
    def delayed_d(self) -> np.ndarray:
        return self.rows(np.arange(self.d.size))[0]

    @property
    def delayed_vd(self) -> np.ndarray:
        return self.rows(np.arange(self.d.size))[1]


__all__ = ["Choice", "CostTerms", "TransitionSearch", "TransitionSpec", "evaluate", "jerk_integral",
           "make_window", "nominal_jerk", "own_followers", "time_weight"]
