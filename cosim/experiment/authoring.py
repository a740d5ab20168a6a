"""Scenario authoring for a network the tool has not seen: a commented starting file, and a pre-run check.

:func:`new_scenario_text` writes a scenario TOML for any ``.net.xml`` (drawn in netedit, or built by
netconvert) or ``.sumocfg`` (its network; its routes become the demand). Its choices, written as comments into the file:

* **route** of the ego: the given ``from_edge``/``to_edge`` joined by sumolib's shortest path for
  passenger cars; by default the longest (in metres) of the shortest paths from an entry edge (no
  predecessor) to an exit edge (no successor), i.e. the trip that crosses most of the network;
* **mission**: ``merge`` when the ego can start in a car lane that, followed straight along the route
  (lane connections to the next route edge), *ends*: it has no outgoing connection at all before the last
  route edge (a lane drop or an acceleration lane; sidewalks and other lanes cars may not use are
  ignored). The ego departs in that lane (the rightmost such lane, ending earliest) and the mission edge
  is the edge on which the lane ends. Otherwise, when no lane chain of the first edge reaches the last
  edge without a lane change (a weave, a turn lane), ``lanes``
  (:class:`cosim.control.lane_sequence.LaneSequenceMission`): per route edge on which only some lanes
  continue on the route, those lanes, and the last edge; the ego departs in the lane with the fewest lane
  changes to drive the route (:func:`lane_plan`). Otherwise ``cross`` onto the route's last edge, from a
  lane that needs no change. The other kinds are listed, commented out, with values for the network;
* **entries**: each entry's role (``cosim.role``, else inferred, ``cosim.sumo.netbuild.entry_role``) and
  the demand it implies at the default density, and a commented ``[demand.entry_veh_h]`` table with
  those flows for authors who know their counts;
* **signals** on the route (``cosim.sumo.netbuild.signals_on_route``: program, cycle, green time and
  worst-case wait of the route's movement; a program that never turns green is flagged);
* **run settings**: ``warmup_s`` = the longest free-flow trip between an entry and an exit (sum of edge
  length / speed limit) rounded up to 10 s; ``duration_s`` = warm-up + 1.5 x the ego's free-flow trip
  + 20 s + the worst-case waits at the signals on the route, rounded up to 10 s (the ego can finish its
  route with slow traffic, a delayed insertion and every signal red on arrival);
* **departure**: in the lane chosen above (else the rightmost car lane), 5 m into the first edge (or its
  middle if shorter) at 0.8 x the lane's speed limit.

:func:`check_scenario` loads a scenario with :func:`cosim.experiment.scenario.load_scenario` (edges exist,
routes connected, depart lanes exist), then checks what SUMO and the runner would only find out at run
time (every vehicle can be inserted: a depart lane cars may use, depart position within it, depart speed
at most 1.5 x the lane's speed limit; the mission's edges are on the ego's route and its lane is a car
lane; the network has exit lanes for the detectors; density >= 0; no signal on the route that never
turns green for its movement; a per-entry demand table names every entry and nothing else) and returns
lines describing what the run will do. A ``.sumocfg`` scenario is checked as a run reads it (its network,
its routes as the demand, its additional files' signal programs). Every problem is an
:class:`cosim.errors.InputError` naming the file and the field.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.config import load_dataclass, read_toml
from cosim.errors import InputError
from cosim.experiment.scenario import ScenarioFile, VehicleSettings, check_entry_table, load_scenario, scenario_path
from cosim.sumo.sumocfg import SumoConfig, count_demand, read_sumocfg
from cosim.sumo.demand import DemandSpec, entry_counts
from cosim.sumo.netbuild import (BUNDLED_NETWORKS, DETECTOR_SETBACK_M, NetworkInfo, SignalOnRoute,
                                 entry_and_exit_edges, load_net, net_file, read_network, signals_on_route)

NET_SUFFIX = ".net.xml"
VEHICLE_CLASS = "passenger"
DEPART_POS_M = 5.0                 # [m] front bumper from the start of the first edge
DEPART_SPEED_SHARE = 0.8           # [-] depart speed / speed limit of the depart lane
MAX_DEPART_SPEED_FACTOR = 1.5      # [-] a depart speed above this x the lane's speed limit is refused
TRIP_MARGIN_FACTOR = 1.5           # [-] the ego's trip may take this x its free-flow time
TRIP_MARGIN_S = 20.0               # [s] plus this much (insertion delay)
TIME_STEP_ROUNDING_S = 10.0        # [s] run times are rounded up to a multiple of this
DEFAULT_DENSITY_VEH_H_LANE = 1000.0  # [veh/h/lane]
MAX_LISTED_EDGES = 200             # edge rows written into a new scenario's comments
MAX_SIGNAL_WAIT_S = 300.0          # [s] a longer worst-case red is flagged (a ramp meter left red), not waited for


# --- reading a network ------------------------------------------------------------------------------------

def read_net(path: Path) -> Any:
    """A ``.net.xml`` read by ``cosim.sumo.netbuild.load_net`` (internal edges left out); InputError naming the
    file (and the line for XML syntax errors) when it is missing, not XML, not a SUMO network or has no edge
    cars may use."""
    if not path.is_file():
        raise InputError("network file not found", source=str(path))
    if not path.name.endswith(NET_SUFFIX):
        raise InputError(f"expected a SUMO network file whose name ends in {NET_SUFFIX}", source=str(path))
    net = load_net(path)  # the reader scenario loading uses, with the same errors
    if not drivable_edges(net):
        raise InputError(f"the network has no edge {VEHICLE_CLASS} cars may use", source=str(path))
    return net


def drivable_edges(net: Any) -> list[Any]:
    """Normal edges passenger cars may use, sorted by id."""
    return sorted((edge for edge in net.getEdges() if edge.allows(VEHICLE_CLASS)), key=lambda edge: edge.getID())


def _entries_and_exits(net: Any) -> tuple[list[Any], list[Any]]:
    return entry_and_exit_edges(net)


def route_length_m(route: tuple[Any, ...]) -> float:
    return sum(edge.getLength() for edge in route)


def free_flow_time_s(route: tuple[Any, ...]) -> float:
    """Time [s] to drive ``route`` at the speed limits."""
    return sum(edge.getLength() / edge.getSpeed() for edge in route)


def shortest_route(net: Any, start: Any, end: Any) -> tuple[Any, ...] | None:
    found, _cost = net.getShortestPath(start, end, vClass=VEHICLE_CLASS)
    return tuple(found) if found else None


def _edge(net: Any, edge_id: str, *, source: str, field: str) -> Any:
    if not net.hasEdge(edge_id):
        raise InputError(f"edge {edge_id!r} is not in the network", source=source, field=field)
    edge = net.getEdge(edge_id)
    if not edge.allows(VEHICLE_CLASS):
        raise InputError(f"edge {edge_id!r} does not allow {VEHICLE_CLASS} cars", source=source, field=field)
    return edge


def entry_exit_trips(net: Any) -> list[tuple[Any, ...]]:
    """The shortest path of every (entry edge, exit edge) pair that has one."""
    entries, exits = _entries_and_exits(net)
    return [route for start in entries for end in exits if (route := shortest_route(net, start, end)) is not None]


def choose_route(net: Any, from_edge: str | None, to_edge: str | None, *, source: str,
                 trips: list[tuple[Any, ...]] | None = None) -> tuple[Any, ...]:
    """The ego's route (module docstring): the longest shortest path among the candidate starts (the given
    edge, else every entry edge) and ends (the given edge, else every exit edge); ties by edge ids.
    ``trips``: :func:`entry_exit_trips` of ``net`` if already computed."""
    entries, exits = _entries_and_exits(net)
    starts = [_edge(net, from_edge, source=source, field="--from")] if from_edge else entries
    ends = [_edge(net, to_edge, source=source, field="--to")] if to_edge else exits
    if not starts or not ends:
        missing = "entry edge (no predecessor)" if not starts else "exit edge (no successor)"
        raise InputError(f"the network has no {missing}: give --from and --to", source=source)
    if from_edge is None and to_edge is None:
        routes = trips if trips is not None else entry_exit_trips(net)
    else:
        routes = [route for start in starts for end in ends if (route := shortest_route(net, start, end)) is not None]
    if not routes:
        field = "--to" if to_edge else "--from"
        raise InputError(f"no route for {VEHICLE_CLASS} cars from {from_edge or 'any entry edge'} to "
                         f"{to_edge or 'any exit edge'}", source=source, field=field)
    return min(routes, key=lambda route: (-route_length_m(route), [edge.getID() for edge in route]))


# --- lanes that end along a route -------------------------------------------------------------------------

@dataclass(frozen=True)
class EndingLane:
    """A depart lane whose straight-ahead lane chain along the route ends: ``lane_id`` (on route edge
    number ``route_index``) has no outgoing connection; ``depart_lane`` is the lane index on the first edge."""

    depart_lane: int
    route_index: int
    lane_id: str
    length_m: float


def car_lanes(edge: Any) -> list[Any]:
    """Lanes of ``edge`` passenger cars may use (sidewalks and bus lanes left out)."""
    return [lane for lane in edge.getLanes() if lane.allows(VEHICLE_CLASS)]


def ending_lane(route: tuple[Any, ...]) -> EndingLane | None:
    """The ego's lane drop along ``route`` (module docstring): the earliest ending lane chain, rightmost
    depart lane first; None when every chain reaches the last edge or turns elsewhere."""
    found = []
    for lane in car_lanes(route[0]):
        depart_lane = lane.getIndex()
        for index, next_edge in enumerate(route[1:]):
            outgoing = lane.getOutgoing()
            if not outgoing:
                found.append(EndingLane(depart_lane, index, lane.getID(), lane.getLength()))
                break
            onward = sorted((c.getToLane() for c in outgoing if c.getTo() == next_edge),
                            key=lambda onward_lane: onward_lane.getIndex())
            if not onward:
                break  # a lane that turns elsewhere: the route needs a lane change, but nothing ends
            lane = onward[0]
    return min(found, key=lambda e: (e.route_index, e.depart_lane)) if found else None


def ending_lanes_on(net: Any, edge_id: str) -> list[Any]:
    """Car lanes of an edge with no outgoing connection (a lane drop), unless the edge is an exit."""
    edge = net.getEdge(edge_id)
    return [] if not edge.getOutgoing() else [lane for lane in car_lanes(edge) if not lane.getOutgoing()]


# --- lanes that continue along a route ---------------------------------------------------------------------

def continuing_lanes(route: tuple[Any, ...]) -> list[tuple[int, ...]]:
    """Per route edge, the indices of its car lanes with a connection to the next route edge (every car
    lane of the last edge): where the ego must be when it leaves that edge."""
    result = []
    for edge, following in zip(route, (*route[1:], None)):
        lanes = car_lanes(edge)
        if following is not None:
            lanes = [lane for lane in lanes if any(c.getTo() == following for c in lane.getOutgoing())]
        result.append(tuple(lane.getIndex() for lane in lanes))
    return result


@dataclass(frozen=True)
class LanePlan:
    """The fewest lane changes [-] that drive ``route``: ``changes`` from ``depart_lane`` on the first
    edge, the ``continuing`` lanes of every edge (:func:`continuing_lanes`); ``changes`` is None when no
    lane sequence drives the route (a lane missing a connection)."""

    depart_lane: int
    changes: int | None
    continuing: tuple[tuple[int, ...], ...]


def lane_plan(route: tuple[Any, ...]) -> LanePlan:
    """Dynamic programme from the last edge back: the cost of a lane is the fewest lane changes that drive
    the rest of the route from it (change within the edge to a continuing lane, follow its connection to
    the next edge); the depart lane is the cheapest car lane of the first edge, the rightmost on a tie."""
    continuing = continuing_lanes(route)
    cost: dict[int, float] = {lane.getIndex(): 0.0 for lane in car_lanes(route[-1])}
    for index in range(len(route) - 2, -1, -1):
        edge, following = route[index], route[index + 1]
        leave: dict[int, float] = {}
        for lane in car_lanes(edge):
            onward = [cost.get(c.getToLane().getIndex(), math.inf) for c in lane.getOutgoing()
                      if c.getTo() == following]
            leave[lane.getIndex()] = min(onward, default=math.inf)
        cost = {lane.getIndex(): min((abs(lane.getIndex() - k) + v for k, v in leave.items()), default=math.inf)
                for lane in car_lanes(edge)}
    depart = min(cost, key=lambda k: (cost[k], k))
    return LanePlan(depart, None if math.isinf(cost[depart]) else int(cost[depart]), tuple(continuing))


def constrained_lanes(route: tuple[Any, ...], plan: LanePlan) -> list[tuple[str, tuple[int, ...]]]:
    """The ``[mission.lanes]`` of a lane-sequence mission: every route edge on which only some car lanes
    continue, then the last edge with all of its car lanes."""
    pairs = [(edge.getID(), lanes) for edge, lanes in zip(route[:-1], plan.continuing[:-1])
             if len(lanes) < len(car_lanes(edge))]
    return [*pairs, (route[-1].getID(), plan.continuing[-1])]


# --- writing a new scenario -------------------------------------------------------------------------------

def _round_up_s(value_s: float) -> float:
    return max(TIME_STEP_ROUNDING_S, math.ceil(value_s / TIME_STEP_ROUNDING_S) * TIME_STEP_ROUNDING_S)


def _toml_string(text: str) -> str:
    return json.dumps(text)  # a JSON string is a valid TOML basic string


def _edge_table(net: Any, info: NetworkInfo) -> list[str]:
    entries, exits = _entries_and_exits(net)
    roles = {e.getID(): "entry" for e in entries} | {e.getID(): "exit" for e in exits}
    for entry in info.entries:
        if entry.is_ramp:
            roles[entry.edge_id] = "entry (on-ramp)"
    edges = drivable_edges(net)
    width = max(8, *(len(e.getID()) for e in edges[:MAX_LISTED_EDGES]))
    rows = [f"#   {'id'.ljust(width)}  lanes  length [m]  speed limit [m/s]  role"]
    for edge in edges[:MAX_LISTED_EDGES]:
        ending = [lane.getID() for lane in ending_lanes_on(net, edge.getID())]
        closed = [str(lane.getIndex()) for lane in edge.getLanes() if not lane.allows(VEHICLE_CLASS)]
        notes = [roles.get(edge.getID(), ""), f"lane ends: {' '.join(ending)}" if ending else "",
                 f"no cars on lane {' '.join(closed)}" if closed else ""]
        role = ", ".join(note for note in notes if note)
        rows.append(f"#   {edge.getID().ljust(width)}  {edge.getLaneNumber():>5}  {edge.getLength():>10.2f}  "
                    f"{edge.getSpeed():>17.2f}  {role}".rstrip())
    if len(edges) > MAX_LISTED_EDGES:
        rows.append(f"#   ... and {len(edges) - MAX_LISTED_EDGES} more edges (open the network in netedit)")
    return rows


def _network_reference(net_path: Path, output_dir: Path | None) -> str:
    absolute = net_path.resolve()
    if output_dir is None:
        return absolute.as_posix()
    return Path(os.path.relpath(absolute, Path(output_dir).resolve())).as_posix()


def _keyed(assignment: str, comment: str) -> str:
    """A TOML line with its comment aligned (commented-out lines keep the alignment)."""
    return f"{assignment:<27} # {comment}"


def _mission_lines(route: tuple[Any, ...], drop: EndingLane | None, plan: LanePlan) -> tuple[list[str], str]:
    """The ``[mission]`` table (chosen kind, then the other kinds commented out) and a one-line summary."""
    ids = [edge.getID() for edge in route]
    widest = max(route, key=lambda edge: len(car_lanes(edge)))
    top_lane = car_lanes(widest)[-1].getIndex()
    alternatives = {
        "lane": [_keyed('# kind = "lane"', "reach a lane of an edge and settle there (centred within 0.5 m)"),
                 _keyed(f"# edge = {_toml_string(widest.getID())}", "an edge of the route"),
                 _keyed(f"# lane = {top_lane}", "[-] lane index on it (its leftmost car lane)")],
        "lanes": [_keyed('# kind = "lanes"', "drive the route in these lanes of its edges (continue on it)"),
                  _keyed("# lanes = { " + ", ".join(f"{_toml_string(edge)} = [{', '.join(map(str, lanes))}]"
                                                  for edge, lanes in constrained_lanes(route, plan)) + " }",
                         "route edge -> lane indices")],
        "cross": [_keyed('# kind = "cross"', "drive onto exit_edge (e.g. through a junction)"),
                  _keyed(f"# exit_edge = {_toml_string(ids[-1])}", "an edge of the route")],
        "overtake": [_keyed('# kind = "overtake"', "overtake a scripted slow leader on the lane to the left"),
                     _keyed('# leader = "leader"', "id of a [[vehicles]] entry (see below)"),
                     _keyed("# trigger_gap_m = 60.0", "[m] start overtaking at this bumper gap"),
                     _keyed("# return_gap_m = 15.0", "[m] return once the leader's front is this far behind "
                            "the ego's rear")],
    }
    if drop is not None:
        chosen = "merge"
        lines = [f"# Chosen: merge, because lane {drop.lane_id} (the ego's lane followed along the route) "
                 "has no successor.",
                 _keyed('kind = "merge"', "accomplished once centred in a lane of that edge that continues "
                        "on the route"),
                 _keyed(f"edge = {_toml_string(ids[drop.route_index])}",
                        f"lane {drop.lane_id} ends {drop.length_m:.1f} m after the start of this edge")]
        summary = f"merge out of the ending lane {drop.lane_id}"
    elif plan.changes:
        chosen = "lanes"
        pairs = constrained_lanes(route, plan)
        where = "; ".join(f"{edge}: {' '.join(map(str, lanes))}" for edge, lanes in pairs[:-1])
        table = ", ".join(f"{_toml_string(edge)} = [{', '.join(map(str, lanes))}]" for edge, lanes in pairs)
        lines = [f"# Chosen: lanes, because no lane of {ids[0]} drives the route without a lane change (lanes",
                 f"# that continue on the route: {where}); at least {plan.changes} lane change(s) from lane "
                 f"{plan.depart_lane} of {ids[0]}.",
                 _keyed('kind = "lanes"', "accomplished once driven through these lanes and centred on the last edge"),
                 _keyed(f"lanes = {{ {table} }}", "route edge -> the lanes of it that continue on the route")]
        summary = f"follow the lanes of the route ({plan.changes} lane change(s) at least)"
    else:
        chosen = "cross"
        lines = ["# Chosen: cross, because the ego can drive the route in one lane chain from lane "
                 f"{plan.depart_lane} and no lane it can start in ends.",
                 _keyed('kind = "cross"', "accomplished once the ego drives onto exit_edge"),
                 _keyed(f"exit_edge = {_toml_string(ids[-1])}", "the last edge of the route")]
        summary = f"drive through to {ids[-1]}"
    lines.append("# Other missions: replace the kind and its keys above with one of these blocks.")
    for kind, block in alternatives.items():
        if kind != chosen:
            lines += [*block, "#"]
    return lines[:-1], summary


def _network_and_config(path: Path) -> tuple[Path, SumoConfig | None]:
    """(the ``.net.xml``, the configuration) of a ``.net.xml`` or a ``.sumocfg`` given to ``new``."""
    if path.suffix == ".sumocfg":
        config = read_sumocfg(path)
        return config.net_file, config
    return path, None


def _entry_comment(info: NetworkInfo, per_hour: dict[str, int], config: SumoConfig | None) -> list[str]:
    """Comment rows: every entry with its role (and why) and the generated demand it implies."""
    if config is not None:
        return [f"# HDV demand: the routes of {config.path.name} (demand.source = \"sumocfg\"); entries: "
                + ", ".join(e.edge_id for e in info.entries)]
    rows = ["# Entries, their role (edge param cosim.role, else inferred from lanes, speed limits and lanes that",
            f"# end) and the HDV demand that implies at {DEFAULT_DENSITY_VEH_H_LANE:g} veh/h/lane:"]
    width = max(8, *(len(e.edge_id) for e in info.entries))
    rows += [f"#   {e.edge_id.ljust(width)}  {_count(e.lanes, 'lane'):<8} {per_hour[e.edge_id]:>6} veh/h  {e.reason}"
             for e in info.entries]
    return rows


def _signal_comment(signals: list[SignalOnRoute], wait_s: float) -> list[str]:
    """Comment rows: the traffic lights on the ego's route (none: one row saying so)."""
    if not signals:
        return ["# Signals on the ego's route: none."]
    rows = [f"# Signals on the ego's route (duration_s includes the worst-case waits, {wait_s:g} s):"]
    rows += [f"#   {signal.describe()}" for signal in signals]
    rows += [f"# WARNING: {signal.tls_id} never turns green for {signal.from_edge} -> {signal.to_edge}: the ego "
             "cannot pass it (change its program in netedit, or the route)" for signal in signals if signal.never_green]
    rows += [f"# WARNING: {signal.tls_id} can stay red for {signal.worst_wait_s:g} s for {signal.from_edge} -> "
             f"{signal.to_edge} (more than {MAX_SIGNAL_WAIT_S:g} s, not added to duration_s)"
             for signal in signals if not signal.never_green and signal.worst_wait_s > MAX_SIGNAL_WAIT_S]
    return rows


