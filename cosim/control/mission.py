"""Ego missions: which lane the ego should be in now, and when the mission counts as accomplished.

A mission is asked twice per step with what the kernel reports after the last step: the ego's
:class:`VehicleState`, its neighbours and ``lane_ends`` (per lane of the ego's current edge, the distance [m]
its front bumper can still drive in that lane on its route before it must change lanes; ``inf`` where the
lane continues along the route, see ``SimulationKernel.lane_ends``):

* :meth:`Mission.target_lane` -> lane index of the current edge to be in (``None``: stay where you are);
* :meth:`Mission.update` -> whether the mission is accomplished at this step (sticky once true).

Every mission follows the route first: when the ego's lane ends on its route (an acceleration lane, a
turn lane it must leave), the target is the nearest lane that continues (:func:`route_lane`).
Lane index 0 is the rightmost lane. The same mission objects judge the ``sumo`` baseline, whose lanes
SUMO chooses, so mission success means the same in every run.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Sequence

from cosim.errors import InputError
from cosim.sumo.kernel import NeighbourState, VehicleState

CENTRED_TOLERANCE_M = 0.5  # [m] |lateral offset| within which the ego counts as settled in a lane


def route_lane(vehicle: VehicleState, lane_ends: Sequence[float]) -> int | None:
    """Nearest lane (fewest changes, then the right one) that continues along the route when the ego's
    lane does not; ``None`` when it does (or no lane continues: nothing a lane change can fix)."""
    if not lane_ends or vehicle.lane_index >= len(lane_ends) or math.isinf(lane_ends[vehicle.lane_index]):
        return None
    continuing = [index for index, end in enumerate(lane_ends) if math.isinf(end)]
    if not continuing:
        return None
    return min(continuing, key=lambda index: (abs(index - vehicle.lane_index), index))


def centred(vehicle: VehicleState) -> bool:
    return abs(vehicle.lateral_offset_m) <= CENTRED_TOLERANCE_M


@dataclass
class Mission(ABC):
    """Base of the missions (module docstring). ``ego_id``: the SUMO id of the ego."""

    ego_id: str
    accomplished_at_s: float | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        if not self.ego_id:
            raise InputError("the ego vehicle id must not be empty", field="ego_id")

    @property
    def accomplished(self) -> bool:
        return self.accomplished_at_s is not None

    def target_lane(self, vehicle: VehicleState, neighbours: Sequence[NeighbourState],
                    lane_ends: Sequence[float]) -> int | None:
        """Lane index (current edge) to be in now; the route's need comes first."""
        needed = route_lane(vehicle, lane_ends)
        return needed if needed is not None else self._target_lane(vehicle, neighbours, lane_ends)

    def update(self, time_s: float, vehicle: VehicleState, neighbours: Sequence[NeighbourState],
               lane_ends: Sequence[float]) -> bool:
        """Record the first time [s] the mission is accomplished; returns whether it is."""
        if self.accomplished_at_s is None and self._accomplished(vehicle, neighbours, lane_ends):
            self.accomplished_at_s = time_s
        return self.accomplished

    @abstractmethod
    def _target_lane(self, vehicle: VehicleState, neighbours: Sequence[NeighbourState],
                     lane_ends: Sequence[float]) -> int | None: ...

    @abstractmethod
    def _accomplished(self, vehicle: VehicleState, neighbours: Sequence[NeighbourState],
                      lane_ends: Sequence[float]) -> bool: ...


@dataclass
class LaneMission(Mission):
    """Reach lane ``target_lane_index`` (of edge ``edge_id``; of any edge when ``None``) and settle there."""

    target_lane_index: int = 0
    edge_id: str | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.target_lane_index < 0:
            raise InputError(f"expected a lane index >= 0, got {self.target_lane_index}", field="target_lane_index")

    def _on_edge(self, vehicle: VehicleState) -> bool:
        return self.edge_id is None or vehicle.edge_id == self.edge_id

    def _target_lane(self, vehicle, neighbours, lane_ends):
        if self.accomplished or not self._on_edge(vehicle):
            return None
        return self.target_lane_index

    def _accomplished(self, vehicle, neighbours, lane_ends):
        return self._on_edge(vehicle) and vehicle.lane_index == self.target_lane_index and centred(vehicle)


