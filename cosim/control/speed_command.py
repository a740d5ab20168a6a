"""The ego's speed command for the next step: the IDM-like speed controller (:mod:`cosim.control.longitudinal`)
with the stop before the end of an ending lane, the speed cap of a change out of such a lane, the creep of
that change at (almost) rest, the alignment with a chosen gap and the lower speed limits ahead.

Units: speeds [m/s], accelerations [m/s2] (decelerations >= 0), distances [m] along the ego's route ahead of
its front bumper (a lane's end) or of the odometer (a plan's exit point), plan time [s], the step ``dt`` [s].
"""

from __future__ import annotations

import math
from dataclasses import replace

from cosim.control.active_plan import inside_time_s
from cosim.control.lateral_timing import LANE_END_CHANGE_MARGIN_M
from cosim.control.longitudinal import LongitudinalParameters, next_speed
from cosim.control.plan_clock import CREEP_SPEED_M_S
from cosim.planning.trajectory import Trajectory
from cosim.sumo.kernel import NeighbourState, SimulationKernel, VehicleState

LATE_STOP_FACTOR = 1.5  # [-] a lane-end stop needing more than this x stop_decel_m_s2 is moved to the lane end
LIMITS_AHEAD_MARGIN_M = 10.0  # [m] lanes ahead are looked at up to the braking distance at b plus this


def exit_deceleration(speed_m_s: float, room_m: float, inside_s: float) -> float:
    """Constant deceleration [m/s2] (>= 0) with which an ego at ``speed_m_s`` [m/s] covers at most ``room_m``
    [m] (to the exit point of an ending lane) in the ``inside_s`` [s] its plan needs to have the body in the
    target lane; when it would stop before that time, the deceleration that stops it within the room."""
    v = max(speed_m_s, 0.0)
    if inside_s <= 0.0 or v * inside_s <= room_m:
        return 0.0
    if room_m <= 0.0:
        return math.inf
    if 2.0 * room_m / inside_s >= v:
        return 2.0 * (v * inside_s - room_m) / inside_s ** 2
    return v * v / (2.0 * room_m)


def exit_speed_cap(speed_m_s: float, room_m: float, inside_s: float, stop_decel_m_s2: float, dt: float) -> float:
    """Speed cap [m/s] for the next step of a change out of an ending lane ``room_m`` [m] before its exit
    point whose body is inside the target lane after ``inside_s`` [s] of plan time: room / inside (below
    creep speed the plan's clock runs at v / v_creep, so that time is a distance and the cap holds at any
    speed; above it the ego brakes towards it at :func:`exit_deceleration` instead of in one step:
    measured, a resumed change 7.6 m before its exit point cut 4.74 -> 2.54 m/s in one step), and never
    faster than lets it brake at ``stop_decel_m_s2`` to creep speed in time for a creep over the rest (a
    replan may lengthen the inside time; this keeps the braking for it comfortable). Where the room is
    enough at the present speed, the cap is room / inside, so the ego may accelerate up to the speed that
    just fits (a cap at the present speed held an ego merging from the bundled acceleration lane at 20.2 m/s
    for 2 s beside traffic at 24 m/s: time lost where SUMO's driver accelerated at 3 m/s2)."""
    before_creep = room_m - CREEP_SPEED_M_S * inside_s
    braking_cap = math.sqrt(CREEP_SPEED_M_S ** 2 + 2.0 * stop_decel_m_s2 * max(before_creep, 0.0))
    if speed_m_s > CREEP_SPEED_M_S and room_m > 0.0:
        deceleration = exit_deceleration(speed_m_s, room_m, inside_s)
        if deceleration > 0.0:
            return min(max(speed_m_s - deceleration * dt, 0.0), braking_cap)
    return min(room_m / inside_s, braking_cap)


def exit_too_short(speed_m_s: float, trajectory: Trajectory, target_d_m: float, room_m: float,
                   inside_tolerance_m: float, stop_decel_m_s2: float, dt: float) -> bool:
    """Whether a change out of an ending lane (plan ``trajectory`` from plan time 0 to ``target_d_m`` [m],
    the body inside the target lane within ``inside_tolerance_m`` [m] of it), ``room_m`` [m] before its exit
    point, would need braking harder than ``stop_decel_m_s2`` this step to keep to :func:`exit_speed_cap`
    (above creep speed; measured: a change resumed 4.9 m before the exit point at 5.6 m/s cut the speed at
    8 m/s2)."""
    if not math.isfinite(room_m) or speed_m_s <= CREEP_SPEED_M_S:
        return False
    inside = inside_time_s(trajectory, 0.0, target_d_m, inside_tolerance_m)
    if inside <= 0.0:
        return False
    cap = exit_speed_cap(speed_m_s, room_m, inside, stop_decel_m_s2, dt)
    return cap < speed_m_s - stop_decel_m_s2 * dt - 1e-9


