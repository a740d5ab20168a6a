"""The kernel interface, its lane-frame geometry, the fake kernel and the libsumo/traci kernel.

Oracles: closed-form geometry (straight lines, circle arcs), Euler kinematics, SUMO's documented mode
values, and real SUMO runs on the straight test road of ``conftest.straight_road`` (eastbound lane
centres at y = -8.0, -4.8, -1.6; westbound at y = 1.6, 4.8).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim.errors import InputError, SimulationError
from cosim.sumo.constants import (
    LANE_CHANGE_MODE_DEFAULT,
    SPEED_MODE_DEFAULT,
    controlled_run_options,
)
from cosim.sumo.fake_kernel import FakeKernel, FakeRoad
from cosim.sumo.geometry import (
    PolylineFrame,
    heading_rad_to_navigation_deg,
    navigation_deg_to_heading_rad,
    velocity_in_frame,
)
from cosim.sumo.kernel import RunOptions, SimulationKernel, lane_centre_offset
from cosim.sumo.libsumo_kernel import LibsumoKernel

finite = st.floats(min_value=-500.0, max_value=500.0, allow_nan=False)


# --- constants -------------------------------------------------------------------------------------------
def test_mode_masks_match_sumo_documented_defaults() -> None:
    assert SPEED_MODE_DEFAULT == 31          # "all checks on" in SUMO's TraCI docs
    assert LANE_CHANGE_MODE_DEFAULT == 1621  # 0b011001010101, SUMO's documented default


def test_controlled_run_options() -> None:
    options = controlled_run_options(step_length_s=0.1, lateral_resolution_m=0.8, seed=7)
    pairs = dict(zip(options[::2], options[1::2]))
    assert float(pairs["--step-length"]) == 0.1
    assert float(pairs["--lateral-resolution"]) == 0.8
    assert pairs["--collision.action"] == "warn"
    assert pairs["--collision.check-junctions"] == "true"
    assert pairs["--seed"] == "7"
    assert "--lateral-resolution" not in controlled_run_options(lateral_resolution_m=None)
    with pytest.raises(ValueError):
        controlled_run_options(step_length_s=0.0)


# --- geometry --------------------------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(x0=finite, y0=finite, angle=st.floats(-math.pi, math.pi), length=st.floats(1.0, 800.0),
       along=st.floats(-100.0, 900.0), offset=st.floats(-20.0, 20.0))
def test_straight_projection_is_exact(x0: float, y0: float, angle: float, length: float, along: float,
                                      offset: float) -> None:
    ux, uy = math.cos(angle), math.sin(angle)
    # a straight lane sampled with an interior vertex (collinear), as netconvert writes long edges
    frame = PolylineFrame([(x0, y0), (x0 + 0.3 * length * ux, y0 + 0.3 * length * uy),
                           (x0 + length * ux, y0 + length * uy)])
    x = x0 + along * ux - offset * uy   # left of the direction of travel is +90 degrees
    y = y0 + along * uy + offset * ux
    point = frame.project(x, y)
    assert point.s_m == pytest.approx(along, abs=1e-7)   # also before the start and beyond the end
    assert point.d_m == pytest.approx(offset, abs=1e-7)
    assert math.cos(point.heading_rad - angle) == pytest.approx(1.0, abs=1e-9)
    assert frame.point_at(along, offset) == pytest.approx((x, y), abs=1e-7)


def test_circle_arc_projection_matches_polar_coordinates() -> None:
    """A left-turning arc of radius R about (0, R), sampled every 0.04 degrees: a point at polar angle phi
    (from the start) and radius r lies at s = R phi and d = R - r (the centre is on the left)."""
    radius, sweep, samples = 100.0, math.pi / 2, 2251
    phis = np.linspace(0.0, sweep, samples)
    frame = PolylineFrame(np.column_stack((radius * np.sin(phis), radius - radius * np.cos(phis))))
    rng = np.random.default_rng(3)
    phi = rng.uniform(0.05, sweep - 0.05, 200)
    r = radius + rng.uniform(-5.0, 5.0, 200)
    s, d, heading = frame.project_many(r * np.sin(phi), radius - r * np.cos(phi))
    chord_error = radius * (1.0 - math.cos(0.5 * sweep / (samples - 1)))  # sagitta [m]
    assert chord_error < 1e-4
    assert np.max(np.abs(s - radius * phi)) < 5e-3     # |r - R| * half a sampling angle, at most
    assert np.max(np.abs(d - (radius - r))) < 2 * chord_error + 1e-9
    assert np.max(np.abs(heading - phi)) <= sweep / (samples - 1)
    assert frame.length_m == pytest.approx(radius * sweep, rel=1e-6)


def test_frame_rejects_degenerate_polylines() -> None:
    with pytest.raises(ValueError):
        PolylineFrame([(1.0, 2.0)])
    with pytest.raises(ValueError):
        PolylineFrame([(1.0, 2.0), (1.0, 2.0)])


@given(vx=finite, vy=finite, heading=st.floats(-math.pi, math.pi))
def test_velocity_in_frame_is_a_rotation(vx: float, vy: float, heading: float) -> None:
    along, left = velocity_in_frame(vx, vy, heading)
    assert math.hypot(along, left) == pytest.approx(math.hypot(vx, vy), abs=1e-9)
    back_x = along * math.cos(heading) - left * math.sin(heading)
    back_y = along * math.sin(heading) + left * math.cos(heading)
    assert (back_x, back_y) == pytest.approx((vx, vy), abs=1e-9)


def test_navigation_angles() -> None:
    assert navigation_deg_to_heading_rad(0.0) == pytest.approx(math.pi / 2)   # north
    assert navigation_deg_to_heading_rad(90.0) == pytest.approx(0.0)          # east
    assert navigation_deg_to_heading_rad(180.0) == pytest.approx(-math.pi / 2)
    for angle in (0.0, 37.0, 90.0, 181.0, 359.0):
        assert heading_rad_to_navigation_deg(navigation_deg_to_heading_rad(angle)) == pytest.approx(angle)


def test_lane_centre_offset() -> None:
    widths = (3.2, 3.5, 3.0)
    assert lane_centre_offset(widths, 0, 2) == pytest.approx(1.6 + 3.5 + 1.5)
    assert lane_centre_offset(widths, 2, 0) == pytest.approx(-(1.6 + 3.5 + 1.5))
    assert lane_centre_offset(widths, 1, 1) == 0.0
    with pytest.raises(IndexError):
        lane_centre_offset(widths, 0, 3)


# --- fake kernel -----------------------------------------------------------------------------------------
def started_fake(**kwargs: object) -> FakeKernel:
    kernel = FakeKernel(**kwargs)  # type: ignore[arg-type]
    kernel.start(RunOptions(step_length_s=0.1))
    return kernel


def test_both_kernels_satisfy_the_interface() -> None:
    assert isinstance(FakeKernel(), SimulationKernel)
    assert isinstance(LibsumoKernel(), SimulationKernel)


def test_fake_constant_speed_is_euler_exact() -> None:
    kernel = started_fake()
    kernel.add_vehicle("v", ["road"], depart_lane_index=2, depart_pos_m=10.0, depart_speed_m_s=20.0)
    kernel.step()
    assert kernel.ego_state("v").lane_pos_m == 10.0    # inserted in this step, not moved
    for _ in range(25):
        kernel.step()
    state = kernel.ego_state("v")
    assert state.lane_pos_m == pytest.approx(10.0 + 20.0 * 25 * 0.1)
    assert state.distance_m == pytest.approx(20.0 * 25 * 0.1)
    assert (state.y_m, state.lane_index, state.accel_m_s2) == (pytest.approx(2.5 * 3.2), 2, 0.0)


def test_fake_track_follows_a_quintic_and_respects_the_lateral_limit() -> None:
    def plan(t: float) -> float:
        u = min(t / 3.0, 1.0)
        return 3.2 * (10 * u**3 - 15 * u**4 + 6 * u**5)

    for raised in (True, False):
        kernel = started_fake()
        kernel.add_vehicle("ego", ["road"], depart_lane_index=0, depart_pos_m=50.0, depart_speed_m_s=20.0)
        kernel.step()
        if raised:
            kernel.take_over("ego")
        errors, lateral_speeds = [], []
        for k in range(1, 36):
            kernel.track("ego", 20.0 * k * 0.1, plan(k * 0.1), 0)
            kernel.step()
            errors.append(kernel.offset_from_lane("ego", 0) - plan(k * 0.1))
            lateral_speeds.append(kernel.ego_state("ego").lateral_speed_m_s)
        if raised:
            assert max(map(abs, errors)) < 1e-9
            assert kernel.ego_state("ego").lane_index == 1
        else:  # 1 m/s default: at t = 1.5 s the plan is at 1.6 m, the vehicle at most at 1.5 m
            assert max(lateral_speeds) <= 1.0 + 1e-12
            assert max(map(abs, errors)) >= 0.1 - 1e-9


def test_fake_neighbours_in_the_road_frame() -> None:
    kernel = started_fake()
    kernel.add_vehicle("ego", ["road"], depart_lane_index=1, depart_pos_m=200.0, depart_speed_m_s=20.0)
    kernel.add_vehicle("ahead_left", ["road"], depart_lane_index=2, depart_pos_m=240.0, depart_speed_m_s=25.0)
    kernel.add_vehicle("behind_right", ["road"], depart_lane_index=0, depart_pos_m=170.0, depart_speed_m_s=15.0)
    kernel.add_vehicle("far", ["road"], depart_lane_index=1, depart_pos_m=400.0, depart_speed_m_s=20.0)
    kernel.step()
    found = {n.vehicle_id: n for n in kernel.neighbours("ego", 100.0)}
    assert set(found) == {"ahead_left", "behind_right"}
    assert (found["ahead_left"].rel_s_m, found["ahead_left"].rel_d_m) == pytest.approx((40.0, 3.2))
    assert (found["behind_right"].rel_s_m, found["behind_right"].rel_d_m) == pytest.approx((-30.0, -3.2))
    assert found["ahead_left"].rel_vs_m_s == 25.0


def test_fake_collision_loop_and_arrival() -> None:
    kernel = started_fake(road=FakeRoad(length_m=300.0), loops={"loop": (1, 150.0)})
    kernel.add_vehicle("fast", ["road"], depart_lane_index=1, depart_pos_m=100.0, depart_speed_m_s=30.0)
    kernel.add_vehicle("slow", ["road"], depart_lane_index=1, depart_pos_m=120.0, depart_speed_m_s=10.0)
    kernel.step()
    # gap 20 - 5 = 15 m closes at 20 m/s: the bodies touch after 0.75 s, i.e. at the end of step 8
    first = None
    for k in range(1, 30):
        kernel.step()
        if kernel.collisions() and first is None:
            first = k
            assert (kernel.collisions()[0].collider_id, kernel.collisions()[0].victim_id) == ("fast", "slow")
    assert first == 8
    for _ in range(100):
        kernel.step()
        if "fast" in kernel.arrived_ids():
            break
    assert "fast" not in kernel.vehicle_ids()
    # arrival when the front reaches 300 m: (300 - 100) / 30 m/s = 6.67 s -> step 67 after insertion
    assert kernel.time_s == pytest.approx(6.8)
    assert kernel.loop_counts() == {"loop": 2}    # both passed 150 m in lane 1 by then


def test_fake_rejects_bad_requests() -> None:
    kernel = FakeKernel()
    with pytest.raises(SimulationError):
        kernel.step()
    kernel.start(RunOptions())
    with pytest.raises(InputError):
        kernel.add_vehicle("v", ["elsewhere"])
    with pytest.raises(InputError):
        kernel.add_vehicle("v", ["road"], depart_lane_index=3)
    kernel.add_vehicle("v", ["road"])
    kernel.step()
    with pytest.raises(InputError):
        kernel.offset_from_lane("v", 5)
    with pytest.raises(SimulationError):
        kernel.ego_state("nobody")


# --- libsumo / traci kernel ------------------------------------------------------------------------------
def start_sumo(road: dict[str, Path], **kernel_options: object) -> LibsumoKernel:
    kernel = LibsumoKernel(**kernel_options)  # type: ignore[arg-type]
    kernel.start(RunOptions(net_file=road["net"], route_files=(road["types"],)))
    return kernel


def add_neighbourhood(kernel: LibsumoKernel) -> None:
    """Ego at 450 m on a_1; neighbours in every lane, behind, ahead on the next edge, oncoming, too far."""
    kernel.add_vehicle("ego", ["a", "b"], type_id="car", depart_lane_index=1, depart_pos_m=450.0,
                       depart_speed_m_s=20.0)
    kernel.add_vehicle("ahead_right", ["a", "b"], type_id="car", depart_lane_index=0, depart_pos_m=480.0,
                       depart_speed_m_s=20.0)
    kernel.add_vehicle("behind_left", ["a", "b"], type_id="car", depart_lane_index=2, depart_pos_m=400.0,
                       depart_speed_m_s=20.0)
    kernel.add_vehicle("next_edge", ["b"], type_id="car", depart_lane_index=1, depart_pos_m=40.0,
                       depart_speed_m_s=20.0)
    kernel.add_vehicle("oncoming", ["-a"], type_id="car", depart_lane_index=0, depart_pos_m=60.0,
                       depart_speed_m_s=15.0)
    kernel.add_vehicle("too_far", ["a", "b"], type_id="car", depart_lane_index=1, depart_pos_m=330.0,
                       depart_speed_m_s=20.0)


@pytest.mark.sumo
def test_sumo_neighbours_on_a_straight_road(straight_road: dict[str, Path]) -> None:
    kernel = start_sumo(straight_road)
    try:
        add_neighbourhood(kernel)
        kernel.step()
        ego = kernel.ego_state("ego")
        assert (ego.x_m, ego.y_m, ego.lane_pos_m, ego.heading_rad) == pytest.approx((447.5, -4.8, 450.0, 0.0))
        found = {n.vehicle_id: n for n in kernel.neighbours("ego", 100.0)}
        assert set(found) == {"ahead_right", "behind_left", "next_edge", "oncoming"}
        # insertion places front bumpers at departPos: the offsets follow from the network coordinates
        assert (found["ahead_right"].rel_s_m, found["ahead_right"].rel_d_m) == pytest.approx((30.0, -3.2))
        assert (found["behind_left"].rel_s_m, found["behind_left"].rel_d_m) == pytest.approx((-50.0, 3.2))
        assert (found["next_edge"].rel_s_m, found["next_edge"].rel_d_m) == pytest.approx((90.0, 0.0))
        oncoming = found["oncoming"]   # front at x = 500 - 60 = 440 heading west: centre at 442.5
        assert (oncoming.rel_s_m, oncoming.rel_d_m) == pytest.approx((-5.0, 4.8 + 4.8))
        assert (oncoming.rel_vs_m_s, oncoming.rel_vd_m_s) == pytest.approx((-15.0, 0.0), abs=1e-9)
        assert oncoming.heading_rad == pytest.approx(math.pi)
        kernel.take_over("ego")
        for _ in range(20):            # everybody moves; the frame stays exact on the straight road
            kernel.set_ego_speed("ego", 20.0)
            kernel.step()
            ego = kernel.ego_state("ego")
            for n in kernel.neighbours("ego", 100.0):
                assert (n.rel_s_m, n.rel_d_m) == pytest.approx((n.x_m - ego.x_m, n.y_m - ego.y_m), abs=1e-6)
                assert n.rel_vs_m_s == pytest.approx(n.speed_m_s * math.cos(n.heading_rad), abs=1e-9)
                assert math.hypot(n.x_m - ego.x_m, n.y_m - ego.y_m) <= 100.0
        assert kernel.lane_widths("a") == (3.2, 3.2, 3.2)
    finally:
        kernel.close()


def neighbour_snapshot(road: dict[str, Path], **kernel_options: object) -> list[tuple]:
    kernel = start_sumo(road, **kernel_options)
    try:
        add_neighbourhood(kernel)
        kernel.step()
        snapshots = []
        for _ in range(10):
            kernel.step()
            snapshots.append(sorted(tuple(vars(n).values()) for n in kernel.neighbours("ego", 100.0)))
            snapshots.append([tuple(vars(kernel.ego_state("ego")).values())])
        return snapshots
    finally:
        kernel.close()


@pytest.mark.sumo
def test_sumo_context_scan_and_traci_agree(straight_road: dict[str, Path]) -> None:
    reference = neighbour_snapshot(straight_road)
    assert neighbour_snapshot(straight_road, neighbour_query="scan") == reference
    assert neighbour_snapshot(straight_road, backend="traci") == reference


@pytest.mark.sumo
def test_sumo_collision_reported_when_bodies_touch(straight_road: dict[str, Path]) -> None:
    kernel = start_sumo(straight_road)
    try:
        kernel.add_vehicle("ego", ["a", "b"], type_id="car", depart_lane_index=1, depart_pos_m=100.0,
                           depart_speed_m_s=10.0)
        kernel.add_vehicle("slow", ["a", "b"], type_id="car", depart_lane_index=1, depart_pos_m=140.0,
                           depart_speed_m_s=10.0)
        kernel.step()
        kernel.take_over("ego")   # speed mode 0: the ego jumps to 30 m/s and drives into the slower car
        reported = []
        for _ in range(25):
            kernel.set_ego_speed("ego", 30.0)
            kernel.set_ego_speed("slow", 10.0)
            kernel.step()
            ego, slow = kernel.ego_state("ego"), kernel.ego_state("slow")
            gap = (slow.lane_pos_m - slow.length_m) - ego.lane_pos_m  # bumper to bumper [m]
            pairs = {(c.collider_id, c.victim_id) for c in kernel.collisions()}
            reported.append((gap, ("ego", "slow") in pairs))
        touching = [hit for gap, hit in reported if gap <= 0.0 and -gap < slow.length_m + ego.length_m]
        apart = [hit for gap, hit in reported if gap > 1e-9]
        assert apart and not any(apart)            # nothing reported before the bodies touch
        assert touching and all(touching)          # reported every step while they overlap
    finally:
        kernel.close()


@pytest.mark.sumo
def test_sumo_arrival_teleport_and_loop(straight_road: dict[str, Path], tmp_path: Path) -> None:
    loops = tmp_path / "loops.add.xml"
    loops.write_text('<additional><inductionLoop id="loop_a1" lane="a_1" pos="300" period="60" '
                     f'file="{tmp_path / "loops.out.xml"}"/></additional>')
    kernel = LibsumoKernel()
    kernel.start(RunOptions(net_file=straight_road["net"], route_files=(straight_road["types"],),
                            additional_files=(loops,), extra_options=("--time-to-teleport", "1")))
    try:
        kernel.add_vehicle("leaving", ["b"], type_id="car", depart_lane_index=0, depart_pos_m=481.0,
                           depart_speed_m_s=20.0)
        for lane in range(3):     # a wall of cars held at 0 m/s: they wait and are teleported
            kernel.add_vehicle(f"wall{lane}", ["a", "b"], type_id="car", depart_lane_index=lane,
                               depart_pos_m=450.0, depart_speed_m_s=0.0)
        for i, pos in enumerate((280.0, 240.0, 200.0)):
            kernel.add_vehicle(f"lane1_{i}", ["a", "b"], type_id="car", depart_lane_index=1, depart_pos_m=pos,
                               depart_speed_m_s=15.0)
        kernel.add_vehicle("lane0", ["a", "b"], type_id="car", depart_lane_index=0, depart_pos_m=280.0,
                           depart_speed_m_s=15.0)
        kernel.step()
        slow_steps: dict[str, int] = {}
        arrival_step, teleports = None, []
        for k in range(1, 80):    # 8 s
            if arrival_step is None:
                kernel.set_ego_speed("leaving", 20.0)
            for lane in range(3):
                kernel.set_ego_speed(f"wall{lane}", 0.0)
            kernel.step()
            if "leaving" in kernel.arrived_ids():
                arrival_step = k
            for vid in kernel.teleported_ids():
                teleports.append((vid, slow_steps.get(vid, 0)))
            for vid in kernel.vehicle_ids():
                slow_steps[vid] = slow_steps.get(vid, 0) + 1 if kernel.ego_state(vid).speed_m_s < 0.1 else 0
        # front at 481 + 2 m per step reaches the lane end (500 m) in step 10
        assert arrival_step == 10
        # only a vehicle that stood still for at least the time-to-teleport (1 s = 10 steps) is teleported
        assert teleports and all(waited >= 10 for _, waited in teleports)
        # three cars drove over the loop on a_1; the one on a_0 did not count
        assert kernel.loop_counts() == {"loop_a1": 3}
    finally:
        kernel.close()


@pytest.mark.sumo
def test_sumo_start_errors(straight_road: dict[str, Path], tmp_path: Path) -> None:
    with pytest.raises(InputError, match="missing.net.xml"):
        LibsumoKernel().start(RunOptions(net_file=tmp_path / "missing.net.xml"))
    broken = tmp_path / "broken.net.xml"
    broken.write_text("this is not a network")
    with pytest.raises(SimulationError):
        LibsumoKernel().start(RunOptions(net_file=broken))
    with pytest.raises(SimulationError, match="invalid document structure"):  # sumo's own message
        LibsumoKernel(backend="traci").start(RunOptions(net_file=broken))
    kernel = start_sumo(straight_road)
    try:
        with pytest.raises(SimulationError):
            kernel.start(RunOptions(net_file=straight_road["net"]))
        with pytest.raises(SimulationError):
            LibsumoKernel().start(RunOptions(net_file=straight_road["net"]))  # one libsumo per process
        with pytest.raises(SimulationError, match="nobody"):
            kernel.ego_state("nobody")
        kernel.add_vehicle("late", ["a", "b"], type_id="car")
        with pytest.raises(SimulationError, match="not in the network"):
            kernel.ego_state("late")      # added, but inserted only by the next step
        kernel.step()
        assert kernel.ego_state("late").lane_pos_m == pytest.approx(0.0)
        with pytest.raises(InputError):
            kernel.offset_from_lane("late", 3)
    finally:
        kernel.close()
    kernel.close()  # twice is fine
    with pytest.raises(SimulationError):
        kernel.step()


@pytest.mark.sumo
def test_sumo_lateral_tracking_needs_the_sublane_model(straight_road: dict[str, Path]) -> None:
    kernel = LibsumoKernel()
    kernel.start(RunOptions(net_file=straight_road["net"], route_files=(straight_road["types"],),
                            lateral_resolution_m=None))
    try:
        kernel.add_vehicle("ego", ["a", "b"], type_id="car", depart_lane_index=0, depart_pos_m=100.0,
                           depart_speed_m_s=20.0)
        kernel.step()
        kernel.take_over("ego")
        kernel.track("ego", 2.5, 0.0, 0)          # longitudinal control works without it
        kernel.step()
        assert kernel.ego_state("ego").distance_m == pytest.approx(2.5)
        with pytest.raises(SimulationError, match="sublane"):
            kernel.track("ego", 5.0, 0.5, 0)
    finally:
        kernel.close()


@pytest.mark.sumo
def test_sumo_lateral_offsets_are_those_of_sumos_collision_check(straight_road: dict[str, Path]) -> None:
    """A creeping lane change turns the ego's body; ``rel_d_m`` stays the difference of SUMO's lateral
    positions (front bumpers, the frame SUMO's sublane collision check and the ego's ``d`` use), not of the
    turned body centres, which differ by (L/2) sin(angle) (0.5 m at 11.5 degrees; found in a run where the
    ego creeping at 1 m/s saw a car alongside 0.5 m further away than SUMO did, and SUMO reported a side
    collision)."""
    kernel = start_sumo(straight_road)
    try:
        kernel.add_vehicle("ego", ["a", "b"], type_id="car", depart_lane_index=0, depart_pos_m=200.0,
                           depart_speed_m_s=1.0)
        kernel.add_vehicle("beside", ["a", "b"], type_id="car", depart_lane_index=1, depart_pos_m=197.0,
                           depart_speed_m_s=1.0)
        kernel.step()
        kernel.take_over("ego")
        kernel.take_over("beside")
        offsets = []
        for _ in range(12):   # 0.06 m sideways per 0.1 m forward: the body turns by up to atan(0.6)
            for vehicle_id in ("ego", "beside"):
                state = kernel.ego_state(vehicle_id)
                d = kernel.offset_from_lane(vehicle_id, 0) + (0.06 if vehicle_id == "ego" else 0.0)
                kernel.track(vehicle_id, state.distance_m + 0.1, d, 0)
            kernel.step()
            ego, beside = kernel.ego_state("ego"), kernel.ego_state("beside")
            (found,) = [n for n in kernel.neighbours("ego", 50.0) if n.vehicle_id == "beside"]
            sumo_offset = (3.2 + beside.lateral_offset_m) - ego.lateral_offset_m  # SUMO's lateral positions
            offsets.append((found.rel_d_m, sumo_offset, abs(ego.heading_rad)))
        turned = [row for row in offsets if row[2] > math.radians(5.0)]
        assert turned, "the ego's body never turned: the test does not test the frame"
        for rel_d, sumo_offset, heading in offsets:
            assert rel_d == pytest.approx(sumo_offset, abs=1e-6)
        # the neighbour's body heading relative to its lane, as the ego sees it from beside
        (ego_seen,) = [n for n in kernel.neighbours("beside", 50.0) if n.vehicle_id == "ego"]
        assert ego_seen.rel_heading_rad == pytest.approx(ego.heading_rad, abs=1e-9)  # straight road along x
        assert abs(ego_seen.rel_heading_rad) > math.radians(5.0)
        # ... where the turned body centres are visibly apart from it
        centre_offset = (beside.y_m - ego.y_m)
        assert abs(centre_offset - offsets[-1][1]) > 0.5 * 5.0 * math.sin(turned[-1][2]) - 0.05
    finally:
        kernel.close()


@pytest.mark.sumo
def test_sumo_speed_limits_ahead_follow_the_route_through_the_junction() -> None:
    """On the bundled intersection, an ego in the left-turn lane of west_near: the lanes ahead are the
    junction's internal lanes of the left turn (9.26 m/s) and north_out (13.89 m/s), at the distances the
    network's lane lengths give, nearest first; beyond the horizon nothing."""
    import sumolib
    from cosim.sumo.netbuild import net_file
    net = net_file("intersection")
    network = sumolib.net.readNet(str(net), withInternal=True)
    kernel = LibsumoKernel()
    kernel.start(RunOptions(net_file=net))
    try:
        kernel.add_vehicle("ego", ["west_near", "north_out"], depart_lane_index=1, depart_pos_m=100.0,
                           depart_speed_m_s=0.0)
        kernel.step()
        ahead = kernel.speed_limits_ahead("ego", 300.0)
        to_end = network.getLane("west_near_1").getLength() - kernel.ego_state("ego").lane_pos_m
        (first, turn_limit), *rest = ahead
        assert first == pytest.approx(to_end) and turn_limit == pytest.approx(9.26)
        internal = [limit for _, limit in rest[:-1]]
        assert all(limit == pytest.approx(9.26) for limit in internal)
        assert rest[-1][1] == pytest.approx(13.89)  # north_out, after the internal lanes of the turn
        assert [distance for distance, _ in ahead] == sorted(distance for distance, _ in ahead)
        assert kernel.speed_limits_ahead("ego", first - 1.0) == ()
    finally:
        kernel.close()
