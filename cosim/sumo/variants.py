"""Network geometry variants: a bundled network's plain sources with a parameter changed, built by netconvert.

An experiment's ``[network]`` table (``acceleration_lane_m = [130.0, 150.0, 170.0]``) sweeps a network
parameter (:data:`PARAMETERS`). Each value is a variant: the network folder's ``.nod.xml``/``.edg.xml``/
``.con.xml`` copied with the geometry changed (:func:`write_variant_sources`) and built with the fixed
options of :func:`cosim.sumo.netbuild.build_network` (so byte-identical for equal inputs). A variant is
identified by :func:`variant_digest`: a hash of the source files, the parameter values and the netconvert
options (the SUMO version enters run keys separately), so it is known before anything is built.

Parameters:

* ``acceleration_lane_m`` [m]: the length of the acceleration lane as netconvert builds it (the lane fed
  by the on-ramp that ends, measured in the ``.net.xml``; the bundled ramp's is 244.5 m). The end node of
  that lane's edge and every node downstream of it move along the edge's direction, so the mainline
  downstream keeps its length; the built length is measured and, if it misses the request by more than
  :data:`LENGTH_TOLERANCE_M`, the shift is corrected once (netconvert's junction offsets are then known).
"""

from __future__ import annotations

import hashlib
import math
import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import InputError, SimulationError
from cosim.sumo.netbuild import (NETCONVERT_OPTIONS, _ending_lane_downstream, build_network, load_net, net_file,
                                 read_network, source_files)

LENGTH_TOLERANCE_M = 0.5  # [m] a built acceleration lane is within this of the requested length


@dataclass(frozen=True)
class NetworkParameter:
    name: str
    unit: str
    minimum: float
    maximum: float
    description: str


PARAMETERS: dict[str, NetworkParameter] = {
    "acceleration_lane_m": NetworkParameter(
        "acceleration_lane_m", "m", 50.0, 1000.0,
        "length of the on-ramp's acceleration lane (the ramp-fed lane that ends), as built by netconvert"),
}


def check_values(values: dict[str, tuple[float, ...]], *, source: str | None = None,
                 prefix: str = "network") -> None:
    """InputError (naming ``source`` and ``prefix.<name>``) for an unknown parameter, an empty list, a
    repeated value or a value outside the parameter's range."""
    for name, listed in values.items():
        where = f"{prefix}.{name}"
        parameter = PARAMETERS.get(name)
        if parameter is None:
            raise InputError(f"unknown network parameter (expected one of: {', '.join(PARAMETERS)})",
                             source=source, field=where)
        if not listed:
            raise InputError(f"expected a non-empty list of values [{parameter.unit}]", source=source, field=where)
        for value in listed:
            if not (math.isfinite(value) and parameter.minimum <= value <= parameter.maximum):
                raise InputError(f"expected values from {parameter.minimum:g} to {parameter.maximum:g} "
                                 f"{parameter.unit} ({parameter.description}), got {value:g}",
                                 source=source, field=where)
        if len(set(listed)) != len(listed):
            raise InputError(f"a value is listed twice in {list(listed)}", source=source, field=where)


def source_folder(network: str | Path) -> Path:
    """The folder holding the plain sources of ``network`` (a bundled name or a ``.net.xml`` beside its
    ``<name>.nod.xml``/``.edg.xml``); InputError when there are none to build a variant from."""
    path = net_file(network)
    folder, stem = path.parent, path.name[: -len(".net.xml")]
    if folder.name != stem:
        raise InputError(f"network variants are built from the sources <name>.nod.xml/.edg.xml in a folder "
                         f"<name>/; {path.name} is in {folder.name}/", source=str(path))
    source_files(folder)  # InputError when a source is missing
    return folder


@dataclass(frozen=True)
class AccelerationLane:
    """Where the acceleration lane of a network is: its lane and edge, the edge's end nodes, its length."""

    lane_id: str
    edge_id: str
    from_node: str
    to_node: str
    length_m: float


def acceleration_lane(network: str | Path) -> AccelerationLane:
    """The acceleration lane of a network: the lane an on-ramp entry feeds that ends (InputError if none)."""
    path = net_file(network)
    info = read_network(path)
    net = load_net(path)
    for entry in info.entries:
        if not entry.is_ramp:
            continue
        lane_id = _ending_lane_downstream(net.getEdge(entry.edge_id))
        if lane_id is not None:
            lane = net.getLane(lane_id)
            edge = lane.getEdge()
            return AccelerationLane(lane_id, edge.getID(), edge.getFromNode().getID(), edge.getToNode().getID(),
                                    float(lane.getLength()))
    raise InputError("the network has no acceleration lane (no on-ramp feeds a lane that ends)", source=str(path))


def variant_digest(folder: Path, values: dict[str, float]) -> str:
    """A hash of the variant's inputs: the source files' bytes, the parameter values, netconvert's options."""
    digest = hashlib.sha256()
    for flag, source in sorted(source_files(folder).items()):
        digest.update(flag.encode() + b"\0" + source.read_bytes() + b"\0")
    digest.update(repr(sorted((name, float(value)) for name, value in values.items())).encode())
    digest.update(repr(NETCONVERT_OPTIONS).encode())
    return digest.hexdigest()


def variant_label(values: dict[str, float]) -> str:
    """``acceleration_lane_m=130`` (several: comma-separated, sorted by name)."""
    return ",".join(f"{name}={values[name]:g}" for name in sorted(values))


