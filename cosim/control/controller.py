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
  minimum car-following TTC (:mod:`cosim.control.plan_safety`: obstacles predicted at constant
  acceleration, the ego driven along the plan by its speed controller) is below ``T_safe`` +
  ``accept_margin_s`` somewhere over the plan and ``check_after_s`` beyond, or the new follower would have
  to brake harder than ``gaps.safe_braking_m_s2``, or a change out of an ending lane would need braking
  harder than ``stop_decel_m_s2``. Keep the lane, retry later (every ``gap_retry_interval_s``).
* ``lane_change``: follow the plan to the next lane towards the mission lane (one lane per manoeuvre).
  Replan every ``replan_interval_s`` and whenever the current plan's predicted TTC falls below ``T_safe``;
  if the replanned change is unsafe too and the ego's centre has not yet left the reference lane, the
  return to the reference lane centre is planned as well and the one with the larger minimum TTC is taken.
* ``abort``: following such a return plan; the given-up change starts again from the present lateral state
  as soon as it is acceptable again (where the lane the abort returns to ends, also at rest).
* ``recentre``: following a plan back to the centre of the current lane, made when the ego is off it
  without a plan (a change that ended on a junction's internal lane, which holds the lateral position).
* ``hold``: the running plan's clock (:mod:`cosim.control.plan_clock`) slows down with the speed (rate
  v / ``CREEP_SPEED_M_S``) and stops at rest, so the ego keeps its lateral position, while it drives slower
  than ``CREEP_SPEED_M_S`` (SUMO turns a body that moves sideways at rest across the road; below
  ``MIN_PLANNING_SPEED_M_S`` it cannot replan either, e.g. queued at the end of an acceleration lane); the
  clock also stops for a vehicle alongside on the side the ego moves to.

A :class:`cosim.errors.PlanningError` from the planner is a *fallback*: when starting a change the ego keeps
its lane (``keep`` this step, retry later); during a change it continues the plan it has. Both are counted
in ``planner_fallbacks`` and flagged in the step's ``planner_fallback`` column.