def _demand_lines(info: NetworkInfo, per_hour: dict[str, int], ramps: list[str],
                  config: SumoConfig | None) -> list[str]:
    """The ``[demand]`` table: the ramp share where there are on-ramps, and a commented per-entry table."""
    if config is not None:
        return ["[demand]", _keyed('source = "sumocfg"', f"the routes of {config.path.name}"),
                _keyed("scale = 1.0", "[-] SUMO's --scale of those routes")]
    lines = (["[demand]", _keyed("ramp_share = 0.2", f"[-] share of the demand entering from the on-ramp(s) "
                                                     f"{', '.join(ramps)}")] if ramps else
             [_keyed("# [demand]", "with an on-ramp entry (edge param cosim.role = \"ramp\", or inferred):"),
              _keyed("# ramp_share = 0.2", "[-] share of the demand entering from the on-ramp(s)")])
    lines += ["# If you know your counts, give every entry's flow instead (at density_veh_h_lane; a run at another",
              "# density scales them; remove ramp_share):",
              "# [demand.entry_veh_h]"]
    lines += [_keyed(f"# {_toml_string(e.edge_id)} = {float(per_hour[e.edge_id]):.1f}", "[veh/h]") for e in info.entries]
    return lines


def new_scenario_text(net_file: Path, *, from_edge: str | None = None, to_edge: str | None = None,
                      output_dir: Path | None = None) -> str:
    """A commented starting scenario (TOML text) for the network ``net_file`` (choices: module docstring).

    ``network`` in the text is ``net_file`` relative to ``output_dir`` (the folder the scenario will be
    written to), or absolute when ``output_dir`` is None. InputError names the file and ``--from``/``--to``
    for a missing or unreadable network, edges not in it, or no route between them.
    """
    net_path, config = _network_and_config(Path(net_file))
    net = read_net(net_path)
    info = read_network(net_path)
    trips = entry_exit_trips(net)
    route = choose_route(net, from_edge, to_edge, source=str(net_file), trips=trips)
    ids = [edge.getID() for edge in route]
    signals = signals_on_route(net_path, tuple(ids), config.additional_files if config else ())
    wait_s = sum(signal.worst_wait_s for signal in signals
                 if not signal.never_green and signal.worst_wait_s <= MAX_SIGNAL_WAIT_S)
    warmup_s = _round_up_s(max((free_flow_time_s(r) for r in trips), default=free_flow_time_s(route)))
    duration_s = warmup_s + _round_up_s(TRIP_MARGIN_FACTOR * free_flow_time_s(route) + TRIP_MARGIN_S + wait_s)
    drop = ending_lane(route)
    plan = lane_plan(route)
    depart_lane = drop.depart_lane if drop else plan.depart_lane
    first_lane = route[0].getLane(depart_lane)
    depart_pos_m = min(DEPART_POS_M, 0.5 * first_lane.getLength())
    depart_speed_m_s = math.floor(10.0 * DEPART_SPEED_SHARE * first_lane.getSpeed()) / 10.0
    mission, summary = _mission_lines(route, drop, plan)
    how = " ".join(filter(None, [f"--from {from_edge}" if from_edge else "", f"--to {to_edge}" if to_edge else ""]))
    ramps = [e.edge_id for e in info.entries if e.is_ramp]
    per_hour = entry_counts(info, DemandSpec(str(net_path), DEFAULT_DENSITY_VEH_H_LANE, 3600.0, 0))
    lines = [
        f"# Scenario for the network {net_path.name}, written by `cosim scenario new`. Check it with",
        "# `cosim scenario check FILE`; run it with `cosim run FILE` or list it in an experiment file.",
        "# Units: [s] seconds, [m] metres, [m/s] metres per second, [veh/h/lane] vehicles per hour and lane.",
        "# Lane index 0 is the rightmost lane of an edge. Relative paths are relative to this file's folder.",
        "#",
        f"# Edges of the network that {VEHICLE_CLASS} cars may use (entries have no predecessor: HDV demand",
        "# starts there; exits have no successor: one E1 detector per exit lane counts the throughput):",
        *_edge_table(net, info),
        "#",
        *_entry_comment(info, per_hour, config),
        "#",
        *_signal_comment(signals, wait_s),
        f"# Ego route ({'given ' + how if how else 'the longest trip from an entry to an exit'}; shortest path):",
        f"#   {' -> '.join(ids)} ({route_length_m(route):.1f} m, {free_flow_time_s(route):.1f} s at the speed "
        "limits)",
        "",
        _keyed('# name = "..."', "defaults to this file's name without .toml"),
        f"description = {_toml_string(f'ego {ids[0]} to {ids[-1]}: {summary}')}",
        _keyed(f"network = {_toml_string(_network_reference(Path(net_file), output_dir))}",
               "the .net.xml or .sumocfg, relative to this file's folder (or a bundled network name)"),
        "",
        "[run]",
        _keyed(f"duration_s = {duration_s:.1f}", "[s] simulated time; HDV demand covers all of it"
               + (f" (includes {wait_s:g} s of worst-case signal waits)" if wait_s else "")),
        _keyed(f"warmup_s = {warmup_s:.1f}", "[s] traffic fills the network (longest free-flow trip, rounded "
               "up); then the ego departs; not measured"),
        _keyed(f"density_veh_h_lane = {DEFAULT_DENSITY_VEH_H_LANE:.1f}", "[veh/h/lane] HDV density at every "
               "entry (experiment files set their own)"),
        _keyed("step_length_s = 0.1", "[s] simulation step"),
        _keyed("lateral_resolution_m = 0.8", "[m] sublane width of SUMO's sublane model"),
        "",
        *_demand_lines(info, per_hour, ramps, config),
        "",
        "[ego]",
        _keyed(f"route = {json.dumps(ids)}", "edge ids, each connected to the next"),
        _keyed(f"depart_lane = {depart_lane}", f"[-] lane index on {ids[0]} (car lanes "
               f"{' '.join(str(lane.getIndex()) for lane in car_lanes(route[0]))})"
               + (f"; it leads into {drop.lane_id}, which ends" if drop else "")),
        _keyed(f"depart_pos_m = {depart_pos_m:.1f}", f"[m] front bumper from the start of {ids[0]} (lane "
               f"length {first_lane.getLength():.1f} m)"),
        _keyed(f"depart_speed_m_s = {depart_speed_m_s:.1f}", f"[m/s] {DEPART_SPEED_SHARE} x the lane's speed "
               f"limit of {first_lane.getSpeed():.2f} m/s"),
        "",
        "[mission]",
        *mission,
        "",
        _keyed("# [[vehicles]]", "a scripted vehicle inserted with the ego (the leader of an overtake)"),
        _keyed('# id = "leader"', "unique vehicle id"),
        _keyed('# type = "slow_leader"', "a vType of routes/vtypes.add.xml"),
        _keyed(f"# route = {json.dumps(ids)}", "edge ids"),
        _keyed(f"# depart_lane = {depart_lane}", "[-] lane index on the first edge"),
        _keyed("# depart_pos_m = 90.0", "[m] front bumper from the start of the first edge (ahead of the ego)"),
        _keyed("# depart_speed_m_s = 18.0", "[m/s]"),
        _keyed("# max_speed_m_s = 18.0", "[m/s] it never drives faster"),
        _keyed("# keep_lane = true", "and never changes lanes"),
        "",
        "[controller]",
        _keyed("lane_change_duration_s = 4.0", "[s] nominal duration of one lane change"),
        "",
    ]
    return "\n".join(lines)


