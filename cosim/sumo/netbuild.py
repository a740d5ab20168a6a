"""Bundled SUMO networks: rebuilding ``.net.xml`` from plain sources, reading entries/exits, detectors.

A network folder ``networks/<name>/`` holds ``<name>.nod.xml``, ``<name>.edg.xml`` (and ``<name>.con.xml``
where lane connections are given explicitly) and the ``<name>.net.xml`` netconvert builds from them with
:data:`NETCONVERT_OPTIONS`. netconvert's own header comment holds the build date and the input paths, so
:func:`build_network` replaces it with a fixed comment: two builds of the same sources are byte-identical.

Network facts other modules need (entry edges, exit edges, the routes between them, which entry is an
on-ramp) are read from the ``.net.xml`` by :func:`read_network`, so a network drawn in netedit works too.
An entry edge is marked as an on-ramp by the edge parameter ``cosim.role = "ramp"`` (``"mainline"``: not a
ramp). Without the parameter the role is inferred (:func:`infer_entry_role`): an entry is a ramp when it
joins a road that another, larger entry also feeds, either through a lane that ends (an acceleration
lane) or, with fewer car lanes than that entry, no faster speed limit and no other way to go (a zipper).
An edge with neither predecessor nor successor (isolated) is neither an entry nor an exit.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import sumolib

from cosim.data import NETWORKS_DIR
from cosim.errors import InputError, SimulationError
from cosim.sumo.sumocfg import xml_root_tag

BUNDLED_NETWORKS: tuple[str, ...] = ("highway", "intersection", "ramp")

# Fixed netconvert options for every bundled network (right-hand traffic, no U-turns, node coordinates kept
# as written in the sources so scenario positions in metres match what netedit shows).
NETCONVERT_OPTIONS: tuple[str, ...] = (
    "--no-turnarounds", "true",
    "--lefthand", "false",
    "--offset.disable-normalization", "true",
    "--default.lanewidth", "3.2",          # [m], used where an edge gives no width
    "--junctions.corner-detail", "5",
    "--no-internal-links", "false",         # internal lanes are needed for turning at the intersection
    "--precision", "2",                     # [digits after the decimal point] for coordinates in metres
)

DETECTOR_PERIOD_S = 60.0  # [s] aggregation period of the E1 induction loops
DETECTOR_SETBACK_M = 20.0  # [m] distance of each loop upstream of the end of its exit lane
DETECTOR_OUTPUT = "e1.out.xml"  # E1 output file, relative to the folder of the detector file

_HEADER_COMMENT = re.compile(r"<!--.*?-->\s*", re.DOTALL)
RAMP_ROLE = "ramp"
MAINLINE_ROLE = "mainline"
ROLE_PARAM = "cosim.role"
CAR_CLASS = "passenger"
_FOLLOW_EDGES = 3  # edges followed downstream of an entry when looking for the lane it feeds to end


def find_sumo_binary(name: str) -> Path:
    """Path of a SUMO executable (``sumo``, ``netconvert``): next to this Python, else on PATH, else SUMO_HOME."""
    candidates = [Path(sys.executable).parent / name]
    on_path = shutil.which(name)
    if on_path:
        candidates.append(Path(on_path))
    if os.environ.get("SUMO_HOME"):
        candidates.append(Path(os.environ["SUMO_HOME"]) / "bin" / name)
    for candidate in candidates:
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise SimulationError(f"SUMO executable {name!r} not found next to {sys.executable}, on PATH or in SUMO_HOME")


def network_folder(name_or_folder: str | Path) -> Path:
    """The folder of a bundled network name (``"ramp"``) or of a given folder path."""
    folder = Path(name_or_folder)
    if not folder.is_dir() and str(name_or_folder) in BUNDLED_NETWORKS:
        folder = NETWORKS_DIR / str(name_or_folder)
    if not folder.is_dir():
        raise InputError(f"expected a bundled network name ({', '.join(BUNDLED_NETWORKS)}) or a folder",
                         source=str(name_or_folder))
    return folder


def net_file(name_or_folder: str | Path) -> Path:
    """The ``.net.xml`` of a bundled network, a network folder, or the given ``.net.xml`` path itself."""
    path = Path(name_or_folder)
    if path.is_file() and path.name.endswith(".net.xml"):
        return path
    folder = network_folder(name_or_folder)
    built = folder / f"{folder.name}.net.xml"
    if not built.is_file():
        raise InputError(f"expected the network file {built.name} in the folder", source=str(folder))
    return built


def load_net(name_or_path: str | Path, *, with_internal: bool = False) -> Any:
    """sumolib's network of a bundled network name, a network folder or a ``.net.xml``: the one place a
    network is read, for scenario loading, authoring and the network facts of this package. InputError
    naming the file when it is missing, its XML does not parse (line and column), its root element is not
    ``<net>``, or sumolib cannot read it (sumolib raises whatever its parser meets: IndexError, KeyError, ...)."""
    given = Path(name_or_path)
    if given.name.endswith(".net.xml") and not given.is_file():
        raise InputError("network file not found", source=str(given))
    path = net_file(name_or_path)
    root = xml_root_tag(path)
    if root != "net":
        raise InputError(f"expected a SUMO network (root element <net>), got <{root}>", source=str(path))
    try:
        return sumolib.net.readNet(str(path), withInternal=with_internal)
    except Exception as exc:
        raise InputError(f"not a readable SUMO network ({type(exc).__name__}: {' '.join(str(exc).split())})",
                         source=str(path)) from None


def source_files(folder: Path) -> dict[str, Path]:
    """netconvert input flag -> source file of a network folder (the connection file is optional)."""
    name = folder.name
    sources = {"-n": folder / f"{name}.nod.xml", "-e": folder / f"{name}.edg.xml"}
    for source in sources.values():
        if not source.is_file():
            raise InputError(f"expected the network source {source.name}", source=str(folder))
    if (folder / f"{name}.con.xml").is_file():
        sources["-x"] = folder / f"{name}.con.xml"
    return sources


def netconvert_arguments(folder: Path, out_path: Path) -> list[str]:
    """netconvert arguments (without the executable) building ``out_path`` from the sources in ``folder``."""
    arguments = [part for flag, source in source_files(folder).items() for part in (flag, str(source))]
    return arguments + list(NETCONVERT_OPTIONS) + ["-o", str(out_path)]


def rebuild_command(name_or_folder: str | Path) -> str:
    """The shell command that rebuilds ``<folder>/<name>.net.xml``, to be run inside that folder."""
    folder = network_folder(name_or_folder)
    flags = [f"{flag} {source.name}" for flag, source in source_files(folder).items()]
    return " ".join(["netconvert", *flags, *NETCONVERT_OPTIONS, "-o", f"{folder.name}.net.xml"])


def build_network(name_or_folder: str | Path, out_path: str | Path | None = None) -> Path:
    """Run netconvert on a network folder's sources; write ``out_path`` (default: ``<folder>/<name>.net.xml``).

    The header comment netconvert writes (date, input paths) is replaced by a fixed comment, so the output
    depends only on the sources, the options and the SUMO version. Returns the written path.
    """
    folder = network_folder(name_or_folder)
    target = Path(out_path) if out_path is not None else folder / f"{folder.name}.net.xml"
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        raw = Path(scratch) / "raw.net.xml"
        command = [str(find_sumo_binary("netconvert")), *netconvert_arguments(folder, raw)]
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        if result.returncode != 0 or not raw.is_file():
            raise SimulationError(f"netconvert failed for {folder}: {result.stderr.strip() or result.stdout.strip()}")
        text = raw.read_text(encoding="utf-8")
    # XML comments may not contain "--", so the options themselves are not repeated in the header.
    sources = ", ".join(source.name for source in source_files(folder).values())
    header = (f"<!-- Built by cosim.sumo.netbuild (python -m cosim.sumo.netbuild {folder.name}) from {sources}\n"
              f"     with the netconvert options NETCONVERT_OPTIONS of cosim/sumo/netbuild.py. -->\n\n")
    declaration, _, body = text.partition("\n")
    body = _HEADER_COMMENT.sub("", body.lstrip(), count=1)
    target.write_text(f"{declaration}\n{header}{body}", encoding="utf-8")
    return target


def canonical_xml(path: str | Path) -> tuple:
    """A comparable tree of an XML file: tags, attributes, stripped text; comments and layout ignored."""
    def node(element: ET.Element) -> tuple:
        return (element.tag, tuple(sorted(element.attrib.items())), (element.text or "").strip(),
                tuple(node(child) for child in element))
    return node(ET.parse(path).getroot())


@dataclass(frozen=True)
class Entry:
    """An edge where traffic enters the network. ``lanes``: number of car lanes; ``is_ramp``: an on-ramp;
    ``reason``: why (``cosim.role`` set in the network, or the inference of :func:`infer_entry_role`)."""

    edge_id: str
    lanes: int
    is_ramp: bool
    reason: str = ""


@dataclass(frozen=True)
class Route:
    """A route from an entry edge to an exit edge (shortest path by travel time at the speed limit)."""

    route_id: str
    edges: tuple[str, ...]

    @property
    def entry(self) -> str:
        return self.edges[0]

    @property
    def exit(self) -> str:
        return self.edges[-1]


@dataclass(frozen=True)
class NetworkInfo:
    """What demand and detectors need to know about a network.

    ``exit_lanes``: (lane id, lane length [m]) of every lane of every exit edge.
    """

    name: str
    net_file: Path
    entries: tuple[Entry, ...]
    exits: tuple[str, ...]
    exit_lanes: tuple[tuple[str, float], ...]
    routes: tuple[Route, ...]

    def routes_from(self, entry_edge: str) -> tuple[Route, ...]:
        """Routes that start on ``entry_edge``, sorted by route id."""
        return tuple(route for route in self.routes if route.entry == entry_edge)


def _car_lanes(edge) -> list:
    """Lanes of ``edge`` passenger cars may use (sidewalks and bike lanes carry no car demand or loop)."""
    return [lane for lane in edge.getLanes() if lane.allows(CAR_CLASS)]


def _ending_lane_downstream(edge) -> str | None:
    """The first lane fed by ``edge`` that ends (no outgoing connection on an edge that has successors),
    following each car lane's connections up to ``_FOLLOW_EDGES`` edges downstream; None if none ends."""
    frontier = [lane for lane in _car_lanes(edge)]
    for _ in range(_FOLLOW_EDGES):
        onward = []
        for lane in frontier:
            onward += [c.getToLane() for c in lane.getOutgoing() if c.getToLane().allows(CAR_CLASS)]
        for lane in onward:
            if not lane.getOutgoing() and lane.getEdge().getOutgoing():
                return lane.getID()
        frontier = onward
    return None


