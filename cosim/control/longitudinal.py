"""Longitudinal control: an IDM-like safe-gap speed controller (Treiber, Hennecke & Helbing 2000).

acceleration = a_max [1 - (v / v0)^delta - (s* / s)^2],  s* = s0 + max(0, v T + v dv / (2 sqrt(a_max b)))

with ``s`` the bumper-to-bumper gap to a leader and ``dv = v - v_leader`` the closing speed. The
interaction term is evaluated for every *leader*: a neighbour whose centre is ahead of the ego's centre
and whose lateral extent overlaps the ego's (``|rel_d| < (w_ego + w_other) / 2 + lateral_margin``), so a
straddling ego keeps its gap in both lanes it occupies, or will overlap it within ``merge_horizon_s`` at
the present lateral speeds (a car merging in from another lane, e.g. at a zipper). The most restrictive
leader wins; the result is clipped to [-max_decel, a_max].

``v0`` is the controller's desired speed (``ControllerParameters.speed_limit_factor`` x the lane's limit,
capped by ``desired_speed_m_s``, which may be ``inf``); ``a_max`` defaults to the acceleration of SUMO's
ego vType (``routes/vtypes.add.xml``: ``ego_sumo`` accel 3.0 m/s2), so the two egos want the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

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
    exponent: float = 4.0                # [-] delta
    lateral_margin_m: float = 0.0        # [m] extra lateral extent when deciding who is a leader
    stop_decel_m_s2: float = 3.0         # [m/s2] deceleration at which braking for a lane end begins
    lane_end_margin_m: float = 10.0      # [m] the ego stops this far before a lane end, leaving room to creep
                                         # diagonally into the next lane (a body cannot move sideways at rest)
    merge_horizon_s: float = 2.0         # [s] a neighbour ahead that will overlap the ego laterally within
                                         # this time (at the present lateral speeds) is a leader already

    def __post_init__(self) -> None:
        if not (self.desired_speed_m_s > 0 and not math.isnan(self.desired_speed_m_s)):
            raise ValueError(f"desired_speed_m_s must be positive (inf: no cap), got {self.desired_speed_m_s!r}")
        for name in ("time_headway_s", "max_accel_m_s2", "comfortable_decel_m_s2",
                     "max_decel_m_s2", "exponent", "stop_decel_m_s2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        for name in ("min_gap_m", "lateral_margin_m", "lane_end_margin_m", "merge_horizon_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def leaders(neighbours: Sequence[NeighbourState], ego_length_m: float, ego_width_m: float,
            lateral_margin_m: float = 0.0, *, merge_horizon_s: float = 0.0,
            ego_lateral_speed_m_s: float = 0.0) -> list[tuple[float, float]]:
    """(bumper gap [m], leader speed [m/s]) of every neighbour ahead of the ego that overlaps it laterally
    now or, moving sideways at its present speed relative to the ego's ``ego_lateral_speed_m_s`` [m/s],
    within ``merge_horizon_s`` [s] (the lateral offset is linear in time, so checking both ends suffices
    for "moving towards": the closest approach over the horizon)."""
    found = []
    for n in neighbours:
        if n.rel_s_m <= 0.0:
            continue
        reach = 0.5 * (ego_width_m + n.width_m) + lateral_margin_m
        d_now = float(n.rel_d_m)
        d_later = d_now + (float(n.rel_vd_m_s) - ego_lateral_speed_m_s) * merge_horizon_s
        crosses = d_now * d_later <= 0.0  # passes the ego's centre line within the horizon
        if abs(d_now) >= reach and abs(d_later) >= reach and not crosses:
            continue
        found.append((n.rel_s_m - 0.5 * (ego_length_m + n.length_m), float(n.rel_vs_m_s)))
    return found


def idm_acceleration(speed_m_s: float, leader_gaps: Sequence[tuple[float, float]],
                     parameters: LongitudinalParameters) -> float:
    """IDM acceleration [m/s2] at ``speed_m_s`` behind the given (gap [m], leader speed [m/s]) leaders."""
    p = parameters
    v = max(0.0, speed_m_s)
    free = p.max_accel_m_s2 * (1.0 - (v / p.desired_speed_m_s) ** p.exponent)
    acceleration = free
    root = 2.0 * math.sqrt(p.max_accel_m_s2 * p.comfortable_decel_m_s2)
    for gap, leader_speed in leader_gaps:
        desired_gap = p.min_gap_m + max(0.0, v * p.time_headway_s + v * (v - leader_speed) / root)
        if gap <= 0.0:
            return -p.max_decel_m_s2
        acceleration = min(acceleration, free - p.max_accel_m_s2 * (desired_gap / gap) ** 2)
    return max(-p.max_decel_m_s2, min(p.max_accel_m_s2, acceleration))


def next_speed(speed_m_s: float, neighbours: Sequence[NeighbourState], ego_length_m: float, ego_width_m: float,
               parameters: LongitudinalParameters, step_s: float, *, stop_distance_m: float = math.inf,
               accel_cap_m_s2: float = math.inf, ego_lateral_speed_m_s: float = 0.0) -> float:
    """Speed [m/s] to command for the next step of ``step_s`` [s] (never below 0). ``stop_distance_m`` [m]:
    distance from the front bumper to a point the ego must not pass (the end of a lane that does not
    continue on its route); see :func:`stop_acceleration`. ``accel_cap_m_s2`` [m/s2]: a further upper
    bound (the alignment with a chosen gap, ``cosim.control.gaps``), never below ``-max_decel``."""
    gaps = leaders(neighbours, ego_length_m, ego_width_m, parameters.lateral_margin_m,
                   merge_horizon_s=parameters.merge_horizon_s, ego_lateral_speed_m_s=ego_lateral_speed_m_s)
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


__all__ = ["LongitudinalParameters", "idm_acceleration", "leaders", "next_speed", "stop_acceleration"]