# --- checking a scenario ----------------------------------------------------------------------------------

def _network_path(path: Path, settings: ScenarioFile) -> tuple[Path, SumoConfig | None]:
    """(the ``.net.xml``, the ``.sumocfg`` if the scenario names one) of a scenario file; InputError naming
    the scenario's ``network`` field for a configuration that cannot be read."""
    if settings.network in BUNDLED_NETWORKS:
        return net_file(settings.network), None
    named = (path.parent / settings.network).resolve()
    if named.suffix != ".sumocfg":
        return named, None
    try:
        config = read_sumocfg(named)
    except InputError as exc:
        raise InputError(f"{exc} (the configuration of this scenario)", source=str(path), field="network") from None
    return config.net_file, config


def _check_insertion(net: Any, vehicle: VehicleSettings, where: str, source: str) -> str:
    lane = net.getEdge(vehicle.route[0]).getLane(vehicle.depart_lane)
    if not lane.allows(VEHICLE_CLASS):
        raise InputError(f"lane {lane.getID()} does not allow {VEHICLE_CLASS} cars (a sidewalk or a reserved "
                         "lane)", source=source, field=f"{where}.depart_lane")
    if vehicle.depart_pos_m > lane.getLength():
        raise InputError(f"expected a depart position within lane {lane.getID()} (0..{lane.getLength():.2f} m), "
                         f"got {vehicle.depart_pos_m}", source=source, field=f"{where}.depart_pos_m")
    limit = MAX_DEPART_SPEED_FACTOR * lane.getSpeed()
    if vehicle.depart_speed_m_s > limit:
        raise InputError(f"expected a depart speed <= {MAX_DEPART_SPEED_FACTOR} x the speed limit of "
                         f"{lane.getID()} ({limit:.2f} m/s), got {vehicle.depart_speed_m_s}", source=source,
                         field=f"{where}.depart_speed_m_s")
    return f"lane {lane.getID()} at {vehicle.depart_pos_m:g} m, {vehicle.depart_speed_m_s:g} m/s"


