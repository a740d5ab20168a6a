"""Competence of the controlled ego (issue 14) on the fake kernel: the six failure mechanisms, gap
selection, and decision thresholds that alone decide a start time.

Oracles: closed-form kinematics (constant speeds), the IDM formula, the rest-to-rest quintic
d(t) = D (10u^3 - 15u^4 + 6u^5) (its lateral overlap with a car in the next lane starts at u = 0.4569 for a
3.2 m shift and 1.8 m wide bodies, upright), body overlap of axis-aligned rectangles. Where a threshold
decides, the plan's gaps and TTCs are those of the turned outlines (the controller's check,
cosim.control.outline_check, is the measures' cosim.measures.following, tested against SUMO's FCD
outlines in tests/test_outline_fcd.py), evaluated here on the quintic in closed form. The fake kernel
moves every vehicle at its commanded speed; the tests script the others step by step.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import pytest

from cosim.control import ControllerParameters, EgoController, LaneMission, LongitudinalParameters, MergeMission
from cosim.control.gaps import FollowerModel, GapParameters, choose_gap, follower_braking
from cosim.control.lateral_timing import LANE_END_CHANGE_MARGIN_M
from cosim.control.longitudinal import cah_acceleration, idm_acceleration, leaders, next_speed
from cosim.control.plan_clock import CREEP_SPEED_M_S
from cosim.measures.following import car_following
from cosim.planning import ObstacleState
from cosim.sumo.fake_kernel import FakeKernel, FakeRoad
from cosim.sumo.kernel import NeighbourState, RunOptions

DT_S = 0.1               # [s]
LANE_WIDTH_M = 3.2       # [m]
DURATION_S = 4.0         # [s] nominal lane change
OVERLAP_U = 0.4569       # [-] quintic phase at which |d - 3.2| < 1.8 m (bodies 1.8 m wide) begins
LENGTH_M = 5.0           # [m] every body

Script = Callable[[FakeKernel, float], None]


def road(*, lane_end_m: tuple[tuple[int, float], ...] = (), limit_m_s: float = 50.0) -> FakeKernel:
    kernel = FakeKernel(FakeRoad(length_m=3000.0, lane_end_m=lane_end_m, speed_limit_m_s=limit_m_s))
    kernel.start(RunOptions(step_length_s=DT_S))
    return kernel


def add(kernel: FakeKernel, vehicle_id: str, lane: int, front_m: float, speed_m_s: float) -> None:
    kernel.add_vehicle(vehicle_id, ["road"], depart_lane_index=lane, depart_pos_m=front_m,
                       depart_speed_m_s=speed_m_s)


def controller_parameters(speed_m_s: float, **changes: object) -> ControllerParameters:
    """Desired speed capped at ``speed_m_s`` [m/s] (a free road holds it), 4 s changes."""
    longitudinal = changes.pop("longitudinal", LongitudinalParameters(desired_speed_m_s=speed_m_s))
    return ControllerParameters(longitudinal=longitudinal, lane_change_duration_s=DURATION_S, **changes)


def overlaps(kernel: FakeKernel) -> list[str]:
    ego = kernel.ego_state("ego")
    return [n.vehicle_id for n in kernel.neighbours("ego", 60.0)
            if abs(n.rel_s_m) < 0.5 * (ego.length_m + n.length_m) and abs(n.rel_d_m) < 0.5 * (ego.width_m + n.width_m)]


def drive(controller: EgoController, kernel: FakeKernel, seconds: float, script: Script | None = None,
          ) -> list[str]:
    """Step ``seconds`` [s], calling ``script(kernel, time)`` before each step; every body overlap seen."""
    seen: list[str] = []
    for _ in range(round(seconds / DT_S)):
        if script is not None:
            script(kernel, kernel.time_s)
        controller.step()
        seen += overlaps(kernel)
    return seen


def start_index(controller: EgoController) -> int:
    """Row of the first lane-change start."""
    return next(i for i, row in enumerate(controller.rows) if row["planner_state"] == "lane_change")


def lateral_jerk(controller: EgoController) -> np.ndarray:
    """Third difference of the executed offset from the start lane [m/s3] (fake road: offsets from lane 0)."""
    y = np.array([row["lane_index"] * LANE_WIDTH_M + row["lateral_offset_m"] for row in controller.rows])
    return np.diff(y, 3) / DT_S ** 3


# --- 1 and 4: freeze at a lane end; the lane-end stop at standstill -----------------------------------------

def test_stopped_ego_at_a_lane_end_merges_zipper_style_when_the_queue_moves() -> None:
    """An ego standing 10.5 m before the end of its ending lane beside a queue in the next lane: the queued
    car alongside drives off at t = 3 s, the one behind stays. "hold" must not last while the gap is open:
    the ego starts within 1 s of the gap being acceptable, creeps (never faster than the lane end allows),
    never passes the lane end with its centre in the ending lane, and ends centred in lane 1."""
    lane_end = 500.0
    kernel = road(lane_end_m=((0, lane_end),))
    add(kernel, "ego", 0, lane_end - 10.0, 0.0)
    add(kernel, "alongside", 1, lane_end - 9.0, 0.0)
    add(kernel, "behind", 1, lane_end - 28.0, 0.0)
    kernel.step()

    def script(k: FakeKernel, t: float) -> None:
        k.set_ego_speed("alongside", 5.0 if t >= 3.0 else 0.0)
        k.set_ego_speed("behind", 0.0)

    controller = EgoController(kernel, "quintic", controller_parameters(15.0), MergeMission("ego", edge_id="road"))
    seen = drive(controller, kernel, 30.0, script)
    assert not seen
    states = [row["planner_state"] for row in controller.rows]
    assert set(states[:25]) <= {"keep", "yield"}      # nothing moves while the queue stands
    started = start_index(controller)
    assert 3.0 < controller.rows[started]["time_s"] < 3.0 + 4.0  # the car alongside needs ~3 s to clear
    for row in controller.rows:
        if row["lane_index"] == 0:
            assert row["lane_pos_m"] <= lane_end - LANE_END_CHANGE_MARGIN_M + 1e-6
    assert controller.mission_success and kernel.ego_state("ego").lane_index == 1


def test_abort_at_a_lane_end_resumes_when_the_gap_reopens() -> None:
    """The freeze of issue 14 (ramp, 400 veh/h/lane, seed 7): the ego starts out of its ending lane at low
    speed, a car closes in behind in the target lane, the ego aborts and stops before the lane end. Once
    that car has passed and the lane is free, the ego must resume and merge (before: the abort's clock was
    paused at rest, so it never ended, and a new attempt needed no active plan: "hold" to the end)."""
    lane_end = 500.0
    kernel = road(lane_end_m=((0, lane_end),))
    add(kernel, "ego", 0, lane_end - 45.0, 4.0)
    kernel.step()

    def script(k: FakeKernel, t: float) -> None:
        if abs(t - 1.0) < 1e-9:  # appears 25 m behind, 6 m/s faster: the change becomes unsafe
            add(k, "closing", 1, k.ego_state("ego").lane_pos_m - 25.0, 10.0)
        if "closing" in k.vehicle_ids():
            k.set_ego_speed("closing", 10.0)

    controller = EgoController(kernel, "quintic", controller_parameters(4.0), MergeMission("ego", edge_id="road"))
    seen = drive(controller, kernel, 40.0, script)
    assert not seen
    states = [row["planner_state"] for row in controller.rows]
    assert "abort" in states or "hold" in states
    aborted = next(i for i, s in enumerate(states) if s == "abort")
    resumed = next(i for i in range(aborted, len(states)) if states[i] == "lane_change")
    assert resumed > aborted
    assert controller.mission_success and kernel.ego_state("ego").lane_index == 1
    assert all(row["lane_pos_m"] <= lane_end - LANE_END_CHANGE_MARGIN_M + 1e-6
               for row in controller.rows if row["lane_index"] == 0)


def test_a_change_from_rest_creeps_and_stops_behind_a_queued_car() -> None:
    """Mechanism 4: the lane-end stop was lifted at 0 m/s (0.5 x remaining x speed <= distance), so a change
    started at rest drove diagonally into a queued car. Now the ego creeps (at a speed that lets its centre
    cross the line before the lane end) until its centre has left the ending lane, and never touches the
    stopped car ahead in lane 1."""
    lane_end = 500.0
    kernel = road(lane_end_m=((0, lane_end),))
    add(kernel, "ego", 0, lane_end - 10.0, 0.0)
    add(kernel, "queued", 1, lane_end - 10.0 + 25.0, 0.0)   # rear 20 m ahead of the ego's front
    kernel.step()
    controller = EgoController(kernel, "quintic", controller_parameters(15.0), MergeMission("ego", edge_id="road"))
    seen = drive(controller, kernel, 30.0, lambda k, t: k.set_ego_speed("queued", 0.0))
    assert not seen
    in_ending_lane = [row for row in controller.rows if row["lane_index"] == 0]
    # the speed at which the centre crosses the line before the end: 9 m of room over a change planned at
    # creep speed (duration about 13.6 m x 1.1 / v, crossing half-way): about 1.2 m/s, never a drive
    assert max(row["speed_m_s"] for row in in_ending_lane) <= 1.5 * CREEP_SPEED_M_S
    assert max(row["lane_pos_m"] for row in in_ending_lane) <= lane_end - LANE_END_CHANGE_MARGIN_M + 1e-6
    assert kernel.ego_state("ego").lane_index == 1
    queued, ego = kernel.ego_state("queued"), kernel.ego_state("ego")
    assert queued.lane_pos_m - queued.length_m - ego.lane_pos_m > 0.0


# --- 2: an abort is bounded ---------------------------------------------------------------------------------

def test_abort_is_a_bounded_return_to_the_lane_it_left() -> None:
    """A change starts on a free lane; 1 s later a fast car appears 40 m behind in the target lane. The ego
    aborts: during the abort its offset never exceeds the offset it had then by more than 0.8 m (it
    carries 0.7 m/s and 1.2 m/s2 towards lane 1, which a quintic within 6 m/s3 and 3 m/s2 removes over
    about 3 s, moving on by some 0.7 m), its centre never leaves lane 0 and it is on its way back to lane 0's
    centre when it tries again; the executed lateral jerk stays within the planner's 6 m/s3 bound (before: replanning every step from the current lateral speed drifted an abort 2.7 m)."""
    kernel = road()
    add(kernel, "ego", 0, 100.0, 20.0)
    kernel.step()

    def script(k: FakeKernel, t: float) -> None:
        if abs(t - 1.0) < 1e-9:
            add(k, "fast", 1, k.ego_state("ego").lane_pos_m - 40.0, 34.0)
        if "fast" in k.vehicle_ids():
            k.set_ego_speed("fast", 34.0)

    controller = EgoController(kernel, "quintic", controller_parameters(20.0), LaneMission("ego", 1))
    seen = drive(controller, kernel, 9.0, script)
    assert not seen
    states = [row["planner_state"] for row in controller.rows]
    aborted = states.index("abort")
    resumed = next((i for i in range(aborted, len(states)) if states[i] == "lane_change"), len(states))
    offsets = np.array([row["route_d_m"] for row in controller.rows])
    during = offsets[aborted:resumed]
    assert np.max(during) <= offsets[aborted] + 0.8 and np.max(during) < 0.5 * LANE_WIDTH_M
    assert during[-1] < 0.5 * offsets[aborted]  # on its way back to lane 0's centre when it tries again
    assert np.max(np.abs(lateral_jerk(controller))) <= 6.0 * 1.05
    assert controller.mission_success  # the fast car passed: the change resumed and finished


