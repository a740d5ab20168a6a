"""The safety of a transition's candidates: the evaluation window, the definitions, and every candidate at once.

Definitions (DESIGN 3, :mod:`cosim.planning.search` module docstring): car-following TTC with lateral
overlap and its squared shortfall below T_safe integrated over the window [s]; a *contact* is a sample at
which the ego's lane-frame covering box comes within the margins of an obstacle's. Plan-frame units: s, d
[m] (lane frame: s along the lane, d across it), speeds [m/s], times [s].

:class:`SpeedPlanTerms` holds what depends on the speed plans only (one search builds it once per
transition); its :meth:`~SpeedPlanTerms.shortfall` gives the shortfall integral of every (shape, delay,
speed plan) candidate and :meth:`~SpeedPlanTerms.contacts` the contact count of the candidates of given
(shape, delay) rows. Where an obstacle keeps its lateral offset over the window (every
obstacle on its lane), the samples at which the ego's body overlaps it laterally form a few runs of the
shape's own time, the same runs for every delay shifted by the delay, so its shortfall integral is a
difference of prefix sums per run; only the lane-changing obstacles and the contacts (the samples where the
boxes overlap along the lane for some speed plan) are evaluated sample by sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.planning.obstacles import ObstacleState, predict_many
from cosim.planning.parameters import PlannerParameters
from cosim.planning.sampled_shapes import ShapeBatch

OVERLAP_MARGIN_M = 1e-6      # [m] a shape's end points count as overlapping an obstacle only this far inside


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
class _Pairs:
    """(obstacle, sample) pairs evaluated sample by sample: what the lateral test needs at each, and what the
    pair adds for each speed plan where the test holds."""

    samples: np.ndarray        # (K,) sample index of each pair
    obstacle_d: np.ndarray     # (K,) [m] the obstacle's lateral offset there
    obstacle_vd: np.ndarray    # (K,) [m/s] its lateral speed
    half_width: np.ndarray     # (K,) [m] half-width across the lane of its covering box
    reach: np.ndarray          # (K,) [m] (ego width + its width) / 2: the bodies overlap laterally closer than this
    along_width: np.ndarray    # (K,) [m^2/s] ego width x max(lowest speed, 1e-9) (of body_half_width)
    along_squared: np.ndarray  # (K,) [m^2/s^2] max(lowest speed, 1e-9)^2
    values: np.ndarray         # (P, K) squared shortfall x quadrature weight, or 1.0 where the boxes overlap along

    @classmethod
    def of(cls, window: Window, ego_width: float, lowest_speed: np.ndarray, flat: np.ndarray,
           values: np.ndarray) -> "_Pairs":
        """The pairs at ``flat`` indices of the (m, n) window arrays; ``lowest_speed`` (n,) [m/s] is the lowest
        speed of the plans at each sample (the largest heading a lateral motion can have there)."""
        n = window.times.size
        samples = flat % n
        width = window.widths[flat // n]
        along = np.maximum(lowest_speed[samples], 1e-9)
        return cls(samples, window.obstacle_d.ravel()[flat], window.obstacle_vd.ravel()[flat],
                   window.half_width.ravel()[flat], 0.5 * (ego_width + width), ego_width * along, along * along,
                   values[:, flat])

    def overlap(self, shapes: ShapeBatch) -> np.ndarray:
        """(B, D, P) sum of the values where the bodies overlap laterally (centre distance below the reach)."""
        d, _ = shapes.rows(self.samples)                                        # (B, D, K)
        return (np.abs(self.obstacle_d - d) < self.reach).astype(float) @ self.values.T

    def contact(self, shapes: ShapeBatch, shape_rows: np.ndarray, delay_rows: np.ndarray, ego_length: float,
                lateral_margin_m: float, dt: float) -> np.ndarray:
        """(R, P) sum of the values where the covering boxes overlap across the lane (:func:`_lateral_terms`;
        the ego's box from body_half_width at the lowest speed, its per-pair part made once), for R
        (shape, delay) rows given by their indices."""
        d, vd = shapes.rows_of(self.samples, shape_rows, delay_rows)            # (R, K)
        across = np.abs(vd)
        half_width = 0.5 * (ego_length * across + self.along_width) / np.sqrt(across * across + self.along_squared)
        sweep = 0.5 * dt * np.abs(self.obstacle_vd - vd)
        near = np.abs(self.obstacle_d - d) < half_width + self.half_width + lateral_margin_m + sweep
        return near.astype(float) @ self.values.T


@dataclass(frozen=True)
class SpeedPlanTerms:
    """What every candidate of a transition owes to its speed plan (P plans on the window, m obstacles, n
    samples), and the safety of any set of lateral shapes with it (module docstring)."""

    plans: int
    lane_keeping: np.ndarray   # (mk,) indices of the obstacles whose lateral offset is the same at every sample
    keeping_d: np.ndarray      # (mk,) [m] their offsets
    keeping_reach: np.ndarray  # (mk,) [m] (ego width + their width) / 2
    prefix: np.ndarray         # (P, mk, n + 1) prefix sums over the samples of their shortfall weights [s]
    changing: _Pairs           # the other obstacles' pairs with a shortfall for some plan
    touching: _Pairs           # every pair whose boxes overlap along the lane for some plan
    before: np.ndarray         # (P, n) shortfall integral [s] over samples 0..k while the ego is at its start offset
    after: np.ndarray          # (P, n + 1) ... over samples k..n-1 while it is at its target offset
    ttc: np.ndarray            # (P, m, n) [s] car-following TTC if the bodies overlap laterally, at every pair

    @classmethod
    def of(cls, window: Window, parameters: PlannerParameters, ego_length: float, ego_width: float,
           s: np.ndarray, vs: np.ndarray, start_d: float, target_d: float) -> "SpeedPlanTerms":
        """For speed plans given as (P, n) arrays of the ego's centre s [m] and speed [m/s] on the window, for a
        transition from lateral offset ``start_d`` to ``target_d`` [m]."""
        m, n = window.obstacle_s.shape
        plans = s.shape[0]
        ttc, weighted, contact = _longitudinal_terms(window, parameters, ego_length, ego_width, s, vs)
        # the part of the shortfall every lateral motion of the transition has: at its start offset before it
        # starts, at its target offset after it ends (overlap judged OVERLAP_MARGIN_M inside the bodies' width,
        # so that a shape's end points, exact to rounding, overlap wherever these do)
        reach = 0.5 * (ego_width + window.widths)[:, None] - OVERLAP_MARGIN_M
        at_start = np.einsum("pmn,mn->pn", weighted, np.abs(window.obstacle_d - start_d) < reach)
        at_target = np.einsum("pmn,mn->pn", weighted, np.abs(window.obstacle_d - target_d) < reach)
        after = np.zeros((plans, n + 1))
        after[:, :n] = np.cumsum(at_target[:, ::-1], axis=1)[:, ::-1]
        keeping = np.all(window.obstacle_d == window.obstacle_d[:, :1], axis=1)     # (m,)
        lane_keeping = np.flatnonzero(keeping)
        prefix = np.zeros((plans, lane_keeping.size, n + 1))
        np.cumsum(weighted[:, lane_keeping], axis=2, out=prefix[:, :, 1:])
        lowest = vs.min(axis=0)
        weighted, contact = weighted.reshape(plans, m * n), contact.reshape(plans, m * n)
        changing = np.flatnonzero(np.any(weighted > 0.0, axis=0) & np.repeat(~keeping, n))
        touching = np.flatnonzero(np.any(contact > 0.0, axis=0))
        return cls(plans, lane_keeping, window.obstacle_d[lane_keeping, 0],
                   0.5 * (ego_width + window.widths[lane_keeping]), prefix,
                   _Pairs.of(window, ego_width, lowest, changing, weighted),
                   _Pairs.of(window, ego_width, lowest, touching, contact),
                   np.cumsum(at_start, axis=1), after, ttc)

    def shortfall(self, shapes: ShapeBatch) -> np.ndarray:
        """(B, D, P) shortfall integral [s] of every (shape, delay, speed plan) candidate, for B shapes delayed by
        D shifts (the definition of :func:`evaluate`)."""
        shortfall = self._lane_keeping_shortfall(shapes)
        if self.changing.samples.size:
            shortfall = shortfall + self.changing.overlap(shapes)
        return shortfall

    def contacts(self, shapes: ShapeBatch, shape_rows: np.ndarray, delay_rows: np.ndarray, ego_length: float,
                 lateral_margin_m: float, dt: float) -> np.ndarray:
        """(R, P) contact samples of the candidates of R (shape, delay) rows with every speed plan."""
        if self.touching.samples.size == 0:
            return np.zeros((shape_rows.size, self.plans))
        return self.touching.contact(shapes, shape_rows, delay_rows, ego_length, lateral_margin_m, dt)

    def _lane_keeping_shortfall(self, shapes: ShapeBatch) -> np.ndarray:
        """(B, D, P) shortfall integral of the lane-keeping obstacles: per run [a, e) of the shape's samples j
        at which the bodies overlap laterally, the samples t of a delay of s samples with max(t - s, 0) in the
        run, [0, s + e) if a = 0 and [s + a, s + e) otherwise, cut at n: a difference of prefix sums."""
        count, n = shapes.d.shape
        delays = shapes.shifts.size
        out = np.zeros((count, delays, self.plans))
        if self.lane_keeping.size == 0:
            return out
        inside = np.abs(self.keeping_d[None, :, None] - shapes.d[:, None, :]) < self.keeping_reach[None, :, None]
        edges = np.zeros(inside.shape[:2] + (n + 2,), dtype=np.int8)
        edges[..., 1:-1] = inside
        change = np.diff(edges, axis=-1)                                         # +1 where a run starts, -1 after
        shape_index, obstacle, start = np.nonzero(change == 1)
        stop = np.nonzero(change == -1)[2]
        if shape_index.size == 0:
            return out
        shifts = shapes.shifts[None, :]
        high = np.minimum(shifts + stop[:, None], n)                              # (runs, D)
        low = np.where(start[:, None] == 0, 0, np.minimum(shifts + start[:, None], n))
        rows = obstacle[:, None]
        runs = self.prefix[:, rows, high] - self.prefix[:, rows, low]           # (P, runs, D)
        owner = (shape_index[None, :] == np.arange(count)[:, None]).astype(float)  # (B, runs)
        return (owner @ runs.transpose(1, 2, 0).reshape(shape_index.size, -1)).reshape(count, delays, self.plans)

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