def limits_ahead_cap(kernel: SimulationKernel, ego_id: str, speed_m_s: float, *, desired_speed_m_s: float,
                     speed_limit_factor: float, limit_decel_m_s2: float) -> float:
    """Speed cap [m/s] from the lanes ahead with a lower desired speed (``speed_limit_factor`` x the
    limit, capped by ``desired_speed_m_s``, e.g. a junction's turn): the speed from which the ego reaches
    each at the deceleration b = ``limit_decel_m_s2`` (SUMO's passenger-car decel; at the lane-end stop's
    3 m/s2 the ego braked 14 m earlier, and lost 0.79 s against SUMO's driver's 0.47 s at the bundled
    intersection), min_i sqrt(v_i^2 + 2 b d_i) taken at the end of the step (v' = -b dt + sqrt(b^2 dt^2 + v_i^2 + 2 b d_i), so the step's braking is at
    most b); inf when none.
    Without it the desired speed of the present lane held until the turn, where SUMO's right of way
    (speed mode 25) braked the ego at 6 m/s2 (measured on the bundled intersection, every seed at
    400 veh/h/lane; SUMO's own driver brakes there alike)."""
    b = limit_decel_m_s2
    horizon = speed_m_s ** 2 / (2.0 * b) + LIMITS_AHEAD_MARGIN_M
    b_dt = b * kernel.step_length_s
    cap = math.inf
    for distance, limit in kernel.speed_limits_ahead(ego_id, horizon):
        target = min(desired_speed_m_s, speed_limit_factor * limit)
        cap = min(cap, -b_dt + math.sqrt(b_dt * b_dt + target * target + 2.0 * b * max(distance, 0.0)))
    return cap


def speed_command(vehicle: VehicleState, neighbours: tuple[NeighbourState, ...],
                  longitudinal: LongitudinalParameters, dt: float, *, lane_end_m: float, exit_room_m: float,
                  inside_s: float, accel_cap_m_s2: float, free_accel_m_s2: float, lateral_shift_m: float | None,
                  limits_cap_m_s: float) -> float:
    """Speed [m/s] for the next step: the IDM of :mod:`cosim.control.longitudinal` with this step's
    ``longitudinal`` parameters (the desired speed of the ego's lane), the stop before the end of an
    ending lane ``lane_end_m`` [m] ahead (inf: none), the gap alignment's acceleration cap
    ``accel_cap_m_s2`` [m/s2] (inf: none), the cap ``limits_cap_m_s`` of :func:`limits_ahead_cap`, and the
    creep of a change out of an ending lane at (almost) rest. ``exit_room_m`` [m] is the room left to such a
    change's exit point (inf: not such a change) and ``inside_s`` [s] the plan time until its body is inside
    the target lane; ``free_accel_m_s2`` [m/s2] the IDM acceleration without gap alignment this step and
    ``lateral_shift_m`` [m] the ego's planned lateral shift over the merge horizon (the speed model's)."""
    if math.isfinite(lane_end_m) and lane_end_m - longitudinal.lane_end_margin_m \
            < vehicle.speed_m_s ** 2 / (2.0 * LATE_STOP_FACTOR * longitudinal.stop_decel_m_s2):
        # too late to stop ``lane_end_margin_m`` short of the end at LATE_STOP_FACTOR x the stop
        # deceleration (a change out of the lane lifted that stop, then was aborted; the normal approach
        # brakes at the stop deceleration from where it is needed): the stop moves to
        # LANE_END_CHANGE_MARGIN_M short of the end instead of to a point behind the ego (measured:
        # 2.75 -> 0 m/s in one step, 27 m/s2)
        longitudinal = replace(longitudinal, lane_end_margin_m=min(longitudinal.lane_end_margin_m,
                                                                   LANE_END_CHANGE_MARGIN_M))
    changing_out = math.isfinite(exit_room_m) and inside_s > 1e-9  # until the body is inside the target lane
    stop, inside_cap = lane_end_m, math.inf
    if changing_out:
        # leaving an ending lane: the body must be inside the target lane by the exit point (the lane's
        # end less LANE_END_CHANGE_MARGIN_M), so the speed is capped at (distance left) / (plan time
        # until the body is inside); below creep speed the plan's clock runs at v / v_creep, so there
        # that time is a distance, and the cap holds at any speed. The stop at the lane end is lifted.
        inside_cap = exit_speed_cap(vehicle.speed_m_s, exit_room_m, inside_s, longitudinal.stop_decel_m_s2, dt)
        stop = math.inf
    speed = next_speed(vehicle.speed_m_s, neighbours, vehicle.length_m, vehicle.width_m, longitudinal,
                       dt, stop_distance_m=stop, accel_cap_m_s2=accel_cap_m_s2,
                       ego_lateral_speed_m_s=vehicle.lateral_speed_m_s, ego_lateral_shift_m=lateral_shift_m)
    speed = min(speed, max(inside_cap, 0.0), limits_cap_m_s)
    if changing_out and vehicle.speed_m_s <= CREEP_SPEED_M_S + 1e-9:
        speed = min(speed, CREEP_SPEED_M_S)  # creeping stays creeping (plans were checked at that speed)
    if changing_out and speed < CREEP_SPEED_M_S:
        # zipper: a change out of an ending lane started at (almost) rest creeps on, so that its lateral
        # clock runs, as long as no leader is close and the lane end leaves room
        free = free_accel_m_s2 > -longitudinal.comfortable_decel_m_s2
        if free and exit_room_m > 0.0:
            creep = min(CREEP_SPEED_M_S, vehicle.speed_m_s + longitudinal.max_accel_m_s2 * dt,
                        math.sqrt(2.0 * longitudinal.stop_decel_m_s2 * exit_room_m))
            speed = max(speed, creep)
    if changing_out:  # never past the exit point in one step (the Euler update overshoots it)
        speed = min(speed, max(0.0, exit_room_m) / dt)
    elif math.isfinite(lane_end_m):
        speed = min(speed, max(0.0, lane_end_m - longitudinal.lane_end_margin_m) / dt)
    # never harder than the emergency limit (a stop point reached too fast is passed, within the margin)
    return max(speed, vehicle.speed_m_s - longitudinal.max_decel_m_s2 * dt)


__all__ = ["exit_deceleration", "exit_speed_cap", "exit_too_short", "limits_ahead_cap", "speed_command"]
