"""The per-step ego controller (cosim.control) driven by the fake kernel, plus one real SUMO run.

Oracles: the closed-form quintic d(t) = D (10u^3 - 15u^4 + 6u^5) (replanning a quintic from its own
mid-state over the remaining time gives the same curve), the IDM equilibrium gap, body overlap of
axis-aligned rectangles, and lane geometry (one lane = 3.2 m on the fake road).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.control import (ControllerParameters, EgoController, LaneMission, LongitudinalParameters,
                           idm_acceleration, leaders, perceive)
from cosim.errors import PlanningError
from cosim.planning.base import LateralState, Piece, Planner
from cosim.schema import EGO_STEP_COLUMNS, EGO_STYLE_COLUMNS
from cosim.sumo.fake_kernel import FakeKernel, FakeRoad
from cosim.sumo.kernel import RunOptions

LANE_WIDTH_M = 3.2      # [m] FakeRoad default
EGO_SPEED_M_S = 20.0    # [m/s]
EGO_DEPART_M = 50.0     # [m] front bumper
DT_S = 0.1              # [s]
DURATION_S = 4.0        # [s] nominal lane-change duration


def start_kernel(*others: tuple[str, int, float, float]) -> FakeKernel:
    """Fake 3-lane road with the ego in lane 0 and ``others`` = (id, lane, front position [m], speed [m/s])."""
    kernel = FakeKernel(FakeRoad(length_m=2000.0))
    kernel.start(RunOptions(step_length_s=DT_S))
    kernel.add_vehicle("ego", ["road"], depart_lane_index=0, depart_pos_m=EGO_DEPART_M,
                       depart_speed_m_s=EGO_SPEED_M_S)
    for vehicle_id, lane, position, speed in others:
        kernel.add_vehicle(vehicle_id, ["road"], depart_lane_index=lane, depart_pos_m=position,
                           depart_speed_m_s=speed)
    kernel.step()
    return kernel


def parameters(**changes: object) -> ControllerParameters:
    longitudinal = LongitudinalParameters(desired_speed_m_s=EGO_SPEED_M_S)  # free road: speed holds
    return ControllerParameters(longitudinal=longitudinal, lane_change_duration_s=DURATION_S, **changes)


def overlapping_bodies(kernel: FakeKernel) -> list[str]:
    """Neighbours whose rectangle overlaps the ego's (both extents strictly overlapping)."""
    ego = kernel.ego_state("ego")
    return [n.vehicle_id for n in kernel.neighbours("ego", 50.0)
            if abs(n.rel_s_m) < 0.5 * (ego.length_m + n.length_m) and abs(n.rel_d_m) < 0.5 * (ego.width_m + n.width_m)]


def run(controller: EgoController, kernel: FakeKernel, seconds: float) -> list[str]:
    """Step ``seconds`` [s]; return every body overlap seen (fake kernel collisions and our own check)."""
    overlaps: list[str] = []
    for _ in range(round(seconds / DT_S)):
        controller.step()
        overlaps += [c.victim_id for c in kernel.collisions()] + overlapping_bodies(kernel)
    return overlaps


