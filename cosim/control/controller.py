"""The per-step ego controller: perceive -> predict -> decide -> plan -> track (DESIGN section 2).

Each step, before the kernel advances, :meth:`EgoController.command` reads the ego and its neighbours,
decides what to do, (re)plans the lateral motion with the chosen planner, sets the speed with the IDM-like
safe-gap controller (:mod:`cosim.control.longitudinal`) and commands the next step through
:meth:`SimulationKernel.track`. One row per step is logged with the ``cosim.schema.EGO_STEP_COLUMNS`` names.

Frames: the tracked point is the one ``SimulationKernel.track`` controls (the odometer ``distance_m`` along
the route, and ``offset_from_lane`` from the *reference lane*: the lane the current manoeuvre started in;
while keeping a lane, the lane the ego is in). Plans are made in the planning lane frame of
:mod:`cosim.control.perception`: ego centre at ``s = 0`` at plan time, ``d`` from the reference lane centre.

Decision rules (states are the ``planner_state`` values):

* ``keep``: the mission lane is reached (or cannot be planned now); hold the centre of the current lane.
* ``yield``: the mission needs a lane change but gap acceptance refused it: the candidate plan's predicted
  car-following TTC against every obstacle (constant-acceleration prediction, ego at constant speed)
  drops below ``T_safe`` somewhere over the plan and ``check_after_s`` beyond. Keep the lane, retry later.
* ``lane_change``: follow the plan to the next lane towards the mission lane (one lane per manoeuvre).
  Replan every ``replan_interval_s`` and whenever the current plan's predicted TTC falls below ``T_safe``;
  if the replanned change is unsafe too and the ego's centre has not yet left the reference lane, the
  return to the reference lane centre is planned as well and the one with the larger minimum TTC is taken.
* ``abort``: following such a return plan.
* ``recentre``: following a plan back to the centre of the current lane, made when the ego is off it
  without a plan (a change that ended on a junction's internal lane, which holds the lateral position).
* ``hold``: the running plan's clock slows down with the speed (rate v / ``CREEP_SPEED_M_S``) and stops at
  rest, so the ego keeps its lateral position, while it drives slower than ``CREEP_SPEED_M_S`` (SUMO turns a body that moves sideways at rest across the road; below
  ``MIN_PLANNING_SPEED_M_S`` it cannot replan either, e.g. queued at the end of an acceleration lane).

A :class:`cosim.errors.PlanningError` from the planner is a *fallback*: when starting a change the ego keeps
its lane (``keep`` this step, retry later); during a change it continues the plan it has. Both are counted
in ``planner_fallbacks`` and flagged in the step's ``planner_fallback`` column.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from cosim.control.controller_parameters import ControllerParameters, loop_planner_parameters
from cosim.control.gaps import GapChoice, alignment_acceleration, choose_gap, follower_braking
from cosim.control.lateral_timing import (LANE_END_CHANGE_MARGIN_M, ROOM_SHARE, bounded_duration_s,
                                          feasible_duration_s, room_limited_duration_s)
from cosim.control.longitudinal import HeadwayRelaxation, LongitudinalParameters, idm_acceleration, leaders, next_speed
from cosim.control.mission import LaneMission, Mission, route_lane
from cosim.control.perception import AccelerationFilter, footprint, perceive, usable
from cosim.control.plan_safety import plan_ttc, predicted_min_ttc
from cosim.control.step_log import ego_row
from cosim.control.styles import StyleRuntime, candidate_path
from cosim.errors import PlanningError
from cosim.planning import EgoState, ObstacleState, PlanRequest, lane_change, make_planner
from cosim.planning.base import Planner
from cosim.planning.trajectory import Trajectory
from cosim.sumo.kernel import NeighbourState, SimulationKernel, VehicleState, lane_centre_offset

RECENTRE_TOLERANCE_M = 0.05  # [m] without a plan, an ego further than this from its lane centre re-centres
CREEP_SPEED_M_S = 1.0  # [m/s] below this a running lateral plan is paused ("hold")
LATE_STOP_FACTOR = 1.5  # [-] a lane-end stop needing more than this x stop_decel_m_s2 is moved to the lane end
LIMITS_AHEAD_MARGIN_M = 10.0  # [m] lanes ahead are looked at up to the braking distance at b plus this
AT_END_ROOM_M = 2.0  # [m] closer than this to the exit point of an ending lane a change out runs from rest
STANDSTILL_LATERAL_SPEED_M_S = 0.2  # [m/s] peak lateral speed of a change out of an ending lane at rest
STOP_PROFILE_SHARE = 0.7  # [-] of the continuous-time jerk-limited stop's peak deceleration (_lateral_stop_rate)
STOP_SIMULATION_STEPS = 200  # the simulated lateral stop (lateral_stop) gives up after this many steps
SIDESWIPE_LOOKAHEAD_S = 0.5  # [s] a vehicle coming alongside this long after a lateral stop would end counts
RATE_EASE_SHARE = 0.5  # [-] of j dt^3: how much the rise of a plan's clock rate may change per step near rate 1
CLOCK_RATE_ACCEL_M_S2 = 0.5  # [m/s2] lateral acceleration a plan's clock may add per step as its rate rises
INSIDE_MIN_TOLERANCE_M = 0.2  # [m] smallest tolerance of "the body is inside the target lane" (narrow lanes)
LANE_WIDTH_FALLBACK_M = 3.2  # [m] lane width assumed when no normal edge is known
LATERAL_CLEARANCE_M = 0.3  # [m] the lateral motion pauses rather than come closer to a vehicle alongside
FITTING_PLANNER = "quintic"  # the closed-form rest-to-rest quintic: exactly the requested duration
JUNCTION_JERK_SHARE = 5.0 / 6.0  # [-] of j dt^3: a replan starts from the plan's state if its first move keeps
#                                  the third difference within this (a plan at its bound j: 5/6 j dt^3)
MIN_PLANNING_SPEED_M_S = 0.5  # [m/s] below this the ego does not start or replan a lateral manoeuvre (except
#                               to leave a lane that ends: a stuck merger plans as if at this speed)


@dataclass
class ActivePlan:
    """A lateral plan being followed: made at kernel time ``start_time_s`` [s] on edge ``edge_id``, offsets
    from the centre of lane ``reference_lane_index`` plus ``shift_m`` [m] (non-zero after the ego crossed
    onto another edge, whose lanes are numbered differently: :meth:`EgoController._remap_plan`), ending at
    ``target_d_m`` [m]; ``origin_d_m`` [m] is the centre of the lane the manoeuvre left (where an abort goes)."""

    trajectory: Trajectory
    start_time_s: float
    reference_lane_index: int
    target_d_m: float
    last_replan_s: float
    edge_id: str = ""
    shift_m: float = 0.0
    origin_d_m: float = 0.0
    given_up_d_m: float | None = None  # [m] an abort's: the target of the change it gave up (to resume)
    exit_by_m: float = math.inf  # [m] odometer by which a change out of an ending lane must have the body
    #                              in the target lane (the lane's end less LANE_END_CHANGE_MARGIN_M)
    _peak_lateral_speed: float | None = field(default=None, init=False, repr=False)

    @property
    def aborting(self) -> bool:
        return self.target_d_m == self.origin_d_m

    def d_at(self, time_s: float) -> float:
        return float(self.trajectory.d(time_s - self.start_time_s)) + self.shift_m

    def lateral_state_at(self, time_s: float) -> tuple[float, float]:
        t = time_s - self.start_time_s
        return float(self.trajectory.d(t, 1)), float(self.trajectory.d(t, 2))

    @property
    def peak_lateral_speed(self) -> float:
        """[m/s] the plan's largest |d'(t)| (101 samples)."""
        if self._peak_lateral_speed is None:
            times = np.linspace(0.0, self.trajectory.end_time, 101)
            self._peak_lateral_speed = float(np.max(np.abs(np.asarray(self.trajectory.d(times, 1), dtype=float))))
        return self._peak_lateral_speed

    @property
    def standstill_rate(self) -> float:
        """Clock rate [-] at which the plan's peak lateral speed is STANDSTILL_LATERAL_SPEED_M_S (at most 1):
        a constant rate stretches the plan in time, so the motion stays as smooth as the plan."""
        peak = self.peak_lateral_speed
        return 1.0 if peak <= STANDSTILL_LATERAL_SPEED_M_S else STANDSTILL_LATERAL_SPEED_M_S / peak

    def remaining_s(self, time_s: float) -> float:
        return self.trajectory.end_time - (time_s - self.start_time_s)

    def inside_time_s(self, time_s: float, tolerance_m: float) -> float:
        """Plan time [s] from ``time_s`` until the offset is within ``tolerance_m`` [m] of the target (the
        body inside the target lane when the tolerance is half the lane width less half the body's)."""
        return inside_time_s(self.trajectory, time_s - self.start_time_s, self.target_d_m - self.shift_m,
                             tolerance_m)


def inside_time_s(trajectory: Trajectory, from_s: float, target_d_m: float, tolerance_m: float) -> float:
    """Plan time [s] from plan time ``from_s`` until d(t) is within ``tolerance_m`` [m] of ``target_d_m``
    (41 samples to the plan's end); the time to the end if it never is."""
    end = max(trajectory.end_time, from_s)
    times = np.linspace(from_s, end, 41)
    inside = np.abs(np.asarray(trajectory.d(times), dtype=float) - target_d_m) <= tolerance_m
    return float(times[np.argmax(inside)] - from_s) if inside.any() else end - from_s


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


def lateral_stop(last_m: float, before_m: float, dt: float, jerk_m_s3: float) -> tuple[float, float, float]:
    """(time [s], distance [m], first move [m]) of the lateral stop :meth:`EgoController._lateral_stop_rate`
    makes after commanded moves ``last_m`` and ``before_m`` [m] (the latest first, positive towards the side
    it moves to), step by step: the acceleration towards rest falls by at most ``jerk_m_s3`` dt per step to
    at most STOP_PROFILE_SHARE x sqrt(2 j v). An ego still accelerating sideways covers more than the
    closed-form estimate of :meth:`EgoController._sideswipe_risk` (half its speed times 2 sqrt(v / j) /
    STOP_PROFILE_SHARE): at 1.3 m/s and +1.5 m/s2, 0.94 m against 0.86 m."""
    last, before = max(last_m, 0.0), before_m
    time_s = distance_m = 0.0
    first = None
    for _ in range(STOP_SIMULATION_STEPS):
        if last <= 0.0:
            break
        speed = last / dt
        towards = max((last - before) / dt ** 2 - jerk_m_s3 * dt,
                      -STOP_PROFILE_SHARE * math.sqrt(2.0 * jerk_m_s3 * speed))
        last, before = max(0.0, speed + towards * dt) * dt, last
        first = last if first is None else first
        time_s += dt
        distance_m += last
    return time_s, distance_m, 0.0 if first is None else first


class EgoController:
    """Controls one ego vehicle through a :class:`SimulationKernel` (see the module docstring).

    ``planner`` is a planner name of ``cosim.planning.PLANNERS`` (built with ``parameters.planner``) or a
    ready :class:`Planner`. Call :meth:`command` before every ``kernel.step()``, or :meth:`step` for both.
    """

    def __init__(self, kernel: SimulationKernel, planner: str | Planner, parameters: ControllerParameters,
                 mission: Mission) -> None:
        self.kernel = kernel
        self.parameters = parameters
        self.mission = mission
        self.planner = make_planner(planner, loop_planner_parameters(parameters)) if isinstance(planner, str) \
            else planner
        # out of an ending lane a plan must bring the body into the target lane before the end; when the
        # planner's own plan (it may stretch the duration) does not, the closed-form quintic is used
        self._fitting_planner = make_planner(FITTING_PLANNER, parameters.planner)
        self.rows: list[dict[str, object]] = []
        self.last_neighbours: tuple[NeighbourState, ...] = ()
        self.last_plan_ttc_s = math.inf
        self.neighbours_dropped = 0  # neighbour observations with a non-finite state, ignored (perception.usable)
        self.planner_fallbacks = 0
        self.plans_made = 0
        self.state = "keep"
        self._plan: ActivePlan | None = None
        self._taken_over = False
        self._respecting = False
        self._free_accel_m_s2 = 0.0  # [m/s2] the IDM acceleration without gap alignment, this step
        self._longitudinal_now = parameters.longitudinal  # the speed controller's parameters this step
        self._relaxation = HeadwayRelaxation()            # its desired headway after a closer leader appears
        self._clock_rate = 1.0  # [-] rate of the plan's clock in the last step (_advance_clock)
        self._rate_rise = 0.0  # [-] the change of that rate in the last step
        self._moves = (0.0, 0.0)  # [m] the lateral moves commanded in the last two steps, the latest first
        self._fell_back = False
        self._ego_ceiling_m_s = math.inf  # [m/s] the fastest the ego will drive over a plan, this step
        self._acceleration_filter = AccelerationFilter(parameters.acceleration_filter_s)
        self._accelerations: dict[str, float] = {}
        self._next_gap_try_s = -math.inf
        self._asking = False  # the ego asked SUMO's drivers for a gap last step (kernel.ask_for_gap)
        self.gap_choice: GapChoice | None = None  # the gap chosen this step while waiting (None: none)
        # driving styles (cosim/control/styles.py): each style's planners built when first used
        self.styles = StyleRuntime(parameters, lambda styled: (
            make_planner(planner, loop_planner_parameters(styled)) if isinstance(planner, str)
            else type(planner)(loop_planner_parameters(styled)), make_planner(FITTING_PLANNER, styled.planner)))

    @property
    def t_safe_s(self) -> float:
        return self.parameters.planner.t_safe_s

    @property
    def mission_success(self) -> bool:
        return self.mission.accomplished

    @property
    def mission_time_s(self) -> float | None:
        """Kernel time [s] at which the mission was accomplished (None: not yet)."""
        return self.mission.accomplished_at_s

    def step(self) -> dict[str, object]:
        """:meth:`command`, then advance the kernel one step; returns the logged row."""
        row = self.command()
        self.kernel.step()
        return row

    # --- one step ------------------------------------------------------------------------------------------
    def command(self) -> dict[str, object]:
        """Decide, plan and command the next step; log and return the row of the current state."""
        kernel, ego_id, p = self.kernel, self.mission.ego_id, self.parameters
        if not self._taken_over:
            kernel.take_over(ego_id, max_lateral_speed_m_s=p.max_lateral_speed_m_s)
            self._taken_over = True
        now, dt = kernel.time_s, kernel.step_length_s
        vehicle = kernel.ego_state(ego_id)
        sensed = kernel.neighbours(ego_id, p.neighbour_radius_m)
        neighbours = tuple(n for n in sensed if usable(n))
        self.neighbours_dropped += len(sensed) - len(neighbours)
        self.last_neighbours = sensed
        self._accelerations = self._acceleration_filter.update(neighbours, dt)
        longitudinal = self._longitudinal(vehicle)
        step_leaders = leaders(
            neighbours, vehicle.length_m, vehicle.width_m, longitudinal.lateral_margin_m,
            merge_horizon_s=longitudinal.merge_horizon_s, ego_lateral_speed_m_s=vehicle.lateral_speed_m_s,
            ego_lateral_shift_m=self._planned_shift(now, longitudinal.merge_horizon_s),
            ego_speed_m_s=vehicle.speed_m_s)
        longitudinal = self._relaxation.update(longitudinal, vehicle.speed_m_s, [
            (leader[0], leader[1]) for leader in step_leaders if not getattr(leader, "merging", False)], dt)
        self._longitudinal_now = longitudinal
        self._free_accel_m_s2 = idm_acceleration(vehicle.speed_m_s, step_leaders, longitudinal)
        replanned = fallback = False
        self._fell_back = False  # set by _plan_to when the fitting planner stood in for a failed plan
        lane_ends = kernel.lane_ends(ego_id)
        lane_ending = vehicle.lane_index < len(lane_ends) and math.isfinite(lane_ends[vehicle.lane_index])
        # the fastest the ego will drive over a plan: its desired speed; in an ending lane at creep speed or
        # below, creep speed (a change out of it then creeps until the centre has crossed, see _speed)
        self._ego_ceiling_m_s = longitudinal.desired_speed_m_s
        if lane_ending and vehicle.speed_m_s <= CREEP_SPEED_M_S + 1e-9:
            self._ego_ceiling_m_s = CREEP_SPEED_M_S

        if self._plan is not None and self._plan.remaining_s(now) <= 1e-9:
            self._plan = None
            self.state = "keep"
        if self._plan is not None and not vehicle.edge_id.startswith(":") and vehicle.edge_id != self._plan.edge_id:
            self._remap_plan(vehicle)
        reference = self._plan.reference_lane_index if self._plan else vehicle.lane_index
        offset = kernel.offset_from_lane(ego_id, reference)
        if self._plan is None:
            self.mission.update(now, vehicle, neighbours, lane_ends)
        on_road = not math.isnan(offset)
        target = self.mission.target_lane(vehicle, neighbours, lane_ends) if on_road else None
        self._apply_style(now, vehicle, neighbours, offset, target)  # driving styles (cosim/control/styles.py)
        lane_end = lane_ends[vehicle.lane_index] if lane_ending else math.inf
        if self._plan is not None and self._plan.aborting:
            # an abort back into an ending lane stops for that lane's end already from the lane it left
            lane_end = min(lane_end, self._reference_lane_end(vehicle, lane_ends))
        waiting_for: int | None = None  # the lane the ego waits to change into (it asks SUMO's drivers)
        self.gap_choice = None

        if on_road and self._plan is None and target is not None and vehicle.lane_index != target:
            next_lane = self._next_lane(vehicle, target)
            if next_lane is not None:
                self.gap_choice = self._choose_gap(vehicle, neighbours, offset, next_lane, lane_end)
                if now + 1e-9 >= self._next_gap_try_s and (vehicle.speed_m_s >= MIN_PLANNING_SPEED_M_S or lane_ending):
                    replanned, fallback = self._try_start(vehicle, neighbours, offset, now, next_lane)
                if self._plan is None:
                    waiting_for = next_lane
        elif on_road and self._plan is not None and self._plan.aborting:
            # an abort is a bounded manoeuvre back to the lane it left (never replanned), but it gives way to
            # a new attempt as soon as the gap it left is acceptable again ("hold" never lasts while a gap
            # is open), also when its centre is still beyond the line; at a lane end even at rest, as a
            # zipper merge (the end of the lane it returns to: stopped there straddling the line, measured on
            # a 104 m acceleration lane, it never tried again while its centre was in the other lane)
            reference_end = self._reference_lane_end(vehicle, lane_ends)
            if target is not None and target != self._plan.reference_lane_index or math.isfinite(reference_end):
                replanned, fallback = self._try_resume(vehicle, neighbours, offset, now, reference_end)
        elif on_road and self._plan is not None:
            replanned, fallback = self._maybe_replan(vehicle, neighbours, offset, now)
        elif on_road and self._plan is None and abs(offset) > RECENTRE_TOLERANCE_M \
                and vehicle.speed_m_s >= MIN_PLANNING_SPEED_M_S:
            replanned, fallback = self._recentre(vehicle, neighbours, offset, now)
        speed = self._speed(vehicle, neighbours, lane_end, now, waiting=waiting_for is not None)
        slowest = min(vehicle.speed_m_s, speed)  # [m/s] of now and the coming step
        # logged: the offset the plan asked for now, before its clock moves for the coming step (after it,
        # d_at(now) lags that by the plan's lateral speed x dt x (1 - rate), which read as SUMO placing the
        # ego up to 0.05 m beyond the commanded offset in creeping changes; SUMO executes it exactly)
        asked_d = self._plan.d_at(now) if self._plan else 0.0
        if self._plan is not None and not replanned:
            self._advance_clock(vehicle, neighbours, now, dt, slowest)
        else:
            self._clock_rate = 1.0  # a new plan starts from the executed lateral state at full rate
            if self._plan is not None:  # but not into a car beside (a plan replanned every step would never be
                self._advance_clock(vehicle, neighbours, now, dt, slowest, fresh=True)  # checked otherwise)
        if on_road and (waiting_for is not None or self._asking):
            kernel.ask_for_gap(ego_id, waiting_for, discretionary=route_lane(vehicle, lane_ends) is None)
            self._asking = waiting_for is not None

        plan_d = self._plan.d_at(now) if self._plan else 0.0
        d_next = self._plan.d_at(now + dt) if self._plan else self._settle(offset, dt)
        if p.respect_right_of_way_m > 0.0:
            near_junction = not on_road or kernel.distance_to_lane_end_m(ego_id) <= p.respect_right_of_way_m
            if near_junction != self._respecting:
                kernel.respect_right_of_way(ego_id, near_junction)
                self._respecting = near_junction
        kernel.track(ego_id, vehicle.distance_m + speed * dt, d_next, reference)
        self._moves = (d_next - (offset if math.isfinite(offset) else plan_d), self._moves[0])
        fallback = fallback or self._fell_back
        if fallback:
            self.planner_fallbacks += 1
        row = self._row(vehicle, now, offset, asked_d, replanned, fallback)
        self.rows.append(row)
        return row

    def _advance_clock(self, vehicle: VehicleState, neighbours: tuple[NeighbourState, ...], now: float, dt: float,
                       slowest: float, *, fresh: bool = False) -> None:
        """Run the plan's clock at a rate [-] of real time for the coming step (``self._clock_rate``):
        * a car cannot move sideways at (almost) rest (SUMO would pivot its body about the rear): below
          creep speed the rate is v / v_creep (v: the lower of the present and the commanded speed), so
          lateral motion fades out with the speed instead of stopping in one step ("hold");
        * at the very end of an ending lane (within AT_END_ROOM_M of the exit point) a change out of it runs
          at least at the constant rate that keeps its peak lateral speed at STANDSTILL_LATERAL_SPEED_M_S, as
          SUMO's drivers change lanes there from rest (else it could never progress: measured, an ego in
          "hold" 1.1 m before the end of the acceleration lane to the end of the run);
        * a vehicle alongside on the side the ego moves to closer than LATERAL_CLEARANCE_M stops it;
        * one that will be alongside (now or within the time a jerk-limited lateral stop takes, plus
          SIDESWIPE_LOOKAHEAD_S) within that clearance plus the stop's distance slows the lateral motion to
          rest at the planner's jerk bound (:meth:`_lateral_stop_rate`), instead of stopping it in one step
          when it is beside (measured: a creeping change at 1 m/s sideways stopped in one step, 108 m/s3);
        * the rate rises by at most CLOCK_RATE_ACCEL_M_S2 x dt / (the plan's peak lateral speed) per step, so
          that leaving a hold adds at most that lateral acceleration (a rate jumping from 0.16 to 1 within
          0.3 s as the ego drove off was a 1.3 m/s lateral speed in three steps), and eases into rate 1
          within the jerk budget the plan leaves (:meth:`_rate_ease_in`).
        A ``fresh`` plan (made this step from the executed lateral state, which carries the last rate) gets
        only the last three."""
        plan = self._plan
        assert plan is not None
        rate, holding = 1.0, False
        if slowest < CREEP_SPEED_M_S and not fresh:
            rate, holding = max(slowest, 0.0) / CREEP_SPEED_M_S, True
            if not plan.aborting and plan.exit_by_m - vehicle.distance_m < AT_END_ROOM_M:
                rate, holding = max(rate, plan.standstill_rate), False
        rate = min(rate, self._clock_rate + CLOCK_RATE_ACCEL_M_S2 * dt / max(plan.peak_lateral_speed, 1e-6))
        if rate > self._clock_rate:
            rate = min(rate, self._clock_rate + self._rate_ease_in(plan, now, dt))
        risk = self._sideswipe_risk(vehicle, neighbours, now, dt, rate)
        if risk == "beside":
            rate, holding = 0.0, True
        elif risk == "coming":
            rate = min(rate, self._lateral_stop_rate(plan, now, dt))
            holding = holding or rate <= 0.0
        if risk != "beside" and (rate < 1.0 or self._clock_rate < 1.0):
            # a stop for a car beside may be abrupt; every other change of rate is smooth (at rate 1
            # throughout the plan is followed as planned, its own jerk bounded by the planner)
            rate = self._jerk_limited_rate(plan, now, dt, rate)
        if holding:
            self.state = "hold"
        plan.start_time_s += dt * (1.0 - rate)
        self._rate_rise = rate - self._clock_rate
        self._clock_rate = rate

    def _rate_ease_in(self, plan: ActivePlan, now: float, dt: float) -> float:
        """Largest rise [-] of the clock's rate this step: the last rise plus at most b, and no more than lets
        the rate reach 1 with its rise falling by at most b per step (n rises b, 2b, .. cover about
        rise^2 / (2b) + rise / 2). b is the change of rise that moves the ego by RATE_EASE_SHARE of the jerk
        budget the plan leaves at the present rate r, (j - r^3 |plan jerk|) dt^3, at the plan's lateral speed
        v (j: the planner's jerk bound). A rising rate adds the lateral acceleration v dr/dt; arriving at rate 1, where it cannot rise
        further, at full rise took that acceleration away in one step, on top of the plan's own jerk
        (measured: a clock recovering from a stop for a car coming alongside rose 0.943 -> 0.970 -> 0.996 ->
        1 while the plan ran at -6 m/s3: 9.1 m/s3). Where the plan uses all of j the rate stays as it is (a
        constant rate is as smooth as the plan)."""
        t = now - plan.start_time_s
        speed = abs(float(plan.trajectory.d(t, 1)))
        if speed < 1e-6:
            return 1.0
        jerk = self.parameters.planner.max_lat_jerk_m_s3
        budget = max(jerk - self._clock_rate ** 3 * abs(float(plan.trajectory.d(t, 3))), 0.0)
        b = RATE_EASE_SHARE * budget * dt ** 2 / speed
        room = max(1.0 - self._clock_rate, 0.0)
        return min(max(self._rate_rise, 0.0) + b, -0.5 * b + math.sqrt(0.25 * b * b + 2.0 * b * room))

    def _plan_move(self, plan: ActivePlan, now: float, dt: float, rate: float) -> float:
        """[m] the lateral move of the coming step at clock ``rate`` (before the clock is moved)."""
        t = now - plan.start_time_s
        return float(plan.trajectory.d(t + rate * dt)) - float(plan.trajectory.d(t))

    def _rate_for_move(self, plan: ActivePlan, now: float, dt: float, move: float) -> float:
        """The clock rate in [0, 1] whose coming move is ``move`` [m] (bisection: the move grows with the
        rate while the plan moves one way; the nearest end when out of reach)."""
        low, high = 0.0, 1.0
        full = self._plan_move(plan, now, dt, 1.0)
        direction = math.copysign(1.0, full)
        if direction * move <= 0.0:
            return 0.0
        if direction * move >= direction * full:
            return 1.0
        for _ in range(30):
            middle = 0.5 * (low + high)
            if direction * self._plan_move(plan, now, dt, middle) < direction * move:
                low = middle
            else:
                high = middle
        return 0.5 * (low + high)

    def _jerk_limited_rate(self, plan: ActivePlan, now: float, dt: float, rate: float) -> float:
        """``rate`` [-], changed as little as needed for the third difference of the commanded lateral
        positions to stay within j dt^3 (j: the planner's jerk bound): the coming move within j dt^3 of the
        last move plus its change. A rate that rises or falls with the speed or the traffic beside then adds
        no jerk beyond the bound (measured: a clock rate rising from 0.4 to 1 in the last second of a plan
        compressed its braking phase: 9.6 m/s3)."""
        last, before = self._moves
        expected, allowed = 2.0 * last - before, self.parameters.planner.max_lat_jerk_m_s3 * dt ** 3
        move = self._plan_move(plan, now, dt, rate)
        if abs(move - expected) <= allowed:
            return rate
        return self._rate_for_move(plan, now, dt, min(max(move, expected - allowed), expected + allowed))

    def _lateral_stop_rate(self, plan: ActivePlan, now: float, dt: float) -> float:
        """Clock rate [-] for the next step of a lateral stop at the planner's jerk bound j: the lateral
        acceleration towards rest changes by at most j dt per step and is at most STOP_PROFILE_SHARE x
        sqrt(2 j |v|), so it is back at 0 when the speed v is (at the share 1 of continuous time the steps
        overshoot: 12 m/s3 at the last one; 0.7 keeps j for stops from 0.3-1.5 m/s). A stop from v takes
        about 2 sqrt(|v| / j) / STOP_PROFILE_SHARE and covers about half that times |v|. From the commanded
        moves: v = last move / dt, a = (last - the one before) / dt^2."""
        last, before = self._moves
        along = math.copysign(1.0, self._plan_move(plan, now, dt, 1.0))
        magnitude = along * last / dt
        if magnitude <= 0.0:
            return 0.0
        jerk = self.parameters.planner.max_lat_jerk_m_s3
        towards = along * (last - before) / dt ** 2
        towards = max(towards - jerk * dt, -STOP_PROFILE_SHARE * math.sqrt(2.0 * jerk * magnitude))
        return self._rate_for_move(plan, now, dt, along * max(0.0, magnitude + towards * dt) * dt)

    def _apply_style(self, now: float, vehicle: VehicleState, neighbours: tuple[NeighbourState, ...],
                     offset: float, target: int | None) -> None:
        """The driving style in force this step (:mod:`cosim.control.styles`) sets the parameters and planners
        the step decides with; ``adaptive`` picks it from the risk predicted along the running plan, or the
        change to the next lane towards ``target`` the ego waits for, or its present offset; off the road
        (offset NaN) the style stays."""
        if not self.styles.enabled:
            return
        plan, path = self._plan, (lambda t: offset)
        next_lane = self._next_lane(vehicle, target) if target is not None and target != vehicle.lane_index else None
        if plan is not None:
            path = lambda t: plan.d_at(now + t)
        elif next_lane is not None:
            path = candidate_path(offset, lane_centre_offset(self.kernel.lane_widths(vehicle.edge_id),
                                  vehicle.lane_index, next_lane), self.parameters.lane_change_duration_s)
        self.parameters, self.planner, self._fitting_planner = self.styles.at(now, lambda: None if math.isnan(
            offset) else self.styles.risk(perceive(neighbours, offset, self._accelerations), vehicle, path))

    def _planned_shift(self, now: float, horizon_s: float) -> float | None:
        """Lateral displacement [m] of the ego over the next ``horizon_s`` [s] for the speed model's merge
        horizon: its present lateral speed (the plan's, at the clock's rate) extrapolated, but never past the
        plan's end, where it stops (extrapolating beyond it made a car beyond the target lane a leader at a
        negative gap: 9 m/s2 stops). Not the plan's whole displacement over the horizon: that made the
        target-lane leader a leader at the first step of a change, and the ego braked to the IDM's gap behind
        it before moving over (measured: a cooperative merge aborted 0.8 s in, again and again, its follower
        closing in as the ego slowed). ``None`` without a plan (the present lateral speed is extrapolated)."""
        plan = self._plan
        if plan is None:
            return None
        speed = self._clock_rate * plan.lateral_state_at(now)[0]
        remaining = plan.d_at(plan.start_time_s + plan.trajectory.end_time) - plan.d_at(now)
        if speed * remaining <= 0.0:
            return 0.0 if abs(remaining) < 1e-9 or speed == 0.0 else speed * horizon_s
        return math.copysign(min(abs(speed) * horizon_s, abs(remaining)), remaining)

    def _settle(self, offset: float, dt: float) -> float:
        """Offset [m] to command without a plan: the lane centre, approached from a residual ``offset`` [m]
        below ``RECENTRE_TOLERANCE_M`` (a plan that ended on a junction's internal lane) by at most
        j_max dt^3 / 3 per step, so that the executed third difference stays within a third of the planner's
        lateral jerk bound (one step of 0.012 m was 12 m/s3); exactly 0.0 once there (the waiting ego's
        lateral command must be exactly 0 for SUMO's drivers to cooperate, see ``ask_for_gap``)."""
        if not math.isfinite(offset):
            return 0.0
        step = self.parameters.planner.max_lat_jerk_m_s3 * dt ** 3 / 3.0
        return 0.0 if abs(offset) <= step else offset - math.copysign(step, offset)

    def _speed(self, vehicle: VehicleState, neighbours: tuple[NeighbourState, ...], lane_end: float, now: float,
               *, waiting: bool) -> float:
        """Speed [m/s] for the next step: the IDM of :mod:`cosim.control.longitudinal` at the desired speed
        ``speed_limit_factor`` x the lane's limit (capped by ``longitudinal.desired_speed_m_s``), the stop
        before the end of an ending lane, the alignment with the chosen gap while waiting, and the creep of
        a change out of an ending lane at (almost) rest."""
        p, plan = self.parameters, self._plan
        longitudinal = self._longitudinal_now  # this step's, from command()
        if math.isfinite(lane_end) and lane_end - longitudinal.lane_end_margin_m \
                < vehicle.speed_m_s ** 2 / (2.0 * LATE_STOP_FACTOR * longitudinal.stop_decel_m_s2):
            # too late to stop ``lane_end_margin_m`` short of the end at LATE_STOP_FACTOR x the stop
            # deceleration (a change out of the lane lifted that stop, then was aborted; the normal approach
            # brakes at the stop deceleration from where it is needed): the stop moves to
            # LANE_END_CHANGE_MARGIN_M short of the end instead of to a point behind the ego (measured:
            # 2.75 -> 0 m/s in one step, 27 m/s2)
            longitudinal = replace(longitudinal, lane_end_margin_m=min(longitudinal.lane_end_margin_m,
                                                                       LANE_END_CHANGE_MARGIN_M))
        changing_out = plan is not None and not plan.aborting and math.isfinite(plan.exit_by_m)
        inside = plan.inside_time_s(now, self._inside_tolerance(vehicle)) if changing_out else 0.0
        changing_out = changing_out and inside > 1e-9  # until the body is inside the target lane
        dt = self.kernel.step_length_s
        stop, inside_cap = lane_end, math.inf
        if changing_out:
            # leaving an ending lane: the body must be inside the target lane by ``exit_by_m`` (the lane's
            # end less LANE_END_CHANGE_MARGIN_M), so the speed is capped at (distance left) / (plan time
            # until the body is inside); below creep speed the plan's clock runs at v / v_creep, so there
            # that time is a distance, and the cap holds at any speed. The stop at the lane end is lifted.
            room = plan.exit_by_m - vehicle.distance_m
            inside_cap = exit_speed_cap(vehicle.speed_m_s, room, inside, longitudinal.stop_decel_m_s2, dt)
            stop = math.inf
        cap = alignment_acceleration(self.gap_choice, vehicle.speed_m_s, p.gaps) if waiting else math.inf
        speed = next_speed(vehicle.speed_m_s, neighbours, vehicle.length_m, vehicle.width_m, longitudinal,
                           dt, stop_distance_m=stop, accel_cap_m_s2=cap,
                           ego_lateral_speed_m_s=vehicle.lateral_speed_m_s,
                           ego_lateral_shift_m=self._planned_shift(now, longitudinal.merge_horizon_s))
        speed = min(speed, max(inside_cap, 0.0), self._limits_ahead_cap(vehicle, longitudinal))
        if changing_out and vehicle.speed_m_s <= CREEP_SPEED_M_S + 1e-9:
            speed = min(speed, CREEP_SPEED_M_S)  # creeping stays creeping (plans were checked at that speed)
        if changing_out and speed < CREEP_SPEED_M_S:
            # zipper: a change out of an ending lane started at (almost) rest creeps on, so that its lateral
            # clock runs, as long as no leader is close and the lane end leaves room
            room = plan.exit_by_m - vehicle.distance_m
            free = self._free_accel_m_s2 > -longitudinal.comfortable_decel_m_s2
            if free and room > 0.0:
                creep = min(CREEP_SPEED_M_S, vehicle.speed_m_s + longitudinal.max_accel_m_s2 * dt,
                            math.sqrt(2.0 * longitudinal.stop_decel_m_s2 * room))
                speed = max(speed, creep)
        if changing_out:  # never past the exit point in one step (the Euler update overshoots it)
            speed = min(speed, max(0.0, plan.exit_by_m - vehicle.distance_m) / dt)
        elif math.isfinite(lane_end):
            speed = min(speed, max(0.0, lane_end - longitudinal.lane_end_margin_m) / dt)
        # never harder than the emergency limit (a stop point reached too fast is passed, within the margin)
        speed = max(speed, vehicle.speed_m_s - longitudinal.max_decel_m_s2 * dt)
        return speed

    def _limits_ahead_cap(self, vehicle: VehicleState, longitudinal: LongitudinalParameters) -> float:
        """Speed cap [m/s] from the lanes ahead with a lower desired speed (``speed_limit_factor`` x the
        limit, e.g. a junction's turn): the speed from which the ego reaches each at the deceleration b =
        ``stop_decel_m_s2`` (that of the lane-end stop), min_i sqrt(v_i^2 + 2 b d_i) taken at the end of
        the step (v' = -b dt + sqrt(b^2 dt^2 + v_i^2 + 2 b d_i), so the step's braking is at most b); inf
        when none.
        Without it the desired speed of the present lane held until the turn, where SUMO's right of way
        (speed mode 25) braked the ego at 6 m/s2 (measured on the bundled intersection, every seed at
        400 veh/h/lane; SUMO's own driver brakes there alike)."""
        p, b = self.parameters, longitudinal.stop_decel_m_s2
        horizon = vehicle.speed_m_s ** 2 / (2.0 * b) + LIMITS_AHEAD_MARGIN_M
        b_dt = b * self.kernel.step_length_s
        cap = math.inf
        for distance, limit in self.kernel.speed_limits_ahead(self.mission.ego_id, horizon):
            target = min(p.longitudinal.desired_speed_m_s, p.speed_limit_factor * limit)
            cap = min(cap, -b_dt + math.sqrt(b_dt * b_dt + target * target + 2.0 * b * max(distance, 0.0)))
        return cap

    def _sideswipe_risk(self, vehicle: VehicleState, neighbours: tuple[NeighbourState, ...], now: float,
                        dt: float, rate: float = 1.0) -> str | None:
        """``"beside"`` when even the next move of a jerk-limited lateral stop (:func:`lateral_stop`, at most
        the plan's move at the clock ``rate`` [-] chosen so far) brings the ego within ``LATERAL_CLEARANCE_M`` [m] of a vehicle alongside
        (longitudinal overlap of the bodies) on the side it moves to (measured: judged on the plan's own
        move at the full rate, a creeping change whose clock had slowed to 0.6 for that car was stopped in
        one step with 0.345 m to spare, 27.7 m/s3); ``"coming"`` when a vehicle on that side is alongside,
        or will be within the time such a stop takes plus ``SIDESWIPE_LOOKAHEAD_S`` (both at their present
        speeds) while the ego is not yet in its band, closer than that clearance plus the stop's lateral
        distance (the larger of the closed form and :func:`lateral_stop`); else None."""
        plan = self._plan
        assert plan is not None
        move = self._plan_move(plan, now, dt, rate)  # at the clock's rate so far (at most 1)
        if abs(move) < 1e-9:
            return None
        along, jerk = math.copysign(1.0, move), self.parameters.planner.max_lat_jerk_m_s3
        lateral_speed = abs(self._moves[0]) / dt
        stop_s = 2.0 * math.sqrt(lateral_speed / jerk) / STOP_PROFILE_SHARE
        stop_m = 0.5 * lateral_speed * stop_s
        # the stop starting now, from the commanded motion (at rest: none, as the closed form): its time and
        # its first move (never more than the plan's); and the stop after the coming move, whose distance
        # the lateral motion needs if it goes on this step (from rest the plan accelerates towards the car)
        simulated_s, _, first = lateral_stop(along * self._moves[0], along * self._moves[1], dt, jerk)
        stop_s, stopping = max(stop_s, simulated_s), min(abs(move), first)
        stop_m = abs(move) + max(stop_m, lateral_stop(abs(move), along * self._moves[0], dt, jerk)[1])
        horizon = stop_s + SIDESWIPE_LOOKAHEAD_S
        risk = None
        for n in neighbours:
            rel_d, length, width = footprint(n)
            if rel_d * move <= 0.0:
                continue
            clearance = abs(rel_d) - 0.5 * (vehicle.width_m + width)
            half = 0.5 * (vehicle.length_m + length)
            if abs(n.rel_s_m) < half:
                if clearance - stopping < LATERAL_CLEARANCE_M:
                    return "beside"
                if clearance - stop_m < LATERAL_CLEARANCE_M:
                    risk = "coming"
                continue
            if clearance <= 0.0:  # the ego already reaches into its band: stopping there would only leave it
                continue          # in its way (going on or back is the TTC check's decision)
            closing = (vehicle.speed_m_s - n.rel_vs_m_s) * math.copysign(1.0, n.rel_s_m)  # [m/s] > 0: nearer
            if closing > 0.0 and (abs(n.rel_s_m) - half) / closing <= horizon \
                    and clearance - stop_m < LATERAL_CLEARANCE_M:
                risk = "coming"
        return risk

    def _longitudinal(self, vehicle: VehicleState) -> LongitudinalParameters:
        """The speed controller's parameters with the desired speed of the ego's lane now: its limit times
        ``speed_limit_factor``, capped by ``longitudinal.desired_speed_m_s``."""
        p = self.parameters
        desired = min(p.longitudinal.desired_speed_m_s,
                      p.speed_limit_factor * self.kernel.speed_limit_m_s(vehicle.vehicle_id))
        return replace(p.longitudinal, desired_speed_m_s=desired)

    def _exit_too_short(self, vehicle: VehicleState, trajectory: Trajectory, target_d: float, room_m: float) -> bool:
        """Whether a change out of an ending lane, ``room_m`` [m] before its exit point, would need braking
        harder than ``stop_decel_m_s2`` this step to keep to :func:`exit_speed_cap` (above creep speed;
        measured: a change resumed 4.9 m before the exit point at 5.6 m/s cut the speed at 8 m/s2)."""
        if not math.isfinite(room_m) or vehicle.speed_m_s <= CREEP_SPEED_M_S:
            return False
        inside = inside_time_s(trajectory, 0.0, target_d, self._inside_tolerance(vehicle))
        if inside <= 0.0:
            return False
        stop_decel, dt = self._longitudinal_now.stop_decel_m_s2, self.kernel.step_length_s
        cap = exit_speed_cap(vehicle.speed_m_s, room_m, inside, stop_decel, dt)
        return cap < vehicle.speed_m_s - stop_decel * dt - 1e-9

    def _inside_tolerance(self, vehicle: VehicleState) -> float:
        """[m] offset from a lane's centre within which the ego's body is inside the lane (half the lane
        width less half the body's; on an internal edge the narrowest lane of the last normal edge)."""
        edge = vehicle.edge_id if not vehicle.edge_id.startswith(":") else (self._plan.edge_id if self._plan else "")
        widths = self.kernel.lane_widths(edge) if edge else (LANE_WIDTH_FALLBACK_M,)
        return max(0.5 * (min(widths) - vehicle.width_m), INSIDE_MIN_TOLERANCE_M)

    # --- decisions -----------------------------------------------------------------------------------------
    def _ego(self, vehicle, offset: float, lateral: tuple[float, float] = (0.0, 0.0), *,
             lane_ending: bool = False) -> EgoState:
        """The ego as the planner sees it: at least ``MIN_PLANNING_SPEED_M_S``, and in an ending lane at
        least ``CREEP_SPEED_M_S`` (the speed it creeps at while it changes out of it)."""
        floor = CREEP_SPEED_M_S if lane_ending else MIN_PLANNING_SPEED_M_S
        return EgoState(s=0.0, d=offset, speed=max(vehicle.speed_m_s, floor),
                        lateral_speed=lateral[0], lateral_acceleration=lateral[1],
                        length=vehicle.length_m, width=vehicle.width_m)

    def _plan_to(self, ego: EgoState, obstacles: tuple[ObstacleState, ...], target_d: float,
                 duration: float, *, room_m: float = math.inf, inside_tolerance_m: float = 0.0,
                 running: bool = False) -> tuple[Trajectory, float]:
        """Plan to ``target_d`` [m] over ``duration`` [s]; return it with its predicted minimum TTC [s].
        With a finite ``room_m`` [m] (the distance to the exit point of an ending lane), a plan whose body
        would not be inside the target lane (within ``inside_tolerance_m`` of ``target_d``) within
        ``ROOM_SHARE`` of it at the ego's speed is replaced by the closed-form quintic over ``duration``, as
        is a plan the planner cannot make within its comfort bounds there: at the end of the lane, at
        creep speed or at rest, no lane change keeps the curvature bound, and the change out then runs
        time-stretched at a bounded lateral speed (:meth:`_advance_clock`; measured: with the searching
        planner a change resumed at rest 1 m before the exit point failed at every step to the end of the
        run)."""
        request = PlanRequest(ego, lane_change(target_d, duration), obstacles)
        try:
            result = self.planner.plan(request)
        except PlanningError:
            if not math.isfinite(room_m) or self._fitting_planner is self.planner:
                raise
            result = self._fitting_planner.plan(request)
            self._fell_back = True  # counted with this step's fallbacks (command)
        self.plans_made += 1
        trajectory = result.trajectory
        if self.planner.searches and not result.report.feasible:
            # a searching planner found no collision-free candidate: not a plan to drive (a fixed-timing
            # baseline's flag is information only; the TTC check below judges its plan)
            self.last_plan_ttc_s = 0.0
            return trajectory, 0.0
        if math.isfinite(room_m) and ego.speed * inside_time_s(trajectory, 0.0, target_d, inside_tolerance_m) \
                > ROOM_SHARE * room_m:
            trajectory = self._fitting_planner.plan(PlanRequest(ego, lane_change(target_d, duration), obstacles)).trajectory
            self.plans_made += 1
        ttc = self._plan_ttc(trajectory, obstacles, ego, 0.0, running=running)
        self.last_plan_ttc_s = ttc
        return trajectory, ttc

    def _plan_ttc(self, trajectory: Trajectory, obstacles: tuple[ObstacleState, ...], ego: EgoState,
                  start_s: float, d_shift_m: float = 0.0, *, running: bool = False) -> float:
        """Predicted minimum TTC [s] of a plan from plan time ``start_s`` [s] with the ego driven by its speed
        controller at this step's parameters (:func:`cosim.control.plan_safety.plan_ttc`); a ``running``
        change keeps to a share of ``min_gap_m``."""
        p = self.parameters
        return plan_ttc(trajectory, obstacles, ego, start_s, d_shift_m, running=running, min_gap_m=p.min_gap_m,
                        check_after_s=p.check_after_s, check_step_s=p.check_step_s,
                        longitudinal=self._longitudinal_now, max_speed_m_s=self._ego_ceiling_m_s)

    def _next_lane(self, vehicle: VehicleState, target: int) -> int | None:
        """The next lane towards lane ``target`` (one lane per manoeuvre); None when the edge lacks it."""
        next_lane = vehicle.lane_index + (1 if target > vehicle.lane_index else -1)
        return next_lane if 0 <= next_lane < len(self.kernel.lane_widths(vehicle.edge_id)) else None

    def _choose_gap(self, vehicle: VehicleState, neighbours, offset: float, next_lane: int,
                    lane_end: float) -> GapChoice | None:
        """The gap of lane ``next_lane`` to align with (:func:`cosim.control.gaps.choose_gap`)."""
        p = self.parameters
        widths = self.kernel.lane_widths(vehicle.edge_id)
        target_d = lane_centre_offset(widths, vehicle.lane_index, next_lane)
        limit = min(p.longitudinal.desired_speed_m_s,
                    p.speed_limit_factor * self.kernel.speed_limit_m_s(vehicle.vehicle_id))
        duration = feasible_duration_s(p.lane_change_duration_s, target_d - offset,
                                       max(vehicle.speed_m_s, MIN_PLANNING_SPEED_M_S), p.planner)
        return choose_gap(perceive(neighbours, offset, self._accelerations), ego_length_m=vehicle.length_m,
                          ego_speed_m_s=vehicle.speed_m_s, max_speed_m_s=limit, target_d_m=target_d,
                          lane_width_m=widths[next_lane], lane_end_m=lane_end, change_duration_s=duration,
                          parameters=p.gaps)

    def _new_follower_braking(self, vehicle: VehicleState, obstacles: tuple[ObstacleState, ...],
                              target_d: float, lane_width: float) -> float:
        """Deceleration [m/s2] the nearest vehicle behind the ego in the lane centred at ``target_d`` [m]
        must apply once the ego is in front of it (MOBIL's safety criterion, ``cosim.control.gaps``)."""
        behind = [o for o in obstacles if abs(o.d - target_d) < 0.5 * lane_width and o.s <= 0.0]
        if not behind:
            return 0.0
        follower = max(behind, key=lambda o: o.s)
        gap = -follower.s - 0.5 * (vehicle.length_m + follower.length)
        return follower_braking(follower.speed, gap, vehicle.speed_m_s, self.parameters.gaps.follower)

    def _acceptable(self, vehicle: VehicleState, obstacles: tuple[ObstacleState, ...], ttc: float,
                    target_d: float, lane_width: float) -> bool:
        """Gap acceptance of a change plan with predicted minimum TTC ``ttc`` [s]: TTC >= T_safe +
        ``accept_margin_s`` and the new follower need not brake harder than ``gaps.safe_braking_m_s2``."""
        if ttc < self.t_safe_s + self.parameters.accept_margin_s:
            return False
        braking = self._new_follower_braking(vehicle, obstacles, target_d, lane_width)
        return braking <= self.parameters.gaps.safe_braking_m_s2

    def _try_start(self, vehicle, neighbours, offset: float, now: float, next_lane: int) -> tuple[bool, bool]:
        """Gap acceptance for lane ``next_lane``; returns (replanned, fallback)."""
        reference = vehicle.lane_index
        widths = self.kernel.lane_widths(vehicle.edge_id)
        target_d = lane_centre_offset(widths, reference, next_lane)
        lane_ends = self.kernel.lane_ends(vehicle.vehicle_id)
        lane_ending = reference < len(lane_ends) and math.isfinite(lane_ends[reference])
        ego = self._ego(vehicle, offset, lane_ending=lane_ending)
        obstacles = perceive(neighbours, offset, self._accelerations)
        self._next_gap_try_s = now + self.parameters.gap_retry_interval_s
        try:
            duration = feasible_duration_s(self.parameters.lane_change_duration_s, target_d - offset, ego.speed,
                                           self.parameters.planner)
            room = math.inf
            if lane_ending:
                duration = room_limited_duration_s(duration, target_d - offset, ego.speed, lane_ends[reference],
                                                   self.parameters.planner)
                room = lane_ends[reference] - LANE_END_CHANGE_MARGIN_M
            trajectory, ttc = self._plan_to(ego, obstacles, target_d, duration, room_m=room,
                                            inside_tolerance_m=self._inside_tolerance(vehicle))
        except PlanningError:
            self.state = "keep"
            return False, True
        if not self._acceptable(vehicle, obstacles, ttc, target_d, widths[next_lane]) \
                or self._exit_too_short(vehicle, trajectory, target_d, room):
            self.state = "yield"
            return False, False
        exit_by = vehicle.distance_m + lane_ends[reference] - LANE_END_CHANGE_MARGIN_M if lane_ending else math.inf
        self._plan = ActivePlan(trajectory, now, reference, target_d, now, edge_id=vehicle.edge_id,
                                exit_by_m=exit_by)
        self.state = "lane_change"
        return True, False

    def _reference_lane_end(self, vehicle: VehicleState, lane_ends: tuple[float, ...]) -> float:
        """Distance [m] to the end of the running plan's reference lane (the lane an abort returns to) when
        the ego is on that plan's edge; inf if it does not end or there is no plan."""
        plan = self._plan
        if plan is None or plan.edge_id != vehicle.edge_id \
                or plan.reference_lane_index >= len(lane_ends):
            return math.inf
        return lane_ends[plan.reference_lane_index]

    def _try_resume(self, vehicle, neighbours, offset: float, now: float, lane_end: float) -> tuple[bool, bool]:
        """During an abort: resume the change towards the lane it gave up, from the current lateral state,
        when that is acceptable again (with the abort's lane ending ``lane_end`` [m] ahead, finite, even at
        rest); returns (replanned, fallback)."""
        plan, p = self._plan, self.parameters
        assert plan is not None
        lane_ending = math.isfinite(lane_end)
        if now + 1e-9 < self._next_gap_try_s or not (vehicle.speed_m_s >= MIN_PLANNING_SPEED_M_S or lane_ending):
            return False, False
        self._next_gap_try_s = now + p.gap_retry_interval_s
        given_up = plan.given_up_d_m
        if given_up is None:
            return False, False
        obstacles = perceive(neighbours, offset, self._accelerations)
        ego = self._ego(vehicle, offset, self._lateral_state(vehicle, now), lane_ending=lane_ending)
        widths = self.kernel.lane_widths(vehicle.edge_id)
        try:
            duration = bounded_duration_s(given_up - offset, ego, p.lane_change_duration_s, p.planner)
            room = math.inf
            if lane_ending:
                duration = room_limited_duration_s(duration, given_up - offset, ego.speed, lane_end, p.planner)
                room = lane_end - LANE_END_CHANGE_MARGIN_M
            trajectory, ttc = self._plan_to(ego, obstacles, given_up, duration, room_m=room,
                                            inside_tolerance_m=self._inside_tolerance(vehicle))
        except PlanningError:
            return False, True
        lane_width = widths[min(plan.reference_lane_index, len(widths) - 1)]
        if not self._acceptable(vehicle, obstacles, ttc, given_up, lane_width) \
                or self._exit_too_short(vehicle, trajectory, given_up, room):
            return False, False
        exit_by = vehicle.distance_m + lane_end - LANE_END_CHANGE_MARGIN_M if lane_ending else math.inf
        self._plan = ActivePlan(trajectory, now, plan.reference_lane_index, given_up, now,
                                edge_id=plan.edge_id, shift_m=0.0, origin_d_m=plan.origin_d_m, exit_by_m=exit_by)
        self.state = "lane_change"
        return True, False

    def _lateral_state(self, vehicle: VehicleState, now: float) -> tuple[float, float]:
        """(lateral speed [m/s], lateral acceleration [m/s2]) the ego executes now, for a plan made now.

        The plan's state at the rate r its clock ran at in the last step (r v, r^2 a) where the first move a
        plan from it makes continues the commanded moves within JUNCTION_JERK_SHARE of the planner's jerk
        bound j (third difference of the positions, the new plan's own jerk not counted: it adds at most
        j dt^3 / 6); always so while the clock runs at a constant rate (the time-scaled plan is as smooth as
        the plan). Where the rate changed, r^2 a misses the clock's own change, v dr/dt, which is all of the
        deceleration while the clock slows for a car coming alongside (measured: replans from r^2 a started
        at +0.1-0.7 m/s2 where the commanded motion was at -1.5 to -1.9 m/s2, 15.7-22.3 m/s3): then the
        state of the quadratic through the last three commanded positions (a = (last move - the one before)
        / dt^2, speed = last move / dt + a dt / 2), from which the junction's third difference is the new
        plan's own jerk times dt^3 / 6. Its acceleration is kept within the planner's bound and its speed
        never points against the last move (after an abrupt stop for a car beside the quadratic would
        extrapolate backwards)."""
        plan = self._plan
        if plan is None:
            return vehicle.lateral_speed_m_s, 0.0
        rate, dt = self._clock_rate, self.kernel.step_length_s
        speed, acceleration = plan.lateral_state_at(now)
        speed, acceleration = rate * speed, rate * rate * acceleration
        last, before = self._moves
        junction = speed * dt + 0.5 * acceleration * dt ** 2 - (2.0 * last - before)
        if abs(junction) <= JUNCTION_JERK_SHARE * self.parameters.planner.max_lat_jerk_m_s3 * dt ** 3:
            return speed, acceleration
        bound = self.parameters.planner.max_lat_acc_m_s2
        acceleration = min(max((last - before) / dt ** 2, -bound), bound)
        speed = last / dt + 0.5 * acceleration * dt
        if speed * last <= 0.0:
            speed = last / dt
        return speed, acceleration

    def _recentre(self, vehicle, neighbours, offset: float, now: float) -> tuple[bool, bool]:
        """Plan back to the centre of the current lane when the ego is off it without a plan (a change that
        ended on a junction's internal lane, where the lateral position is held); a planner failure falls
        back to moving there directly."""
        ego = EgoState(s=0.0, d=offset, speed=max(vehicle.speed_m_s, MIN_PLANNING_SPEED_M_S),
                       lateral_speed=vehicle.lateral_speed_m_s, length=vehicle.length_m, width=vehicle.width_m)
        p = self.parameters
        try:
            duration = feasible_duration_s(p.min_replan_duration_s, offset, ego.speed, p.planner)
            trajectory, _ttc = self._plan_to(ego, perceive(neighbours, offset, self._accelerations), 0.0, duration)
        except PlanningError:
            return False, True
        self._plan = ActivePlan(trajectory, now, vehicle.lane_index, 0.0, now, edge_id=vehicle.edge_id)
        self.state = "recentre"
        return True, False

    def _maybe_replan(self, vehicle, neighbours, offset: float, now: float) -> tuple[bool, bool]:
        """Replan a running change when due or unsafe, from the lateral state it executes; when the change
        is unsafe and the ego's centre is still in the lane it left, an abort back to that lane's centre is
        planned too and taken if its minimum TTC is larger. Returns (replanned, fallback)."""
        plan, p = self._plan, self.parameters
        assert plan is not None
        obstacles = perceive(neighbours, offset, self._accelerations)
        t_now = now - plan.start_time_s
        remaining = plan.remaining_s(now)
        lane_ending = math.isfinite(plan.exit_by_m)
        ego = self._ego(vehicle, offset, lane_ending=lane_ending)
        current_ttc = self._plan_ttc(plan.trajectory, obstacles, ego, t_now, plan.shift_m, running=True)
        periodic = now - plan.last_replan_s >= p.replan_interval_s - 1e-9 and remaining >= p.min_replan_duration_s
        periodic = periodic or plan.shift_m != 0.0  # a plan carried onto a new edge is redone in its frame
        unsafe = current_ttc < self.t_safe_s
        if not (periodic or unsafe) or vehicle.speed_m_s < MIN_PLANNING_SPEED_M_S:
            return False, False
        ego = self._ego(vehicle, offset, self._lateral_state(vehicle, now), lane_ending=lane_ending)
        destination = plan.target_d_m

        def duration_to(target_d: float) -> float:
            # the time left, but never longer than a fresh change would take: the planner may stretch a
            # request by its largest duration scale, and repeated replans must not compound that
            fresh = feasible_duration_s(p.lane_change_duration_s, target_d - offset, ego.speed, p.planner)
            return min(max(remaining, p.min_replan_duration_s), max(fresh, p.min_replan_duration_s))

        given_up = None
        try:
            trajectory, ttc = self._plan_to(ego, obstacles, destination, duration_to(destination),
                                            room_m=plan.exit_by_m - vehicle.distance_m,
                                            inside_tolerance_m=self._inside_tolerance(vehicle), running=True)
            lane_width = self.kernel.lane_widths(vehicle.edge_id)[plan.reference_lane_index]
            if ttc < self.t_safe_s and abs(offset - plan.origin_d_m) < 0.5 * lane_width:
                back, back_ttc = self._plan_to(ego, obstacles, plan.origin_d_m,
                                               bounded_duration_s(plan.origin_d_m - offset, ego,
                                                                  p.min_replan_duration_s, p.planner))
                if back_ttc > ttc:
                    trajectory, destination, given_up = back, plan.origin_d_m, plan.target_d_m
        except PlanningError:
            plan.last_replan_s = now
            return False, True
        self._plan = ActivePlan(trajectory, now, plan.reference_lane_index, destination, now,
                                edge_id=plan.edge_id, origin_d_m=plan.origin_d_m, given_up_d_m=given_up,
                                exit_by_m=plan.exit_by_m)
        self.state = "abort" if self._plan.aborting else "lane_change"
        return True, False

    def _remap_plan(self, vehicle: VehicleState) -> None:
        """The ego crossed onto edge ``vehicle.edge_id`` during a plan: express the plan in the new edge's
        lanes. The new reference lane is the one the ego's centre is in; the plan's offsets shift so that
        it continues from where the ego is, and its target and origin snap to the nearest lane centres of
        the new edge (the next :meth:`_maybe_replan` then replans in the new frame)."""
        plan = self._plan
        assert plan is not None
        now = self.kernel.time_s
        reference = vehicle.lane_index
        shift = self.kernel.offset_from_lane(self.mission.ego_id, reference) - plan.d_at(now)
        widths = self.kernel.lane_widths(vehicle.edge_id)
        centres = [lane_centre_offset(widths, reference, lane) for lane in range(len(widths))]

        def snap(value: float) -> float:
            return min(centres, key=lambda centre: abs(centre - value))

        plan.shift_m += shift
        plan.target_d_m = snap(plan.target_d_m + shift)
        plan.origin_d_m = snap(plan.origin_d_m + shift)
        if plan.given_up_d_m is not None:
            plan.given_up_d_m = snap(plan.given_up_d_m + shift)
        plan.reference_lane_index, plan.edge_id = reference, vehicle.edge_id

    def plan_preview(self, step_s: float = 0.25) -> tuple[list[float], list[float], float]:
        """The active plan from now to its end, for display: (distance ahead of the ego's centre [m] at its
        current speed, lateral displacement from its current position [m], the plan's last predicted
        minimum TTC [s]); empty lists without a plan."""
        plan = self._plan
        if plan is None or not self.rows:
            return [], [], math.inf
        now = self.kernel.time_s
        speed = float(self.rows[-1]["speed_m_s"])
        remaining = max(plan.remaining_s(now), 0.0)
        count = max(2, int(remaining / step_s) + 1)
        times = [now + remaining * i / (count - 1) for i in range(count)]
        current = plan.d_at(now)
        return ([speed * (t - now) for t in times], [plan.d_at(t) - current for t in times],
                self.last_plan_ttc_s)

    # --- logging -------------------------------------------------------------------------------------------
    def _row(self, vehicle, now: float, offset: float, plan_d: float, replanned: bool,
             fallback: bool) -> dict[str, object]:
        return ego_row(vehicle, now, route_d_m=offset, plan_d_m=plan_d, planner_state=self.state,
                       replanned=replanned, fallback=fallback, driving_style=self.styles.current)


__all__ = ["ActivePlan", "ControllerParameters", "EgoController", "LaneMission", "Mission", "ego_row",
           "feasible_duration_s", "loop_planner_parameters", "predicted_min_ttc"]