def _mission_line(net: Any, settings: ScenarioFile, source: str) -> list[str]:
    mission, route = settings.mission, settings.ego.route

    def on_route(edge_id: str, field: str) -> None:
        if edge_id not in route:
            raise InputError(f"edge {edge_id!r} is not on the ego's route {list(route)}", source=source, field=field)

    if mission.kind == "merge":
        on_route(mission.edge or "", "mission.edge")
        ending = [lane.getID() for lane in ending_lanes_on(net, mission.edge or "")]
        if not ending:
            return [f"mission: merge on {mission.edge}",
                    f"warning: no lane of {mission.edge} ends, so the merge mission is accomplished as soon as "
                    f"the ego is centred in a lane of {mission.edge}"]
        return [f"mission: merge on {mission.edge}: leave the ending lane(s) {', '.join(ending)} and settle in a "
                "lane that continues on the route"]
    if mission.kind == "lane":
        edges = [mission.edge] if mission.edge else list(route)
        if mission.edge:
            on_route(mission.edge, "mission.edge")
        usable = sorted({lane.getIndex() for e in edges for lane in car_lanes(net.getEdge(e))})
        if mission.lane not in usable:
            raise InputError(f"expected a car lane index ({' '.join(map(str, usable))}) on "
                             f"{mission.edge or 'the route'}, got {mission.lane}", source=source, field="mission.lane")
        return [f"mission: lane {mission.lane} of {mission.edge or 'any route edge'}, centred within 0.5 m"]
    if mission.kind == "cross":
        on_route(mission.exit_edge, "mission.exit_edge")
        return [f"mission: cross onto {mission.exit_edge}"]
    if mission.kind == "lanes":
        route_edges = tuple(net.getEdge(edge_id) for edge_id in route)
        onward = dict(zip(route, continuing_lanes(route_edges)))
        for edge_id, lanes in mission.lanes.items():
            usable = [lane.getIndex() for lane in car_lanes(net.getEdge(edge_id))]
            wrong = [index for index in lanes if index not in usable]
            if wrong or not lanes:
                raise InputError(f"expected car lane indices of {edge_id} ({' '.join(map(str, usable))}), got "
                                 f"{list(lanes)}", source=source, field=f"mission.lanes.{edge_id}")
            if not set(lanes) & set(onward[edge_id]):
                raise InputError(f"expected at least one lane of {edge_id} that continues on the route "
                                 f"({' '.join(map(str, onward[edge_id]))}), got {list(lanes)}", source=source,
                                 field=f"mission.lanes.{edge_id}")
        return ["mission: drive the route in the lanes " + "; ".join(
            f"{edge_id} {' '.join(map(str, lanes))}" for edge_id, lanes in mission.lanes.items())
            + ", centred on the last"]
    leader = next(v for v in settings.vehicles if v.id == mission.leader)
    return [f"mission: overtake {leader.id} (route {' -> '.join(leader.route)}) on the lane to the left, start "
            f"at a {mission.trigger_gap_m:g} m gap, return {mission.return_gap_m:g} m ahead of it"]


