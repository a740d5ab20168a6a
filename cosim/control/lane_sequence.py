"""A lane-sequence mission: drive the route through the lanes of each edge that continue on it.

Derived from a network's lane connections by ``cosim scenario new`` for routes no single lane can drive
(a weave: right, then left; a left turn whose approach starts in a right-turn lane). ``lanes`` lists, in
route order, ``(edge id, lane indices)`` pairs: on that edge the ego must be in one of those lanes (the
lanes with a connection to the next route edge; every car lane for the last edge). The route's own need
(``cosim.control.mission.route_lane``, from SUMO's best lanes) comes first; otherwise, on a listed edge
the ego is steered to the nearest listed lane (fewest changes, then the right one).

Accomplished once the ego has been seen, on every listed edge, in one of its lanes, and is centred in a
listed lane of the last listed edge. The same object judges the ``sumo`` baseline.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

from cosim.control.mission import Mission, centred
from cosim.errors import InputError
from cosim.sumo.kernel import NeighbourState, VehicleState


@dataclass
class LaneSequenceMission(Mission):
    """Follow ``lanes`` ((edge id, allowed lane indices), in route order; module docstring)."""

    lanes: tuple[tuple[str, tuple[int, ...]], ...] = ()
    satisfied: set[str] = field(default_factory=set, init=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.lanes:
            raise InputError("expected at least one (edge, lanes) pair", field="lanes")
        for edge_id, indices in self.lanes:
            if not indices or any(index < 0 for index in indices):
                raise InputError(f"expected lane indices >= 0 for edge {edge_id!r}, got {list(indices)}",
                                 field=f"lanes.{edge_id}")

    def allowed(self, edge_id: str) -> tuple[int, ...] | None:
        """Lane indices allowed on ``edge_id``; None when the edge is not listed."""
        return next((indices for listed, indices in self.lanes if listed == edge_id), None)

    def _observe(self, vehicle: VehicleState) -> None:
        indices = self.allowed(vehicle.edge_id)
        if indices is not None and vehicle.lane_index in indices:
            self.satisfied.add(vehicle.edge_id)

    def _target_lane(self, vehicle: VehicleState, neighbours: Sequence[NeighbourState],
                     lane_ends: Sequence[float]) -> int | None:
        self._observe(vehicle)
        indices = self.allowed(vehicle.edge_id)
        if indices is None or vehicle.lane_index in indices:
            return None
        return min(indices, key=lambda index: (abs(index - vehicle.lane_index), index))

    def _accomplished(self, vehicle: VehicleState, neighbours: Sequence[NeighbourState],
                      lane_ends: Sequence[float]) -> bool:
        self._observe(vehicle)
        last_edge, last_lanes = self.lanes[-1]
        return (vehicle.edge_id == last_edge and vehicle.lane_index in last_lanes and centred(vehicle)
                and all(edge_id in self.satisfied for edge_id, _ in self.lanes))


__all__ = ["LaneSequenceMission"]