@pytest.mark.parametrize("planner", ["quintic", "ttc-double-quintic"])
def test_ego_reaches_the_target_lane(planner: str) -> None:
    kernel = start_kernel()
    controller = EgoController(kernel, planner, parameters(), LaneMission("ego", 1))
    overlaps = run(controller, kernel, DURATION_S + 2.0)
    ego = kernel.ego_state("ego")
    assert ego.lane_index == 1
    assert kernel.offset_from_lane("ego", 0) == pytest.approx(LANE_WIDTH_M, abs=0.05)
    assert controller.mission_success and controller.planner_fallbacks == 0 and not overlaps
    assert ego.speed_m_s == pytest.approx(EGO_SPEED_M_S, abs=1e-9)  # IDM at v = v0 with no leader: a = 0
    rows = controller.rows
    assert all(tuple(row) == EGO_STEP_COLUMNS + EGO_STYLE_COLUMNS for row in rows)
    assert sum(row["replanned"] for row in rows) >= 2  # the start plus at least one periodic replan (1 s)
    if planner != "quintic":
        return  # ttc-double-quintic may choose another duration when it replans from a moving state
    # executed path = closed-form quintic from the first step (periodic replans reproduce the same curve)
    start = rows[0]["time_s"]
    changing = [row for row in rows if row["time_s"] - start < DURATION_S - 1e-9]  # then re-referenced
    u = np.array([(row["time_s"] - start) / DURATION_S for row in changing])
    closed_form = LANE_WIDTH_M * (10 * u**3 - 15 * u**4 + 6 * u**5)
    executed = np.array([row["route_d_m"] for row in changing])
    assert np.max(np.abs(executed - closed_form)) < 1e-6


def test_gap_acceptance_waits_for_the_vehicle_alongside() -> None:
    """A vehicle in the target lane, 2 m behind the ego's front and 1 m/s faster, blocks the change until it
    has passed; the change then happens with no body overlap ever."""
    blocker_speed = EGO_SPEED_M_S + 1.0  # [m/s]
    kernel = start_kernel(("blocker", 1, EGO_DEPART_M - 2.0, blocker_speed))
    controller = EgoController(kernel, "quintic", parameters(), LaneMission("ego", 1))
    overlaps: list[str] = []
    blocker_lead_m: list[float] = []  # [m] blocker's rear ahead of the ego's front, per step before it
    for _ in range(round(16.0 / DT_S)):
        blocker, ego = kernel.ego_state("blocker"), kernel.ego_state("ego")
        blocker_lead_m.append((blocker.lane_pos_m - blocker.length_m) - ego.lane_pos_m)
        controller.step()
        overlaps += [c.victim_id for c in kernel.collisions()] + overlapping_bodies(kernel)
    assert not overlaps
    states = [row["planner_state"] for row in controller.rows]
    started = next(i for i, row in enumerate(controller.rows) if row["replanned"])
    assert started > 0 and set(states[:started]) == {"yield"}
    # the change starts only once the blocker's rear clears the ego's front before the bodies overlap
    # laterally (|d - 3.2| < 1.8 m, i.e. d > 1.4 m, reached at u = 0.4569 of the quintic, 1.83 s); the ego
    # may drop back while it waits (gap alignment), so this is checked on the executed motion
    overlap_step = started + round(0.4569 * DURATION_S / DT_S)
    assert blocker_lead_m[overlap_step] > 0.0
    # while waiting, the ego aligned with the gap behind the faster blocker (it dropped back)
    assert controller.rows[started]["speed_m_s"] < EGO_SPEED_M_S - 1.0
    assert kernel.ego_state("ego").lane_index == 1 and controller.mission_success


class FailingPlanner(Planner):
    """A planner whose every transition is infeasible (raises PlanningError, as a solver failure does)."""

    name = "failing"

    def transition(self, start: LateralState, target_d: float, duration: float) -> list[Piece]:
        raise PlanningError("infeasible transition")


def test_planner_failure_falls_back_to_keeping_the_lane() -> None:
    kernel = start_kernel()
    controller = EgoController(kernel, FailingPlanner(), parameters(gap_retry_interval_s=0.5),
                               LaneMission("ego", 1))
    run(controller, kernel, 3.0)
    steps = len(controller.rows)
    assert controller.planner_fallbacks == sum(row["planner_fallback"] for row in controller.rows)
    assert controller.planner_fallbacks == math.ceil(3.0 / 0.5)  # one attempt every 0.5 s
    assert steps == 30 and not controller.mission_success
    assert kernel.ego_state("ego").lane_index == 0
    assert max(abs(row["route_d_m"]) for row in controller.rows) < 1e-12
    assert {row["planner_state"] for row in controller.rows} == {"keep"}