def infer_entry_role(edge, entry_edges: list) -> tuple[bool, str]:
    """(is an on-ramp, reason) of an entry edge without the ``cosim.role`` parameter (module docstring).

    A ramp joins an edge ``J`` (its only successor) that another entry with more car lanes also reaches
    (directly, or as the only successor of that entry's successor chain), and either the lane it feeds
    ends downstream (an acceleration lane) or it has fewer car lanes and a speed limit [m/s] no higher."""
    successors = list(edge.getOutgoing())
    if len(successors) != 1:
        return False, "mainline: traffic from it can turn several ways" if successors else "mainline"
    joined = successors[0]
    lanes, speed = len(_car_lanes(edge)), edge.getSpeed()
    larger = []
    for other in entry_edges:
        if other is edge or len(_car_lanes(other)) <= lanes:
            continue
        chain, current = [], other
        for _ in range(_FOLLOW_EDGES):
            chain.append(current)
            if current is joined or len(current.getOutgoing()) != 1:
                break
            current = list(current.getOutgoing())[0]
        if joined in chain or joined in other.getOutgoing():
            larger.append(other)
    if not larger:
        return False, f"mainline: no larger entry joins {joined.getID()}"
    widest = max(larger, key=lambda e: (len(_car_lanes(e)), e.getSpeed()))
    ending = _ending_lane_downstream(edge)
    if ending is not None:
        return True, (f"on-ramp (inferred): joins {joined.getID()} with {widest.getID()} "
                      f"({len(_car_lanes(widest))} lanes) through lane {ending}, which ends")
    if speed <= widest.getSpeed() + 1e-6:
        return True, (f"on-ramp (inferred): {lanes} lane(s) at {speed:.2f} m/s joins {joined.getID()} with "
                      f"{widest.getID()} ({len(_car_lanes(widest))} lanes, {widest.getSpeed():.2f} m/s)")
    return False, f"mainline: faster than {widest.getID()}"


