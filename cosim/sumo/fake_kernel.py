"""A pure-Python :class:`cosim.sumo.kernel.SimulationKernel`: vehicles moved kinematically on a straight road.

The road is one edge (``FakeRoad.edge_id``) along +x from x = 0 to ``length_m``, with ``lane_count``
lanes of equal width; lane 0 is the rightmost, its centre at y = width / 2, lane i's at (i + 1/2) * width.
Every vehicle keeps its speed unless a speed was commanded (``set_ego_speed``, which, as in SUMO, holds
until changed), and moves sideways only when shifted (``shift_ego_laterally``), at most
``maxSpeedLat * dt`` per step (1 m/s unless :meth:`FakeKernel.take_over` raised it). Positions follow
SUMO's Euler update (``front += v_next * dt``). Nobody reacts to anybody: it is a test harness for the
controller's perception, planning and tracking, not a traffic model.

Bodies stay aligned with the road (heading 0, also while moving sideways); collisions are overlaps of
these axis-aligned rectangles; a lane listed in ``FakeRoad.lane_end_m`` ends at that x (``lane_ends``
reports it; nothing stops a vehicle there: the controller must); ``ask_for_gap`` calls are recorded in
``FakeKernel.gap_requests``, and nobody reacts to them; vehicles arrive when the front bumper
reaches the road end; induction loops ``(lane_index, position_m)`` count front bumpers crossing them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

from cosim.errors import InputError, SimulationError
from cosim.sumo.constants import EGO_MAX_SPEED_LAT_M_S
from cosim.sumo.kernel import Collision, NeighbourState, RunOptions, VehicleState, lane_centre_offset

DEFAULT_MAX_SPEED_LAT_M_S = 1.0  # [m/s] SUMO's default vType maxSpeedLat
LATERAL_TOLERANCE_M = 1e-4  # [m] a lateral command below this is sent as exactly 0.0 (as LibsumoKernel does)


@dataclass(frozen=True)
class FakeRoad:
    """The straight road of the fake kernel (lengths [m])."""

    lane_count: int = 3
    lane_width_m: float = 3.2
    length_m: float = 1000.0
    edge_id: str = "road"
    speed_limit_m_s: float = 50.0
    lane_end_m: tuple[tuple[int, float], ...] = ()  # (lane index, x [m]) of lanes that end before the road
    #                                               does (an acceleration lane); the others run to its end
    speed_zones: tuple[tuple[float, float], ...] = ()  # (x [m], limit [m/s]) from where another limit holds
    #                                                  (all lanes), increasing x; before the first,
    #                                                  ``speed_limit_m_s``


@dataclass(frozen=True)
class FakeVehicleType:
    """Body size [m] of a vehicle type (SUMO's passenger-car defaults)."""

    length_m: float = 5.0
    width_m: float = 1.8


@dataclass
class _Vehicle:
    vehicle_id: str
    length_m: float
    width_m: float
    front_x_m: float
    centre_y_m: float
    speed_m_s: float
    accel_m_s2: float = 0.0
    lateral_speed_m_s: float = 0.0
    distance_m: float = 0.0
    commanded_speed_m_s: float | None = None
    pending_shift_m: float = 0.0
    max_speed_lat_m_s: float = DEFAULT_MAX_SPEED_LAT_M_S


@dataclass
class FakeKernel:
    """SimulationKernel over :class:`FakeRoad` (see the module docstring)."""

    road: FakeRoad = field(default_factory=FakeRoad)
    vehicle_types: Mapping[str, FakeVehicleType] = field(
        default_factory=lambda: {"DEFAULT_VEHTYPE": FakeVehicleType()})
    loops: Mapping[str, tuple[int, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._running = False
        self._time_s = 0.0
        self._dt = 0.0
        self._vehicles: dict[str, _Vehicle] = {}
        self._pending: list[_Vehicle] = []
        self._collisions: tuple[Collision, ...] = ()
        self._arrived: tuple[str, ...] = ()
        self._departed: tuple[str, ...] = ()
        self._loop_counts = {loop: 0 for loop in self.loops}
        self.last_shift_m = 0.0  # [m] the lateral move the last track() commanded
        self.gap_requests: list[tuple[float, int | None, bool]] = []  # (time [s], target lane, discretionary)

    # --- lifecycle and stepping ------------------------------------------------------------------------------
    def start(self, run: RunOptions) -> None:
        """Start at t = 0 with ``run.step_length_s``; SUMO input files and the seed are not used."""
        if self._running:
            raise SimulationError("kernel already started; close() it first")
        if run.step_length_s <= 0.0:
            raise InputError(f"expected a positive step length, got {run.step_length_s}", field="step_length_s")
        self.__post_init__()
        self._dt = float(run.step_length_s)
        self._running = True

    def close(self) -> None:
        """End the simulation; safe to call twice."""
        self._running = False

    def _require(self) -> None:
        if not self._running:
            raise SimulationError("kernel not started")

    def step(self) -> None:
        """Move every vehicle one step, then insert the vehicles added since the last step."""
        self._require()
        dt = self._dt
        arrived = []
        for vehicle in list(self._vehicles.values()):
            new_speed = vehicle.speed_m_s if vehicle.commanded_speed_m_s is None else vehicle.commanded_speed_m_s
            vehicle.accel_m_s2 = (new_speed - vehicle.speed_m_s) / dt
            vehicle.speed_m_s = new_speed
            previous_front = vehicle.front_x_m
            vehicle.front_x_m += new_speed * dt
            vehicle.distance_m += new_speed * dt
            limit = vehicle.max_speed_lat_m_s * dt
            shift = max(-limit, min(limit, vehicle.pending_shift_m))
            vehicle.centre_y_m += shift
            vehicle.lateral_speed_m_s = shift / dt
            vehicle.pending_shift_m = 0.0
            for loop, (lane_index, position_m) in self.loops.items():
                if (previous_front < position_m <= vehicle.front_x_m
                        and self._lane_index(vehicle.centre_y_m) == lane_index):
                    self._loop_counts[loop] += 1
            if vehicle.front_x_m >= self.road.length_m:
                arrived.append(vehicle.vehicle_id)
        for vehicle_id in arrived:
            del self._vehicles[vehicle_id]
        for vehicle in self._pending:
            self._vehicles[vehicle.vehicle_id] = vehicle
        self._departed = tuple(vehicle.vehicle_id for vehicle in self._pending)
        self._pending = []
        self._arrived = tuple(arrived)
        self._collisions = self._find_collisions()
        self._time_s += dt

    def _find_collisions(self) -> tuple[Collision, ...]:
        found = []
        vehicles = sorted(self._vehicles.values(), key=lambda v: v.front_x_m)
        for i, behind in enumerate(vehicles):
            for ahead in vehicles[i + 1:]:
                if ahead.front_x_m - ahead.length_m >= behind.front_x_m:
                    break  # sorted by front: no later vehicle can overlap ``behind`` longitudinally
                if abs(ahead.centre_y_m - behind.centre_y_m) < 0.5 * (ahead.width_m + behind.width_m):
                    lane = self._lane_index(behind.centre_y_m)
                    found.append(Collision(behind.vehicle_id, ahead.vehicle_id, "collision",
                                           f"{self.road.edge_id}_{lane}", behind.front_x_m,
                                           behind.speed_m_s, ahead.speed_m_s))
        return tuple(found)

    @property
    def time_s(self) -> float:
        """Simulation time [s]."""
        return self._time_s

    @property
    def step_length_s(self) -> float:
        """Step length [s]."""
        return self._dt

    def add_vehicle(self, vehicle_id: str, route_edges: Sequence[str], *, type_id: str = "DEFAULT_VEHTYPE",
                    depart_lane_index: int = 0, depart_pos_m: float = 0.0, depart_speed_m_s: float = 0.0) -> None:
        """Insert a vehicle (front bumper at ``depart_pos_m``, centred in its lane) at the next step."""
        self._require()
        if tuple(route_edges) != (self.road.edge_id,):
            raise InputError(f"the fake road has one edge {self.road.edge_id!r}, got {list(route_edges)}",
                             field="route_edges")
        if type_id not in self.vehicle_types:
            raise InputError(f"unknown vehicle type {type_id!r}", field="type_id")
        if not 0 <= depart_lane_index < self.road.lane_count:
            raise InputError(f"lanes are 0..{self.road.lane_count - 1}, got {depart_lane_index}",
                             field="depart_lane_index")
        if vehicle_id in self._vehicles or any(v.vehicle_id == vehicle_id for v in self._pending):
            raise SimulationError(f"vehicle {vehicle_id!r} exists already")
        vtype = self.vehicle_types[type_id]
        self._pending.append(_Vehicle(vehicle_id, vtype.length_m, vtype.width_m, float(depart_pos_m),
                                      (depart_lane_index + 0.5) * self.road.lane_width_m, float(depart_speed_m_s)))

    def vehicle_ids(self) -> tuple[str, ...]:
        """Ids of the vehicles on the road."""
        return tuple(self._vehicles)

    # --- reading ---------------------------------------------------------------------------------------------
    def _lane_index(self, centre_y_m: float) -> int:
        index = math.floor(centre_y_m / self.road.lane_width_m)
        return max(0, min(self.road.lane_count - 1, index))

    def _vehicle(self, vehicle_id: str) -> _Vehicle:
        self._require()
        vehicle = self._vehicles.get(vehicle_id)
        if vehicle is None:
            raise SimulationError(f"vehicle {vehicle_id!r} is not in the network at t={self._time_s:.2f} s")
        return vehicle

    def _state(self, vehicle: _Vehicle) -> VehicleState:
        lane = self._lane_index(vehicle.centre_y_m)
        return VehicleState(
            vehicle_id=vehicle.vehicle_id,
            x_m=vehicle.front_x_m - 0.5 * vehicle.length_m,
            y_m=vehicle.centre_y_m,
            heading_rad=0.0,
            speed_m_s=vehicle.speed_m_s,
            lateral_speed_m_s=vehicle.lateral_speed_m_s,
            accel_m_s2=vehicle.accel_m_s2,
            length_m=vehicle.length_m,
            width_m=vehicle.width_m,
            edge_id=self.road.edge_id,
            lane_id=f"{self.road.edge_id}_{lane}",
            lane_index=lane,
            lane_pos_m=vehicle.front_x_m,
            lateral_offset_m=vehicle.centre_y_m - (lane + 0.5) * self.road.lane_width_m,
            distance_m=vehicle.distance_m,
        )

    def ego_state(self, ego_id: str) -> VehicleState:
        """State of one vehicle."""
        return self._state(self._vehicle(ego_id))

    def neighbours(self, ego_id: str, radius_m: float) -> tuple[NeighbourState, ...]:
        """Vehicles whose centre is within ``radius_m`` of the ego's; the lane frame is the road's (x, y)."""
        ego = self.ego_state(ego_id)
        result = []
        for vehicle in self._vehicles.values():
            if vehicle.vehicle_id == ego_id:
                continue
            other = self._state(vehicle)
            if math.hypot(other.x_m - ego.x_m, other.y_m - ego.y_m) <= radius_m:
                result.append(NeighbourState(**vars(other), rel_s_m=other.x_m - ego.x_m,
                                             rel_d_m=other.y_m - ego.y_m, rel_vs_m_s=other.speed_m_s,
                                             rel_vd_m_s=other.lateral_speed_m_s))
        return tuple(result)

    def lane_widths(self, edge_id: str) -> tuple[float, ...]:
        """Widths of the road's lanes [m]."""
        if edge_id != self.road.edge_id:
            raise InputError(f"the fake road has one edge {self.road.edge_id!r}, got {edge_id!r}", field="edge_id")
        return (self.road.lane_width_m,) * self.road.lane_count

    def offset_from_lane(self, ego_id: str, reference_lane_index: int) -> float:
        """Offset [m] of the vehicle's centre from the centre of lane ``reference_lane_index`` (left positive)."""
        ego = self.ego_state(ego_id)
        widths = self.lane_widths(ego.edge_id)
        if not 0 <= reference_lane_index < len(widths):
            raise InputError(f"lanes are 0..{len(widths) - 1}, got {reference_lane_index}",
                             field="reference_lane_index")
        return lane_centre_offset(widths, reference_lane_index, ego.lane_index) + ego.lateral_offset_m

    def lane_ends(self, ego_id: str) -> tuple[float, ...]:
        """Per lane: distance [m] from the front bumper to the end of a lane in ``FakeRoad.lane_end_m``
        (0 once past it), ``inf`` for the lanes that run to the road end."""
        front = self._vehicle(ego_id).front_x_m
        ends = dict(self.road.lane_end_m)
        return tuple(max(0.0, ends[lane] - front) if lane in ends else math.inf
                     for lane in range(self.road.lane_count))

    def collisions(self) -> tuple[Collision, ...]:
        """Body overlaps after the last step (repeated while they last, as in SUMO)."""
        return self._collisions

    def teleported_ids(self) -> tuple[str, ...]:
        """Always empty: the fake kernel does not teleport."""
        return ()

    def arrived_ids(self) -> tuple[str, ...]:
        """Vehicles whose front reached the road end in the last step."""
        return self._arrived

    def loop_counts(self) -> Mapping[str, int]:
        """Per loop: front bumpers that crossed it (in its lane) since the start."""
        return dict(self._loop_counts)

    def departed_ids(self) -> tuple[str, ...]:
        """Vehicles inserted in the last step."""
        return self._departed

    def traffic_state(self) -> tuple[int, float]:
        """(vehicles on the road, their mean speed [m/s]; NaN when none)."""
        speeds = [vehicle.speed_m_s for vehicle in self._vehicles.values()]
        return len(speeds), (sum(speeds) / len(speeds) if speeds else math.nan)

    def distance_to_lane_end_m(self, ego_id: str) -> float:
        """Distance [m] from the front bumper to the end of its lane (the road end, or the lane's own)."""
        vehicle = self._vehicle(ego_id)
        end = dict(self.road.lane_end_m).get(self._lane_index(vehicle.centre_y_m), self.road.length_m)
        return max(0.0, end - vehicle.front_x_m)

    def speed_limit_m_s(self, ego_id: str) -> float:
        """The road's speed limit [m/s] at the front bumper: of the last speed zone begun, else the road's
        (not enforced: nobody in the fake kernel drives by itself)."""
        front = self._vehicle(ego_id).front_x_m
        limit = self.road.speed_limit_m_s
        for start_m, zone_limit in self.road.speed_zones:
            if start_m <= front:
                limit = zone_limit
        return limit

    def speed_limits_ahead(self, ego_id: str, horizon_m: float) -> tuple[tuple[float, float], ...]:
        """The speed zones that begin ahead of the front bumper within ``horizon_m`` [m]."""
        front = self._vehicle(ego_id).front_x_m
        return tuple((start_m - front, limit) for start_m, limit in self.road.speed_zones
                     if 0.0 < start_m - front <= horizon_m)

    def respect_right_of_way(self, ego_id: str, respect: bool) -> None:
        """No junctions on the fake road: nothing to respect."""
        self._vehicle(ego_id)

    # --- commanding ------------------------------------------------------------------------------------------
    def take_over(self, ego_id: str, *, max_lateral_speed_m_s: float = EGO_MAX_SPEED_LAT_M_S) -> None:
        """Raise the vehicle's lateral speed limit to ``max_lateral_speed_m_s`` [m/s]."""
        self._vehicle(ego_id).max_speed_lat_m_s = float(max_lateral_speed_m_s)

    def ask_for_gap(self, ego_id: str, target_lane_index: int | None, *, discretionary: bool) -> None:
        """Recorded in ``gap_requests`` (time, target lane, discretionary); nobody reacts."""
        self._vehicle(ego_id)
        self.gap_requests.append((self._time_s, target_lane_index, bool(discretionary)))

    def set_ego_speed(self, ego_id: str, speed_m_s: float) -> None:
        """Speed [m/s] from the next step on (clamped at 0), held until changed."""
        self._vehicle(ego_id).commanded_speed_m_s = max(0.0, float(speed_m_s))

    def shift_ego_laterally(self, ego_id: str, lateral_distance_m: float) -> None:
        """Lateral move [m] (left positive) in the next step, limited to ``maxSpeedLat * dt``."""
        self._vehicle(ego_id).pending_shift_m = float(lateral_distance_m)

    def track(self, ego_id: str, s_next_m: float, d_next_m: float, reference_lane_index: int) -> None:
        """Command the next step: odometer to ``s_next_m`` [m], offset from the reference lane to ``d_next_m``."""
        ego = self.ego_state(ego_id)
        self.set_ego_speed(ego_id, (s_next_m - ego.distance_m) / self._dt)
        shift = d_next_m - self.offset_from_lane(ego_id, reference_lane_index)
        self.last_shift_m = 0.0 if abs(shift) < LATERAL_TOLERANCE_M else shift
        self.shift_ego_laterally(ego_id, self.last_shift_m)