def test_idm_equilibrium_gap_and_leaders_in_both_lanes() -> None:
    p = LongitudinalParameters(desired_speed_m_s=30.0, improved=False, coolness=0.0)  # the IDM's formulas
    v = 20.0  # [m/s], leader at the same speed
    desired = p.min_gap_m + v * p.time_headway_s
    equilibrium = desired / math.sqrt(1.0 - (v / p.desired_speed_m_s) ** p.exponent)
    assert idm_acceleration(v, [(equilibrium, v)], p) == pytest.approx(0.0, abs=1e-12)
    assert idm_acceleration(v, [(equilibrium * 0.9, v)], p) < 0 < idm_acceleration(v, [(equilibrium * 1.1, v)], p)
    # the IIDM (the default): equilibrium exactly at s* = s0 + v T; beyond it a_free (1 - z^(2 a / a_free)),
    # z = s* / s, so a leader twice s* ahead takes almost nothing off the free acceleration
    improved = LongitudinalParameters(desired_speed_m_s=30.0, coolness=0.0)
    free = improved.max_accel_m_s2 * (1.0 - (v / 30.0) ** improved.exponent)
    assert idm_acceleration(v, [(desired, v)], improved) == pytest.approx(0.0, abs=1e-12)
    assert idm_acceleration(v, [(2.0 * desired, v)], improved) == pytest.approx(
        free * (1.0 - 0.5 ** (2.0 * improved.max_accel_m_s2 / free)), rel=1e-12)
    assert idm_acceleration(v, [(0.8 * desired, v)], improved) == pytest.approx(
        improved.max_accel_m_s2 * (1.0 - 1.25 ** 2), rel=1e-12)
    assert idm_acceleration(v, [], improved) == pytest.approx(free, rel=1e-12)
    # a straddling ego (centre on the lane line) has a leader in each lane; a vehicle two lanes over is none
    kernel = start_kernel(("left", 1, 90.0, 15.0), ("right", 0, 100.0, 15.0), ("far", 2, 80.0, 15.0))
    kernel.take_over("ego")  # 10 m/s lateral: at most 1 m per step, so the 1.6 m shift takes two steps
    for _ in range(2):
        kernel.shift_ego_laterally("ego", 0.25 * LANE_WIDTH_M)
        kernel.step()
    ego = kernel.ego_state("ego")
    assert kernel.offset_from_lane("ego", 0) == pytest.approx(0.5 * LANE_WIDTH_M)
    found = leaders(kernel.neighbours("ego", 100.0), ego.length_m, ego.width_m)
    closing = 2 * DT_S * (EGO_SPEED_M_S - 15.0)  # [m] the ego gained on both in the two steps
    assert [leader.gap_m for leader in sorted(found)] == pytest.approx([40.0 - closing - 5.0, 50.0 - closing - 5.0])
    assert [(leader.speed_m_s, leader.merging) for leader in found] == [(15.0, False), (15.0, False)]


def test_perception_uses_the_reference_lane_frame() -> None:
    kernel = start_kernel(("left", 1, 70.0, 25.0))
    kernel.shift_ego_laterally("ego", 1.0)
    kernel.take_over("ego")
    kernel.step()
    offset = kernel.offset_from_lane("ego", 0)
    (obstacle,) = perceive(kernel.neighbours("ego", 100.0), offset)
    assert offset == pytest.approx(1.0)
    assert obstacle.d == pytest.approx(LANE_WIDTH_M)   # the neighbour is centred in lane 1
    assert obstacle.s == pytest.approx(20.0 + 0.5)     # fronts 20 m apart after one more step at +5 m/s
    assert obstacle.speed == 25.0 and obstacle.name == "left"