def entry_role(edge, entry_edges: list) -> tuple[bool, str]:
    """(is an on-ramp, reason): the edge parameter ``cosim.role`` when set, else :func:`infer_entry_role`."""
    role = edge.getParam(ROLE_PARAM)
    if role == RAMP_ROLE:
        return True, f"on-ramp ({ROLE_PARAM} = {RAMP_ROLE})"
    if role == MAINLINE_ROLE:
        return False, f"mainline ({ROLE_PARAM} = {MAINLINE_ROLE})"
    return infer_entry_role(edge, entry_edges)


def entry_and_exit_edges(net) -> tuple[list, list]:
    """(entry edges: no predecessor, exit edges: no successor) among the edges cars may use, sorted by id;
    an isolated edge (neither) is left out of both unless the network has nothing else."""
    edges = sorted((edge for edge in net.getEdges() if edge.allows(CAR_CLASS)), key=lambda edge: edge.getID())
    connected = [edge for edge in edges if edge.getIncoming() or edge.getOutgoing()] or edges
    return ([edge for edge in connected if not edge.getIncoming()],
            [edge for edge in connected if not edge.getOutgoing()])


def read_network(name_or_path: str | Path) -> NetworkInfo:
    """Entries (edges without predecessor), exits (edges without successor) and routes of a network.

    Only edges and lanes that passenger cars may use count (an entry's ``lanes`` are its car lanes);
    isolated edges are left out (:func:`entry_and_exit_edges`); entry roles by :func:`entry_role`. Routes:
    the fastest path from each entry to each reachable exit, id ``<entry>_to_<exit>``. Raises InputError
    when the network has no entry with a route to an exit.
    """
    path = net_file(name_or_path)
    net = load_net(path)
    entry_edges, exit_edges = entry_and_exit_edges(net)
    routes = []
    for start in entry_edges:
        for end in exit_edges:
            found, _ = net.getShortestPath(start, end, vClass=CAR_CLASS)
            if found:
                routes.append(Route(f"{start.getID()}_to_{end.getID()}", tuple(edge.getID() for edge in found)))
    if not routes:
        raise InputError("expected at least one route from an entry edge to an exit edge", source=str(path))
    routed = [edge for edge in entry_edges if any(route.entry == edge.getID() for route in routes)]
    entries = tuple(Entry(edge.getID(), len(_car_lanes(edge)), *entry_role(edge, routed)) for edge in routed)
    exit_lanes = tuple((lane.getID(), lane.getLength()) for edge in exit_edges for lane in _car_lanes(edge))
    name = path.name[: -len(".net.xml")]
    return NetworkInfo(name, path, entries, tuple(edge.getID() for edge in exit_edges), exit_lanes, tuple(routes))


