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
  candidate gives an *infeasible* choice (``feasible = False``): the admissible candidate with the fewest
  contact samples, then the lowest cost, for display only; the controller must not drive it.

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
term is >= 0, so they are an exact *lower bound*. The durations whose shape is the cheap bound shape (for
the TTC-penalised double quintic: wherever the closed-form quintic meets the comfort bounds; for a
baseline: always) are evaluated all at once: every candidate's shortfall integral, then the contacts of
the (duration, delay) rows in the order of their candidates' costs until the cheapest collision-free one is
found. The other durations (those that need a bounded double quintic, a QP per junction ratio) follow one
by one in the order of their bounds, and the search stops when the next bound reaches the best cost found
(branch and bound). A tighter bound prunes within that order: the part of the safety term that no lateral
shape avoids (the samples at the start offset before the delay ends and at the target offset after the
motion ends, where the ego's offset is known; cumulative sums per speed plan), so a duration whose every
candidate is already too dear is skipped before its shape is made. The result is the exact minimiser over
the candidate set; among equal costs the first in the order of the bounds (duration), then delay, then
speed change.

**Cost of the evaluation** (:mod:`cosim.planning.candidate_safety`). An obstacle on its lane overlaps the
ego laterally at a few runs of the shape's own samples, the same runs for every delay, shifted; its
shortfall integral is a difference of prefix sums per run. Lane-changing obstacles and contacts are
evaluated at the (obstacle, sample) pairs where some speed plan has a shortfall or a contact along the lane
(elsewhere every candidate contributes exactly zero).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import numpy as np

from cosim.errors import PlanningError
from cosim.planning.candidate_safety import (Evaluation, SpeedPlanTerms, Window, _evaluate_lateral,
                                             _longitudinal_terms, evaluate, make_window, own_followers)
from cosim.planning.obstacles import ObstacleState
from cosim.planning.parameters import PlannerParameters
from cosim.planning.polynomials import jerk_gram
from cosim.planning.sampled_shapes import (COMFORT_TOLERANCE, Comfort, Shape, ShapeBatch, batch_comfort, single_pieces)
from cosim.planning.speed_profiles import LongitudinalBounds, SpeedChange, evaluate_changes, speed_change

LateralState = tuple[float, float, float]
Piece = tuple[float, np.ndarray]
ShapeFunction = Callable[[LateralState, float, float], list[Piece]]

MIN_DISPLACEMENT_M = 0.5     # [m] floor of D in J_nom (a re-centring of a few cm is not "free")
MIN_CURVATURE_SPEED = 0.1    # [m/s] the curvature bound reads |d''| <= kappa_max max(v, 0.1)^2
PRUNE = True                 # branch and bound (False: evaluate every candidate; for tests)
REST = 1e-9                  # [m/s, m/s2] a lateral state this close to rest may be delayed
FLOOR_TOLERANCE = 1e-9       # relative: a pruning bound is lowered by this much against rounding
CONTACT_CHUNK = 8            # candidates whose contacts are checked first (then 4x as many each round)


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
                 bound_shape: ShapeFunction | None = None, bound_limit_m_s2: float | None = None,
                 unavoidable: np.ndarray | None = None) -> None:
        """``shape_is_bounded``: a two-piece shape is a bounded double quintic (reported as status "bounded").
        ``bound_shape``: a cheaper shape whose jerk integral is a lower bound of ``shape``'s for every duration
        (the closed-form quintic, the minimum-jerk motion), used to order and prune candidates.
        ``bound_limit_m_s2``: ``shape`` is ``bound_shape`` wherever that one-piece shape meets |d''| <= this
        [m/s2] and the jerk bound at its comfort points (such durations are evaluated all at once, the others
        one by one in the branch and bound); None: only where ``bound_shape`` is ``shape``.
        ``unavoidable``: (m,) obstacles whose predicted contact does not exclude a plan (:func:`own_followers`)."""
        self.parameters = parameters
        self.shape = shape
        self.bound_shape = bound_shape or shape
        self.bound_limit_m_s2 = bound_limit_m_s2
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
        """The exact minimiser of the cost over the collision-free candidates (module docstring); among equal
        costs the first in the order of the lower bounds (duration, then delay, then speed change)."""
        p = self.parameters
        dt = p.sample_dt_s
        delays, durations, changes = self.delays(spec), self.durations(spec), self.speed_changes(spec)
        if not changes:
            raise PlanningError("no speed change within the longitudinal bounds is reachable from the ego's state")
        window = self.window(spec)
        n = window.times.size
        tau = window.times - spec.speed_start_s
        speed_s, speed_v = evaluate_changes(changes, tau)                    # (P, n)
        longitudinal = SpeedPlanTerms.of(window, p, self.ego_length, self.ego_width, speed_s, speed_v,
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
        ordered = [int(ti) for ti in np.argsort(bounds.reshape(len(durations), -1).min(axis=1), kind="stable")]
        admit = _Admission(p, spec, delays, changes, speed_v.min(axis=1))
        best: _Best | None = None
        tables: list[_Judged] = []
        evaluated = 0

        def judge(indices: list[int], batch: ShapeBatch, ok: np.ndarray) -> None:
            """Evaluate the candidates of the durations ``indices`` (in the search's order; their shapes
            ``batch``, their admissible candidates ``ok``, (B, D, P)): every shortfall, then the contacts of
            the (shape, delay) rows in the order of their candidates' costs until the cheapest collision-free
            candidate is found (or none is left that could beat the best)."""
            nonlocal best, evaluated
            shortfall = longitudinal.shortfall(batch)
            totals = bounds[indices] + p.lambda_ttc * shortfall                # (B, D, P)
            contacts = np.full(totals.shape, np.nan)                           # made row by row, below
            admitted = int(ok.sum())
            evaluated += admitted
            tables.append(_Judged(indices, batch, ok, shortfall, contacts, totals))
            costs = np.where(ok, totals, np.inf).ravel()
            order = np.argsort(costs, kind="stable")[:admitted]   # ties: (duration, delay, change) order
            plans, delays_count = totals.shape[2], totals.shape[1]
            rows_done = np.zeros(totals.shape[0] * delays_count, dtype=bool)   # (shape, delay) rows with contacts
            start, size = 0, CONTACT_CHUNK
            while start < order.size:
                if best is not None and costs[order[start]] > best.total:
                    return
                next_candidates = order[start: start + size]
                rows = np.unique(next_candidates // plans)
                rows = rows[~rows_done[rows]]
                if rows.size:
                    shape_rows, delay_rows = np.divmod(rows, delays_count)
                    contacts[shape_rows, delay_rows] = longitudinal.contacts(
                        batch, shape_rows, delay_rows, self.ego_length, p.lateral_margin_m, dt)
                    rows_done[rows] = True
                free = contacts.ravel()[next_candidates] == 0.0
                if free.any():
                    row, di, ci = np.unravel_index(int(next_candidates[int(np.argmax(free))]), totals.shape)
                    found = _Best(float(totals[row, di, ci]), ordered.index(indices[row]), indices[row], int(di),
                                  int(ci), float(shortfall[row, di, ci]))
                    if best is None or found.key < best.key:
                        best = found
                    return
                start, size = start + size, 4 * size

        # the durations whose shape is the cheap one, all at once
        comfort = batch_comfort([pieces[ti] for ti in ordered]) if single_pieces(pieces) else None  # times, acc, jerk
        if self.bound_shape == self.shape:
            shape_is_bound = np.ones(len(ordered), dtype=bool)
        elif self.bound_limit_m_s2 is not None and comfort is not None:
            shape_is_bound = (comfort[1] <= self.bound_limit_m_s2 + COMFORT_TOLERANCE).all(axis=1) & \
                (comfort[2] <= p.max_lat_jerk_m_s3 + COMFORT_TOLERANCE).all(axis=1)
        else:
            shape_is_bound = np.zeros(len(ordered), dtype=bool)
        at_once = [ti for ti, keep in zip(ordered, shape_is_bound) if keep]
        if at_once:
            group = [pieces[ti] for ti in at_once]
            ok = admit.batch(*(part[shape_is_bound] for part in comfort)) if comfort is not None else \
                np.array([admit.one(g) for g in group])
            judge(at_once, ShapeBatch.of(group, n, dt, shifts), ok)
        # the others one by one, in the order of their lower bounds, while one can still beat the best
        for position, ti in enumerate(ordered):
            if ti in at_once:
                continue
            # a candidate beats the best with a lower cost, or with the same cost from an earlier duration
            if best is not None and PRUNE and (float(bounds[ti].min()), position) >= best.key[:2]:
                break
            if best is not None and PRUNE and (float(floors[ti].min()), position) >= best.key[:2]:
                continue   # no candidate of this duration can beat the best (its shape is not even made)
            if self.bound_shape != self.shape:
                pieces[ti] = self.shape(spec.lateral, spec.target_d, durations[ti])
                jerk_term = p.lambda_jerk * jerk_integral(pieces[ti]) / j_nom
                bounds[ti] = bounds[ti] + (jerk_term - jerk_terms[ti])
                floors[ti] = floors[ti] + (jerk_term - jerk_terms[ti])
                jerk_terms[ti] = jerk_term
            ok = admit.one(pieces[ti])
            if best is not None and PRUNE:
                ok &= (floors[ti] < best.total) | ((floors[ti] == best.total) & (position < best.position))
            if ok.any():
                judge([ti], ShapeBatch.of([pieces[ti]], n, dt, shifts), ok[None])
        admissible = sum(int(table.admitted.sum()) for table in tables)
        if admissible == 0:
            raise PlanningError(
                f"no duration in {durations[0]:.2f}-{durations[-1]:.2f} s meets the comfort bounds "
                f"(a_y <= {p.max_lat_acc_m_s2} m/s2, jerk <= {p.max_lat_jerk_m_s3} m/s3, "
                f"curvature <= {p.max_curvature_1_m} 1/m) for a {abs(spec.target_d - spec.lateral[0]):.2f} m shift")
        feasible = best is not None
        if best is not None:
            ti, di, ci, shortfall_value = best.duration, best.delay, best.change, best.shortfall
        else:
            ti, di, ci, shortfall_value = _fallback(tables, ordered)
        time_term = float(bounds[ti][di, ci] - jerk_terms[ti] - lon_terms[ci])
        terms = CostTerms(float(jerk_terms[ti]), p.lambda_ttc * shortfall_value, time_term, float(lon_terms[ci]),
                          shortfall_value)
        chosen = pieces[ti]
        judged = next(table for table in tables if ti in table.durations)
        chosen_d = judged.shapes.d[judged.durations.index(ti)][np.maximum(np.arange(n) - shifts[di], 0)]  # delayed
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
        shape = Shape.of(pieces, window.times.size, dt, [int(round(delay / dt))])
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


@dataclass(frozen=True)
class _Judged:
    """The candidates of some durations as :meth:`TransitionSearch.choose` judged them, each array
    (durations, delays, speed changes)."""

    durations: list[int]      # duration indices, in the search's order
    shapes: ShapeBatch
    admitted: np.ndarray      # meets the comfort bounds (and the pruning bound)
    shortfall: np.ndarray     # [s]
    contacts: np.ndarray      # contact samples; NaN where not needed (rows after the cheapest free candidate)
    totals: np.ndarray        # cost


def _fallback(tables: list[_Judged], ordered: list[int]) -> tuple[int, int, int, float]:
    """(duration, delay, change, shortfall [s]) of the candidate to show when none is collision-free: the
    fewest contact samples, then the lowest cost; among equals the first in the search's order."""
    found: tuple | None = None
    for table in tables:
        ok, shortfall, contacts, totals = table.admitted, table.shortfall, table.contacts, table.totals
        for row, ti in enumerate(table.durations):
            blocked = ok[row] & (contacts[row] > 0)
            if not blocked.any():
                continue
            key = np.where(blocked, contacts[row] + totals[row] / (1.0 + np.abs(totals[row]).max()), np.inf)
            di, ci = np.unravel_index(int(np.argmin(key)), key.shape)
            candidate = ((float(contacts[row, di, ci]), float(totals[row, di, ci])), ordered.index(ti), ti, int(di),
                         int(ci), float(shortfall[row, di, ci]))
            if found is None or candidate[:2] < found[:2]:
                found = candidate
    assert found is not None
    return found[2], found[3], found[4], found[5]


@dataclass(frozen=True)
class _Best:
    """The best collision-free candidate so far: its cost and where it is in the search's order."""

    total: float
    position: int     # of its duration in the order of the lower bounds
    duration: int     # indices into the durations, delays and speed changes
    delay: int
    change: int
    shortfall: float  # [s]

    @property
    def key(self) -> tuple[float, int, int, int]:
        return (self.total, self.position, self.delay, self.change)


class _Admission:
    """Which (delay, speed change) candidates of a shape meet the lateral comfort bounds: a_max and j_max at
    its comfort points, and the curvature bound kappa_max v^2 at the speeds of each speed plan whose lowest
    speed makes it tighter than a_max somewhere (elsewhere it is looser everywhere)."""

    def __init__(self, parameters: PlannerParameters, spec: TransitionSpec, delays: list[float],
                 changes: list[SpeedChange], lowest_speed: np.ndarray) -> None:
        self.parameters, self.changes = parameters, changes
        self.offsets = (spec.start_s - spec.speed_start_s) + np.asarray(delays)   # (D,) [s] of the change's clock
        self.tight = np.flatnonzero(parameters.max_curvature_1_m * np.maximum(lowest_speed, MIN_CURVATURE_SPEED) ** 2
                                    < parameters.max_lat_acc_m_s2)

    def one(self, pieces: list[Piece]) -> np.ndarray:
        """(D, P) for one shape."""
        comfort = Comfort.of(pieces, self.parameters)
        return self._ok(comfort.times[None], comfort.acc[None], np.array([comfort.within_bounds]))[0]

    def batch(self, times: np.ndarray, acc: np.ndarray, jerk: np.ndarray) -> np.ndarray:
        """(B, D, P) for B shapes from their comfort times [s] and absolute lateral acceleration [m/s2] and
        jerk [m/s3] there, each (B, k) (:func:`batch_comfort`)."""
        p = self.parameters
        within = (acc <= p.max_lat_acc_m_s2 + COMFORT_TOLERANCE).all(axis=1) & \
            (jerk <= p.max_lat_jerk_m_s3 + COMFORT_TOLERANCE).all(axis=1)
        return self._ok(times, acc, within)

    def _ok(self, times: np.ndarray, acc: np.ndarray, within: np.ndarray) -> np.ndarray:
        """From comfort times [s] and |d''| [m/s2] (B, k) and whether a_max and j_max hold (B,)."""
        ok = np.repeat(np.repeat(within[:, None, None], self.offsets.size, axis=1), len(self.changes), axis=2)
        if within.any():
            tau = self.offsets[None, :, None] + times[:, None, :]                  # (B, D, k)
            kappa = self.parameters.max_curvature_1_m
            for ci in self.tight:
                speed = np.maximum(self.changes[ci].evaluate(tau, 1), MIN_CURVATURE_SPEED)
                ok[:, :, ci] &= (acc[:, None, :] <= kappa * speed ** 2).all(axis=2)
        return ok


__all__ = ["Choice", "CostTerms", "TransitionSearch", "TransitionSpec", "evaluate", "jerk_integral",
           "make_window", "nominal_jerk", "own_followers", "time_weight"]
