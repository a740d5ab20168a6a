"""The lane-sequence mission without SUMO: the lane it asks for on each listed edge, the route's need
first, and when it counts as accomplished (oracle: the mission's definition in
cosim/control/lane_sequence.py, applied by hand to a weave: ramp lane 0 -> weave lanes 1 2 -> main_out)."""

from __future__ import annotations

import math

import pytest

from cosim.control.lane_sequence import LaneSequenceMission
from cosim.errors import InputError
from cosim.experiment.scenario import MissionSettings
from cosim.sumo.kernel import VehicleState

LANES = (("weave", (1, 2)), ("main_out", (0, 1)))
CONTINUES = (math.inf, math.inf, math.inf)  # every lane of the current edge continues (lane_ends)


def ego(edge: str, lane: int, offset_m: float = 0.0) -> VehicleState:
    return VehicleState("ego", 0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 4.5, 1.8, edge, f"{edge}_{lane}", lane, 10.0,
                        offset_m, 0.0)


def test_it_asks_for_the_nearest_listed_lane_and_leaves_the_rest_to_the_route() -> None:
    mission = LaneSequenceMission("ego", lanes=LANES)
    assert mission.target_lane(ego("ramp_in", 0), [], (math.inf,)) is None      # not a listed edge
    assert mission.target_lane(ego("weave", 0), [], CONTINUES) == 1             # nearest of 1 2
    assert mission.target_lane(ego("weave", 2), [], CONTINUES) is None          # already in one
    # the route's need (SUMO's best lanes) comes first: lanes 0 and 1 end on the route, lane 2 continues
    assert mission.target_lane(ego("weave", 1), [], (80.0, 80.0, math.inf)) == 2


def test_accomplished_only_after_every_listed_edge_was_driven_in_its_lanes() -> None:
    mission = LaneSequenceMission("ego", lanes=LANES)
    assert not mission.update(1.0, ego("weave", 0), [], CONTINUES)
    assert not mission.update(2.0, ego("main_out", 0), [], CONTINUES)  # weave never seen in lane 1 or 2
    fresh = LaneSequenceMission("ego", lanes=LANES)
    assert not fresh.update(1.0, ego("weave", 0), [], CONTINUES)
    assert not fresh.update(2.0, ego("weave", 1), [], CONTINUES)
    assert not fresh.update(3.0, ego("main_out", 0, offset_m=0.9), [], CONTINUES)  # not centred yet
    assert fresh.update(4.0, ego("main_out", 0, offset_m=0.2), [], CONTINUES) and fresh.accomplished_at_s == 4.0


def test_the_scenario_table_builds_it_in_route_order_and_refuses_empty_lanes() -> None:
    built = MissionSettings(kind="lanes", lanes={"weave": (1, 2), "main_out": (0, 1)}).build("ego")
    assert isinstance(built, LaneSequenceMission) and built.lanes == LANES
    with pytest.raises(InputError, match="needs 'lanes'"):
        MissionSettings(kind="lanes")
    with pytest.raises(InputError, match="expected lane indices >= 0 for edge 'weave'"):
        LaneSequenceMission("ego", lanes=(("weave", ()),))
