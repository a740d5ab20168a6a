"""The SUMO kernel: :class:`cosim.sumo.kernel.SimulationKernel` over libsumo (default) or traci.

libsumo runs SUMO inside this process (one simulation per process at a time); the traci backend talks to
a ``sumo`` / ``sumo-gui`` process over a socket (slower, ~60 us per call, but it can show the GUI).

Reading: the state of a vehicle comes from a variable subscription made on its first query; the
neighbourhood of the ego from a context subscription around it (``neighbour_query="context"``, the
default) or, for comparison, a scan of all vehicle positions (``"scan"``); both return the same set.
Measured with 102 vehicles, radius 100 m (18 neighbours), 2-core machine: libsumo raw query 0.05 ms
(context) vs 0.12 ms (scan), but the context subscription adds about as much to SUMO's step, so the two
tie at ~1 ms per step in all; over traci the context query costs 0.3 ms per step and the scan 17-28 ms.
Everything else the kernel reads per step: the collisions, teleports and arrivals of the step and the
vehicles on each induction loop.

Ego lane frame: the centre line of the ego's lane, continued by the lanes SUMO's route planning
(``getBestLanes``) continues it with; behind the start of the ego's lane the first segment is extended
straight, so on a curve vehicles behind on an earlier edge are placed approximately.

Takeover (DESIGN section 4): the ego runs in the sublane model with speed mode 0 and lane-change mode 0;
per step ``track`` sets the speed ``(s_next - s) / dt`` and asks for the lateral move ``d_next - d``
(``changeSublane``); with ``maxSpeedLat`` and ``lcAccelLat`` raised by :meth:`LibsumoKernel.take_over`
SUMO executes both exactly in the next step, and its drivers see the ego in every lane its body covers.
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Callable, Literal, Mapping, Sequence, TypeVar

import numpy as np

from cosim.errors import InputError, SimulationError
from cosim.sumo.constants import (
    ASK_DURATION_S,
    ASK_MAX_SPEED_LAT_M_S,
    EGO_LC_ACCEL_LAT_M_S2,
    EGO_LC_STRATEGIC,
    LANE_CHANGE_MODE_ASK,
    EGO_MAX_SPEED_LAT_M_S,
    LANE_CHANGE_MODE_ALL_OFF,
    SPEED_MODE_ALL_CHECKS_OFF,
    SPEED_MODE_RESPECT_ROAD,
    controlled_run_options,
)
from cosim.sumo.geometry import PolylineFrame, navigation_deg_to_heading_rad, velocity_in_frame
from cosim.sumo.kernel import Collision, NeighbourState, RunOptions, VehicleState, lane_centre_offset
from cosim.sumo.netbuild import find_sumo_binary

Backend = Literal["libsumo", "traci"]
NeighbourQuery = Literal["context", "scan"]
GUI_VIEW_ID = "View #0"  # sumo-gui's first (only) view
CONTEXT_MARGIN_M = 30.0  # [m] extra subscription radius: covers front-bumper vs centre distances (trucks)
LIMITS_AHEAD_M = 300.0  # [m] speed_limits_ahead looks this far past the end of the present lane at most
LATERAL_TOLERANCE_M = 1e-6  # [m] a lateral command below this is "hold the lane"
HOLD_DEAD_BAND_M = 1e-4  # [m] SUMO does not execute a changeSublane below about this; such a command is sent
#                          as exactly 0.0, which SUMO's drivers need to see to help a waiting ego (DESIGN 8)
TRACI_RETRY_WAIT_S = 0.05  # [s] between attempts to connect to a starting sumo process
TRACI_CONNECT_RETRIES = 600  # 30 s in all: large networks load slowly

_F = TypeVar("_F", bound=Callable[..., Any])
_LIBSUMO_IN_USE = False  # libsumo holds one simulation per process


def is_lefthand_network(net_file: Path) -> bool:
    """Whether a ``.net.xml`` was built for left-hand traffic (root attribute ``lefthand="true"``). SUMO then
    numbers lanes from the left (lane 0 is the leftmost) and its lateral positions, lateral speeds and
    ``changeSublane`` moves are positive towards higher lane indices, i.e. to the *right*."""
    try:
        for _event, element in ET.iterparse(str(net_file), events=("start",)):
            return element.get("lefthand", "false").lower() in ("true", "1")
    except (ET.ParseError, OSError):  # not XML: SUMO reports the error when it starts
        pass
    return False


def _sumo_errors(method: _F) -> _F:
    """Turn libsumo / traci exceptions raised inside ``method`` into SimulationError."""

    @functools.wraps(method)
    def wrapper(self: "LibsumoKernel", *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except self._sumo_exceptions as exc:  # noqa: B030 (tuple built at start)
            raise SimulationError(f"SUMO: {method.__name__}: {exc}") from exc

    return wrapper  # type: ignore[return-value]


class LibsumoKernel:
    """SimulationKernel over a real SUMO (see the module docstring)."""

    def __init__(self, *, backend: Backend = "libsumo", gui: bool = False,
                 neighbour_query: NeighbourQuery = "context") -> None:
        if backend not in ("libsumo", "traci"):
            raise InputError(f"expected 'libsumo' or 'traci', got {backend!r}", field="backend")
        if gui and backend != "traci":
            raise InputError("sumo-gui needs the traci backend", field="gui")
        if neighbour_query not in ("context", "scan"):
            raise InputError(f"expected 'context' or 'scan', got {neighbour_query!r}", field="neighbour_query")
        self._backend = backend
        self._gui = gui
        self._neighbour_query = neighbour_query
        self._api: Any = None
        self._tc: Any = None
        self._sumo_exceptions: tuple[type[BaseException], ...] = ()
        self._reset()

    def _reset(self) -> None:
        self._step_length_s = 0.0
        self._time_s = 0.0
        self._sublane = False
        self._lateral_sign = 1.0  # +1: geometric left = towards higher lane index; -1 in left-hand networks
        self._stderr: Any = None
        self._routes_added = 0
        self._vars: tuple[int, ...] = ()
        self._subscribed: set[str] = set()
        self._context_radius: dict[str, float] = {}
        self._lane_frames: dict[str, tuple[PolylineFrame, float]] = {}
        self._edge_widths: dict[str, tuple[float, ...]] = {}
        # (lane, edge, ahead) -> the ego's path and the lanes it is made of (_ego_path_and_lanes)
        self._ego_paths: dict[tuple[str, str, float], tuple[PolylineFrame, frozenset[str]]] = {}
        self._routes: dict[str, tuple[str, ...]] = {}  # vehicle id -> its route (edges), refreshed on a miss
        self._lane_links: dict[str, tuple[str, ...]] = {}  # lane id -> the lanes its links lead to
        self._next_lanes: dict[str, tuple[str, tuple[str, ...]]] = {}  # vehicle id -> (its lane, lanes after)
        self._limits_ahead: dict[tuple[str, str], tuple[tuple[float, float], ...]] = {}  # speed_limits_ahead
        self._collisions: tuple[Collision, ...] = ()
        self._teleported: tuple[str, ...] = ()
        self._arrived: tuple[str, ...] = ()
        self._departed: tuple[str, ...] = ()
        self._normal_edges: tuple[str, ...] = ()
        self._lane_values: dict[tuple[str, str], float] = {}
        self._loops: tuple[str, ...] = ()
        self._loop_previous: dict[str, frozenset[str]] = {}
        self._loop_counts: dict[str, int] = {}
        self._max_speed_lat: dict[str, float] = {}  # ego id -> maxSpeedLat [m/s] set by take_over
        self._asking: set[str] = set()  # egos asking SUMO for a discretionary change (ask_for_gap)
        self._polylines: set[str] = set()  # gui_polyline ids drawn

    # --- lifecycle -----------------------------------------------------------------------------------------
    def command_line(self, run: RunOptions) -> list[str]:
        """The SUMO command line this kernel starts for ``run`` (binary first)."""
        binary = "sumo-gui" if self._gui else "sumo"
        command = [str(find_sumo_binary(binary)) if self._backend == "traci" else binary]
        if run.net_file is None:
            raise InputError("a SUMO run needs a network file", field="net_file")
        for path in (run.net_file, *run.route_files, *run.additional_files):
            if not Path(path).is_file():
                raise InputError("file not found", source=str(path))
        command += ["-n", str(run.net_file)]
        if run.route_files:
            command += ["-r", ",".join(str(p) for p in run.route_files)]
        if run.additional_files:
            command += ["-a", ",".join(str(p) for p in run.additional_files)]
        command += controlled_run_options(step_length_s=run.step_length_s,
                                          lateral_resolution_m=run.lateral_resolution_m,
                                          seed=run.seed, quiet=run.quiet)
        if run.end_time_s is not None:
            command += ["--end", repr(float(run.end_time_s))]
        if self._gui:
            command += ["--start", "true", "--quit-on-end", "true", "--window-size", "1400,900"]
        return command + list(run.extra_options)

    def start(self, run: RunOptions) -> None:
        """Start SUMO for ``run``; SimulationError (with SUMO's message) if it does not start."""
        if self._api is not None:
            raise SimulationError("kernel already started; close() it first")
        command = self.command_line(run)
        self._reset()
        self._sublane = run.lateral_resolution_m is not None
        self._lateral_sign = -1.0 if is_lefthand_network(Path(run.net_file)) else 1.0
        if self._backend == "libsumo":
            self._start_libsumo(command)
        else:
            self._start_traci(command, quiet=run.quiet)
        try:
            tc = self._tc
            self._vars = (tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_SPEED_LAT, tc.VAR_ACCELERATION,
                          tc.VAR_LENGTH, tc.VAR_WIDTH, tc.VAR_ROAD_ID, tc.VAR_LANE_ID, tc.VAR_LANE_INDEX,
                          tc.VAR_LANEPOSITION, tc.VAR_LANEPOSITION_LAT, tc.VAR_DISTANCE)
            self._step_length_s = float(self._api.simulation.getDeltaT())
            self._time_s = float(self._api.simulation.getTime())
            self._loops = tuple(self._api.inductionloop.getIDList())
            self._normal_edges = tuple(edge for edge in self._api.edge.getIDList() if not edge.startswith(":"))
        except self._sumo_exceptions as exc:  # traci: sumo accepted the connection, then failed loading
            detail = self._traci_stderr()
            self.close()
            raise SimulationError(f"SUMO did not start ({' '.join(command)}): {exc} {detail}".strip()) from exc
        self._loop_counts = {loop: 0 for loop in self._loops}
        self._loop_previous = {loop: frozenset() for loop in self._loops}

    def _start_libsumo(self, command: list[str]) -> None:
        global _LIBSUMO_IN_USE
        import libsumo

        if _LIBSUMO_IN_USE:
            raise SimulationError("libsumo already runs a simulation in this process")
        self._sumo_exceptions = (libsumo.TraCIException, libsumo.FatalTraCIError)
        try:
            libsumo.start(command)
        except self._sumo_exceptions as exc:
            message = " ".join(str(exc).split())  # SUMO's messages can span lines; ours are one line
            raise SimulationError(f"SUMO did not start ({' '.join(command)}): {message}") from exc
        _LIBSUMO_IN_USE = True
        self._api, self._tc = libsumo, libsumo.constants

    def _start_traci(self, command: list[str], *, quiet: bool) -> None:
        import traci
        import traci.exceptions
        from traci.main import getFreeSocketPort

        self._sumo_exceptions = (traci.exceptions.TraCIException, traci.exceptions.FatalTraCIError)
        port = getFreeSocketPort()
        self._stderr = tempfile.TemporaryFile(mode="w+")  # SUMO's messages, read back if it fails
        process = None
        try:
            process = subprocess.Popen(command + ["--remote-port", str(port)], stderr=self._stderr,
                                       stdout=subprocess.DEVNULL if quiet else None)
            with contextlib.redirect_stdout(io.StringIO()):  # traci prints every connection retry
                connection = traci.connect(port, numRetries=TRACI_CONNECT_RETRIES, proc=process,
                                           waitBetweenRetries=TRACI_RETRY_WAIT_S)
        except (*self._sumo_exceptions, OSError) as exc:
            if process is not None and process.poll() is None:
                process.kill()
                process.wait()
            detail = self._traci_stderr()
            self.close()  # not started: only releases the stderr file
            raise SimulationError(f"SUMO did not start ({' '.join(command)}): {exc} {detail}".strip()) from exc
        self._api, self._tc = connection, traci.constants

    def _traci_stderr(self) -> str:
        """What the sumo process wrote to stderr (traci backend), for error messages."""
        if self._stderr is None:
            return ""
        self._stderr.seek(0)
        return " ".join(self._stderr.read().split())[-2000:]

    def close(self) -> None:
        """End the simulation; safe to call twice."""
        global _LIBSUMO_IN_USE
        if self._api is None:
            if self._stderr is not None:
                self._stderr.close()
                self._stderr = None
            return
        try:
            self._api.close()
        except self._sumo_exceptions:
            pass
        finally:
            if self._backend == "libsumo":
                _LIBSUMO_IN_USE = False
            if self._stderr is not None:
                self._stderr.close()
                self._stderr = None
            self._api = None

    def _require(self) -> Any:
        if self._api is None:
            raise SimulationError("kernel not started")
        return self._api

    # --- stepping --------------------------------------------------------------------------------------------
    @_sumo_errors
    def step(self) -> None:
        """Advance one step and read the step's collisions, teleports, arrivals and loop passages."""
        api = self._require()
        api.simulationStep()
        simulation = api.simulation
        self._time_s = float(simulation.getTime())
        self._teleported = tuple(simulation.getStartingTeleportIDList())
        self._arrived = tuple(simulation.getArrivedIDList())
        self._departed = tuple(simulation.getDepartedIDList())
        self._collisions = tuple(
            Collision(c.collider, c.victim, c.type, c.lane, float(c.pos), float(c.colliderSpeed),
                      float(c.victimSpeed))
            for c in simulation.getCollisions())
        for loop in self._loops:
            present = frozenset(api.inductionloop.getLastStepVehicleIDs(loop))
            self._loop_counts[loop] += len(present - self._loop_previous[loop])
            self._loop_previous[loop] = present
        for vehicle_id in self._arrived:
            self._subscribed.discard(vehicle_id)
            self._context_radius.pop(vehicle_id, None)

    @property
    def time_s(self) -> float:
        """Simulation time at the end of the last step [s] (0 before the start)."""
        return self._time_s

    @property
    def step_length_s(self) -> float:
        """Step length [s]."""
        return self._step_length_s

    @_sumo_errors
    def add_vehicle(self, vehicle_id: str, route_edges: Sequence[str], *, type_id: str = "DEFAULT_VEHTYPE",
                    depart_lane_index: int = 0, depart_pos_m: float = 0.0, depart_speed_m_s: float = 0.0) -> None:
        """Insert a vehicle at the next step on its own route (front bumper at ``depart_pos_m``)."""
        api = self._require()
        self._routes_added += 1
        route_id = f"cosim_route_{self._routes_added}_{vehicle_id}"
        api.route.add(route_id, list(route_edges))
        api.vehicle.add(vehicle_id, route_id, typeID=type_id, depart="now", departLane=str(depart_lane_index),
                        departPos=repr(float(depart_pos_m)), departSpeed=repr(float(depart_speed_m_s)))

    @_sumo_errors
    def vehicle_ids(self) -> tuple[str, ...]:
        """Ids of the vehicles in the network now."""
        return tuple(self._require().vehicle.getIDList())

    def collisions(self) -> tuple[Collision, ...]:
        """Collisions SUMO reported in the last step (repeated while bodies overlap)."""
        return self._collisions

    def teleported_ids(self) -> tuple[str, ...]:
        """Vehicles that started a teleport in the last step."""
        return self._teleported

    def arrived_ids(self) -> tuple[str, ...]:
        """Vehicles that arrived in the last step."""
        return self._arrived

    def loop_counts(self) -> Mapping[str, int]:
        """Per induction loop: vehicles that entered it since the start."""
        return dict(self._loop_counts)

    def departed_ids(self) -> tuple[str, ...]:
        """Vehicles inserted in the last step."""
        return self._departed

    @property
    def api(self) -> Any:
        """The libsumo (or traci) module of the running simulation. For ``cosim/sumo`` and for tests that
        inject faults only: the rest of cosim goes through this kernel's methods (``RunKernel``)."""
        return self._require()

    @_sumo_errors
    def apply_speed_schedules(self, scheduler: Any) -> int:
        """One step of a ``cosim.sumo.demand.SpeedScheduler`` (call after :meth:`step`)."""
        return int(scheduler.step(self._require()))

    # --- drawing into sumo-gui (cosim run --gui) -------------------------------------------------------------
    def _gui_api(self) -> Any:
        if not self._gui:
            raise SimulationError("drawing needs sumo-gui (LibsumoKernel(backend='traci', gui=True))")
        return self._require()

    @_sumo_errors
    def gui_follow(self, vehicle_id: str, zoom: float) -> None:
        """sumo-gui's view tracks ``vehicle_id`` at ``zoom`` [%]."""
        api = self._gui_api()
        api.gui.trackVehicle(GUI_VIEW_ID, vehicle_id)
        api.gui.setZoom(GUI_VIEW_ID, float(zoom))

    @_sumo_errors
    def gui_highlight(self, vehicle_id: str, colour: tuple[int, int, int, int], size_m: float) -> None:
        """A ring of ``colour`` and radius ``size_m`` [m] around a vehicle."""
        self._gui_api().vehicle.highlight(vehicle_id, tuple(colour), float(size_m))

    @_sumo_errors
    def gui_polyline(self, polyline_id: str, shape: Sequence[tuple[float, float]] | None,
                     colour: tuple[int, int, int, int] = (0, 0, 0, 255), *, layer: int = 0,
                     line_width_m: float = 1.0) -> None:
        """Draw or redraw the open polyline ``polyline_id`` through ``shape`` [m]; ``None`` removes it."""
        polygon = self._gui_api().polygon
        if shape is None:
            if polyline_id in self._polylines:
                polygon.remove(polyline_id)
                self._polylines.discard(polyline_id)
            return
        points = [(float(x), float(y)) for x, y in shape]
        if polyline_id in self._polylines:
            polygon.setShape(polyline_id, points)
            polygon.setColor(polyline_id, tuple(colour))
        else:
            polygon.add(polyline_id, points, tuple(colour), fill=False, layer=int(layer), lineWidth=float(line_width_m))
            self._polylines.add(polyline_id)

    @_sumo_errors
    def gui_screenshot(self, path: str) -> None:
        """Save the view to ``path`` (PNG) at the end of the current step."""
        self._gui_api().gui.screenshot(GUI_VIEW_ID, str(path))

    @_sumo_errors
    def traffic_state(self) -> tuple[int, float]:
        """(vehicles on normal edges, their mean speed [m/s], NaN when none), from per-edge counts."""
        edge = self._require().edge
        count, speed_sum = 0, 0.0
        for edge_id in self._normal_edges:
            number = int(edge.getLastStepVehicleNumber(edge_id))
            if number:
                count += number
                speed_sum += number * float(edge.getLastStepMeanSpeed(edge_id))
        return count, (speed_sum / count if count else math.nan)

    # --- reading ---------------------------------------------------------------------------------------------
    def _state(self, vehicle_id: str, values: Mapping[int, Any]) -> VehicleState:
        tc = self._tc
        front_x, front_y = values[tc.VAR_POSITION]
        heading = navigation_deg_to_heading_rad(values[tc.VAR_ANGLE])
        length = float(values[tc.VAR_LENGTH])
        return VehicleState(
            vehicle_id=vehicle_id,
            x_m=front_x - 0.5 * length * math.cos(heading),
            y_m=front_y - 0.5 * length * math.sin(heading),
            heading_rad=heading,
            speed_m_s=float(values[tc.VAR_SPEED]),
            lateral_speed_m_s=float(values[tc.VAR_SPEED_LAT]),
            accel_m_s2=float(values[tc.VAR_ACCELERATION]),
            length_m=length,
            width_m=float(values[tc.VAR_WIDTH]),
            edge_id=values[tc.VAR_ROAD_ID],
            lane_id=values[tc.VAR_LANE_ID],
            lane_index=int(values[tc.VAR_LANE_INDEX]),
            lane_pos_m=float(values[tc.VAR_LANEPOSITION]),
            lateral_offset_m=float(values[tc.VAR_LANEPOSITION_LAT]),
            distance_m=float(values[tc.VAR_DISTANCE]),
        )

    def _values(self, vehicle_id: str) -> Mapping[int, Any]:
        vehicle = self._require().vehicle
        if vehicle_id not in self._subscribed:
            vehicle.subscribe(vehicle_id, self._vars)
            self._subscribed.add(vehicle_id)
        values = vehicle.getSubscriptionResults(vehicle_id)
        if not values or not values[self._tc.VAR_ROAD_ID]:  # added but not inserted yet: invalid values
            self._subscribed.discard(vehicle_id)
            raise SimulationError(f"vehicle {vehicle_id!r} is not in the network at t={self.time_s:.2f} s")
        return values

    @_sumo_errors
    def ego_state(self, ego_id: str) -> VehicleState:
        """State of one vehicle at the end of the last step."""
        return self._state(ego_id, self._values(ego_id))

    def _lane_frame(self, lane_id: str) -> tuple[PolylineFrame | None, float]:
        """A lane's centre-line frame and its geometry factor (shape length / SUMO lane length); ``None``
        for a degenerate shape (a zero-length internal lane: all points equal)."""
        cached = self._lane_frames.get(lane_id)
        if cached is None:
            lane = self._api.lane
            try:
                frame = PolylineFrame(lane.getShape(lane_id))
            except ValueError:
                cached = (None, 1.0)
            else:
                cached = (frame, frame.length_m / max(float(lane.getLength(lane_id)), 1e-9))
            self._lane_frames[lane_id] = cached
        return cached

    def _ego_path(self, ego: VehicleState, ahead_m: float) -> PolylineFrame:
        """The ego's lane followed by the lanes SUMO's route planning continues it with, >= ahead_m beyond."""
        return self._ego_path_and_lanes(ego, ahead_m)[0]

    def _ego_path_and_lanes(self, ego: VehicleState, ahead_m: float) -> tuple[PolylineFrame, frozenset[str]]:
        """:meth:`_ego_path` and the ids of its lanes (the ego's and the normal lanes that continue it)."""
        key = (ego.lane_id, ego.edge_id, ahead_m)
        cached = self._ego_paths.get(key)
        if cached is not None:
            return cached
        points = [np.asarray(point, dtype=float) for point in self._api.lane.getShape(ego.lane_id)]
        best = self._api.vehicle.getBestLanes(ego.vehicle_id)
        continuation: Sequence[str] = ()
        for entry in best:
            if entry[0] == ego.lane_id:
                continuation = entry[5][1:]
                break
        else:  # on a junction's internal lane: the route continues in the closest best lane
            end = points[-1]
            nearest = min(best, key=lambda e: float(np.hypot(*(np.asarray(self._api.lane.getShape(e[0])[0]) - end))),
                          default=None)
            continuation = tuple(nearest[5]) if nearest is not None else ()
        covered = 0.0
        for lane_id in continuation:
            if covered > ahead_m:
                break
            frame = self._lane_frame(lane_id)[0]
            if frame is None:
                continue
            points.extend(frame.points)
            covered += frame.length_m
        cached = self._ego_paths[key] = (PolylineFrame(points), frozenset((ego.lane_id, *continuation)))
        return cached

    def _successors(self, lane_id: str) -> tuple[str, ...]:
        links = self._lane_links.get(lane_id)
        if links is None:
            links = tuple(str(link[0]) for link in self._api.lane.getLinks(lane_id))
            self._lane_links[lane_id] = links
        return links

    def _next_normal_lanes(self, vehicle: VehicleState) -> tuple[str, ...]:
        """The normal lanes a vehicle drives into after its present lane: through its links onto the next
        edge of its route (from a junction's internal lane, the normal lanes its internal lanes lead to);
        kept per vehicle while it stays in that lane."""
        cached = self._next_lanes.get(vehicle.vehicle_id)
        if cached is not None and cached[0] == vehicle.lane_id:
            return cached[1]
        found = self._find_next_normal_lanes(vehicle)
        self._next_lanes[vehicle.vehicle_id] = (vehicle.lane_id, found)
        return found

    def _find_next_normal_lanes(self, vehicle: VehicleState) -> tuple[str, ...]:
        if vehicle.edge_id.startswith(":"):
            last = self._internal_chain(vehicle.lane_id)[-1]
            return () if last.startswith(":") else (last,)
        route = self._routes.get(vehicle.vehicle_id)
        if route is None or vehicle.edge_id not in route:
            route = self._routes[vehicle.vehicle_id] = tuple(self._api.vehicle.getRoute(vehicle.vehicle_id))
        at = route.index(vehicle.edge_id) if vehicle.edge_id in route else len(route)
        if at + 1 >= len(route):
            return ()
        # a normal lane's links lead to normal lanes (the junction's internal lane is the link's "via")
        return tuple(lane for lane in self._successors(vehicle.lane_id) if lane.rsplit("_", 1)[0] == route[at + 1])

    def _internal_chain(self, lane: str) -> list[str]:
        """``lane`` and, while it is a junction's internal lane, the lanes each leads to (an internal lane
        has one link), up to and including the first normal lane (8 internal lanes at most)."""
        chain: list[str] = []
        while lane.startswith(":") and len(chain) < 8:
            chain.append(lane)
            following = self._successors(lane)
            lane = following[0] if following else ""
        return chain + ([lane] if lane else [])

    def _neighbour_values(self, ego_id: str, radius_m: float) -> Mapping[str, Mapping[int, Any]]:
        vehicle = self._api.vehicle
        query_radius = radius_m + CONTEXT_MARGIN_M
        if self._neighbour_query == "context":
            if self._context_radius.get(ego_id) != query_radius:
                vehicle.subscribeContext(ego_id, self._tc.CMD_GET_VEHICLE_VARIABLE, query_radius, self._vars)
                self._context_radius[ego_id] = query_radius
            return vehicle.getContextSubscriptionResults(ego_id)
        ego_x, ego_y = vehicle.getPosition(ego_id)
        found = {}
        for other in vehicle.getIDList():
            x, y = vehicle.getPosition(other)
            if (x - ego_x) ** 2 + (y - ego_y) ** 2 <= query_radius ** 2:
                found[other] = self._direct_values(other)
        return found

    def _direct_values(self, vehicle_id: str) -> Mapping[int, Any]:
        """The subscribed variables read one call each (the ``scan`` neighbour query)."""
        tc, v = self._tc, self._api.vehicle
        return {tc.VAR_POSITION: v.getPosition(vehicle_id), tc.VAR_ANGLE: v.getAngle(vehicle_id),
                tc.VAR_SPEED: v.getSpeed(vehicle_id), tc.VAR_SPEED_LAT: v.getLateralSpeed(vehicle_id),
                tc.VAR_ACCELERATION: v.getAcceleration(vehicle_id), tc.VAR_LENGTH: v.getLength(vehicle_id),
                tc.VAR_WIDTH: v.getWidth(vehicle_id), tc.VAR_ROAD_ID: v.getRoadID(vehicle_id),
                tc.VAR_LANE_ID: v.getLaneID(vehicle_id), tc.VAR_LANE_INDEX: v.getLaneIndex(vehicle_id),
                tc.VAR_LANEPOSITION: v.getLanePosition(vehicle_id),
                tc.VAR_LANEPOSITION_LAT: v.getLateralLanePosition(vehicle_id),
                tc.VAR_DISTANCE: v.getDistance(vehicle_id)}

    @_sumo_errors
    def neighbours(self, ego_id: str, radius_m: float) -> tuple[NeighbourState, ...]:
        """Vehicles whose centre is within ``radius_m`` [m] of the ego's centre, in the ego lane frame."""
        self._require()
        ego = self.ego_state(ego_id)
        others = [self._state(vid, values) for vid, values in self._neighbour_values(ego_id, radius_m).items()
                  if vid != ego_id and values and values[self._tc.VAR_ROAD_ID]]
        others = [o for o in others if math.hypot(o.x_m - ego.x_m, o.y_m - ego.y_m) <= radius_m]
        if not others:
            return ()
        path, path_lanes = self._ego_path_and_lanes(ego, radius_m + CONTEXT_MARGIN_M)
        ego_s, _, _ = path.project_many([ego.x_m], [ego.y_m])
        s, _, tangent = path.project_many([o.x_m for o in others], [o.y_m for o in others])
        # lateral offsets between front-bumper centres: SUMO's lateral positions, the frame of the ego's own
        # ``d`` (offset_from_lane) and of SUMO's sublane collision check (its upright boxes at those
        # positions); a turned body's centre lies (L/2) sin(angle) to the side of its front
        ego_front, fronts = ego.front_xy, [o.front_xy for o in others]
        _, ego_d, _ = path.project_many([ego_front[0]], [ego_front[1]])
        _, d, _ = path.project_many([f[0] for f in fronts], [f[1] for f in fronts])
        result = []
        side = self._lateral_sign  # geometric left -> towards higher lane index (the controller's d)
        for i, other in enumerate(others):
            lane_frame, factor = self._lane_frame(other.lane_id)
            # the lane's heading at the body centre (lane_pos_m is the front bumper), where ``tangent`` is taken
            lane_heading = (other.heading_rad if lane_frame is None
                            else lane_frame.heading_at((other.lane_pos_m - 0.5 * other.length_m) * factor))
            left_speed = side * other.lateral_speed_m_s
            vx = other.speed_m_s * math.cos(lane_heading) - left_speed * math.sin(lane_heading)
            vy = other.speed_m_s * math.sin(lane_heading) + left_speed * math.cos(lane_heading)
            rel_vs, rel_vd = velocity_in_frame(vx, vy, float(tangent[i]))
            turned = math.remainder(other.heading_rad - lane_heading, math.tau)
            # its lane joins the ego's path (it is not on it yet): it converges as the lanes do; else it
            # follows its lane and approaches the ego's path only by its own lateral speed
            joins = other.lane_id not in path_lanes and any(lane in path_lanes
                                                            for lane in self._next_normal_lanes(other))
            merge_vd = side * rel_vd if joins else side * left_speed
            result.append(NeighbourState(**vars(other), rel_s_m=float(s[i] - ego_s[0]),
                                         rel_d_m=side * float(d[i] - ego_d[0]), rel_vs_m_s=rel_vs,
                                         rel_vd_m_s=side * rel_vd, rel_heading_rad=side * turned,
                                         merge_vd_m_s=merge_vd))
        return tuple(result)

    @_sumo_errors
    def lane_widths(self, edge_id: str) -> tuple[float, ...]:
        """Widths of an edge's lanes, index 0 (rightmost) first [m]."""
        widths = self._edge_widths.get(edge_id)
        if widths is None:
            api = self._require()
            count = int(api.edge.getLaneNumber(edge_id))
            widths = tuple(float(api.lane.getWidth(f"{edge_id}_{i}")) for i in range(count))
            self._edge_widths[edge_id] = widths
        return widths

    @_sumo_errors
    def offset_from_lane(self, ego_id: str, reference_lane_index: int) -> float:
        """Offset [m] of the vehicle's centre from the centre of lane ``reference_lane_index`` of its current
        edge (left positive). NaN on a junction's internal edge, whose lanes do not map to the road's."""
        ego = self.ego_state(ego_id)
        if ego.edge_id.startswith(":"):
            return math.nan
        widths = self.lane_widths(ego.edge_id)
        if not 0 <= reference_lane_index < len(widths):
            raise InputError(f"edge {ego.edge_id!r} has lanes 0..{len(widths) - 1}, got {reference_lane_index}",
                             field="reference_lane_index")
        return lane_centre_offset(widths, reference_lane_index, ego.lane_index) + ego.lateral_offset_m

    @_sumo_errors
    def lane_ends(self, ego_id: str) -> tuple[float, ...]:
        """Per lane of the current edge: drivable distance [m] left in it on the route, ``inf`` where it
        continues (SUMO's ``getBestLanes``: its length counts from the lane start; see the protocol)."""
        api = self._require()
        lane_pos = float(api.vehicle.getLanePosition(ego_id))
        if str(api.vehicle.getRoadID(ego_id)).startswith(":"):
            return ()
        ends = []
        # allowsContinuation (5th field) only says the lane reaches the *next* edge; bestLaneOffset (4th) is
        # 0 only for lanes from which the route can be driven without a lane change
        for lane_id, length, _occupation, offset, _continues, _next in api.vehicle.getBestLanes(ego_id):
            ends.append((int(lane_id.rsplit("_", 1)[1]), math.inf if int(offset) == 0 else max(0.0, float(length) - lane_pos)))
        return tuple(end for _, end in sorted(ends))

    # --- commanding ------------------------------------------------------------------------------------------
    @_sumo_errors
    def take_over(self, ego_id: str, *, max_lateral_speed_m_s: float = EGO_MAX_SPEED_LAT_M_S) -> None:
        """Speed mode 0, lane-change mode 0, ``maxSpeedLat`` = ``max_lateral_speed_m_s`` [m/s] and
        ``lcAccelLat`` = that / step length [m/s2], so a planned lateral move is done in one step;
        ``lcStrategic`` = ``EGO_LC_STRATEGIC`` (drivers help a route-needed change at once, DESIGN 8).
        Without the sublane model only the two modes are set (longitudinal control only)."""
        vehicle = self._require().vehicle
        vehicle.setSpeedMode(ego_id, SPEED_MODE_ALL_CHECKS_OFF)
        vehicle.setLaneChangeMode(ego_id, LANE_CHANGE_MODE_ALL_OFF)
        if not self._sublane:
            return
        vehicle.setParameter(ego_id, "laneChangeModel.lcStrategic", repr(EGO_LC_STRATEGIC))
        self._max_speed_lat[ego_id] = float(max_lateral_speed_m_s)
        vehicle.setMaxSpeedLat(ego_id, max_lateral_speed_m_s)
        accel_lat = max(EGO_LC_ACCEL_LAT_M_S2, max_lateral_speed_m_s / self._step_length_s)
        vehicle.setParameter(ego_id, "laneChangeModel.lcAccelLat", repr(accel_lat))

    @_sumo_errors
    def distance_to_lane_end_m(self, ego_id: str) -> float:
        """Distance [m] from the front bumper to the end of the current lane."""
        api = self._require()
        length = self._lane_value(str(api.vehicle.getLaneID(ego_id)), "length")
        return max(0.0, length - float(api.vehicle.getLanePosition(ego_id)))

    @_sumo_errors
    def configure_vehicle(self, vehicle_id: str, *, max_speed_m_s: float | None = None,
                          keep_lane: bool = False) -> None:
        """A scripted (non-ego) vehicle: cap its speed [m/s]; with ``keep_lane`` it never changes lanes."""
        vehicle = self._require().vehicle
        if max_speed_m_s is not None:
            vehicle.setMaxSpeed(vehicle_id, float(max_speed_m_s))
        if keep_lane:
            vehicle.setLaneChangeMode(vehicle_id, LANE_CHANGE_MODE_ALL_OFF)

    @_sumo_errors
    def speed_limit_m_s(self, ego_id: str) -> float:
        """Speed limit [m/s] of the vehicle's current lane."""
        return self._lane_value(str(self._require().vehicle.getLaneID(ego_id)), "max_speed")

    @_sumo_errors
    def speed_limits_ahead(self, ego_id: str, horizon_m: float) -> tuple[tuple[float, float], ...]:
        """The lanes after the present one on the route (SUMO's next links, each with the chain of a
        junction's internal lanes before it) within ``horizon_m`` [m]: (distance [m] to where each begins,
        its limit [m/s]). Fixed per lane and route, so asked of SUMO once per lane (up to LIMITS_AHEAD_M)."""
        values = self._values(ego_id)  # the step's subscription: no further call to SUMO
        lane_id = str(values[self._tc.VAR_LANE_ID])
        ahead = self._limits_ahead.get((ego_id, lane_id))
        if ahead is None:
            found, distance = [], 0.0  # from the end of the present lane
            for lane in self._lanes_after(ego_id, lane_id):
                if distance > LIMITS_AHEAD_M:
                    break
                found.append((distance, self._lane_value(lane, "max_speed")))
                distance += self._lane_value(lane, "length")
            ahead = self._limits_ahead[(ego_id, lane_id)] = tuple(found)
        to_end = self._lane_value(lane_id, "length") - float(values[self._tc.VAR_LANEPOSITION])
        return tuple((to_end + start, limit) for start, limit in ahead if to_end + start <= horizon_m)

    def _lanes_after(self, ego_id: str, lane_id: str) -> list[str]:
        """The lanes (internal and normal) the vehicle drives over after ``lane_id``, in order: from a
        normal lane through each of its next links; from an internal lane to the next normal lane."""
        if lane_id.startswith(":"):
            following = self._successors(lane_id)
            return self._internal_chain(following[0]) if following else []
        lanes: list[str] = []
        for link in self._api.vehicle.getNextLinks(ego_id):  # (lane, prio, open, foe, via, state, dir, length)
            lanes.extend(self._internal_chain(str(link[4]))[:-1] if link[4] else [])
            lanes.append(str(link[0]))
        return lanes

    def _lane_value(self, lane_id: str, name: str) -> float:
        """A lane's fixed ``length`` [m] or ``max_speed`` [m/s], asked of SUMO once per lane and run."""
        key = (lane_id, name)
        value = self._lane_values.get(key)
        if value is None:
            lane = self._require().lane
            value = self._lane_values[key] = float(lane.getLength(lane_id) if name == "length"
                                                   else lane.getMaxSpeed(lane_id))
        return value

    @_sumo_errors
    def respect_right_of_way(self, ego_id: str, respect: bool) -> None:
        """Speed mode 25 (SUMO's safe speed, right of way and red lights cap the commanded speed; the vType's
        accel/decel limits do not) or 0 (DESIGN 4)."""
        self._require().vehicle.setSpeedMode(ego_id, SPEED_MODE_RESPECT_ROAD if respect else SPEED_MODE_ALL_CHECKS_OFF)

    @_sumo_errors
    def ask_for_gap(self, ego_id: str, target_lane_index: int | None, *, discretionary: bool) -> None:
        """Every waiting step (see the protocol): for a discretionary change lane-change mode 512,
        ``maxSpeedLat`` 1e-6 m/s and ``changeLane(ego, target, 1 s)``; a route-needed one needs no call to
        SUMO. ``None`` (or a route-needed change after a discretionary one) restores mode 0 and the lateral
        limit of :meth:`take_over`. Without the sublane model nothing is asked."""
        if not self._sublane:
            return
        vehicle = self._require().vehicle
        if target_lane_index is not None and discretionary:
            if ego_id not in self._asking:
                vehicle.setLaneChangeMode(ego_id, LANE_CHANGE_MODE_ASK)
                vehicle.setMaxSpeedLat(ego_id, ASK_MAX_SPEED_LAT_M_S)
                self._asking.add(ego_id)
            vehicle.changeLane(ego_id, int(target_lane_index), ASK_DURATION_S)
        elif ego_id in self._asking:
            self._asking.discard(ego_id)
            # the last request lasts ASK_DURATION_S: replace it by one to stay in the current lane, or SUMO
            # executes it (aggressively, in mode 0) as soon as the lateral limit is back
            vehicle.changeLane(ego_id, int(vehicle.getLaneIndex(ego_id)), ASK_DURATION_S)
            vehicle.setLaneChangeMode(ego_id, LANE_CHANGE_MODE_ALL_OFF)
            vehicle.setMaxSpeedLat(ego_id, self._max_speed_lat.get(ego_id, EGO_MAX_SPEED_LAT_M_S))

    @_sumo_errors
    def set_ego_speed(self, ego_id: str, speed_m_s: float) -> None:
        """Speed [m/s] for the next step (clamped at 0: SUMO reads a negative speed as 'release control')."""
        self._require().vehicle.setSpeed(ego_id, max(0.0, float(speed_m_s)))

    @_sumo_errors
    def shift_ego_laterally(self, ego_id: str, lateral_distance_m: float) -> None:
        """Lateral move [m] (left positive) during the next step (``changeSublane``)."""
        self._require().vehicle.changeSublane(ego_id, float(lateral_distance_m))

    def track(self, ego_id: str, s_next_m: float, d_next_m: float, reference_lane_index: int) -> None:
        """Command the next step: odometer to ``s_next_m`` [m], offset from lane ``reference_lane_index`` to
        ``d_next_m`` [m]. On a junction's internal edge the lateral position is held; a move below
        ``HOLD_DEAD_BAND_M`` (SUMO would not execute it) is sent as exactly 0.0 (DESIGN 8)."""
        ego = self.ego_state(ego_id)
        self.set_ego_speed(ego_id, (s_next_m - ego.distance_m) / self._step_length_s)
        d_now = self.offset_from_lane(ego_id, reference_lane_index)
        shift = 0.0 if math.isnan(d_now) else d_next_m - d_now
        if abs(shift) < HOLD_DEAD_BAND_M:
            shift = 0.0  # exactly: any leftover (even 1e-15 m) stops SUMO's drivers helping (DESIGN 8)
        if not self._sublane and abs(shift) > LATERAL_TOLERANCE_M:
            raise SimulationError("lateral tracking needs the sublane model (RunOptions.lateral_resolution_m)")
        self.shift_ego_laterally(ego_id, shift)

    @_sumo_errors
    def path_points(self, ego_id: str, ahead_m: Sequence[float], lateral_m: Sequence[float]) -> list[tuple[float, float]]:
        """Network points (x, y) [m] ``ahead_m`` [m] ahead of the ego's centre along its lane path and
        ``lateral_m`` [m] to the left of its current lateral position (for drawing a plan)."""
        ego = self.ego_state(ego_id)
        path = self._ego_path(ego, max(ahead_m, default=0.0) + CONTEXT_MARGIN_M)
        s0, d0, _ = path.project_many([ego.x_m], [ego.y_m])
        return [path.point_at(float(s0[0]) + a, float(d0[0]) + self._lateral_sign * d)
                for a, d in zip(ahead_m, lateral_m)]

    @_sumo_errors
    def shadow_lane_id(self, vehicle_id: str) -> str:
        """SUMO's shadow lane of a straddling vehicle ('' when it covers one lane only); diagnostics."""
        return str(self._require().vehicle.getShadowLaneID(vehicle_id))
