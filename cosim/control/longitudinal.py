"""Longitudinal control: the improved IDM (IIDM, Treiber & Kesting 2013, Traffic Flow Dynamics 11.3.6) as a
safe-gap speed controller; the original IDM (Treiber, Hennecke & Helbing 2000) with ``improved = False``.

IDM:  acceleration = a_max [1 - (v / v0)^delta - (s* / s)^2],  s* = s0 + max(0, v T + v dv / (2 sqrt(a_max b)))
IIDM (v <= v0, z = s* / s): a_max (1 - z^2) if z >= 1, else a_free (1 - z^(2 a_max / a_free)),
      a_free = a_max (1 - (v / v0)^delta): no braking for a leader farther than s*, equilibrium gap s*

with ``s`` the bumper-to-bumper gap to a leader and ``dv = v - v_leader`` the closing speed. The
interaction term is evaluated for every *leader*: a neighbour whose centre is ahead of the ego's centre
and whose lateral extent overlaps the ego's (``|rel_d| < (w_ego + w_other) / 2 + lateral_margin``), so a
straddling ego keeps its gap in both lanes it occupies, or will overlap it within ``merge_horizon_s`` at
the present lateral speeds (a car merging in from another lane, e.g. at a zipper, or the leader of the lane
the ego moves into). Such a *merging* leader counts at the gap it will have when the overlap begins, and
the braking it can ask for is at most ``stop_decel_m_s2``: it is a prediction, the one the ego's TTC check
makes with the same braking limit (``follow_rollout``), and the lateral motion can still wait (measured: a
car passing alongside in the target lane, 1 m ahead and 3 m/s faster, was a leader at a negative gap: a
0.5 s stop at 9 m/s2 in the middle of a lane change). The most restrictive leader wins; the result is
clipped to [-max_decel, a_max].

``v0`` is the controller's desired speed (``ControllerParameters.speed_limit_factor`` x the lane's limit,
capped by ``desired_speed_m_s``, which may be ``inf``); ``a_max`` defaults to the acceleration of SUMO's
ego vType (``routes/vtypes.add.xml``: ``ego_sumo`` accel 3.0 m/s2), so the two egos want the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple, Sequence

import numpy as np

from cosim.control.perception import footprint
from cosim.sumo.kernel import NeighbourState


@dataclass(frozen=True)
class LongitudinalParameters:
    """Parameters of :func:`idm_acceleration` (units in the names' comments)."""

    desired_speed_m_s: float = math.inf  # [m/s] cap of v0 (the controller's v0 is a factor of the limit)
    time_headway_s: float = 1.5          # [s] T
    min_gap_m: float = 2.0               # [m] s0, standstill gap
    max_accel_m_s2: float = 3.0          # [m/s2] a_max (SUMO's ego vType accel)
    comfortable_decel_m_s2: float = 2.0  # [m/s2] b
    max_decel_m_s2: float = 9.0          # [m/s2] emergency braking limit (SUMO's passenger-car default)
    exponent: float = 32.0               # [-] delta (IDM: 4; 32 accelerates at nearly a_max up to v0, as SUMO's Krauss)
    lateral_margin_m: float = 0.0        # [m] extra lateral extent when deciding who is a leader
    stop_decel_m_s2: float = 3.0         # [m/s2] deceleration at which braking for a lane end begins
    limit_decel_m_s2: float = 4.5        # [m/s2] deceleration at which braking for a lower speed limit ahead
                                         # (a turn) begins: SUMO's passenger-car decel (its own ego: 6.0)
    lane_end_margin_m: float = 10.0      # [m] the ego stops this far before a lane end, leaving room to creep
                                         # diagonally into the next lane (a body cannot move sideways at rest)
    merge_horizon_s: float = 2.0         # [s] a neighbour ahead that will overlap the ego laterally within
                                         # this time (at the present lateral speeds) is a leader already
    improved: bool = True                # [-] the IIDM (Treiber & Kesting 2013) instead of the IDM: no
                                         # interaction below s*/s = 1, free-road approach unchanged
    coolness: float = 0.99               # [-] c of the ACC model (Kesting, Treiber & Helbing 2010): below the
                                         # constant-acceleration heuristic's value the IDM is blended with it,
                                         # so a leader that cuts in close but pulls away is not braked for as
                                         # for a standing car; 0: the IDM alone
    relaxation_min_headway_s: float = 0.5  # [s] after a closer leader appears (a lane change, a cut-in) the
                                         # desired time headway starts at the ego's headway to it, at least
                                         # this (:class:`HeadwayRelaxation`) ...
    relaxation_time_s: float = 10.0      # [s] ... and returns to time_headway_s over this time from that
                                         # least value (0: no relaxation, T at once)

    def __post_init__(self) -> None:
        if not (self.desired_speed_m_s > 0 and not math.isnan(self.desired_speed_m_s)):
            raise ValueError(f"desired_speed_m_s must be positive (inf: no cap), got {self.desired_speed_m_s!r}")
        for name in ("time_headway_s", "max_accel_m_s2", "comfortable_decel_m_s2",
                     "max_decel_m_s2", "exponent", "stop_decel_m_s2",
                     "limit_decel_m_s2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        for name in ("min_gap_m", "lateral_margin_m", "lane_end_margin_m", "merge_horizon_s",
                     "relaxation_min_headway_s", "relaxation_time_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not 0.0 <= self.coolness < 1.0:
            raise ValueError(f"coolness must be in [0, 1), got {self.coolness!r}")


class Leader(NamedTuple):
    """A vehicle the ego follows: bumper gap [m], speed [m/s], acceleration [m/s2], and whether it only
    will overlap the ego laterally (within the merge horizon; the gap is then the one at the start of the
    overlap)."""

    gap_m: float
    speed_m_s: float
    acceleration_m_s2: float = 0.0
    merging: bool = False


def leaders(neighbours: Sequence[NeighbourState], ego_length_m: float, ego_width_m: float,
            lateral_margin_m: float = 0.0, *, merge_horizon_s: float = 0.0,
            ego_lateral_speed_m_s: float = 0.0, ego_lateral_shift_m: float | None = None,
            ego_speed_m_s: float | None = None) -> list[Leader]:
    """Every neighbour ahead of the ego that overlaps it laterally now, or, moving sideways at its present
    speed (``merge_vd_m_s``, see :class:`NeighbourState`), within ``merge_horizon_s`` [s] relative to the
    ego, which moves sideways by ``ego_lateral_shift_m`` [m] over the horizon (its plan's; default its
    present ``ego_lateral_speed_m_s`` [m/s] x the horizon: a plan that ends earlier must not make a car
    beyond its target lane a leader). The relative offset is taken as linear in time, so checking both ends
    suffices for "moving towards": the closest approach over the horizon. A merging leader's gap is the one
    at the time the overlap begins, with both at their present speeds (the ego's ``ego_speed_m_s`` [m/s];
    None: the gap now)."""
    found = []
    for n in neighbours:
        if n.rel_s_m <= 0.0:
            continue
        d_now, length, width = footprint(n)  # the box covering its (possibly turned) body
        reach = 0.5 * (ego_width_m + width) + lateral_margin_m
        shift = ego_lateral_speed_m_s * merge_horizon_s if ego_lateral_shift_m is None else ego_lateral_shift_m
        approach = n.rel_vd_m_s if n.merge_vd_m_s is None else n.merge_vd_m_s  # see NeighbourState
        d_later = d_now + float(approach) * merge_horizon_s - shift
        crosses = d_now * d_later <= 0.0  # passes the ego's centre line within the horizon
        gap = n.rel_s_m - 0.5 * (ego_length_m + length)
        if abs(d_now) < reach:
            found.append(Leader(gap, float(n.rel_vs_m_s), float(n.accel_m_s2)))
        elif abs(d_later) < reach or crosses:
            closing = abs(d_now - d_later) / merge_horizon_s  # [m/s] > 0: it moves from beyond reach to within
            enters_s = (abs(d_now) - reach) / closing
            if ego_speed_m_s is not None:
                gap += (float(n.rel_vs_m_s) - ego_speed_m_s) * enters_s
            found.append(Leader(gap, float(n.rel_vs_m_s), float(n.accel_m_s2), merging=True))
    return found


JUMP_M = 1.0  # [m] a leader's gap this much shorter than the last step's nearest leader's allows is a new one


class HeadwayRelaxation:
    """The speed controller's desired time headway after a closer leader appears: the relaxation of lane
    changing (Schakel, Knoop & van Arem 2012, LMRS, Transportation Research Record 2316; Keane & Gao 2021,
    arXiv:1904.08395). Without it the ACC, finding itself at 0.6 s behind the leader of the gap it merged
    into, brakes at up to b to reopen 1.5 s at once, and the new follower, closing in, brakes hard
    (measured on the highway at 800-2000 veh/h/lane: most of the hard brakes the ego caused).

    A leader is *new* when the nearest leader's bumper gap is more than :data:`JUMP_M` shorter than the last
    step's nearest leader's allows (its gap less its closing speed times the step), or when there was none.
    The desired headway then drops to the ego's headway to it, gap / speed, within
    [``relaxation_min_headway_s``, ``time_headway_s``], and rises again at (T - T_min) / ``relaxation_time_s``
    per second until it is T. It never drops otherwise, so the ego still follows its leaders as the ACC does."""

    def __init__(self) -> None:
        self.headway_s: float | None = None   # [s] None: T (nothing to relax)
        self._last_gap_m = math.inf

    def update(self, parameters: LongitudinalParameters, speed_m_s: float, gaps: Sequence[tuple[float, float]],
               step_s: float) -> LongitudinalParameters:
        """The parameters to drive with this step, given this step's leaders that overlap the ego now (not
        those predicted to merge) as (gap [m], speed [m/s])."""
        target, least = parameters.time_headway_s, min(parameters.relaxation_min_headway_s, parameters.time_headway_s)
        if parameters.relaxation_time_s <= 0.0:
            return parameters
        if self.headway_s is not None:
            self.headway_s += (target - least) / parameters.relaxation_time_s * step_s
            if self.headway_s >= target:
                self.headway_s = None
        nearest = min(gaps, key=lambda g: g[0], default=None)
        if nearest is not None and speed_m_s > 0.0:
            gap, leader_speed = nearest[0], nearest[1]
            allowed = self._last_gap_m - max(speed_m_s - leader_speed, 0.0) * step_s - JUMP_M
            if gap < allowed:
                current = target if self.headway_s is None else self.headway_s
                self.headway_s = min(current, max(least, gap / speed_m_s))
                if self.headway_s >= target:
                    self.headway_s = None
        self._last_gap_m = nearest[0] if nearest is not None else math.inf
        if self.headway_s is None:
            return parameters
        return replace(parameters, time_headway_s=self.headway_s)


def _free_acceleration(v: float, p: LongitudinalParameters) -> float:
    """[m/s2] the free-road term: a_max (1 - (v/v0)^delta) (IIDM above v0: -b (1 - (v0/v)^(a delta / b)))."""
    v0 = p.desired_speed_m_s
    if p.improved and v > v0:
        return -p.comfortable_decel_m_s2 * (1.0 - (v0 / v) ** (p.max_accel_m_s2 * p.exponent / p.comfortable_decel_m_s2))
    return p.max_accel_m_s2 * (1.0 - (v / v0) ** p.exponent)


def _leader_acceleration(v: float, free: float, gap: float, leader_speed: float, p: LongitudinalParameters) -> float:
    """[m/s2] behind one leader at bumper gap ``gap`` [m]: the IDM, or the IIDM (Treiber & Kesting 2013,
    Traffic Flow Dynamics, 11.3.6), whose interaction term vanishes where the gap exceeds s* instead of
    braking from far away (the IDM slowed the ego from 20 to 18.7 m/s behind a car 50 m ahead at its own
    speed, where SUMO's drivers keep theirs)."""
    if gap <= 0.0:
        return -p.max_decel_m_s2
    root = 2.0 * math.sqrt(p.max_accel_m_s2 * p.comfortable_decel_m_s2)
    z = (p.min_gap_m + max(0.0, v * p.time_headway_s + v * (v - leader_speed) / root)) / gap
    if not p.improved:
        return free - p.max_accel_m_s2 * z * z
    if v <= p.desired_speed_m_s:
        if z >= 1.0 or free <= 0.0:
            return p.max_accel_m_s2 * (1.0 - z * z)
        return free * (1.0 - z ** (2.0 * p.max_accel_m_s2 / free))
    return free + p.max_accel_m_s2 * (1.0 - z * z) if z >= 1.0 else free


def cah_acceleration(speed_m_s: float, gap_m: float, leader_speed_m_s: float, leader_accel_m_s2: float,
                     max_accel_m_s2: float) -> float:
    """[m/s2] the constant-acceleration heuristic (Kesting, Treiber & Helbing 2010, eq. 2.5): the
    acceleration that just avoids a collision if the leader keeps its acceleration (at most a_max) and the
    ego reacts at once: v^2 a_l / (v_l^2 - 2 s a_l) where a braking leader would stop first
    (a_l < 0 and v_l (v - v_l) <= -2 s a_l), else a_l - (v - v_l)^2 Theta(v - v_l) / (2 s) (a standing
    leader that does not brake, a_l = 0: -v^2 / (2 s), not the first case's 0 / 0)."""
    v, v_l, s = speed_m_s, leader_speed_m_s, gap_m
    a_l = min(leader_accel_m_s2, max_accel_m_s2)
    if a_l < 0.0 and v_l * (v - v_l) <= -2.0 * s * a_l:
        return v * v * a_l / (v_l * v_l - 2.0 * s * a_l)
    return a_l - (max(v - v_l, 0.0) ** 2) / (2.0 * s)


def idm_acceleration(speed_m_s: float, leader_gaps: Sequence[tuple[float, float] | Leader],
                     parameters: LongitudinalParameters) -> float:
    """Acceleration [m/s2] at ``speed_m_s`` behind the given leaders (:class:`Leader`, or (gap [m], leader
    speed [m/s]) pairs of a leader at constant speed): for each, the IDM (the IIDM when ``improved``),
    blended with :func:`cah_acceleration` where it brakes harder, as the ACC model does (Kesting, Treiber &
    Helbing 2010, eq. 2.6, coolness c = ``coolness``):
    (1 - c) a_IIDM + c [a_CAH + b tanh((a_IIDM - a_CAH) / b)]; a merging leader asks for at most
    ``stop_decel_m_s2`` of braking. The most restrictive leader wins, clipped to [-max_decel, a_max]."""
    p = parameters
    v = max(0.0, speed_m_s)
    free = _free_acceleration(v, p)
    acceleration = free
    for leader in leader_gaps:
        gap, leader_speed = leader[0], leader[1]
        behind = _leader_acceleration(v, free, gap, leader_speed, p)
        if p.coolness > 0.0 and gap > 0.0:
            heuristic = cah_acceleration(v, gap, leader_speed, getattr(leader, "acceleration_m_s2", 0.0),
                                         p.max_accel_m_s2)
            if behind < heuristic:
                b = p.comfortable_decel_m_s2
                behind = (1.0 - p.coolness) * behind + p.coolness * (heuristic + b * math.tanh((behind - heuristic) / b))
        if getattr(leader, "merging", False):  # a prediction (see the module docstring)
            behind = max(behind, -p.stop_decel_m_s2)
        acceleration = min(acceleration, behind)
    return max(-p.max_decel_m_s2, min(p.max_accel_m_s2, acceleration))


def next_speed(speed_m_s: float, neighbours: Sequence[NeighbourState], ego_length_m: float, ego_width_m: float,
               parameters: LongitudinalParameters, step_s: float, *, stop_distance_m: float = math.inf,
               accel_cap_m_s2: float = math.inf, ego_lateral_speed_m_s: float = 0.0,
               ego_lateral_shift_m: float | None = None) -> float:
    """Speed [m/s] to command for the next step of ``step_s`` [s] (never below 0). ``stop_distance_m`` [m]:
    distance from the front bumper to a point the ego must not pass (the end of a lane that does not
    continue on its route); see :func:`stop_acceleration`. ``accel_cap_m_s2`` [m/s2]: a further upper
    bound (the alignment with a chosen gap, ``cosim.control.gaps``), never below ``-max_decel``."""
    gaps = leaders(neighbours, ego_length_m, ego_width_m, parameters.lateral_margin_m,
                   merge_horizon_s=parameters.merge_horizon_s, ego_lateral_speed_m_s=ego_lateral_speed_m_s,
                   ego_lateral_shift_m=ego_lateral_shift_m, ego_speed_m_s=speed_m_s)
    acceleration = idm_acceleration(speed_m_s, gaps, parameters)
    if math.isfinite(stop_distance_m):
        acceleration = min(acceleration, stop_acceleration(speed_m_s, stop_distance_m, parameters))
    acceleration = max(-parameters.max_decel_m_s2, min(acceleration, accel_cap_m_s2))
    return max(0.0, speed_m_s + step_s * acceleration)


def stop_acceleration(speed_m_s: float, distance_m: float, parameters: LongitudinalParameters) -> float:
    """Acceleration [m/s2] for a stop ``distance_m`` [m] ahead (a lane end): unconstrained (+inf) until the
    constant deceleration that stops ``lane_end_margin_m`` (m) before it, v^2 / (2 (distance - margin)), reaches
    ``stop_decel_m_s2``; from then on that deceleration (at most ``max_decel_m_s2``). Unlike the IDM's
    standing-leader term, which starts braking some 150 m early at highway speed, this keeps the speed
    over most of an acceleration lane, as merging drivers do."""
    room = distance_m - parameters.lane_end_margin_m
    if room <= 0.0:
        return -parameters.max_decel_m_s2 if speed_m_s > 0.0 else 0.0
    needed = speed_m_s * speed_m_s / (2.0 * room)
    if needed < parameters.stop_decel_m_s2:
        return math.inf
    return -min(needed, parameters.max_decel_m_s2)


def follow_rollout(speed_m_s: float, times_s: np.ndarray, ego_d_m: np.ndarray, ego_length_m: float,
                   ego_width_m: float, others_s_m: np.ndarray, others_d_m: np.ndarray, others_vs_m_s: np.ndarray,
                   others_length_m: np.ndarray, others_width_m: np.ndarray, parameters: LongitudinalParameters,
                   *, max_speed_m_s: float, max_braking_m_s2: float) -> tuple[np.ndarray, np.ndarray]:
    """The ego's predicted (position s [m] from 0, speed [m/s]) at ``times_s`` [s] (from 0) under this
    module's speed controller: the IDM behind every vehicle ahead that overlaps it laterally at that time
    (the ego's offsets ``ego_d_m`` along its plan; the others' predicted ``others_*`` arrays of shape
    (vehicles, times)), its acceleration clipped to [-``max_braking_m_s2``, a_max] (the braking the
    prediction counts on: a conflict that needs harder braking shows as a shrinking gap), the speed to
    [0, ``max_speed_m_s``]. Semi-implicit Euler on the grid of ``times_s``."""
    p = parameters
    times = np.asarray(times_s, dtype=float)
    s, v = np.zeros_like(times), np.zeros_like(times)
    v[0] = max(0.0, speed_m_s)
    reach = 0.5 * (ego_width_m + np.asarray(others_width_m, dtype=float)) + p.lateral_margin_m
    half_lengths = 0.5 * (ego_length_m + np.asarray(others_length_m, dtype=float))
    for k in range(len(times) - 1):
        speed = float(v[k])
        leader_gaps = ()
        if len(reach):
            ahead = (others_s_m[:, k] > s[k]) & (np.abs(others_d_m[:, k] - ego_d_m[k]) < reach)
            if ahead.any():
                leader_gaps = zip((others_s_m[ahead, k] - s[k] - half_lengths[ahead]).tolist(),
                                  others_vs_m_s[ahead, k].tolist())
        acceleration = max(-max_braking_m_s2, min(p.max_accel_m_s2, idm_acceleration(speed, tuple(leader_gaps), p)))
        dt = times[k + 1] - times[k]
        v[k + 1] = min(max(0.0, speed + acceleration * dt), max(max_speed_m_s, v[0]))
        s[k + 1] = s[k] + 0.5 * (speed + v[k + 1]) * dt
    return s, v


__all__ = ["Leader", "LongitudinalParameters", "cah_acceleration", "follow_rollout", "idm_acceleration", "leaders", "next_speed",
           "stop_acceleration"]