# --- traffic signals on a route -----------------------------------------------------------------------------

GREEN_STATES = "Gg"  # link states of a phase that let traffic go (priority or yielding green)


@dataclass(frozen=True)
class SignalOnRoute:
    """A traffic light the route passes: ``tls_id``, its active ``program_id`` and ``kind`` (static,
    actuated, ...), where (``from_edge`` -> ``to_edge``, the route's movement, link indices ``links``),
    ``cycle_s`` [s] (sum of the phase durations), ``green_s`` [s] per cycle during which at least one of
    the movement's links is green, ``worst_wait_s`` [s] the longest cyclic stretch of phases with none of
    them green (actuated phases counted at ``maxDur`` when given). ``green_s == 0``: it never turns green."""

    tls_id: str
    program_id: str
    kind: str
    from_edge: str
    to_edge: str
    links: tuple[int, ...]
    cycle_s: float
    green_s: float
    worst_wait_s: float

    @property
    def never_green(self) -> bool:
        return self.green_s <= 0.0

    def describe(self) -> str:
        """One line: ``signal J1 (program 0, static, cycle 90 s) at E0 -> E1: green 40 s per cycle, worst wait 50 s``."""
        head = (f"signal {self.tls_id} (program {self.program_id}, {self.kind}, cycle {self.cycle_s:g} s) at "
                f"{self.from_edge} -> {self.to_edge}")
        if self.never_green:
            return f"{head}: never green for this movement (links {' '.join(map(str, self.links))})"
        return f"{head}: green {self.green_s:g} s per cycle, worst wait {self.worst_wait_s:g} s"


