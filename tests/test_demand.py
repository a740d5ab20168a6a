"""Demand generation (exact counts, uniform times, determinism), speed schedules, and no-ego SUMO runs."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from cosim.control import ControllerParameters
import scipy.stats

from cosim.errors import InputError
from cosim.sumo.constants import EGO_LC_ACCEL_LAT_M_S2, EGO_MAX_SPEED_LAT_M_S
from cosim.sumo.demand import (HDV_CLASSES, VTYPES_FILE, BrakingSchedule, DemandSpec, OscillatingSchedule,
                               generate_demand, read_schedules, run_without_ego, write_run_inputs)
from cosim.sumo.netbuild import read_network


def _vehicles(route_file: Path) -> list[ET.Element]:
    return list(ET.parse(route_file).getroot().iter("vehicle"))


def test_counts_are_exactly_density_times_lanes_times_duration(tmp_path: Path) -> None:
    demand = generate_demand(DemandSpec("highway", 1200.0, 300.0, seed=1), tmp_path)
    assert demand.demanded_per_entry == {"hw_in": 1200 * 3 * 300 // 3600}  # = 300
    assert len(_vehicles(demand.route_file)) == 300
    demand = generate_demand(DemandSpec("intersection", 360.0, 600.0, seed=1), tmp_path)
    # 360 veh/h/lane * 600 s = 60 vehicles per lane; every entry has 1 lane (the main road widens to its
    # left-turn pocket only after the entry edge).
    assert demand.demanded_per_entry == {"east_in": 60, "west_in": 60, "north_in": 60, "south_in": 60}


def test_ramp_share_splits_a_total_set_by_the_mainline_lanes(tmp_path: Path) -> None:
    demand = generate_demand(DemandSpec("ramp", 900.0, 400.0, seed=2, ramp_share=0.25), tmp_path)
    total = 900 * 2 * 400 / 3600  # = 200: the downstream section (2 lanes) carries the density per lane
    assert demand.demanded == total
    assert demand.demanded_per_entry == {"ramp_in": 50, "hw_in": 150}
    default = generate_demand(DemandSpec("ramp", 900.0, 400.0, seed=2), tmp_path)
    assert default.demanded_per_entry == {"ramp_in": 40, "hw_in": 160}  # default share 0.2
    ids = [v.get("id") for v in _vehicles(default.route_file)]
    assert sum(i.startswith("ramp_in.") for i in ids) == 40


def test_departures_are_sorted_inside_the_period_and_uniform(tmp_path: Path) -> None:
    spec = DemandSpec("highway", 2000.0, 600.0, seed=7, begin_s=100.0)
    departs = [float(v.get("depart")) for v in _vehicles(generate_demand(spec, tmp_path).route_file)]
    assert departs == sorted(departs)
    assert 100.0 <= min(departs) and max(departs) < 700.0 + 0.01
    # Conditioned on its count, a Poisson process has uniform arrival times: a KS test must not reject.
    assert scipy.stats.kstest((np.array(departs) - 100.0) / 600.0, "uniform").pvalue > 0.01


def test_same_seed_same_bytes_other_seed_other_vehicles(tmp_path: Path) -> None:
    spec = DemandSpec("ramp", 1000.0, 300.0, seed=11)
    first = generate_demand(spec, tmp_path / "a").route_file.read_bytes()
    second = generate_demand(spec, tmp_path / "b").route_file.read_bytes()
    assert first == second
    other = generate_demand(DemandSpec("ramp", 1000.0, 300.0, seed=12), tmp_path / "c")
    assert other.route_file.read_bytes() != first
    a = [v.get("depart") for v in _vehicles(tmp_path / "a" / "demand.rou.xml")]
    b = [v.get("depart") for v in _vehicles(other.route_file)]
    assert len(a) == len(b) and a != b  # same counts, different vehicles


def test_class_mix_is_allocated_exactly_and_does_not_move_departures(tmp_path: Path) -> None:
    base = generate_demand(DemandSpec("highway", 1000.0, 360.0, seed=3), tmp_path / "a")
    assert base.demanded_per_class == {"normal": 210, "aggressive": 45, "cautious": 45}  # 300 x 0.7/0.15/0.15
    mix = {"normal": 0.5, "braking": 0.25, "wide_speed": 0.25}
    mixed = generate_demand(DemandSpec("highway", 1000.0, 360.0, seed=3, class_mix=mix), tmp_path / "b")
    types = [v.get("type") for v in _vehicles(mixed.route_file)]
    assert {t: types.count(t) for t in set(types)} == {"normal": 150, "braking": 75, "wide_speed": 75}
    assert [v.get("depart") for v in _vehicles(base.route_file)] == \
           [v.get("depart") for v in _vehicles(mixed.route_file)]


def test_routes_are_defined_and_exit_weights_steer_them(tmp_path: Path) -> None:
    info = read_network("intersection")
    demand = generate_demand(DemandSpec("intersection", 600.0, 600.0, seed=5,
                                        exit_weights={"east_out": 1.0, "north_out": 1.0}), tmp_path)
    root = ET.parse(demand.route_file).getroot()
    defined = {r.get("id"): tuple(r.get("edges").split()) for r in root.iter("route")}
    assert defined == {r.route_id: r.edges for r in info.routes}
    used = [v.get("route") for v in root.iter("vehicle")]
    assert used and all(defined[route][-1] in ("east_out", "north_out") for route in used)
    assert all(route.split("_to_")[0] == v.get("id").rsplit(".", 1)[0]
               for route, v in zip(used, root.iter("vehicle")))


@pytest.mark.parametrize("kwargs, field", [
    ({"network": "highway", "ramp_share": 0.3}, "ramp_share"),
    ({"network": "ramp", "class_mix": {"reckless": 1.0}}, "class_mix"),
    ({"network": "ramp", "density_veh_h_lane": -1.0}, "density_veh_h_lane"),
    ({"network": "ramp", "duration_s": 0.0}, "duration_s"),
])
def test_bad_demand_input_is_an_input_error(kwargs: dict, field: str, tmp_path: Path) -> None:
    arguments = {"density_veh_h_lane": 1000.0, "duration_s": 60.0, "seed": 0, **kwargs}
    with pytest.raises(InputError) as raised:
        generate_demand(DemandSpec(**arguments), tmp_path)
    assert raised.value.field == field


def test_vtypes_hold_every_class_and_the_ego_takeover_settings() -> None:
    types = {t.get("id"): t for t in ET.parse(VTYPES_FILE).getroot().iter("vType")}
    assert set(HDV_CLASSES) | {"ego", "ego_sumo", "slow_leader"} == set(types)
    ego = types["ego"]
    assert float(ego.get("maxSpeedLat")) == EGO_MAX_SPEED_LAT_M_S
    assert float(ego.get("lcAccelLat")) == EGO_LC_ACCEL_LAT_M_S2
    assert float(ego.get("speedFactor")) * 27.78 > 40.0 and float(ego.get("speedDev")) == 0.0
    assert set(read_schedules()) == {"braking", "wide_speed"}
    # the sumo baseline's ego has the ego's body and wants the controlled ego's desired speed (0.9 x limit)
    baseline = types["ego_sumo"]
    assert (baseline.get("length"), baseline.get("width")) == (ego.get("length"), ego.get("width"))
    assert float(baseline.get("speedFactor")) == ControllerParameters().speed_limit_factor
    assert float(baseline.get("speedDev")) == 0.0


def test_braking_schedule_decelerates_holds_and_releases() -> None:
    schedule = BrakingSchedule(first_s=10.0, period_s=40.0, window_s=12.0, decel_m_s2=3.0, target_m_s=8.0)
    step = 0.1
    assert schedule.command(9.9, 25.0, step) is None
    speed, t, trace = 25.0, 10.0, []
    while (command := schedule.command(t, speed, step)) is not None:
        speed, t = command, t + step
        trace.append(speed)
    assert math.isclose(t, 22.0, abs_tol=1e-9)  # released exactly when the 12 s window ends
    # 17 m/s at 3 m/s2 takes 5.67 s; then the target is held.
    assert math.isclose(trace[9], 25.0 - 3.0 * 1.0, abs_tol=1e-9)
    assert trace[-1] == 8.0 and min(trace) == 8.0
    assert all(b <= a for a, b in zip(trace, trace[1:]))
    assert schedule.command(50.0, 25.0, step) is not None  # next period starts at 10 + 40 s
    assert schedule.command(10.0, 5.0, step) == 5.0  # never accelerates while braking


def test_oscillating_schedule_stays_between_its_bounds_and_matches_the_start_speed() -> None:
    schedule = OscillatingSchedule(low_m_s=15.0, high_m_s=30.0, period_s=20.0)
    times = np.arange(0.0, 60.0, 0.1)
    for start_speed in (15.0, 21.0, 27.78, 30.0):
        phase = schedule.phase_for(start_speed)
        assert math.isclose(schedule.command(0.0, phase), start_speed, abs_tol=1e-9)
        speeds = np.array([schedule.command(t, phase) for t in times])
        assert speeds.min() >= 15.0 - 1e-9 and speeds.max() <= 30.0 + 1e-9
        assert np.allclose([schedule.command(t + 20.0, phase) for t in times[:50]], speeds[:50])
    peak_accel = np.max(np.abs(np.diff(speeds) / 0.1))
    assert peak_accel == pytest.approx(math.pi * 15.0 / 20.0, rel=1e-3)  # amp * 2 pi / period


# --- closed loop: SUMO without ego ------------------------------------------------------------------------

def _run(tmp: Path, spec: DemandSpec, duration_s: float, seed: int = 0):
    return run_without_ego(write_run_inputs(spec, tmp), duration_s, seed=seed)


@pytest.fixture(scope="module")
def highway_run(tmp_path_factory: pytest.TempPathFactory):
    spec = DemandSpec("highway", 1000.0, 300.0, seed=4)
    return _run(tmp_path_factory.mktemp("highway"), spec, 300.0)


@pytest.mark.sumo
def test_highway_inserts_a_moderate_demand(highway_run) -> None:
    assert highway_run.demanded == 250
    assert highway_run.inserted >= 0.95 * highway_run.demanded


@pytest.mark.sumo
def test_highway_conserves_vehicles_and_detectors_count_every_arrival(highway_run) -> None:
    result = highway_run
    assert result.inserted == result.arrived + result.running
    assert result.pending == result.demanded - result.inserted
    # Loops sit 20 m before the end of the exit lanes: every arrived vehicle passed one, no one else did
    # except vehicles still running on those last 20 m.
    assert result.arrived <= result.detector_total <= result.arrived + result.running
    assert result.collisions == 0 and result.teleports == 0


@pytest.mark.sumo
@pytest.mark.parametrize("network, density, duration_s", [("ramp", 1200.0, 180.0), ("intersection", 300.0, 300.0)])
def test_conservation_on_ramp_and_intersection(network: str, density: float, duration_s: float,
                                               tmp_path: Path) -> None:
    spec = DemandSpec(network, density, 120.0, seed=9, class_mix={"normal": 0.6, "braking": 0.2, "wide_speed": 0.2})
    result = _run(tmp_path, spec, duration_s)
    assert result.inserted == result.arrived + result.running
    assert result.arrived <= result.detector_total <= result.arrived + result.running
    assert result.teleports == 0
    # every entry delivers vehicles to an exit: on the ramp network this means ramp traffic merged
    assert all(result.arrived_per_entry[entry] > 0 for entry in result.arrived_per_entry)


@pytest.mark.sumo
def test_same_seed_gives_identical_counts(tmp_path: Path) -> None:
    spec = DemandSpec("ramp", 1500.0, 90.0, seed=21, class_mix={"normal": 0.8, "wide_speed": 0.2})
    first = _run(tmp_path / "a", spec, 120.0, seed=3)
    second = _run(tmp_path / "b", spec, 120.0, seed=3)
    assert first == second
    assert first.arrived > 0


def test_unknown_exit_weight_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not an exit edge"):
        generate_demand(DemandSpec("intersection", 300.0, 60.0, seed=0, exit_weights={"nowhere": 1.0}), tmp_path)


@pytest.mark.sumo
def test_speed_schedules_act_in_sumo(tmp_path: Path) -> None:
    import libsumo

    from cosim.sumo.constants import controlled_run_options
    from cosim.sumo.demand import SpeedScheduler

    spec = DemandSpec("highway", 60.0, 60.0, seed=2, class_mix={"braking": 0.5, "wide_speed": 0.5})
    inputs = write_run_inputs(spec, tmp_path)
    libsumo.start(["sumo", *inputs.sumo_arguments(), *controlled_run_options(seed=0)])
    scheduler = SpeedScheduler(inputs.additional_files[0])
    speeds: dict[str, list[float]] = {}
    try:
        for _ in range(700):  # 70 s
            libsumo.simulationStep()
            scheduler.step(libsumo)
            for vehicle_id in libsumo.vehicle.getIDList():
                speeds.setdefault(vehicle_id, []).append(libsumo.vehicle.getSpeed(vehicle_id))
        types = {vehicle_id: libsumo.vehicle.getTypeID(vehicle_id) for vehicle_id in libsumo.vehicle.getIDList()}
    finally:
        libsumo.close()
    braking = [v for v, t in types.items() if t == "braking" and len(speeds[v]) > 300]
    waving = [v for v, t in types.items() if t == "wide_speed" and len(speeds[v]) > 300]
    assert braking and waving
    for vehicle_id in braking:  # brakes at 3 m/s2 from 15 s after departure down to 8 m/s
        trace = np.array(speeds[vehicle_id])
        assert trace[:140].min() > 20.0
        assert trace[150:300].min() == pytest.approx(8.0, abs=0.05)
        assert np.diff(trace[150:170]) / 0.1 == pytest.approx(-3.0, abs=1e-6)
    for vehicle_id in waving:  # one full 20 s period visits both ends of [15, 30] m/s
        trace = np.array(speeds[vehicle_id][:300])
        assert trace.min() == pytest.approx(15.0, abs=0.1) and trace.max() == pytest.approx(30.0, abs=0.6)