# --- 3: the zipper: cars merging from another lane are leaders --------------------------------------------

def neighbour(rel_s: float, rel_d: float, speed: float, lateral_speed: float = 0.0) -> NeighbourState:
    return NeighbourState(vehicle_id="n", x_m=0.0, y_m=0.0, heading_rad=0.0, speed_m_s=speed,
                          lateral_speed_m_s=lateral_speed, accel_m_s2=0.0, length_m=LENGTH_M, width_m=1.8,
                          edge_id="road", lane_id="road_1", lane_index=1, lane_pos_m=0.0, lateral_offset_m=0.0,
                          distance_m=0.0, rel_s_m=rel_s, rel_d_m=rel_d, rel_vs_m_s=speed, rel_vd_m_s=lateral_speed)


def test_a_car_merging_in_from_the_next_lane_is_a_leader_before_it_overlaps() -> None:
    """A car 20 m ahead in the next lane (3.2 m left) moving right at 1 m/s overlaps the ego laterally
    (|d| < 1.8 m) after 1.4 s: a merging leader with a 2 s merge horizon, not with 1 s, and not when it
    moves away. Its gap is the one at the start of the overlap: 15 m now, closing at 20 - 15 m/s for 1.4 s,
    8 m; the speed command is the IDM's behind it, braking at most stop_decel_m_s2 (it is a prediction)."""
    merging = neighbour(20.0, 3.2, 15.0, lateral_speed=-1.0)
    assert leaders([merging], LENGTH_M, 1.8, merge_horizon_s=2.0) == [(15.0, 15.0, 0.0, True)]
    assert leaders([merging], LENGTH_M, 1.8, merge_horizon_s=2.0, ego_speed_m_s=20.0) == [
        pytest.approx((15.0 - 5.0 * 1.4, 15.0, 0.0, True))]
    assert leaders([merging], LENGTH_M, 1.8, merge_horizon_s=1.0) == []
    assert leaders([neighbour(20.0, 3.2, 15.0, lateral_speed=+1.0)], LENGTH_M, 1.8, merge_horizon_s=2.0) == []
    parameters = LongitudinalParameters(desired_speed_m_s=25.0, merge_horizon_s=2.0)
    unbounded = idm_acceleration(20.0, [(8.0, 15.0)], parameters)
    assert unbounded < -parameters.stop_decel_m_s2  # a car already in the lane at 8 m: harder braking
    expected = 20.0 + DT_S * max(unbounded, -parameters.stop_decel_m_s2)
    assert next_speed(20.0, [merging], LENGTH_M, 1.8, parameters, DT_S) == pytest.approx(expected, abs=1e-12)
    in_lane = neighbour(13.0, 0.0, 15.0)  # the same gap of 8 m, overlapping now: the IDM's full braking
    assert next_speed(20.0, [in_lane], LENGTH_M, 1.8, parameters, DT_S) == pytest.approx(20.0 + DT_S * unbounded)


def test_a_car_on_a_converging_road_or_oncoming_is_not_a_merging_leader() -> None:
    """A car whose road converges with the ego's (its velocity carries it 5.4 m/s towards the ego's path in
    the ego's frame) but which keeps to its lane (``merge_vd_m_s`` 0: its lane does not join the ego's) is
    no leader; the same car whose lane joins the ego's (``merge_vd_m_s`` = ``rel_vd_m_s``, a zipper) is.
    Measured before: the bundled ramp's ego braked at 9 m/s2 for highway cars beside the ramp, and the
    intersection's ego at 6-9 m/s2 for an oncoming car 24 m to its side."""
    beside = NeighbourState(**{**vars(neighbour(8.7, 13.2, 25.0)), "rel_vd_m_s": -5.8, "merge_vd_m_s": 0.0})
    assert leaders([beside], LENGTH_M, 1.8, merge_horizon_s=2.0) == []
    joining = NeighbourState(**{**vars(beside), "merge_vd_m_s": -5.8})
    assert leaders([joining], LENGTH_M, 1.8, merge_horizon_s=2.0) == [pytest.approx((8.7 - LENGTH_M, 25.0, 0.0, True))]
    unknown = NeighbourState(**{**vars(beside), "merge_vd_m_s": None})  # a kernel that does not say: rel_vd
    assert leaders([unknown], LENGTH_M, 1.8, merge_horizon_s=2.0) == leaders([joining], LENGTH_M, 1.8,
                                                                            merge_horizon_s=2.0)


