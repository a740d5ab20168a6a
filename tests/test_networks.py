"""Bundled networks: sources and built nets never drift apart, and the nets have the stated geometry."""

from __future__ import annotations

import filecmp
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import sumolib

from cosim.errors import InputError
from cosim.sumo.netbuild import (BUNDLED_NETWORKS, DETECTOR_SETBACK_M, NETWORKS_DIR, build_network,
                                 canonical_xml, detector_xml, read_network)

SPEED_LIMIT_HIGHWAY = 27.78  # [m/s]


def _net(name: str) -> sumolib.net.Net:
    return sumolib.net.readNet(str(NETWORKS_DIR / name / f"{name}.net.xml"), withInternal=False)


@pytest.mark.parametrize("name", BUNDLED_NETWORKS)
def test_committed_net_equals_a_rebuild_from_its_sources(name: str, tmp_path: Path) -> None:
    rebuilt = build_network(name, tmp_path / f"{name}.net.xml")
    assert canonical_xml(rebuilt) == canonical_xml(NETWORKS_DIR / name / f"{name}.net.xml")


@pytest.mark.parametrize("name", BUNDLED_NETWORKS)
def test_two_builds_are_byte_identical(name: str, tmp_path: Path) -> None:
    first = build_network(name, tmp_path / "a" / "net.xml")
    second = build_network(NETWORKS_DIR / name, tmp_path / "b" / "net.xml")
    assert filecmp.cmp(first, second, shallow=False)
    assert str(tmp_path) not in first.read_text(encoding="utf-8")  # no machine-specific paths


@pytest.mark.parametrize("name", BUNDLED_NETWORKS)
def test_committed_detector_file_matches_the_network(name: str) -> None:
    committed = (NETWORKS_DIR / name / "detectors.add.xml").read_text(encoding="utf-8")
    assert committed == detector_xml(read_network(name))


def test_unknown_network_is_an_input_error() -> None:
    with pytest.raises(InputError, match="bundled network"):
        build_network("no_such_network")


def test_ramp_geometry_and_forced_merge() -> None:
    net = _net("ramp")
    lanes = {edge.getID(): edge.getLaneNumber() for edge in net.getEdges()}
    assert lanes == {"hw_in": 2, "ramp_in": 1, "merge": 3, "hw_out": 2}
    mainline = sum(net.getEdge(e).getLength() for e in ("hw_in", "merge", "hw_out"))
    assert 1500.0 <= mainline <= 2000.0
    for edge_id in ("hw_in", "merge", "hw_out"):
        assert all(math.isclose(lane.getSpeed(), SPEED_LIMIT_HIGHWAY) for lane in net.getEdge(edge_id).getLanes())
    acceleration_lane = net.getEdge("merge").getLane(0)
    assert acceleration_lane.getOutgoing() == []  # the acceleration lane ends: ramp traffic must merge
    ramp_targets = {c.getToLane().getID() for c in net.getEdge("ramp_in").getLane(0).getOutgoing()}
    assert ramp_targets == {"merge_0"}
    through = {(c.getFromLane().getIndex(), c.getToLane().getIndex())
               for c in net.getEdge("merge").getOutgoing()[net.getEdge("hw_out")]}
    assert through == {(1, 0), (2, 1)}
    info = read_network("ramp")
    assert [(e.edge_id, e.is_ramp) for e in info.entries] == [("hw_in", False), ("ramp_in", True)]
    assert info.exits == ("hw_out",)


def test_highway_is_straight_three_lanes() -> None:
    net = _net("highway")
    edges = [net.getEdge(e) for e in ("hw_in", "hw_mid", "hw_out")]
    assert all(edge.getLaneNumber() == 3 for edge in edges)
    assert 2000.0 <= sum(edge.getLength() for edge in edges) <= 3000.0
    for edge in edges:
        for lane in edge.getLanes():
            assert math.isclose(lane.getSpeed(), SPEED_LIMIT_HIGHWAY)
            ys = {round(y, 2) for _, y in lane.getShape()}
            assert len(ys) == 1  # straight, parallel to x
    info = read_network("highway")
    assert [r.edges for r in info.routes] == [("hw_in", "hw_mid", "hw_out")]
    assert [lane for lane, _ in info.exit_lanes] == ["hw_out_0", "hw_out_1", "hw_out_2"]