def test_a_neighbour_with_a_non_finite_state_is_ignored_not_fatal() -> None:
    """A NaN-speed vehicle right in the target lane is dropped by perception (counted), while a finite
    copy of it blocks the change: the controller neither crashes nor plans against garbage."""
    from dataclasses import replace as copy_with

    kernel = start_kernel(("blocker", 1, EGO_DEPART_M + 2.0, EGO_SPEED_M_S))
    real_neighbours = kernel.neighbours

    def corrupted(ego_id: str, radius_m: float):
        return tuple(copy_with(n, rel_vs_m_s=math.nan, accel_m_s2=math.inf) for n in real_neighbours(ego_id, radius_m))

    kernel.neighbours = corrupted  # type: ignore[method-assign]
    controller = EgoController(kernel, "quintic", parameters(), LaneMission("ego", target_lane_index=1))
    rows = [controller.step() for _ in range(10)]
    assert controller.neighbours_dropped == 10          # one corrupted neighbour per step, each dropped
    assert all(math.isfinite(r["plan_d_m"]) for r in rows)
    assert controller.state == "lane_change"            # with the blocker invisible, the lane is free
    kernel.neighbours = real_neighbours  # type: ignore[method-assign]
    blocked = EgoController(kernel, "quintic", parameters(), LaneMission("ego", target_lane_index=1))
    blocked.step()
    assert blocked.neighbours_dropped == 0 and blocked.state == "yield"


def test_the_ttc_check_predicts_the_ego_slowing_behind_a_stopped_car_it_follows() -> None:
    """Measured (ramp 1600 veh/h/lane, seed 5): a change out of the acceleration lane at 6-8 m/s and +1.8
    m/s2 was aborted because the check held that acceleration for the whole plan and ran the ego into a
    stopped car 48 m ahead in its own lane. The check now drives the ego with its speed controller (IDM,
    braking at most ``stop_decel_m_s2`` = 3 m/s2) and counts a leader it follows only where the bodies would
    touch. Oracles: 7 m/s stops within 7^2 / (2 x 3) = 8.2 m < 48 m, so no touch (the constant-acceleration
    check closes in at 1.8 m/s2 while the ego's outline still heads into the car: a finite TTC, 0.75 s with
    upright boxes, 3.6 s with the turned outline, whose heading takes it past the car); 15 m/s with the car
    8 m ahead cannot stop (37.5 m): TTC 0."""
    from cosim.control.plan_safety import check_times, ego_follow_motion, predicted_min_ttc
    from cosim.planning import ObstacleState, make_planner
    from cosim.planning.base import EgoState, PlanRequest
    from cosim.planning.manoeuvres import lane_change

    longitudinal = LongitudinalParameters(desired_speed_m_s=25.0)
    for speed, ahead_m, touches in ((7.0, 48.0, False), (15.0, 8.0 + 5.0, True)):
        ego = EgoState(speed=speed, acceleration=1.8, length=5.0)
        trajectory = make_planner("quintic").plan(PlanRequest(ego, lane_change(3.2, 6.0), ())).trajectory
        stopped = ObstacleState(s=ahead_m, d=0.0, speed=0.0, length=5.0, width=1.8, name="stopped")
        motion = ego_follow_motion(trajectory, (stopped,), ego, start_s=0.0, end_s=7.0, step_s=0.1, d_shift_m=0.0,
                                   parameters=longitudinal, max_speed_m_s=25.0, max_braking_m_s2=3.0)
        assert motion[0].shape == check_times(0.0, 7.0, 0.1).shape
        assert np.all(np.diff(motion[0]) >= -1e-12) and np.min(np.diff(motion[1])) >= -3.0 * 0.1 - 1e-12
        followed = predicted_min_ttc(trajectory, (stopped,), ego, start_s=0.0, end_s=7.0, step_s=0.1,
                                     ego_motion=motion, followed=frozenset({"stopped"}))
        constant = predicted_min_ttc(trajectory, (stopped,), ego, start_s=0.0, end_s=7.0, step_s=0.1,
                                     ego_accel_m_s2=1.8, ego_max_speed_m_s=25.0)
        assert (constant == 0.0) if touches else (0.0 < constant < 5.0)  # constant acceleration: a conflict
        assert followed == (0.0 if touches else math.inf)