@pytest.mark.sumo
def test_sumo_kernel_says_which_neighbours_lanes_join_the_egos_path(tmp_path) -> None:
    """On the bundled ramp a highway car beside the ego on the ramp approaches its path in the ego's frame
    (the roads converge) but drives into the next lane: ``merge_vd_m_s`` is its own lateral speed, 0. On a
    zipper (the ramp's lane and the mainline's right lane become one) the ramp car's lane joins the ego's:
    ``merge_vd_m_s`` is ``rel_vd_m_s``."""
    from cosim.sumo.libsumo_kernel import LibsumoKernel
    from cosim.sumo.netbuild import net_file
    from test_wild_networks import ZIPPER_CONNECTIONS, ZIPPER_EDGES, ZIPPER_NODES, build

    def neighbours_after(net, vehicles, steps: int) -> dict[str, NeighbourState]:
        kernel = LibsumoKernel()
        kernel.start(RunOptions(net_file=net, step_length_s=DT_S))
        try:
            for vehicle_id, edges, lane, pos, speed in vehicles:
                kernel.add_vehicle(vehicle_id, edges, depart_lane_index=lane, depart_pos_m=pos, depart_speed_m_s=speed)
            for _ in range(steps):
                kernel.step()
            return {n.vehicle_id: n for n in kernel.neighbours("ego", 100.0)}
        finally:
            kernel.close()

    import sumolib
    ramp = net_file("ramp")
    network = sumolib.net.readNet(str(ramp))
    ramp_lane, highway_lane = network.getLane("ramp_in_0"), network.getLane("hw_in_0")
    ego_pos = 230.0  # [m] where the ramp still converges with the highway (measured: 12 m apart, -5.4 m/s)
    x, y = sumolib.geomhelper.positionAtShapeOffset(ramp_lane.getShape(), ego_pos)
    highway_pos = sumolib.geomhelper.polygonOffsetWithMinimumDistanceToPoint((x, y), highway_lane.getShape())
    found = neighbours_after(ramp, [("ego", ["ramp_in", "merge"], 0, ego_pos, 15.0),
                                    ("car", ["hw_in", "merge"], 0, highway_pos + 5.0, 15.0)], 1)
    car = found["car"]
    assert abs(car.rel_vd_m_s) > 0.5 and car.rel_vd_m_s * car.rel_d_m < 0.0  # converging in the ego's frame
    assert car.merge_vd_m_s == pytest.approx(0.0, abs=1e-9)

    zipper = build(tmp_path, "zipper", ZIPPER_NODES, ZIPPER_EDGES, ZIPPER_CONNECTIONS, node_types={"J1": "zipper"})
    zipper_net = sumolib.net.readNet(str(zipper))
    main_length, ramp_length = zipper_net.getEdge("E0").getLength(), zipper_net.getEdge("E3").getLength()
    found = neighbours_after(zipper, [("ego", ["E0", "E1"], 0, main_length - 40.0, 15.0),
                                      ("car", ["E3", "E1"], 0, ramp_length - 30.0, 15.0)], 1)
    car = found["car"]
    assert abs(car.rel_vd_m_s) > 0.5 and car.merge_vd_m_s == car.rel_vd_m_s


# --- 5: right of way and signals on by default ----------------------------------------------------------------

class RecordingKernel(FakeKernel):
    """A fake kernel that records respect_right_of_way calls (time [s], respect)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.respect_calls: list[tuple[float, bool]] = []

    def respect_right_of_way(self, ego_id: str, respect: bool) -> None:
        self.respect_calls.append((self.time_s, respect))


def test_right_of_way_is_respected_by_default_near_the_end_of_the_lane() -> None:
    """Default ControllerParameters: SUMO's right of way and signals apply within 50 m of the lane's end
    (the road ends at 1000 m): switched on at the first step with the front within 50 m, never before."""
    assert ControllerParameters().respect_right_of_way_m == 50.0
    kernel = RecordingKernel(FakeRoad(length_m=1000.0))
    kernel.start(RunOptions(step_length_s=DT_S))
    add(kernel, "ego", 0, 900.0, 10.0)
    kernel.step()
    controller = EgoController(kernel, "quintic", ControllerParameters(
        longitudinal=LongitudinalParameters(desired_speed_m_s=10.0)), LaneMission("ego", 0))
    drive(controller, kernel, 6.0)
    assert len(kernel.respect_calls) == 1 and kernel.respect_calls[0][1] is True
    # front at 900 m + 10 m/s: within 50 m of the end from t = 5.0 s (the step after insertion is t = 0.1)
    assert kernel.respect_calls[0][0] == pytest.approx(5.1, abs=1e-9)


# --- 6: desired speed from the road, acceleration like SUMO's ego ----------------------------------------------

def test_desired_speed_is_the_limit_times_the_factor_and_the_ego_accelerates_like_sumos() -> None:
    """Free road with a 30 m/s limit: the ego accelerates at a_max (1 - (v / v0)^32) with a_max = 3 m/s2
    (SUMO's ego vType) and v0 = 0.9 x 30 = 27 m/s, and settles at 27 m/s. The exponent 32 (IDM's usual 4
    approaches v0 slowly) is near SUMO's Krauss driver, which accelerates at a_max up to v0: at 0.95 v0 it
    still accelerates at 0.81 a_max (exponent 8: 0.34). Measured at 400 veh/h/lane (seed 3, ramp, and
    seed 2, intersection, with the 4.5 m/s2 braking for a lower limit ahead): time loss 0.31 -> 0.17 s and
    0.79 -> 0.56 s, SUMO's driver 0.16 and 0.47 s."""
    assert LongitudinalParameters().exponent == 32.0
    assert 1.0 - 0.95 ** 32 == pytest.approx(0.806, abs=1e-3)
    kernel = road(limit_m_s=30.0)
    add(kernel, "ego", 0, 50.0, 10.0)
    kernel.step()
    controller = EgoController(kernel, "quintic", ControllerParameters(), LaneMission("ego", 0))
    controller.step()
    assert kernel.ego_state("ego").speed_m_s == pytest.approx(10.0 + DT_S * 3.0 * (1 - (10.0 / 27.0) ** 32), abs=1e-12)
    drive(controller, kernel, 40.0)
    assert kernel.ego_state("ego").speed_m_s == pytest.approx(27.0, abs=0.05)


def test_the_ego_slows_for_a_lower_limit_ahead_at_the_limit_deceleration() -> None:
    """Limit 20 m/s, then 10 m/s from 400 m (a junction's turn): the desired speeds are 0.9 x the limits,
    18 and 9 m/s. The ego brakes from where the speed that reaches 9 m/s at b = limit_decel_m_s2 = 4.5 m/s2
    (SUMO's passenger-car decel) by the zone, taken at the step's end, -b dt + sqrt((b dt)^2 + 9^2 + 2 b d),
    falls below 18 m/s (d = ((18 + b dt)^2 - (b dt)^2 - 9^2) / (2 b) = 28.8 m before the zone), at b and
    no harder, and enters the zone at 9 m/s (one step of slack); before, it held 18 m/s to the zone, where
    SUMO braked it at 6 m/s2 (and at b = 3 m/s2 it braked 14 m earlier, 42.3 m before the zone: time loss
    at the bundled intersection, 400 veh/h/lane, 0.79 against 0.47 s)."""
    assert LongitudinalParameters().limit_decel_m_s2 == 4.5
    kernel = FakeKernel(FakeRoad(length_m=3000.0, speed_limit_m_s=20.0, speed_zones=((400.0, 10.0),)))
    kernel.start(RunOptions(step_length_s=DT_S))
    add(kernel, "ego", 0, 200.0, 18.0)
    kernel.step()
    controller = EgoController(kernel, "quintic", ControllerParameters(), LaneMission("ego", 0))
    assert kernel.speed_limits_ahead("ego", 300.0) == ((200.0, 10.0),)  # inserted at the first step
    drive(controller, kernel, 15.0)
    fronts = np.array([float(row["lane_pos_m"]) for row in controller.rows])
    speeds = np.array([float(row["speed_m_s"]) for row in controller.rows])
    braking = np.diff(speeds) / DT_S
    first_brake = fronts[:-1][braking < -1e-6][0]
    start = 400.0 - ((18.0 + 0.45) ** 2 - 0.45 ** 2 - 9.0 ** 2) / 9.0
    assert start <= first_brake <= start + 18.0 * DT_S  # the step that passes it
    assert braking.min() >= -4.5 - 1e-9
    assert speeds[fronts >= 400.0][0] <= 9.0 + 4.5 * DT_S
    assert speeds[-1] == pytest.approx(9.0, abs=0.05)  # and the zone's desired speed after it


# --- speed model oracle: a closing leader -------------------------------------------------------------------

def test_idm_with_a_closing_leader_matches_the_formula() -> None:
    """v = 20 m/s, leader 30 m ahead at 15 m/s: s* = s0 + v T + v dv / (2 sqrt(a b)) = 2 + 30 + 100 / (2
    sqrt(6)) = 52.41 m; IDM a = 3 [1 - (20/27)^4 - (52.41/30)^2] = -7.04 m/s2 (the interaction term alone
    turns a free-road +2.1 m/s2 into hard braking; IDM's exponent 4 here); the IIDM at z = s*/s = 1.747 >= 1:
    a = 3 (1 - z^2) = -6.16 m/s2, whatever the exponent (both without the ACC blend, coolness 0)."""
    parameters = LongitudinalParameters(desired_speed_m_s=27.0, improved=False, coolness=0.0, exponent=4.0)
    desired_gap = 2.0 + 20.0 * 1.5 + 20.0 * 5.0 / (2.0 * math.sqrt(3.0 * 2.0))
    expected = 3.0 * (1.0 - (20.0 / 27.0) ** 4 - (desired_gap / 30.0) ** 2)
    assert idm_acceleration(20.0, [(30.0, 15.0)], parameters) == pytest.approx(expected, abs=1e-12)
    assert expected == pytest.approx(-6.0, abs=1.1)
    improved = LongitudinalParameters(desired_speed_m_s=27.0, coolness=0.0)
    assert idm_acceleration(20.0, [(30.0, 15.0)], improved) == pytest.approx(
        3.0 * (1.0 - (desired_gap / 30.0) ** 2), abs=1e-12)