def test_intersection_priority_rule_pockets_and_turns() -> None:
    net = _net("intersection")
    center = net.getNode("center")
    assert center.getType() == "priority"
    for arm in ("south", "north"):
        assert 380.0 <= net.getEdge(f"{arm}_in").getLength() <= 400.0
    lanes = {edge.getID(): edge.getLaneNumber() for edge in net.getEdges()}
    assert lanes == {"west_in": 1, "west_near": 2, "west_out": 1, "east_in": 1, "east_near": 2, "east_out": 1,
                     "north_in": 1, "north_out": 2, "south_in": 1, "south_out": 2}
    for arm in ("west", "east"):
        approach = net.getEdge(f"{arm}_in").getLength() + net.getEdge(f"{arm}_near").getLength()
        assert 370.0 <= approach <= 400.0
        assert 180.0 <= net.getEdge(f"{arm}_near").getLength() <= 200.0  # the left-turn pocket
        # the single approach lane feeds only lane 0: a left-turner enters the pocket by a lane change
        assert {c.getToLane().getIndex() for c in net.getEdge(f"{arm}_in").getLane(0).getOutgoing()} == {0}
    # the pocket (lane 1) leads only to the left turn, into lane 1 of the side road; lane 0 never turns left
    def targets(edge_id: str, lane: int) -> set[tuple[str, int, str]]:
        return {(c.getToLane().getEdge().getID(), c.getToLane().getIndex(), c.getState())
                for c in net.getEdge(edge_id).getLane(lane).getOutgoing()}
    assert targets("west_near", 1) == {("north_out", 1, "m")}   # yields to oncoming traffic
    assert targets("west_near", 0) == {("east_out", 0, "M"), ("south_out", 0, "M")}
    assert targets("east_near", 1) == {("south_out", 1, "m")}
    assert targets("east_near", 0) == {("west_out", 0, "M"), ("north_out", 0, "M")}
    # Side road (north/south) yields to everything: its links are minor ("m").
    for edge_id in ("north_in", "south_in"):
        assert {state for _, _, state in targets(edge_id, 0)} == {"m"}
    info = read_network("intersection")
    assert len(info.routes) == 12  # 4 entries x 3 exits, no U-turns
    assert all(r.entry.split("_")[0] != r.exit.split("_")[0] for r in info.routes)
    assert next(r for r in info.routes if r.route_id == "west_in_to_north_out").edges == (
        "west_in", "west_near", "north_out")


def test_intersection_left_turn_yields_only_to_the_opposing_through_movement() -> None:
    """The left turn (pocket -> lane 1 of the side road) crosses the opposing through lane; the opposing right
    turn ends in lane 0 of the same side road, so it is no foe (capacity model: cosim.sumo.capacity)."""
    net = _net("intersection")
    root = ET.parse(NETWORKS_DIR / "intersection" / "intersection.net.xml").getroot()
    center = next(j for j in root.iter("junction") if j.get("id") == "center")
    responses = {int(r.get("index")): r.get("response")[::-1] for r in center.iter("request")}  # bit k: link k
    by_movement = {(c.getFromLane().getID(), c.getToLane().getID()): c.getJunctionIndex()
                   for edge in net.getNode("center").getIncoming() for cs in edge.getOutgoing().values() for c in cs}
    left = by_movement[("west_near_1", "north_out_1")]
    yields_to = {movement for movement, index in by_movement.items() if responses[left][index] == "1"}
    assert yields_to == {("east_near_0", "west_out_0")}


@pytest.mark.parametrize("name", BUNDLED_NETWORKS)
def test_detectors_sit_on_every_exit_lane(name: str) -> None:
    info = read_network(name)
    net = _net(name)
    exit_lanes = {lane.getID() for edge_id in info.exits for lane in net.getEdge(edge_id).getLanes()}
    assert {lane for lane, _ in info.exit_lanes} == exit_lanes
    text = detector_xml(info)
    for lane_id, length in info.exit_lanes:
        assert f'lane="{lane_id}" pos="{length - DETECTOR_SETBACK_M:.2f}"' in text