def _downstream_nodes(edges: list[ET.Element], start: str, excluded_edge: str) -> set[str]:
    """Nodes reachable from ``start`` along the edges' from -> to direction, ``start`` included."""
    reached, frontier = {start}, [start]
    while frontier:
        node = frontier.pop()
        for edge in edges:
            if edge.get("id") != excluded_edge and edge.get("from") == node and edge.get("to") not in reached:
                reached.add(edge.get("to"))
                frontier.append(edge.get("to"))
    return reached


def _shift_sources(folder: Path, target: Path, lane: AccelerationLane, shift_m: float) -> None:
    """Copy the sources of ``folder`` into ``target`` with the acceleration lane's end node and everything
    downstream moved ``shift_m`` [m] along the lane's edge (its straight from -> to direction)."""
    sources = source_files(folder)
    nodes_tree, edges_tree = ET.parse(sources["-n"]), ET.parse(sources["-e"])
    nodes = {node.get("id"): node for node in nodes_tree.getroot().iter("node")}
    edges = list(edges_tree.getroot().iter("edge"))
    start, end = nodes[lane.from_node], nodes[lane.to_node]
    dx, dy = float(end.get("x")) - float(start.get("x")), float(end.get("y")) - float(start.get("y"))
    norm = math.hypot(dx, dy)
    ux, uy = dx / norm, dy / norm
    moved = _downstream_nodes(edges, lane.to_node, lane.edge_id)
    if lane.from_node in moved:
        raise InputError(f"cannot resize the acceleration lane {lane.lane_id}: the network loops back to its "
                         f"start node {lane.from_node}", source=str(sources["-e"]))
    for node_id in moved:
        node = nodes[node_id]
        node.set("x", f"{float(node.get('x')) + shift_m * ux:.2f}")
        node.set("y", f"{float(node.get('y')) + shift_m * uy:.2f}")
    for edge in edges:
        ends = (edge.get("from") in moved, edge.get("to") in moved)
        if edge.get("id") == lane.edge_id:
            if edge.get("shape"):
                raise InputError(f"cannot resize the acceleration lane: edge {lane.edge_id} has a shape",
                                 source=str(sources["-e"]))
            continue
        if ends[0] != ends[1]:
            raise InputError(f"cannot resize the acceleration lane: edge {edge.get('id')} joins the moved part "
                             f"of the network to the rest", source=str(sources["-e"]))
        if all(ends) and edge.get("shape"):
            points = [tuple(map(float, point.split(","))) for point in edge.get("shape").split()]
            edge.set("shape", " ".join(f"{x + shift_m * ux:.2f},{y + shift_m * uy:.2f}" for x, y in points))
    target.mkdir(parents=True, exist_ok=True)
    name = target.name
    nodes_tree.write(target / f"{name}.nod.xml", encoding="UTF-8", xml_declaration=True)
    edges_tree.write(target / f"{name}.edg.xml", encoding="UTF-8", xml_declaration=True)
    if "-x" in sources:
        shutil.copyfile(sources["-x"], target / f"{name}.con.xml")


def build_variant(network: str | Path, values: dict[str, float], out_folder: str | Path) -> Path:
    """Build the variant ``values`` of ``network`` into ``out_folder`` (its sources and ``<name>.net.xml``,
    the folder named after the network so it is a network folder like the bundled ones); returns the
    ``.net.xml``. A folder already holding the built network of the same inputs (:func:`variant_digest`,
    kept in ``variant.sha256``) is reused. SimulationError when the built length misses the request."""
    folder = source_folder(network)
    check_values({name: (value,) for name, value in values.items()})
    target = Path(out_folder) / folder.name
    built = target / f"{folder.name}.net.xml"
    marker = target / "variant.sha256"
    digest = variant_digest(folder, values)
    if built.is_file() and marker.is_file() and marker.read_text(encoding="utf-8").strip() == digest:
        return built
    if "acceleration_lane_m" in values:
        requested = float(values["acceleration_lane_m"])
        lane = acceleration_lane(folder)
        shift = requested - lane.length_m
        for _attempt in range(2):
            _shift_sources(folder, target, lane, shift)
            build_network(target, built)
            measured = acceleration_lane(built).length_m
            if abs(measured - requested) <= LENGTH_TOLERANCE_M:
                break
            shift += requested - measured
        else:
            raise SimulationError(f"netconvert built an acceleration lane of {measured:.2f} m for the requested "
                                  f"{requested:g} m (tolerance {LENGTH_TOLERANCE_M:g} m)")
    else:  # no parameter: the sources as they are
        target.mkdir(parents=True, exist_ok=True)
        for source in source_files(folder).values():
            shutil.copyfile(source, target / source.name)
        build_network(target, built)
    marker.write_text(digest + "\n", encoding="utf-8")
    return built


def applicable(network: str | Path, name: str) -> str | None:
    """Why parameter ``name`` cannot vary ``network`` (None: it can)."""
    try:
        source_folder(network)
        if name == "acceleration_lane_m":
            acceleration_lane(network)
    except InputError as exc:
        return exc.message
    return None


__all__ = ["LENGTH_TOLERANCE_M", "PARAMETERS", "AccelerationLane", "NetworkParameter", "acceleration_lane",
           "applicable", "build_variant", "check_values", "source_folder", "variant_digest", "variant_label"]