def test_acc_model_blends_the_iidm_with_the_constant_acceleration_heuristic() -> None:
    """The default speed model is the ACC model (Kesting, Treiber & Helbing 2010), c = 0.99, b = 2 m/s2.
    The closing leader above (30 m, 15 m/s, not accelerating): CAH = -(v - v_l)^2 / (2 s) = -25/60 m/s2,
    ACC = 0.01 a_IIDM + 0.99 (a_CAH + b tanh((a_IIDM - a_CAH) / b)). A car cut in 4 m ahead at 24 m/s (ego
    21 m/s): the IIDM brakes at its 9 m/s2 limit, the ACC model at b tanh(...) ~ b plus 1 % of the IIDM's
    unclipped -77 m/s2, under 3 m/s2, as a driver would for a car pulling away. A standing car 20 m ahead at 20 m/s needs v^2 / (2 s) = 10 m/s2: both
    brake at the limit."""
    acc = LongitudinalParameters(desired_speed_m_s=27.0)
    iidm = LongitudinalParameters(desired_speed_m_s=27.0, coolness=0.0)
    a_iidm = idm_acceleration(20.0, [(30.0, 15.0)], iidm)
    a_cah = -25.0 / 60.0
    assert cah_acceleration(20.0, 30.0, 15.0, 0.0, 3.0) == pytest.approx(a_cah, abs=1e-12)
    assert idm_acceleration(20.0, [(30.0, 15.0)], acc) == pytest.approx(
        0.01 * a_iidm + 0.99 * (a_cah + 2.0 * math.tanh((a_iidm - a_cah) / 2.0)), abs=1e-12)
    assert idm_acceleration(21.0, [(4.0, 24.0)], iidm) == -9.0
    assert -3.0 < idm_acceleration(21.0, [(4.0, 24.0)], acc) < -2.0
    # the leader brakes at 4 m/s2 and would stop within the gap first: CAH = v^2 a_l / (v_l^2 - 2 s a_l)
    assert cah_acceleration(20.0, 30.0, 15.0, -4.0, 3.0) == pytest.approx(400.0 * -4.0 / (225.0 + 240.0))
    assert cah_acceleration(20.0, 20.0, 0.0, 0.0, 3.0) == -10.0  # standing, not braking: -v^2 / (2 s)
    assert cah_acceleration(20.0, 20.0, 0.0, -2.0, 3.0) == pytest.approx(400.0 * -2.0 / 80.0)
    assert idm_acceleration(20.0, [(20.0, 0.0)], acc) == idm_acceleration(20.0, [(20.0, 0.0)], iidm) == -9.0
    assert idm_acceleration(20.0, [(80.0, 20.0)], acc) == idm_acceleration(20.0, [(80.0, 20.0)], iidm)  # free
    with pytest.raises(ValueError, match="coolness"):
        LongitudinalParameters(coolness=1.0)


# --- gap selection -----------------------------------------------------------------------------------------

def obstacle(name: str, s: float, speed: float, d: float = LANE_WIDTH_M, acceleration: float = 0.0) -> ObstacleState:
    return ObstacleState(s=s, d=d, speed=speed, acceleration=acceleration, length=LENGTH_M, width=1.8, name=name)


def choose(obstacles: list[ObstacleState], ego_speed: float = 20.0, lane_end: float = math.inf):
    return choose_gap(obstacles, ego_length_m=LENGTH_M, ego_speed_m_s=ego_speed, max_speed_m_s=25.0,
                      target_d_m=LANE_WIDTH_M, lane_width_m=LANE_WIDTH_M, lane_end_m=lane_end,
                      change_duration_s=DURATION_S, parameters=GapParameters())


def test_gap_beside_is_chosen_while_open_and_the_gap_behind_once_it_closes() -> None:
    """Target lane: a platoon ahead from A0 every 14 m at the ego's 20 m/s (no gap in it fits the ego), B
    behind and C 80 m behind. With A0 30 m ahead and B 30 m behind, the gap B|A0 beside the ego is
    aligned now (time 0, no acceleration). With A0 11 m ahead and B  closing up at 23 m/s from 13 m behind (B|A0 shrinks
    from 19 m), no alignment with B|A0 exists; the gap behind, C|B, is chosen, reached by dropping back."""
    def platoon(first_m: float) -> list[ObstacleState]:
        return [obstacle(f"A{i}", first_m + 14.0 * i, 20.0) for i in range(10)]

    open_gap = choose(platoon(30.0) + [obstacle("B", -30.0, 20.0), obstacle("C", -80.0, 20.0)])
    assert open_gap is not None and open_gap.gap.name == "B|A0" and open_gap.time_s == 0.0
    assert open_gap.acceleration_m_s2 == 0.0
    closed = choose(platoon(11.0) + [obstacle("B", -13.0, 23.0), obstacle("C", -80.0, 20.0)])
    assert closed is not None and closed.gap.name == "C|B"
    assert closed.acceleration_m_s2 < 0.0 and closed.time_s > 0.0


def test_no_gap_is_chosen_whose_follower_must_brake_harder_than_the_safe_limit() -> None:
    """A single follower F 25 m behind (bumper gap 20 m) at 30 m/s, the ego at 20 m/s: IDM braking
    2.6 (s*/20)^2 with s* = 2.5 + 30 + 30 x 10 / (2 sqrt(2.6 x 4.5)) = 76.4 m is 37 m/s2 > 4 m/s2, so the
    gap ahead of F is not aligned now; the choice waits (time > 0) or takes the gap behind F."""
    braking = follower_braking(30.0, 20.0, 20.0, FollowerModel())
    desired = 2.5 + 30.0 + 30.0 * 10.0 / (2.0 * math.sqrt(2.6 * 4.5))
    assert braking == pytest.approx(2.6 * (desired / 20.0) ** 2, rel=1e-12) and braking > 4.0
    choice = choose([obstacle("F", -25.0, 30.0)])
    assert choice is not None
    assert choice.follower_braking_m_s2 <= GapParameters().safe_braking_m_s2
    assert choice.gap.name == "F|-" or choice.time_s > 0.0


def test_change_waits_until_the_new_followers_braking_is_within_the_limit() -> None:
    """Closed loop, speed alignment off: F in lane 1 drives 1 m/s slower than the ego (20 m/s), its front
    6.5 m behind the ego's rear. The predicted TTC is infinite (F falls back) and the bumper gap above
    min_gap_m, so MOBIL's safe braking alone decides: the change starts at the first step at which
    F's IDM braking behind the ego is <= 4 m/s2 (computed here from the logged positions)."""
    kernel = road()
    add(kernel, "ego", 0, 100.0, 20.0)
    add(kernel, "F", 1, 100.0 - LENGTH_M - 6.5, 19.0)
    kernel.step()
    parameters = controller_parameters(20.0, gaps=GapParameters(speed_alignment=False))
    controller = EgoController(kernel, "quintic", parameters, LaneMission("ego", 1))
    gaps: list[float] = []

    def script(k: FakeKernel, t: float) -> None:
        k.set_ego_speed("F", 19.0)
        gaps.append(k.ego_state("ego").lane_pos_m - LENGTH_M - k.ego_state("F").lane_pos_m)

    assert not drive(controller, kernel, 20.0, script)
    started = start_index(controller)
    braking = [follower_braking(19.0, gap, 20.0, FollowerModel()) for gap in gaps]
    first_ok = next(i for i, b in enumerate(braking) if b <= 4.0)
    assert started == first_ok and started > 10
    assert controller.mission_success


# --- thresholds that alone decide a start time ----------------------------------------------------------------