def _count(number: int, singular: str, plural: str | None = None) -> str:
    return f"{number} {singular if number == 1 else plural or singular + 's'}"


def _demand_lines_checked(scenario: Any, info: NetworkInfo, config: SumoConfig | None, source: str) -> list[str]:
    """What the run's HDV demand is: the configuration's routes, or per entry (role, veh/h) at the
    scenario's density (its per-entry table where given). InputError names ``demand.*`` fields."""
    settings = scenario.settings
    run = settings.run
    if scenario.demand_source == "sumocfg":
        counted = count_demand(config.route_files, run.duration_s) if config else None
        size = "flows of unknown size" if counted is None else f"{round(counted * settings.demand.scale)} vehicles"
        return [f"HDV demand: the routes of {config.path.name if config else 'the configuration'} ({size} over "
                f"{run.duration_s:g} s, scale {settings.demand.scale:g})"]
    if settings.demand.entry_veh_h:
        per_hour, how = check_entry_table(scenario), "from [demand.entry_veh_h]"
    else:
        try:
            per_hour = entry_counts(info, scenario.demand_spec(run.density_veh_h_lane, 3600.0, 0))
        except InputError as exc:
            raise InputError(exc.message, source=source, field=f"demand.{exc.field}") from None
        how = f"at the default {run.density_veh_h_lane:g} veh/h/lane"
    return [f"entries (HDV demand {how}): " + ", ".join(
        f"{e.edge_id} ({_count(e.lanes, 'lane')}{', on-ramp' if e.is_ramp else ''}) {per_hour[e.edge_id]} veh/h"
        for e in info.entries)] + [f"  {e.edge_id}: {e.reason}" for e in info.entries if e.is_ramp]