@dataclass
class MergeMission(Mission):
    """Leave an ending lane (an acceleration lane) of edge ``edge_id``: accomplished once the ego, having
    driven on that edge, is settled in a lane that continues along its route (on that edge or later)."""

    edge_id: str = ""
    reached_edge: bool = field(default=False, init=False)

    def _target_lane(self, vehicle, neighbours, lane_ends):
        return None  # route_lane does the work

    def _accomplished(self, vehicle, neighbours, lane_ends):
        self.reached_edge = self.reached_edge or vehicle.edge_id == self.edge_id
        return (self.reached_edge and vehicle.lane_index < len(lane_ends)
                and math.isinf(lane_ends[vehicle.lane_index]) and centred(vehicle))


@dataclass
class CrossMission(Mission):
    """Drive through a junction onto ``exit_edge_id``; approach lanes follow the route (:func:`route_lane`)."""

    exit_edge_id: str = ""

    def _target_lane(self, vehicle, neighbours, lane_ends):
        return None

    def _accomplished(self, vehicle, neighbours, lane_ends):
        return vehicle.edge_id == self.exit_edge_id


@dataclass
class OvertakeMission(Mission):
    """Overtake vehicle ``leader_id`` on the lane to the left and come back.

    The *original lane* is the lane in which the ego first sees the leader ahead of it. Phases: *approach*
    until the leader, or a vehicle between the ego and the leader in the ego's lane (one that cut in: the
    ego is then held up by the leader's queue), is within ``trigger_gap_m`` [m] (bumper gap) ahead; *pass*
    in the lane to the left of
    the original lane until the leader's front is ``return_gap_m`` [m] behind the ego's rear; then
    *return* to the original lane. Accomplished when settled back in the original lane with the leader
    behind, whoever chose the lanes (the ``sumo`` baseline may start its own overtaking earlier).
    """

    leader_id: str = ""
    trigger_gap_m: float = 60.0   # [m]
    return_gap_m: float = 15.0    # [m]
    original_lane: int | None = field(default=None, init=False)
    passed: bool = field(default=False, init=False)
    _close: bool = field(default=False, init=False, repr=False)

    def _leader(self, neighbours: Sequence[NeighbourState]) -> NeighbourState | None:
        return next((n for n in neighbours if n.vehicle_id == self.leader_id), None)

    def _observe(self, vehicle: VehicleState, neighbours: Sequence[NeighbourState]) -> None:
        leader = self._leader(neighbours)
        if leader is None:
            return
        half_lengths = 0.5 * (vehicle.length_m + leader.length_m)
        gap = leader.rel_s_m - half_lengths
        if self.original_lane is None:
            # the lane both are in when the ego first sees the leader ahead of it (whoever drives the ego)
            if leader.lane_index == vehicle.lane_index and leader.edge_id == vehicle.edge_id and gap > 0.0:
                self.original_lane = vehicle.lane_index
        elif not self.passed and -leader.rel_s_m - half_lengths >= self.return_gap_m:
            self.passed = True
        if leader.lane_index == vehicle.lane_index and leader.edge_id == vehicle.edge_id:
            # the queue the leader heads: vehicles in the ego's lane between the ego and the leader
            queue = (n.rel_s_m - 0.5 * (vehicle.length_m + n.length_m) for n in neighbours
                     if n.lane_index == vehicle.lane_index and n.edge_id == vehicle.edge_id
                     and 0.0 < n.rel_s_m < leader.rel_s_m)
            gap = min(gap, min(queue, default=math.inf))
        self._close = gap <= self.trigger_gap_m

    def _target_lane(self, vehicle, neighbours, lane_ends):
        self._observe(vehicle, neighbours)
        if self.original_lane is None or self.accomplished:
            return None
        if self.passed:
            return self.original_lane
        return self.original_lane + 1 if self._close or vehicle.lane_index != self.original_lane else None

    def _accomplished(self, vehicle, neighbours, lane_ends):
        self._observe(vehicle, neighbours)
        return self.passed and vehicle.lane_index == self.original_lane and centred(vehicle)


__all__ = ["CENTRED_TOLERANCE_M", "CrossMission", "LaneMission", "MergeMission", "Mission", "OvertakeMission",
           "route_lane"]
