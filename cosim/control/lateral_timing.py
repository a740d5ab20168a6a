"""How long a lateral manoeuvre takes: durations [s] that keep the planner's comfort bounds and the room
left before the end of an ending lane.

Units: lateral distances [m] across the lane (the sign does not matter), speeds along the lane [m/s],
lateral speed [m/s] and acceleration [m/s2] in the planning lane frame (:mod:`cosim.control.perception`).
A rest-to-rest quintic over T covering D peaks at 5.7735 D / T^2 lateral acceleration.
"""

from __future__ import annotations

import math

import numpy as np

from cosim.planning import EgoState, PlannerParameters

LANE_END_CHANGE_MARGIN_M = 1.0  # [m] during a manoeuvre at a lane end the ego may drive to this short of it
DURATION_STEP_S = 0.25  # [s] a bounded manoeuvre's duration grows in these steps until it keeps the bounds
MAX_DURATION_STEPS = 40  # at most 10 s longer than the nominal
INSIDE_PHASE = 0.64  # [-] phase u of a rest-to-rest quintic at which it has covered 78 % of the way (3.2 m
#                      lane, 1.8 m body: the body is inside the target lane)
ROOM_SHARE = 0.8  # [-] a change out of an ending lane plans to be inside the target lane within this share
#                    of the room left


def feasible_duration_s(nominal_s: float, lateral_distance_m: float, speed_m_s: float,
                        planner: PlannerParameters) -> float:
    """Lane-change duration [s]: the nominal one, lengthened so that the closed-form quintic over it meets
    the lateral-acceleration bound (peak 5.7735 D / T^2) and, at low speed, the curvature bound (peak
    about 5.7735 D / (T v)^2); 10 % headroom for the optimiser."""
    distance = abs(lateral_distance_m)
    by_acceleration = math.sqrt(5.7735 * distance / planner.max_lat_acc_m_s2)
    by_curvature = math.sqrt(5.7735 * distance / planner.max_curvature_1_m) / max(speed_m_s, 1e-3)
    return max(nominal_s, 1.1 * by_acceleration, 1.1 * by_curvature)


def quintic_peaks(distance_m: float, speed_m_s: float, acceleration_m_s2: float,
                  duration_s: float) -> tuple[float, float]:
    """Peak |jerk| [m/s3] and |acceleration| [m/s2] of the quintic from (0, ``speed_m_s``,
    ``acceleration_m_s2``) to (``distance_m``, 0, 0) over ``duration_s`` [s] (101 samples)."""
    t = duration_s
    d, v, a = distance_m, speed_m_s, acceleration_m_s2
    # d(t) = v t + a/2 t^2 + c3 t^3 + c4 t^4 + c5 t^5 with d(T) = D, d'(T) = 0, d''(T) = 0
    c3 = (20 * d - (12 * v * t) - 3 * a * t * t) / (2 * t ** 3)
    c4 = (-30 * d + 16 * v * t + 3 * a * t * t) / (2 * t ** 4)
    c5 = (12 * d - 6 * v * t - a * t * t) / (2 * t ** 5)
    u = np.linspace(0.0, t, 101)
    acc = a + 6 * c3 * u + 12 * c4 * u ** 2 + 20 * c5 * u ** 3
    jerk = 6 * c3 + 24 * c4 * u + 60 * c5 * u ** 2
    return float(np.max(np.abs(jerk))), float(np.max(np.abs(acc)))


def room_limited_duration_s(duration_s: float, lateral_distance_m: float, speed_m_s: float, lane_end_m: float,
                            planner: PlannerParameters) -> float:
    """``duration_s`` [s] of a change out of an ending lane ``lane_end_m`` [m] ahead at ``speed_m_s`` [m/s],
    shortened so that the body is inside the target lane (at phase ``INSIDE_PHASE``) within ``ROOM_SHARE``
    of the room left to the exit point (``LANE_END_CHANGE_MARGIN_M`` short of the end), but never shorter
    than the lateral-acceleration bound allows (curvature yields first: near the end of the lane a tighter
    curve beats standing still)."""
    room = lane_end_m - LANE_END_CHANGE_MARGIN_M
    by_room = ROOM_SHARE * max(room, 0.0) / (INSIDE_PHASE * max(speed_m_s, 1e-3))
    by_acceleration = 1.1 * math.sqrt(5.7735 * abs(lateral_distance_m) / planner.max_lat_acc_m_s2)
    return max(min(duration_s, by_room), by_acceleration)


def bounded_duration_s(lateral_distance_m: float, ego: EgoState, nominal_s: float,
                       planner: PlannerParameters) -> float:
    """Duration [s] of a manoeuvre over ``lateral_distance_m`` [m] from the ego's lateral state: the
    nominal one ``nominal_s`` [s] (a change's nominal duration; an abort uses the short minimum replan
    duration, so that the lateral speed it carries takes it little further), lengthened for the
    lateral-acceleration and curvature bounds (:func:`feasible_duration_s`) and until the closed-form
    quintic from the ego's lateral speed and acceleration to rest keeps the planner's lateral jerk and
    acceleration bounds (:func:`quintic_peaks`), in steps of ``DURATION_STEP_S``."""
    duration = feasible_duration_s(nominal_s, lateral_distance_m, ego.speed, planner)
    for _ in range(MAX_DURATION_STEPS):
        jerk, acceleration = quintic_peaks(lateral_distance_m, ego.lateral_speed, ego.lateral_acceleration,
                                           duration)
        if jerk <= planner.max_lat_jerk_m_s3 and acceleration <= planner.max_lat_acc_m_s2:
            break
        duration += DURATION_STEP_S
    return duration


__all__ = ["INSIDE_PHASE", "LANE_END_CHANGE_MARGIN_M", "ROOM_SHARE", "bounded_duration_s", "feasible_duration_s",
           "quintic_peaks", "room_limited_duration_s"]