def test_min_gap_alone_decides_when_a_car_pulling_away_just_ahead_is_cut_behind() -> None:
    """Speed alignment off. L in lane 1 drives 0.5 m/s faster than the ego, its rear 0.2 m behind the
    ego's front: the TTC to it is infinite (it pulls away), so only ``min_gap_m`` = 3 m decides: the change
    starts once no sampled moment of the plan has the outlines overlapping laterally at a gap below 3 m
    (upright boxes: the gap at the first sample with u >= 0.4569, gap(start) + 0.5 t_o >= 3). With
    min_gap_m = 0 it would start at once."""
    kernel = road()
    add(kernel, "ego", 0, 100.0, 20.0)
    add(kernel, "L", 1, 100.0 - 0.2 + LENGTH_M, 20.5)
    kernel.step()
    parameters = controller_parameters(20.0, gaps=GapParameters(speed_alignment=False))
    controller = EgoController(kernel, "quintic", parameters, LaneMission("ego", 1))
    gaps: list[float] = []

    def script(k: FakeKernel, t: float) -> None:
        k.set_ego_speed("L", 20.5)
        gaps.append(k.ego_state("L").lane_pos_m - LENGTH_M - k.ego_state("ego").lane_pos_m)

    assert not drive(controller, kernel, 12.0, script)

    def tight(gap: float) -> bool:
        following = plan_against_leader(gap, 20.0, 20.5, 0.0, DURATION_S + 1.0)
        return bool(np.any(following["lateral_overlap"] & (following["gap_m"] < 3.0 - 1e-9)))
    expected = next(i for i, gap in enumerate(gaps) if not tight(gap))
    assert start_index(controller) == expected and expected > 5
    # the upright boxes' oracle starts within a step of it (the turned body reaches over a little earlier)
    t_overlap = math.ceil(OVERLAP_U * DURATION_S / DT_S - 1e-9) * DT_S
    upright = next(i for i, gap in enumerate(gaps) if gap + 0.5 * t_overlap >= 3.0 - 1e-9)
    assert 0 <= expected - upright <= 1


def plan_against_leader(gap_m: float, ego_speed_m_s: float, leader_speed_m_s: float, leader_accel_m_s2: float,
                        t_to_s: float) -> dict[str, np.ndarray]:
    """The turned outlines' car following (``car_following``) at the 0.1 s samples t in [0, t_to] of a
    quintic change of LANE_WIDTH_M over DURATION_S at a constant ``ego_speed_m_s``, against a leader in the
    target lane whose rear is ``gap_m`` ahead of the ego's front at t = 0, at constant acceleration."""
    t = np.arange(0.0, t_to_s + 1e-9, DT_S)
    u = np.minimum(t / DURATION_S, 1.0)
    d = LANE_WIDTH_M * (10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5)
    vd = LANE_WIDTH_M * (30 * u ** 2 - 60 * u ** 3 + 30 * u ** 4) / DURATION_S
    ones = np.ones_like(t)
    leader_speed = leader_speed_m_s + leader_accel_m_s2 * t
    ego = {"x_m": ego_speed_m_s * t, "y_m": d, "heading_rad": np.arctan2(vd, ego_speed_m_s), "speed_m_s": ego_speed_m_s * ones,
           "length_m": LENGTH_M * ones, "width_m": 1.8 * ones}
    leader = {"x_m": gap_m + LENGTH_M + leader_speed_m_s * t + 0.5 * leader_accel_m_s2 * t * t,
              "y_m": LANE_WIDTH_M * ones, "heading_rad": 0.0 * ones, "speed_m_s": leader_speed,
              "length_m": LENGTH_M * ones, "width_m": 1.8 * ones}
    return car_following(ego, leader)


def closing_min_ttc(gap_m: float, closing_m_s: float, easing_m_s2: float, t_from_s: float, t_to_s: float) -> float:
    """Oracle: min over t in [t_from, t_to] (0.1 s samples) of the car-following TTC gap(t) / closing(t) of a
    pair closing at ``closing_m_s`` [m/s] whose closing speed falls at ``easing_m_s2`` [m/s2] (constant);
    +inf once it does not close."""
    best = math.inf
    for t in np.arange(t_from_s, t_to_s + 1e-9, DT_S):
        closing = closing_m_s - easing_m_s2 * t
        if closing <= 0.0:
            continue
        gap = gap_m - closing_m_s * t + 0.5 * easing_m_s2 * t * t
        best = min(best, gap / closing if gap > 0 else 0.0)
    return best


@pytest.mark.parametrize("margin_s", [0.5, 1.5])
def test_accept_margin_alone_decides_the_start_behind_an_accelerating_leader(margin_s: float) -> None:
    """Speed alignment off. L in lane 1, its rear 12 m ahead of the ego's front, drives 6 m/s slower than
    the ego (20 m/s) and accelerates at 2 m/s2 up to 26 m/s (the closing speed falls, so the predicted TTC
    rises; the gap bottoms out at 3 m). The change starts at the first step whose predicted minimum TTC
    over the plan (to T + 1 s) is >= T_safe + accept_margin_s, the TTC of the turned outlines computed
    here from the logged gap and closing speed (with upright boxes over the overlapping part t_o to
    T + 1 s, in closed form, the change would start earlier: 0.3 s with either margin)."""
    easing = 2.0  # [m/s2]
    kernel = road()
    add(kernel, "ego", 0, 200.0, 20.0)
    add(kernel, "L", 1, 200.0 + 12.0 + LENGTH_M, 14.0)
    kernel.step()
    parameters = controller_parameters(20.0, accept_margin_s=margin_s, acceleration_filter_s=DT_S,
                                       gaps=GapParameters(speed_alignment=False))
    controller = EgoController(kernel, "quintic", parameters, LaneMission("ego", 1))
    samples: list[tuple[float, float]] = []

    def script(k: FakeKernel, t: float) -> None:
        leader = k.ego_state("L")
        samples.append((leader.lane_pos_m - LENGTH_M - k.ego_state("ego").lane_pos_m, 20.0 - leader.speed_m_s))
        k.set_ego_speed("L", min(26.0, leader.speed_m_s + easing * DT_S))

    assert not drive(controller, kernel, 8.0, script)
    t_overlap = math.ceil(OVERLAP_U * DURATION_S / DT_S - 1e-9) * DT_S
    threshold = ControllerParameters().planner.t_safe_s + margin_s
    # the filter's time constant is one step, so L is predicted with its last step's acceleration: exactly
    # +2 m/s2 from the second step on (fake kernel accelerations are exact)
    expected = next(i for i, (gap, closing) in enumerate(samples) if i >= 1 and float(np.min(
        plan_against_leader(gap, 20.0, 20.0 - closing, easing, DURATION_S + 1.0)["ttc_s"])) >= threshold - 1e-9)
    assert start_index(controller) == expected and expected > 3
    upright = next(i for i, (gap, closing) in enumerate(samples) if i >= 1 and
                   closing_min_ttc(gap, closing, easing, t_overlap, DURATION_S + 1.0) >= threshold - 1e-9)
    assert expected >= upright   # the ego's outline, heading into L's lane, is in conflict for longer


# --- the planner in the loop ---------------------------------------------------------------------------------

def test_the_loop_planner_leaves_timing_to_the_gap_selection_unless_asked() -> None:
    from cosim.control.controller_parameters import loop_planner_parameters
    parameters = controller_parameters(20.0)
    loop = loop_planner_parameters(parameters)
    assert loop.start_delays_s == (0.0,) and loop.speed_changes_m_s == parameters.planner.speed_changes_m_s
    assert loop.duration_scales == parameters.planner.duration_scales  # duration and shape still searched
    own = loop_planner_parameters(controller_parameters(20.0, planner_chooses_timing=True))
    assert own.start_delays_s == parameters.planner.start_delays_s


def test_a_plan_the_searching_planner_calls_infeasible_is_never_started() -> None:
    """A free road (every TTC check would pass), but the planner reports that every candidate collides: the
    ego keeps its lane; the same planner with the flag honest starts the change at once."""
    import dataclasses

    from cosim.planning.ttc_double_quintic import TTCDoubleQuinticPlanner

    class Pessimist(TTCDoubleQuinticPlanner):
        def plan(self, request):  # type: ignore[no-untyped-def]
            result = super().plan(request)
            return dataclasses.replace(result, report=dataclasses.replace(result.report, feasible=False))

    for planner, expect_start in ((Pessimist(), False), (TTCDoubleQuinticPlanner(), True)):
        kernel = road()
        add(kernel, "ego", 0, 100.0, 20.0)
        kernel.step()
        controller = EgoController(kernel, planner, controller_parameters(20.0), LaneMission("ego", 1))
        drive(controller, kernel, 3.0)
        started = any(row["planner_state"] == "lane_change" for row in controller.rows)
        assert started == expect_start