def check_scenario(path: Path) -> list[str]:
    """Validate a scenario file beyond :func:`load_scenario` (module docstring) and describe the run it
    defines: network, entries with their demand at the default density, the ego's route with edge lengths,
    the signals on it, the mission, duration and warm-up, detector lanes. A ``.sumocfg`` network is
    checked as a run reads it. InputError names the file and the field (a signal on the route that never
    turns green for the route's movement: ``ego.route``)."""
    source_path = scenario_path(path)
    source = str(source_path)
    settings = load_dataclass(ScenarioFile, read_toml(source_path), source=source)
    network_path, config = _network_path(source_path, settings)
    try:
        net = read_net(network_path)
    except InputError as exc:
        raise InputError(f"{exc} (the network of this scenario)", source=source, field="network") from None
    scenario = load_scenario(source_path)
    run, ego = settings.run, settings.ego
    ego_depart = _check_insertion(net, ego, "ego", source)
    scripted = [f"scripted vehicle {v.id}: {' -> '.join(v.route)}, {_check_insertion(net, v, f'vehicles[{i}]', source)}"
                for i, v in enumerate(settings.vehicles)]
    mission = _mission_line(net, settings, source)
    info = read_network(network_path)
    if not info.exit_lanes:
        raise InputError("the network has no exit lane for the detectors", source=source, field="network")
    demand = _demand_lines_checked(scenario, info, config, source)
    route = tuple(net.getEdge(e) for e in ego.route)
    signals = signals_on_route(network_path, tuple(ego.route), config.additional_files if config else ())
    blocked = [signal for signal in signals if signal.never_green]
    if blocked:
        raise InputError(f"signal {blocked[0].tls_id} (program {blocked[0].program_id}) never turns green for "
                         f"{blocked[0].from_edge} -> {blocked[0].to_edge}: the ego cannot pass it", source=source,
                         field="ego.route")
    wait_s = sum(signal.worst_wait_s for signal in signals)
    lines = [f"network: {settings.network} ({_count(len(drivable_edges(net)), 'edge')}, "
             f"{_count(len(info.entries), 'entry', 'entries')}, {_count(len(info.exits), 'exit')})",
             *demand,
             "ego route: " + " -> ".join(f"{edge.getID()} ({edge.getLength():.1f} m)" for edge in route)
             + f", {route_length_m(route):.1f} m, {free_flow_time_s(route):.1f} s at the speed limits",
             *([f"signals on the route: {len(signals)}, worst-case wait {wait_s:g} s in all"] if signals else []),
             *[f"  {signal.describe()}" for signal in signals],
             f"ego departs at {run.warmup_s:g} s in {ego_depart}",
             *scripted, *mission,
             f"run: {run.duration_s:g} s simulated, warm-up {run.warmup_s:g} s, measured "
             f"{run.duration_s - run.warmup_s:g} s, step {run.step_length_s:g} s, sublane resolution "
             f"{run.lateral_resolution_m:g} m",
             f"detectors: an induction loop {DETECTOR_SETBACK_M:g} m before the end of each exit lane: "
             + ", ".join(lane_id for lane_id, _length in info.exit_lanes)]
    needed_s = free_flow_time_s(route) + wait_s
    if run.duration_s - run.warmup_s < needed_s:
        waits = f" plus {wait_s:g} s of worst-case signal waits" if wait_s else ""
        lines.append(f"warning: {run.duration_s - run.warmup_s:g} s after the warm-up is less than the ego's "
                     f"free-flow trip ({free_flow_time_s(route):.1f} s){waits}; it may not reach the end of its route")
    lines.append(f"ok: {scenario.name} is ready to run")
    return lines


__all__ = ["EndingLane", "LanePlan", "check_scenario", "continuing_lanes", "lane_plan", "choose_route", "ending_lane", "new_scenario_text", "read_net"]