def _phase_duration_s(phase: ET.Element) -> float:
    duration = float(phase.get("duration", "0"))
    return max(duration, float(phase.get("maxDur", duration)))


def active_programs(files: tuple[Path, ...]) -> dict[str, ET.Element]:
    """tls id -> the ``tlLogic`` element SUMO runs: the last one defined for that id across ``files`` (the
    network first, then additional files in their order, as SUMO loads them)."""
    programs: dict[str, ET.Element] = {}
    for file in files:
        for logic in ET.parse(file).getroot().iter("tlLogic"):
            programs[logic.get("id", "")] = logic
    return programs


def signals_on_route(net_path: str | Path, route: tuple[str, ...],
                     additional_files: tuple[Path, ...] = ()) -> list[SignalOnRoute]:
    """Every signalised movement of ``route`` (edge ids) in order, with its active program's timing
    (:class:`SignalOnRoute`); ``additional_files`` may redefine programs (a ``.sumocfg``'s)."""
    path = net_file(net_path)
    net = load_net(path)
    programs = active_programs((path, *(f for f in additional_files if Path(f).is_file())))
    found = []
    for before, after in zip(route, route[1:]):
        if not (net.hasEdge(before) and net.hasEdge(after)):
            continue
        by_tls: dict[str, set[int]] = {}
        for connection in net.getEdge(before).getConnections(net.getEdge(after)):
            if connection.getTLSID():
                by_tls.setdefault(connection.getTLSID(), set()).add(connection.getTLLinkIndex())
        for tls_id, links in sorted(by_tls.items()):
            logic = programs.get(tls_id)
            if logic is None:
                continue
            phases = [(_phase_duration_s(phase), any(0 <= i < len(phase.get("state", "")) and
                                                      phase.get("state", "")[i] in GREEN_STATES for i in links))
                      for phase in logic.iter("phase")]
            cycle = sum(duration for duration, _ in phases)
            green = sum(duration for duration, go in phases if go)
            worst, stretch = 0.0, 0.0
            for duration, go in phases * 2:  # twice round: a red stretch may wrap over the cycle's end
                stretch = 0.0 if go else stretch + duration
                worst = max(worst, stretch)
            found.append(SignalOnRoute(tls_id, logic.get("programID", ""), logic.get("type", "static"), before,
                                       after, tuple(sorted(links)), cycle, green, min(worst, cycle)))
    return found


