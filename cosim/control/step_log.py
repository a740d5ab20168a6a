"""The per-step ego row the controller (and the observer of an ego SUMO drives) logs.

Units and frames are those of the columns (``cosim.schema.EGO_STEP_COLUMNS``): SUMO's world frame [m, rad]
for the pose, [m/s] and [m/s2] along the ego's heading, ``route_d_m`` [m] the offset from the reference lane
centre and ``plan_d_m`` [m] the offset the plan asked for (both left positive).
"""

from __future__ import annotations

from cosim.schema import EGO_STEP_COLUMNS, EGO_STYLE_COLUMNS
from cosim.sumo.kernel import VehicleState


def ego_row(vehicle: VehicleState, time_s: float, *, route_d_m: float, plan_d_m: float, planner_state: str,
            replanned: bool = False, fallback: bool = False, driving_style: str = "") -> dict[str, object]:
    """One row of the per-step ego table (``cosim.schema.EGO_STEP_COLUMNS`` + ``EGO_STYLE_COLUMNS``)."""
    values: dict[str, object] = {
        "time_s": time_s, "x_m": vehicle.x_m, "y_m": vehicle.y_m, "heading_rad": vehicle.heading_rad,
        "speed_m_s": vehicle.speed_m_s, "accel_m_s2": vehicle.accel_m_s2, "length_m": vehicle.length_m,
        "width_m": vehicle.width_m, "edge_id": vehicle.edge_id, "lane_index": vehicle.lane_index,
        "lane_pos_m": vehicle.lane_pos_m, "lateral_offset_m": vehicle.lateral_offset_m,
        "route_d_m": route_d_m, "plan_d_m": plan_d_m, "planner_state": planner_state,
        "replanned": int(replanned), "planner_fallback": int(fallback), "driving_style": driving_style,
    }
    return {name: values[name] for name in EGO_STEP_COLUMNS + EGO_STYLE_COLUMNS}


__all__ = ["ego_row"]
