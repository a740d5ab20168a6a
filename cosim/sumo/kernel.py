"""The simulation kernel the controller and the runner see: one small interface, two implementations.

``LibsumoKernel`` (``cosim.sumo.libsumo_kernel``) drives a real SUMO; ``FakeKernel``
(``cosim.sumo.fake_kernel``) moves vehicles kinematically on a straight road so the controller can be
unit-tested without SUMO. Both satisfy :class:`SimulationKernel`.

Units and frames (the same as ``cosim.schema``). "Left positive" below means *towards higher lane indices*:
left in right-hand networks (lane 0 is the rightmost), right in left-hand ones (``lefthand="true"``, lane 0
the leftmost), as SUMO's own lateral positions and ``changeSublane`` do; every lateral quantity the kernel
gives (ego offsets, neighbours' ``rel_d_m``/``rel_vd_m_s``) uses that one sign.

* network frame: ``x_m``, ``y_m`` [m]; ``heading_rad`` is the mathematical angle of the body's axis
  (0 = east, counter-clockwise), not SUMO's navigation degrees.
* ``x_m``, ``y_m`` of a :class:`VehicleState` are the **centre of the body**; SUMO's own position is the
  front-bumper centre (``front_xy``).
* ``lane_pos_m`` is SUMO's lane position of the **front bumper** [m]; ``lateral_offset_m`` SUMO's lateral
  position: the offset of the front-bumper centre from its lane's centre line (left positive) [m];
  ``distance_m`` the odometer (distance the front bumper drove along the route since insertion) [m].
  The front-bumper centre is the point :meth:`SimulationKernel.track` controls: ``s`` is the odometer,
  ``d`` the offset from a reference lane's centre line (``offset_from_lane``). While a vehicle moves
  sideways SUMO turns its body (``heading_rad``), so the body centre's offset differs from the front's.
* ``speed_m_s`` is the longitudinal speed along the lane, ``lateral_speed_m_s`` the sideways speed (left
  positive) [m/s]; ``accel_m_s2`` the longitudinal acceleration of the last step [m/s2].
* ego lane frame of a :class:`NeighbourState` (see ``cosim.schema``): ``rel_s_m`` is the signed distance
  of the neighbour's centre ahead of the ego's centre along the ego's lane (continued along its route),
  ``rel_d_m`` the lateral offset of the neighbour's front-bumper centre from the ego's (left positive):
  the difference of SUMO's lateral positions, the frame of the ego's ``d`` and of SUMO's sublane collision
  check (upright boxes at the lateral positions; a turned body's centre is (L/2) sin(angle) to the side of
  its front), ``rel_vs_m_s`` and ``rel_vd_m_s`` the neighbour's (absolute) velocity components in that frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Protocol, Sequence, runtime_checkable

from cosim.sumo.constants import LATERAL_RESOLUTION_M, STEP_LENGTH_S


@dataclass(frozen=True)
class RunOptions:
    """What a kernel needs to start one simulation.

    ``net_file`` and ``route_files`` / ``additional_files`` are SUMO inputs (ignored by the fake kernel);
    ``step_length_s`` [s]; ``lateral_resolution_m`` [m] (``None``: no sublane model); ``seed`` for SUMO's
    random numbers; ``end_time_s`` [s] (``None``: no end); ``extra_options``: further SUMO options, given
    verbatim after the project's controlled-run options.
    """

    net_file: Path | None = None
    route_files: tuple[Path, ...] = ()
    additional_files: tuple[Path, ...] = ()
    step_length_s: float = STEP_LENGTH_S
    lateral_resolution_m: float | None = LATERAL_RESOLUTION_M
    seed: int = 0
    end_time_s: float | None = None
    quiet: bool = True
    extra_options: tuple[str, ...] = field(default_factory=tuple)


@dataclass(frozen=True)
class VehicleState:
    """One vehicle at the end of the last step (units and frames: module docstring)."""

    vehicle_id: str
    x_m: float
    y_m: float
    heading_rad: float
    speed_m_s: float
    lateral_speed_m_s: float
    accel_m_s2: float
    length_m: float
    width_m: float
    edge_id: str
    lane_id: str
    lane_index: int
    lane_pos_m: float
    lateral_offset_m: float
    distance_m: float

    @property
    def front_xy(self) -> tuple[float, float]:
        """Front-bumper centre (x, y) [m] (SUMO's vehicle position)."""
        half = 0.5 * self.length_m
        return (self.x_m + half * math.cos(self.heading_rad), self.y_m + half * math.sin(self.heading_rad))


@dataclass(frozen=True, kw_only=True)
class NeighbourState(VehicleState):
    """A vehicle near the ego, with its position and velocity in the ego's lane frame (module docstring).

    The four ``rel_*`` fields are keyword-only."""

    rel_s_m: float
    rel_d_m: float
    rel_vs_m_s: float
    rel_vd_m_s: float
    rel_heading_rad: float = 0.0  # [rad] the body's heading relative to its own lane's direction (towards
    #                               higher lane indices positive): SUMO turns a body moving sideways, most
    #                               at low speed, where it pivots about the rear (measured 23 degrees at 1.4 m/s)
    merge_vd_m_s: float | None = None  # [m/s] the lateral speed (towards higher d) at which it will approach
    #                               the ego's path, for the speed model's merge horizon: ``rel_vd_m_s`` where
    #                               its lane joins the ego's path ahead (a zipper), else only its own lateral
    #                               speed in its lane (a car on a road converging with the ego's, or crossing
    #                               or oncoming, follows its lane: measured, cars on the highway beside the
    #                               bundled on-ramp were braked for at 9 m/s2 as merging leaders, an oncoming
    #                               car at the intersection at 6-9 m/s2); None: ``rel_vd_m_s``


@dataclass(frozen=True)
class Collision:
    """One collision as SUMO reports it in one step (repeated every step while the bodies overlap)."""

    collider_id: str
    victim_id: str
    kind: str            # SUMO's collision type, e.g. "collision", "frontal", "side", "junction"
    lane_id: str
    lane_pos_m: float    # [m] position of the collision along that lane
    collider_speed_m_s: float
    victim_speed_m_s: float


@runtime_checkable
class SimulationKernel(Protocol):
    """The operations the controller, the measures and the runner use. All lengths [m], times [s]."""

    def start(self, run: RunOptions) -> None:
        """Start one simulation (a second start without :meth:`close` is an error)."""

    def step(self) -> None:
        """Advance one step; afterwards ``collisions``, ``teleported_ids`` and ``arrived_ids`` describe it."""

    @property
    def time_s(self) -> float:
        """Simulation time at the end of the last step [s]."""

    @property
    def step_length_s(self) -> float:
        """Step length [s]."""

    def add_vehicle(self, vehicle_id: str, route_edges: Sequence[str], *, type_id: str = "DEFAULT_VEHTYPE",
                    depart_lane_index: int = 0, depart_pos_m: float = 0.0, depart_speed_m_s: float = 0.0) -> None:
        """Insert a vehicle at the next step (front bumper at ``depart_pos_m`` on the first edge)."""

    def vehicle_ids(self) -> tuple[str, ...]:
        """Ids of the vehicles in the network now."""

    def ego_state(self, ego_id: str) -> VehicleState:
        """State of one vehicle (any id, not only the ego)."""

    def neighbours(self, ego_id: str, radius_m: float) -> tuple[NeighbourState, ...]:
        """Every other vehicle whose centre is within ``radius_m`` of the ego's centre: all lanes, both
        directions, ahead and behind, in the ego lane frame."""

    def lane_widths(self, edge_id: str) -> tuple[float, ...]:
        """Widths of an edge's lanes, index 0 (rightmost) first [m]."""

    def lane_ends(self, ego_id: str) -> tuple[float, ...]:
        """Per lane of the vehicle's current edge (index 0 first): the distance [m] from its front bumper
        (along the lane) it can still drive in that lane on its route before it must change lanes; ``inf``
        where the lane continues along the route (to the route's end). Empty on an internal edge."""

    def distance_to_lane_end_m(self, ego_id: str) -> float:
        """Distance [m] from the vehicle's front bumper to the end of its current lane (normal or internal)."""

    def speed_limit_m_s(self, ego_id: str) -> float:
        """Speed limit of the vehicle's lane [m/s] (SUMO: lane limit x the vehicle's speed factor is not
        applied; the controller chooses its own desired speed below this)."""

    def speed_limits_ahead(self, ego_id: str, horizon_m: float) -> tuple[tuple[float, float], ...]:
        """(distance [m] from the front bumper to where a lane begins, that lane's speed limit [m/s]) of
        the lanes after the present one the vehicle drives over on its route within ``horizon_m`` [m]
        (junctions' internal lanes included), nearest first."""

    def respect_right_of_way(self, ego_id: str, respect: bool) -> None:
        """While ``respect`` is true SUMO caps the commanded speed by its own safe speed, the junction's
        right of way and red lights (speed mode 25); otherwise the commanded speed is applied as given
        (speed mode 0)."""

    def departed_ids(self) -> tuple[str, ...]:
        """Vehicles inserted in the last step."""

    def traffic_state(self) -> tuple[int, float]:
        """(vehicles on normal edges, their mean speed [m/s]; NaN when there are none) now."""

    def take_over(self, ego_id: str, *, max_lateral_speed_m_s: float = ...) -> None:
        """Hand the vehicle to the controller (once, after insertion): speed mode 0, lane-change mode 0,
        ``maxSpeedLat`` and ``lcAccelLat`` high enough that :meth:`track` is followed exactly, and
        ``lcStrategic`` high (SUMO's drivers help a route-needed change at once, DESIGN 8)."""

    def ask_for_gap(self, ego_id: str, target_lane_index: int | None, *, discretionary: bool) -> None:
        """While the ego waits to change into lane ``target_lane_index`` of its edge, call this every step:
        SUMO's drivers then open a gap for it (DESIGN 8). A route-needed change (``discretionary`` false)
        needs nothing beyond an exactly-zero lateral command while waiting (:meth:`track` sends one) and
        the high ``lcStrategic`` of :meth:`take_over`; a discretionary one is requested from SUMO
        (lane-change mode 512 + ``changeLane``) with the ego's ``maxSpeedLat`` lowered so that SUMO cannot
        execute it. ``None``: stop asking (the normal lateral limits and lane-change mode 0 return); call it
        before the :meth:`track` of the step in which the manoeuvre starts."""

    def set_ego_speed(self, ego_id: str, speed_m_s: float) -> None:
        """Longitudinal speed for the next step [m/s]."""

    def shift_ego_laterally(self, ego_id: str, lateral_distance_m: float) -> None:
        """Move the ego sideways by ``lateral_distance_m`` (left positive) during the next step."""

    def offset_from_lane(self, ego_id: str, reference_lane_index: int) -> float:
        """Lateral offset [m] of the front-bumper centre from the centre line of lane ``reference_lane_index``
        of the edge the vehicle is on now (left positive); continuous when it crosses a lane line. NaN on a
        junction's internal edge (its lanes do not map to the road's); InputError for a lane the edge lacks."""

    def track(self, ego_id: str, s_next_m: float, d_next_m: float, reference_lane_index: int) -> None:
        """Command the next step so that afterwards ``distance_m == s_next_m`` and
        ``offset_from_lane(ego, reference_lane_index) == d_next_m``; call before :meth:`step`, every step
        (the speed holds, the lateral move does not). On an internal edge the lateral position is held. A
        lateral move below 1e-4 m (SUMO's dead band) is sent as exactly 0.0: SUMO's drivers help a waiting
        ego only while its lateral command is exactly zero (DESIGN 8)."""

    def collisions(self) -> tuple[Collision, ...]:
        """Collisions SUMO reported in the last step (not deduplicated)."""

    def teleported_ids(self) -> tuple[str, ...]:
        """Vehicles that started a teleport in the last step."""

    def arrived_ids(self) -> tuple[str, ...]:
        """Vehicles that arrived (left the network) in the last step."""

    def loop_counts(self) -> Mapping[str, int]:
        """Per induction loop id: number of vehicles that have entered it since the start."""

    def close(self) -> None:
        """End the simulation; safe to call twice."""


@runtime_checkable
class RunKernel(SimulationKernel, Protocol):
    """What a closed-loop run (``cosim.experiment.runner``) needs beyond :class:`SimulationKernel`: the SUMO
    command line, scripted vehicles, the HDV speed schedules, and drawing into sumo-gui
    (``cosim.experiment.gui_view``). :class:`cosim.sumo.libsumo_kernel.LibsumoKernel` implements it; nothing
    outside ``cosim/sumo`` touches the libsumo/traci module itself. Colours are RGBA 0-255."""

    def command_line(self, run: RunOptions) -> list[str]:
        """The SUMO command line :meth:`start` runs for ``run`` (recorded in the run folder)."""

    def configure_vehicle(self, vehicle_id: str, *, max_speed_m_s: float | None = None,
                          keep_lane: bool = False) -> None:
        """A scripted (non-ego) vehicle: cap its speed [m/s]; with ``keep_lane`` it never changes lanes."""

    def apply_speed_schedules(self, scheduler: Any) -> int:
        """Run one step of a ``cosim.sumo.demand.SpeedScheduler`` (after :meth:`step`): command the scheduled
        HDVs' speeds for the next step; returns how many were commanded."""

    def path_points(self, ego_id: str, ahead_m: Sequence[float], lateral_m: Sequence[float]) -> list[tuple[float, float]]:
        """Network points (x, y) [m] ``ahead_m`` ahead along the ego's lane path, ``lateral_m`` to its left."""

    def gui_follow(self, vehicle_id: str, zoom: float) -> None:
        """sumo-gui's view tracks ``vehicle_id`` at ``zoom`` [%]."""

    def gui_highlight(self, vehicle_id: str, colour: tuple[int, int, int, int], size_m: float) -> None:
        """Draw a ring of ``colour`` and radius ``size_m`` [m] around a vehicle in sumo-gui."""

    def gui_polyline(self, polyline_id: str, shape: Sequence[tuple[float, float]] | None,
                     colour: tuple[int, int, int, int] = (0, 0, 0, 255), *, layer: int = 0,
                     line_width_m: float = 1.0) -> None:
        """Draw (or redraw) the open polyline ``polyline_id`` through ``shape`` [m] in sumo-gui; ``None``
        removes it (nothing happens when it is not drawn)."""

    def gui_screenshot(self, path: str) -> None:
        """Save sumo-gui's view to ``path`` (PNG) at the end of the current step."""


def lane_centre_offset(widths: Sequence[float], from_index: int, to_index: int) -> float:
    """Lateral distance [m] from the centre of lane ``from_index`` to the centre of lane ``to_index`` of the
    same edge (left positive; lane 0 is the rightmost): half of both widths plus the lanes in between."""
    if not (0 <= from_index < len(widths) and 0 <= to_index < len(widths)):
        raise IndexError(f"lane index out of range 0..{len(widths) - 1}: {from_index}, {to_index}")
    if from_index == to_index:
        return 0.0
    low, high = sorted((from_index, to_index))
    span = 0.5 * widths[low] + sum(widths[low + 1:high]) + 0.5 * widths[high]
    return span if to_index > from_index else -span