@dataclass(frozen=True)
class LaneShape:
    """One lane's centre line for drawing: points (x, y) [m], width [m], index (0 = rightmost), whether it
    is a junction-internal lane, and the number of lanes of its edge."""

    points: tuple[tuple[float, float], ...]
    width_m: float
    index: int
    internal: bool
    lanes_on_edge: int


def network_shapes(path: str | Path) -> tuple[list[tuple[tuple[float, float], ...]], list[LaneShape]]:
    """(junction outlines with at least three points, every lane's :class:`LaneShape`) of a network."""
    net = load_net(path, with_internal=True)
    junctions = [tuple((float(p[0]), float(p[1])) for p in node.getShape()) for node in net.getNodes()
                 if len(node.getShape()) >= 3]
    lanes = []
    for edge in net.getEdges(withInternal=True):
        edge_lanes = edge.getLanes()
        for lane in edge_lanes:
            lanes.append(LaneShape(tuple((float(p[0]), float(p[1])) for p in lane.getShape()), float(lane.getWidth()),
                                   lane.getIndex(), edge.getFunction() == "internal", len(edge_lanes)))
    return junctions, lanes


def detector_xml(info: NetworkInfo, output_file: str = DETECTOR_OUTPUT, period_s: float = DETECTOR_PERIOD_S) -> str:
    """Text of an additional file with one E1 induction loop on every exit lane, ``DETECTOR_SETBACK_M`` before
    its end (or at its middle when shorter). Loop id ``e1_<lane id>``; ``output_file`` is relative to the
    folder the file is written to (SUMO resolves it so)."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f"<!-- E1 induction loops on the exit lanes of {info.name}; period [s], pos [m] from the lane start. -->",
             "<additional>"]
    for lane_id, length in info.exit_lanes:
        position = length - DETECTOR_SETBACK_M if length > 2 * DETECTOR_SETBACK_M else length / 2
        lines.append(f'    <inductionLoop id="e1_{lane_id}" lane="{lane_id}" pos="{position:.2f}" '
                     f'period="{period_s:g}" file="{output_file}"/>')
    lines.append("</additional>")
    return "\n".join(lines) + "\n"


def write_detectors(network: str | Path | NetworkInfo, run_dir: str | Path) -> Path:
    """Write ``detectors.add.xml`` for a network into ``run_dir``; its output goes to ``run_dir/e1.out.xml``."""
    info = network if isinstance(network, NetworkInfo) else read_network(network)
    target = Path(run_dir) / "detectors.add.xml"
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(detector_xml(info), encoding="utf-8")
    return target


def read_detector_counts(output_file: str | Path, begin_s: float = 0.0, *,
                         count: str = "nVehContrib") -> dict[str, int]:
    """Vehicles counted per E1 loop (sum of ``count`` over the intervals that begin at or after ``begin_s``
    [s]; all of them by default) from an E1 output file. ``nVehContrib``: vehicles that left the loop in
    the interval; ``nVehEntered``: vehicles that entered it (the definition the runner's own loop counts use)."""
    path = Path(output_file)
    if not path.is_file():
        raise SimulationError(f"detector output {path} was not written")
    counts: dict[str, int] = {}
    for interval in ET.parse(path).getroot().iter("interval"):
        if float(interval.get("begin", "0")) + 1e-9 < begin_s:
            continue
        detector = interval.get("id", "")
        counts[detector] = counts.get(detector, 0) + int(float(interval.get(count, "0")))
    return counts


def main(argv: list[str] | None = None) -> int:
    """``python -m cosim.sumo.netbuild [name ...]``: rebuild bundled networks (all when none is named)."""
    names = (argv if argv is not None else sys.argv[1:]) or list(BUNDLED_NETWORKS)
    for name in names:
        print(build_network(name))
        folder = network_folder(name)
        (folder / "detectors.add.xml").write_text(detector_xml(read_network(folder)), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