# --- overtaking: a car that cut in between the ego and the slow leader -------------------------------------

def test_overtaking_starts_behind_a_car_that_cut_in_between_the_ego_and_the_slow_leader() -> None:
    """Measured (highway 1600 veh/h/lane, seed 10): a car inserted between the ego and the 18 m/s leader
    held the ego at 18-19 m/s, 30 m behind it, for the whole run, while the leader stayed 90-146 m ahead,
    beyond the 60 m trigger: no overtaking, in `keep` from start to end. The trigger is the bumper gap to
    the leader's queue (any car in the ego's lane between the two). Here: leader 120 m ahead, a car 45 m
    ahead, both at 18 m/s; the ego (desired 25 m/s) must change left while the leader is still > 60 m ahead,
    pass both, return, and accomplish the mission; without the car between it must wait until the leader
    itself is within 60 m."""
    from cosim.control import OvertakeMission

    def run(with_car_between: bool) -> tuple[EgoController, float]:
        kernel = road()
        add(kernel, "ego", 0, 10.0, 18.0)
        add(kernel, "leader", 0, 130.0, 18.0)
        if with_car_between:
            add(kernel, "between", 0, 55.0, 18.0)
        kernel.step()
        mission = OvertakeMission("ego", leader_id="leader", trigger_gap_m=60.0, return_gap_m=15.0)
        controller = EgoController(kernel, "quintic", controller_parameters(25.0), mission)

        def hold_speeds(k: FakeKernel, _t: float) -> None:
            for vehicle_id in ("leader", "between"):
                if vehicle_id in k.vehicle_ids():
                    k.set_ego_speed(vehicle_id, 18.0)

        drive(controller, kernel, 60.0, hold_speeds)
        row = controller.rows[start_index(controller)]
        elapsed = float(row["time_s"]) - float(controller.rows[0]["time_s"])
        leader_gap = 130.0 + 18.0 * elapsed - LENGTH_M - float(row["lane_pos_m"])  # bumper gap [m] at the start
        return controller, leader_gap

    with_car, leader_gap_with_car = run(True)
    without, leader_gap_without = run(False)
    assert with_car.mission_success and without.mission_success
    # the queue triggers at once (the car between is 40 m ahead, the leader 115 m); the leader alone only
    # once it is within the trigger gap
    assert leader_gap_with_car > 100.0
    assert 55.0 < leader_gap_without <= 60.0


def test_a_residual_offset_is_settled_within_the_jerk_bound_and_then_held_at_exactly_zero() -> None:
    """Measured (ramp 2000 veh/h/lane, seed 6): a change that ended on a junction's internal lane left the
    ego 0.0124 m off its lane centre, removed in one step on the next edge: a third difference of 12 m/s3
    against the 6 m/s3 bound. Without a plan the ego now moves at most j_max dt^3 / 3 = 0.002 m per step
    towards the centre and then commands exactly 0.0 (SUMO's drivers cooperate only with an exact 0)."""
    kernel = road()
    add(kernel, "ego", 0, 10.0, 20.0)
    kernel.step()
    controller = EgoController(kernel, "quintic", controller_parameters(20.0), LaneMission("ego", target_lane_index=0))
    controller.command()
    kernel.shift_ego_laterally("ego", -0.0124)   # instead of the step's command
    kernel.step()
    drive(controller, kernel, 2.0)
    offsets = np.array([float(row["lateral_offset_m"]) for row in controller.rows])[1:]  # from the residual on
    assert offsets[0] == pytest.approx(-0.0124)
    step = 6.0 * DT_S ** 3 / 3.0
    assert np.max(np.abs(np.diff(offsets))) <= step + 1e-12
    assert np.max(np.abs(np.diff(offsets, 3))) / DT_S ** 3 <= 6.0 / 3.0 + 1e-9
    settled = math.ceil(0.0124 / step)     # steps to remove it
    assert np.all(offsets[settled:] == 0.0) and np.all(offsets[:settled] < 0.0)


def test_a_car_beyond_the_target_lane_is_no_leader_while_the_plan_stops_short_of_it() -> None:
    """Measured (ramp 1600 veh/h/lane, seed 5): changing into lane 1 at 1.3 m/s sideways, the ego braked at
    9 m/s2 from 6.8 to 0.5 m/s because a car alongside in lane 2 (0.9 m ahead of it, 4.2 m to the side)
    "would overlap within the 2 s merge horizon" when the ego's lateral speed was extrapolated, while the
    plan stopped 0.87 m further, 3.3 m from that car's centre. The horizon now uses the plan's own lateral
    displacement. Here: a 3 s change from lane 0 to lane 1 (peak lateral speed 1.875 x 3.2 / 3 = 2.0 m/s)
    beside a car in lane 2 driving alongside, 3 m ahead: the ego never brakes harder than comfortably."""
    kernel = road()
    add(kernel, "ego", 0, 50.0, 10.0)
    add(kernel, "beside", 2, 53.0, 10.0)
    kernel.step()
    parameters = ControllerParameters(longitudinal=LongitudinalParameters(desired_speed_m_s=10.0),
                                      lane_change_duration_s=3.0)
    controller = EgoController(kernel, "quintic", parameters, LaneMission("ego", target_lane_index=1))

    def keep_beside(k: FakeKernel, _t: float) -> None:
        k.set_ego_speed("beside", 10.0)

    seen = drive(controller, kernel, 8.0, keep_beside)
    speeds = np.array([float(row["speed_m_s"]) for row in controller.rows])
    assert controller.mission_success and not seen
    assert np.min(np.diff(speeds)) / DT_S >= -2.0   # [m/s2] comfortable
    assert any(row["planner_state"] == "lane_change" for row in controller.rows)


def test_exit_deceleration_and_speed_cap_closed_forms() -> None:
    """exit_deceleration: covering ``room`` in ``inside`` s from v at constant deceleration a is
    v T - a T^2 / 2 = room; when that would stop the ego first (v - a T < 0), the stop within the room,
    a = v^2 / (2 room). exit_speed_cap: one step of that deceleration, never above the braking cap."""
    from cosim.control.speed_command import exit_deceleration, exit_speed_cap
    assert exit_deceleration(5.0, 20.0, 3.0) == 0.0                    # 15 m in 3 s fits
    a = exit_deceleration(5.62, 4.91, 1.22)
    assert 5.62 * 1.22 - 0.5 * a * 1.22 ** 2 == pytest.approx(4.91)     # covers exactly the room
    assert exit_deceleration(6.0, 4.0, 3.0) == pytest.approx(36.0 / 8.0)  # stops within 4 m
    assert exit_deceleration(6.0, 0.0, 3.0) == math.inf
    cap = exit_speed_cap(5.62, 4.91, 1.22, 3.0, DT_S)
    braking = math.sqrt(CREEP_SPEED_M_S ** 2 + 2.0 * 3.0 * (4.91 - CREEP_SPEED_M_S * 1.22))
    assert cap == pytest.approx(min(5.62 - a * DT_S, braking))
    assert exit_speed_cap(0.5, 2.0, 4.0, 3.0, DT_S) == pytest.approx(0.5)  # creep: room / inside
    # room to spare at 20 m/s (60 m needed of 150 m): the cap is the speed that just fits, 150 / 3 = 50 m/s,
    # under the braking cap; not the present speed (which kept a merging ego from accelerating)
    braking = math.sqrt(CREEP_SPEED_M_S ** 2 + 2.0 * 3.0 * (150.0 - CREEP_SPEED_M_S * 3.0))
    assert exit_speed_cap(20.0, 150.0, 3.0, 3.0, DT_S) == pytest.approx(min(50.0, braking))
    assert exit_speed_cap(20.0, 150.0, 3.0, 3.0, DT_S) > 20.0 + 3.0 * DT_S