This module decides; its parts live beside it: the settings (:mod:`cosim.control.controller_parameters`),
the plan followed (:mod:`cosim.control.active_plan`) and its clock (:mod:`cosim.control.plan_clock`), the
manoeuvre durations (:mod:`cosim.control.lateral_timing`), the plan's TTC check
(:mod:`cosim.control.plan_safety`), the speed command (:mod:`cosim.control.speed_command`) and the logged
row (:mod:`cosim.control.step_log`).
"""

from __future__ import annotations

import math
from dataclasses import replace

from cosim.control.active_plan import ActivePlan, inside_time_s
from cosim.control.controller_parameters import ControllerParameters, loop_planner_parameters
from cosim.control.gaps import GapChoice, alignment_acceleration, choose_gap, follower_braking
from cosim.control.lateral_timing import (LANE_END_CHANGE_MARGIN_M, ROOM_SHARE, bounded_duration_s,
                                          feasible_duration_s, room_limited_duration_s)
from cosim.control.longitudinal import HeadwayRelaxation, LongitudinalParameters, idm_acceleration, leaders
from cosim.control.mission import LaneMission, Mission, route_lane
from cosim.control.perception import AccelerationFilter, perceive, usable
from cosim.control.plan_clock import CREEP_SPEED_M_S, PlanClock
from cosim.control.plan_safety import plan_ttc, predicted_min_ttc
from cosim.control.speed_command import exit_too_short, limits_ahead_cap, speed_command
from cosim.control.step_log import ego_row
from cosim.control.styles import StyleRuntime, candidate_path
from cosim.errors import PlanningError
from cosim.planning import EgoState, ObstacleState, PlanRequest, lane_change, make_planner
from cosim.planning.base import Planner
from cosim.planning.trajectory import Trajectory
from cosim.sumo.kernel import NeighbourState, SimulationKernel, VehicleState, lane_centre_offset

RECENTRE_TOLERANCE_M = 0.05  # [m] without a plan, an ego further than this from its lane centre re-centres
INSIDE_MIN_TOLERANCE_M = 0.2  # [m] smallest tolerance of "the body is inside the target lane" (narrow lanes)
LANE_WIDTH_FALLBACK_M = 3.2  # [m] lane width assumed when no normal edge is known
FITTING_PLANNER = "quintic"  # the closed-form rest-to-rest quintic: exactly the requested duration
MIN_PLANNING_SPEED_M_S = 0.5  # [m/s] below this the ego does not start or replan a lateral manoeuvre (except
#                               to leave a lane that ends: a stuck merger plans as if at this speed)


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
        self._clock = PlanClock()  # the running plan's clock rate and the last commanded lateral moves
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
        aborting = self._plan is not None and self._plan.aborting
        reference_end = self._reference_lane_end(vehicle, lane_ends) if aborting else math.inf
        # an abort back into an ending lane stops for that lane's end already from the lane it left
        lane_end = min(lane_end, reference_end)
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
        elif on_road and aborting:
            # an abort is a bounded manoeuvre back to the lane it left (never replanned), but it gives way to
            # a new attempt as soon as the gap it left is acceptable again ("hold" never lasts while a gap
            # is open), also when its centre is still beyond the line; at a lane end even at rest, as a
            # zipper merge (the end of the lane it returns to: stopped there straddling the line, measured on
            # a 104 m acceleration lane, it never tried again while its centre was in the other lane)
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
        # [m] to the junction the ego's lane continues into: 0 on its internal lane; an ending lane's end is a
        # manoeuvre's exit point, not a junction to cross
        on_junction = vehicle.edge_id.startswith(":")
        junction_m = math.inf
        if self._plan is not None and not lane_ending:
            junction_m = 0.0 if on_junction else kernel.distance_to_lane_end_m(ego_id)
        if self._plan is not None and not replanned:
            self._advance_clock(vehicle, neighbours, now, dt, slowest, junction_m)
        else:
            self._clock.rate = 1.0  # a new plan starts from the executed lateral state at full rate
            if self._plan is not None:  # but not into a car beside (a plan replanned every step would never
                # be checked otherwise)
                self._advance_clock(vehicle, neighbours, now, dt, slowest, junction_m, fresh=True)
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
        # the commanded move of the coming step; on a junction's internal lane the kernel holds the lateral
        # position, so none (the plan's clock stops there, PlanClock.advance)
        self._clock.record_move(d_next - offset if math.isfinite(offset) else 0.0 if on_junction else d_next - plan_d)
        fallback = fallback or self._fell_back
        if fallback:
            self.planner_fallbacks += 1
        row = self._row(vehicle, now, offset, asked_d, replanned, fallback)
        self.rows.append(row)
        return row

    def _advance_clock(self, vehicle: VehicleState, neighbours: tuple[NeighbourState, ...], now: float, dt: float,
                       slowest: float, junction_m: float, *, fresh: bool = False) -> None:
        """Run the plan's clock for the coming step (:meth:`PlanClock.advance`: slower below creep speed
        ``slowest`` [m/s], from rest at a lane's very end, stopped or slowed for a car alongside, stopped on
        and before the junction ``junction_m`` [m] ahead, within the planner's lateral jerk bound); the
        state is ``hold`` while it holds the ego's lateral position."""
        assert self._plan is not None
        if self._clock.advance(self._plan, vehicle, neighbours, now, dt, slowest,
                               self.parameters.planner.max_lat_jerk_m_s3, fresh=fresh, junction_m=junction_m):
            self.state = "hold"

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
        horizon (:meth:`PlanClock.planned_shift`); ``None`` without a plan."""
        return self._clock.planned_shift(self._plan, now, horizon_s)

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
        """Speed [m/s] for the next step (:func:`cosim.control.speed_command.speed_command`): the IDM at the
        desired speed ``speed_limit_factor`` x the lane's limit (capped by ``longitudinal.desired_speed_m_s``),
        the stop before the end of an ending lane ``lane_end`` [m] ahead, the alignment with the chosen gap
        while ``waiting``, and the cap and creep of a change out of an ending lane."""
        p, plan = self.parameters, self._plan
        longitudinal = self._longitudinal_now  # this step's, from command()
        exit_room, inside = math.inf, 0.0
        if plan is not None and not plan.aborting and math.isfinite(plan.exit_by_m):
            exit_room = plan.exit_by_m - vehicle.distance_m
            inside = plan.inside_time_s(now, self._inside_tolerance(vehicle))
        cap = alignment_acceleration(self.gap_choice, vehicle.speed_m_s, p.gaps) if waiting else math.inf
        limits_cap = limits_ahead_cap(self.kernel, self.mission.ego_id, vehicle.speed_m_s,
                                      desired_speed_m_s=p.longitudinal.desired_speed_m_s,
                                      speed_limit_factor=p.speed_limit_factor,
                                      limit_decel_m_s2=longitudinal.limit_decel_m_s2)
        return speed_command(vehicle, neighbours, longitudinal, self.kernel.step_length_s, lane_end_m=lane_end,
                             exit_room_m=exit_room, inside_s=inside, accel_cap_m_s2=cap,
                             free_accel_m_s2=self._free_accel_m_s2,
                             lateral_shift_m=self._planned_shift(now, longitudinal.merge_horizon_s),
                             limits_cap_m_s=limits_cap)

    def _longitudinal(self, vehicle: VehicleState) -> LongitudinalParameters:
        """The speed controller's parameters with the desired speed of the ego's lane now: its limit times
        ``speed_limit_factor``, capped by ``longitudinal.desired_speed_m_s``."""
        p = self.parameters
        desired = min(p.longitudinal.desired_speed_m_s,
                      p.speed_limit_factor * self.kernel.speed_limit_m_s(vehicle.vehicle_id))
        return replace(p.longitudinal, desired_speed_m_s=desired)

    def _exit_too_short(self, vehicle: VehicleState, trajectory: Trajectory, target_d: float, room_m: float) -> bool:
        """Whether a change out of an ending lane ``room_m`` [m] before its exit point would brake harder than
        ``stop_decel_m_s2`` this step (:func:`cosim.control.speed_command.exit_too_short`)."""
        return exit_too_short(vehicle.speed_m_s, trajectory, target_d, room_m, self._inside_tolerance(vehicle),
                              self._longitudinal_now.stop_decel_m_s2, self.kernel.step_length_s)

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
        """(lateral speed [m/s], lateral acceleration [m/s2]) the ego executes now, for a plan made now
        (:meth:`PlanClock.lateral_state`)."""
        planner = self.parameters.planner
        return self._clock.lateral_state(self._plan, vehicle, now, self.kernel.step_length_s,
                                         planner.max_lat_jerk_m_s3, planner.max_lat_acc_m_s2)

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
        lanes (:meth:`ActivePlan.move_to_edge`). The new reference lane is the one the ego's centre is in;
        the plan's offsets shift so that it continues from where the ego is, and its target and origin snap
        to the nearest lane centres of the new edge (the next :meth:`_maybe_replan` then replans in the new
        frame)."""
        plan = self._plan
        assert plan is not None
        now = self.kernel.time_s
        reference = vehicle.lane_index
        shift = self.kernel.offset_from_lane(self.mission.ego_id, reference) - plan.d_at(now)
        widths = self.kernel.lane_widths(vehicle.edge_id)
        centres = [lane_centre_offset(widths, reference, lane) for lane in range(len(widths))]
        plan.move_to_edge(vehicle.edge_id, reference, shift, centres)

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