def test_an_ego_inside_the_lane_end_margin_stops_short_of_the_end_without_a_violent_stop() -> None:
    """Measured (ramp 1200 veh/h/lane, seed 8): an aborted change out of the acceleration lane left the ego
    inside the 10 m stop margin at 2.75 m/s; the stop point was behind it, so the speed went to 0 in one step
    (27 m/s2, a 62 m/s3 lateral jerk as the lateral motion froze). Too late for the margin, the stop moves to
    LANE_END_CHANGE_MARGIN_M before the end (from 3 m/s, 5 m before the end, the stop is 4 m ahead). A car
    alongside in lane 1 keeps the ego from changing."""
    lane_end = 300.0
    kernel = road(lane_end_m=((0, lane_end),))
    add(kernel, "ego", 0, lane_end - 5.0, 3.0)
    add(kernel, "beside", 1, lane_end - 4.0, 3.0)
    kernel.step()
    controller = EgoController(kernel, "quintic", controller_parameters(25.0), MergeMission("ego", edge_id="road"))

    def keep_beside(k: FakeKernel, _t: float) -> None:   # it stays alongside, so the ego cannot change
        k.set_ego_speed("beside", k.ego_state("ego").speed_m_s)

    drive(controller, kernel, 6.0, keep_beside)
    speeds = np.array([float(row["speed_m_s"]) for row in controller.rows])
    fronts = np.array([float(row["lane_pos_m"]) for row in controller.rows])
    # within the car's braking (9 m/s2; the last step to the stop point is the one cut the lane-end rule
    # makes, 0.6 m/s here), where the stop behind the ego was 3 m/s in one step
    assert np.min(np.diff(speeds)) / DT_S >= -9.0
    assert speeds[-1] == pytest.approx(0.0, abs=0.05)
    assert fronts[-1] <= lane_end - LANE_END_CHANGE_MARGIN_M + 0.05


@pytest.mark.parametrize("planner", ["quintic", "ttc-double-quintic"])
def test_at_the_very_end_of_an_ending_lane_the_change_runs_from_rest_at_a_bounded_lateral_speed(planner: str) -> None:
    """Measured (ramp 1200 veh/h/lane, seed 8): an abort left the ego 1.1 m before the end of the
    acceleration lane at rest, 0.92 m towards the main lane, in "hold" to the end of the run: below creep
    speed the plan's clock runs at v / v_creep, and with no room left to creep the change could never
    progress. Within AT_END_ROOM_M of the exit point a change out now runs from rest at the constant clock
    rate that keeps its peak lateral speed at STANDSTILL_LATERAL_SPEED_M_S (a time-stretched plan, as smooth
    as the plan itself), as SUMO's drivers change lanes there from rest. Here the ego stands at the exit
    point of lane 0 with lane 1 free: it reaches lane 1 without passing the exit point in lane 0, and drives
    off with the plan's clock rising at most CLOCK_RATE_ACCEL_M_S2 (the lateral jerk bound holds). With the
    searching planner too: no change from rest keeps its curvature bound, and it failed at every step (as
    in the grid: ramp 1600 veh/h/lane, seed 25, in "hold" 1 m before the exit point for 43 s) until such a
    plan became the closed-form quintic, run time-stretched."""
    from cosim.control.active_plan import STANDSTILL_LATERAL_SPEED_M_S
    lane_end = 300.0
    kernel = road(lane_end_m=((0, lane_end),))
    add(kernel, "ego", 0, lane_end - LANE_END_CHANGE_MARGIN_M, 0.0)
    kernel.step()
    controller = EgoController(kernel, planner, controller_parameters(25.0), MergeMission("ego", edge_id="road"))
    drive(controller, kernel, 40.0)
    assert controller.mission_success
    offsets = np.array([row["lane_index"] * LANE_WIDTH_M + row["lateral_offset_m"] for row in controller.rows])
    fronts = np.array([float(row["lane_pos_m"]) for row in controller.rows])
    lanes = np.array([row["lane_index"] for row in controller.rows])
    speeds = np.array([float(row["speed_m_s"]) for row in controller.rows])
    at_rest = speeds[1:] < 1e-9
    assert at_rest.sum() > 50     # it did move sideways from rest
    assert np.max(np.abs(np.diff(offsets))[at_rest]) / DT_S <= STANDSTILL_LATERAL_SPEED_M_S * 1.05 + 1e-9
    assert np.all(fronts[lanes == 0] <= lane_end - LANE_END_CHANGE_MARGIN_M + 1e-9)
    assert np.max(np.abs(lateral_jerk(controller))) <= 6.0


def test_a_turned_body_is_covered_by_its_lane_aligned_box() -> None:
    """Measured (ramp 1600 veh/h/lane, seed 3): SUMO's driver pivoting at 1.4 m/s, its body turned 23
    degrees, front 3.24 m to the ego's left and centre 4.64 m ahead, reached 1 m into the ego's lane; an
    upright box at its lateral position (0.54 m of lateral clearance) was no leader, so the ego accelerated
    into its rear. The covering box: centre 3.24 - 2.5 sin(23 deg) = 2.26 m to the side, 1.8 m wide across
    half (L sin a + W cos a = 3.61 m), 2.65 m half along: a leader at a bumper gap of 4.64 - 2.5 - 2.65."""
    from dataclasses import replace as with_changes
    from cosim.control.perception import footprint, neighbour_to_obstacle
    turned = with_changes(neighbour(4.64, 3.24, 1.4), rel_heading_rad=0.402)
    d, length, width = footprint(turned)
    a = 0.402
    assert (d, length, width) == pytest.approx((3.24 - 2.5 * math.sin(a), 5.0 * math.cos(a) + 1.8 * math.sin(a),
                                                 5.0 * math.sin(a) + 1.8 * math.cos(a)))
    assert leaders([neighbour(4.64, 3.24, 1.4)], LENGTH_M, 1.8) == []
    assert leaders([turned], LENGTH_M, 1.8) == [pytest.approx((4.64 - 2.5 - 0.5 * length, 1.4, 0.0, False))]
    obstacle = neighbour_to_obstacle(turned, 0.5)
    assert (obstacle.d, obstacle.length, obstacle.width) == pytest.approx((0.5 + d, length, width))
    assert footprint(neighbour(4.64, 3.24, 1.4)) == (3.24, 5.0, 1.8)  # upright: the body itself


# --- comfort: replans and lateral stops for a car coming alongside --------------------------------------------

def pass_alongside(planner: str, gap_m: float, faster_m_s: float, replan_interval_s: float) -> EgoController:
    """A change from lane 0 to lane 1 at 20 m/s; 1 s in, a car appears in lane 1 ``gap_m`` [m] behind the
    ego's front, ``faster_m_s`` [m/s] faster, and passes alongside. Replans every ``replan_interval_s`` [s]
    (the grid's runs replanned at every step while the predicted TTC stayed below T_safe)."""
    kernel = road()
    add(kernel, "ego", 0, 100.0, 20.0)
    kernel.step()

    def script(k: FakeKernel, t: float) -> None:
        if abs(t - 1.0) < 1e-9:
            add(k, "fast", 1, k.ego_state("ego").lane_pos_m - gap_m, 20.0 + faster_m_s)
        if "fast" in k.vehicle_ids():
            k.set_ego_speed("fast", 20.0 + faster_m_s)

    controller = EgoController(kernel, planner, controller_parameters(20.0, replan_interval_s=replan_interval_s),
                               LaneMission("ego", 1))
    assert not drive(controller, kernel, 10.0, script)
    assert controller.mission_success
    return controller


def test_a_replan_while_the_clock_slows_for_a_car_alongside_continues_the_executed_motion() -> None:
    """Measured (issue 14's grid, highway 1600 veh/h/lane seed 6, ramp 1600 seed 25, ramp 2000 seed 29:
    22.3, 19.7, 15.7 m/s3): while a plan's clock slows for a car coming alongside, the commanded motion
    decelerates by v dr/dt, which the plan's state at the clock's rate (r v, r^2 a) does not hold; a replan
    from that state started at about zero acceleration where the motion was at -1.5 to -1.9 m/s2. Here the
    car passes alongside during the return of an abort and the resumed change, replanned every step: the
    executed lateral jerk stays within the planner's 6 m/s3 (before: 7.99 m/s3 at the first replan after
    the clock had slowed)."""
    controller = pass_alongside("quintic", 8.0, 8.0, 0.1)
    assert sum(row["replanned"] for row in controller.rows) > 20
    assert np.max(np.abs(lateral_jerk(controller))) <= 6.0 + 1e-6


@pytest.mark.parametrize(("gap_m", "faster_m_s"), [(8.0, 4.0), (12.0, 8.0), (16.0, 8.0)])
def test_a_car_alongside_stops_the_lateral_motion_at_the_jerk_bound_and_is_never_touched(
        gap_m: float, faster_m_s: float) -> None:
    """The sideswipe check stopped the lateral motion in one step ("beside") when the plan's move at the
    full rate came within LATERAL_CLEARANCE_M of a car alongside, although the clock was already slowing
    for it and the stop's own next move kept the clearance (measured: ramp 1600 veh/h/lane seed 25, 0.345 m
    to spare, 27.7 m/s3), and it judged the stop from the present motion while the plan, starting from
    rest, accelerated towards the car (24.8 m/s3). With the searching planner and replans every 0.2 s, the
    passing car was touched in every one of these cases and the jerk reached 128-135 m/s3; now the bodies
    never overlap (asserted by pass_alongside) and the jerk stays within 6 m/s3."""
    controller = pass_alongside("ttc-double-quintic", gap_m, faster_m_s, 0.2)
    assert np.max(np.abs(lateral_jerk(controller))) <= 6.0 + 1e-6


def test_the_simulated_lateral_stop_matches_its_recursion_and_covers_an_accelerating_ego() -> None:
    """lateral_stop runs the recursion of PlanClock.lateral_stop_rate: from rest nothing; from a constant 1 m/s
    (moves of 0.1 m) the acceleration falls by j dt per step, so the first move is 0.1 - j dt^3 = 0.094 m;
    an ego still accelerating sideways needs more distance than one at constant speed (and more than the
    closed form 0.5 v 2 sqrt(v / j) / 0.7 at 1.3 m/s and +1.5 m/s2)."""
    from cosim.control.plan_clock import STOP_PROFILE_SHARE, lateral_stop
    assert lateral_stop(0.0, 0.0, DT_S, 6.0) == (0.0, 0.0, 0.0)
    _, steady_m, first = lateral_stop(0.1, 0.1, DT_S, 6.0)
    assert first == pytest.approx(0.1 - 6.0 * DT_S ** 3)
    _, accelerating_m, _ = lateral_stop(0.1, 0.1 - 1.5 * DT_S ** 2, DT_S, 6.0)
    assert accelerating_m > steady_m
    v = 1.3
    closed_form = 0.5 * v * 2.0 * math.sqrt(v / 6.0) / STOP_PROFILE_SHARE
    assert lateral_stop(v * DT_S, (v - 1.5 * DT_S) * DT_S, DT_S, 6.0)[1] > closed_form


def test_the_commanded_deceleration_never_exceeds_the_emergency_limit() -> None:
    """An ego at 12 m/s whose front is 1 m before the stop point of an ending lane (10 m before its end)
    cannot stop there: the command brakes at max_decel_m_s2 (9 m/s2), not 12 m/s in one step, and the
    ego comes to rest within the lane end's margin (12^2 / 18 = 8 m, plus half a step at 12 m/s: 8.6 m)."""
    kernel = road(lane_end_m=((0, 111.0),))
    add(kernel, "ego", 0, 100.0, 12.0)
    kernel.step()
    controller = EgoController(kernel, "quintic", controller_parameters(12.0), LaneMission("ego", 0))
    drive(controller, kernel, 3.0)
    speeds = np.array([float(row["speed_m_s"]) for row in controller.rows])
    assert np.min(np.diff(speeds)) >= -9.0 * DT_S - 1e-9
    assert speeds[-1] == 0.0 and float(controller.rows[-1]["lane_pos_m"]) <= 111.0 + 1e-9


# --- measured dense-ramp runs -------------------------------------------------------------------------------

@pytest.mark.sumo
@pytest.mark.parametrize(("density", "seed"), [(1600.0, 24), (1600.0, 25), (2000.0, 1), (2000.0, 14)])
def test_measured_dense_ramp_runs_merge_within_the_comfort_bounds(tmp_path, density: float, seed: int) -> None:
    """Runs of issue 14's 30-seed grid: at commit 15e7970 ramp 1600 veh/h/lane seed 24 merged with an
    executed peak lateral jerk of 126 m/s3 (a creeping change stopped in one step by a car coming
    alongside), ramp 2000 seed 1 never merged (a change resumed at rest failed the planner's curvature
    bound at every step); at 41b3a00 ramp 2000 seed 14 aborted a change back into the acceleration lane
    30 m before its stop point, accelerated while its centre was in the other lane, was stopped from
    14.8 m/s in 0.2 s (-99 m/s2, 28.8 m/s3) and, at rest straddling the line, was hit from behind; at
    30aee52 ramp 1600 seed 25, creeping out of the acceleration lane at rest at 0.14 m/s sideways, was
    stopped in one step for a car reaching alongside from behind (14.0 m/s3). Now all four merge without
    collision within the planner's 6 m/s3."""
    from cosim.experiment.runner import RunSpec, run
    summary = run(RunSpec("ramp", planner="ttc-double-quintic", density_veh_h_lane=density, seed=seed,
                          duration_s=150.0), tmp_path / "run").summary
    assert summary["status"] == "ok", summary["error"]
    assert summary["mission_success"] and summary["collisions"] == 0
    assert summary["max_lat_jerk_m_s3"] <= 6.0 + 1e-6


@pytest.mark.sumo
def test_a_lateral_motion_comes_to_rest_before_a_junction_and_is_held_on_it(tmp_path) -> None:
    """Ramp 1600 veh/h/lane seed 25 of issue 14's grid: the change out of the acceleration lane has its body
    inside the mainline lane but is still centring when the ego drives onto the junction at the lane's end.
    SUMO holds the lateral position on a junction's internal lane (LibsumoKernel.track), so at 41b3a00 that
    motion, 0.18 m/s sideways, stopped in one step (13.0 m/s3), and the plan's clock ran on meanwhile.
    Now it comes to rest at the jerk bound before the junction, is held on it and resumes on the next edge:
    the executed offsets' third difference over the crossing (2 s before to 2 s after) stays within the
    planner's 6 m/s3. (The lateral offset is from the centre of the lane the ego is in; the merge edge's
    lane 1, the internal lane and hw_out's lane 0 are aligned, so it is continuous across the crossing.)"""
    import pandas as pd

    from cosim.experiment.runner import RunSpec, run
    summary = run(RunSpec("ramp", planner="ttc-double-quintic", density_veh_h_lane=1600.0, seed=25,
                          duration_s=150.0), tmp_path / "run").summary
    assert summary["status"] == "ok", summary["error"]
    steps = pd.read_parquet(tmp_path / "run" / "ego_steps.parquet")
    on_junction = np.flatnonzero(steps["edge_id"].str.startswith(":accel_end").to_numpy())
    assert on_junction.size, "the ego never crossed the junction at the end of the acceleration lane"
    first, last = int(on_junction[0]), int(on_junction[-1])
    assert steps["planner_state"].iloc[first - 1] in ("lane_change", "hold"), \
        "no lateral plan ran as the ego reached the junction: this case no longer tests the crossing"
    window = steps["lateral_offset_m"].to_numpy()[first - round(2.0 / DT_S):last + round(2.0 / DT_S)]
    assert np.all(np.isfinite(window))
    assert np.max(np.abs(np.diff(window, 3))) / DT_S ** 3 <= 6.0 + 1e-6
    held = steps["lateral_offset_m"].to_numpy()[first:last + 1]
    assert np.ptp(held) <= 1e-9   # SUMO held it; the controller asked for nothing else


def test_the_lateral_motion_is_stopped_for_a_junction_from_the_stop_time_on_and_stays_stopped() -> None:
    """PlanClock.junction_ahead: the lateral motion stops before a junction when the ego reaches it within
    the jerk-limited stop's time plus two steps. From 0.2 m/s sideways at 6 m/s3 the simulated stop
    (lateral_stop) takes 0.3 s and the closed form 2 sqrt(v / j) / 0.7 = 0.52 s, so at 25 m/s the rule acts
    from 25 x (0.52 + 0.2) = 18.0 m; at rest it keeps acting from 25 x (0.5 + 0.2) = 17.5 m (the floor:
    without it a motion stopped 5-10 m before the junction started again, then stopped again)."""
    from cosim.control.plan_clock import JUNCTION_STOP_FLOOR_S, PlanClock
    clock = PlanClock()
    clock.moves = (0.02, 0.02)   # [m] per 0.1 s step: 0.2 m/s
    reach = 25.0 * (2.0 * math.sqrt(0.2 / 6.0) / 0.7 + 2.0 * DT_S)
    assert clock.junction_ahead(25.0, reach - 0.01, DT_S, 6.0) and not clock.junction_ahead(25.0, reach + 0.01, DT_S, 6.0)
    clock.moves = (0.0, 0.0)
    at_rest = 25.0 * (JUNCTION_STOP_FLOOR_S + 2.0 * DT_S)
    assert at_rest == pytest.approx(17.5)
    assert clock.junction_ahead(25.0, at_rest - 0.01, DT_S, 6.0) and not clock.junction_ahead(25.0, at_rest + 0.01, DT_S, 6.0)
    assert not clock.junction_ahead(25.0, math.inf, DT_S, 6.0)   # an ending lane: no junction to cross
