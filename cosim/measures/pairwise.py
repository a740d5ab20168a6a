"""Per step and neighbour: lateral overlap, gaps, car-following TTC, TTC_2D, DRAC, footprint overlap.

Inputs (``cosim.schema``): global ``x_m``/``y_m`` (body centres), ``heading_rad``, ``speed_m_s`` (speed
along the vehicle's lane: SUMO's ``speed``, with sublane lateral motion on top; measured in SUMO 1.28
with ``changeSublane`` at 0.5 m/s lateral: ``getSpeed`` 20.000 m/s while the position moved at
20.006 m/s), ``length_m``, ``width_m``. Every measure is computed from the two oriented body outlines
(no lane frame): a turned body during a lane change is seen as turned. The neighbour's lane-frame
``rel_*`` columns are not used.

Definitions (one each; :mod:`cosim.measures.following` and docs/measures.md):

* ``same_way``: headings within 30 degrees (SSAM's rear-end class); only these pairs car-follow.
* ``neighbour_ahead``: the neighbour's centre is ahead of the ego's along the bisector of the two
  headings (so for a same-way pair the ego is the follower); ``closing_speed_m_s`` = v_follower -
  v_leader [m/s] (positive = closing).
* ``lateral_overlap``: same way and the follower's swept outline meets the leader's (strict).
* ``gap_m``: the distance the follower can move along its heading before its outline touches the
  leader's [m] (negative = the outlines overlap now), NaN without lateral overlap.
  ``centre_distance_m``: Euclidean distance of the centres [m].
* ``ttc_s``: gap / closing speed when laterally overlapping and closing; 0 when laterally overlapping
  with gap <= 0 (outlines overlap); +inf otherwise (so crossing and oncoming traffic has +inf).
* ``ttc2d_s``: :func:`cosim.measures.geometry.time_to_touch` of the two rectangles moving at their
  speeds along their headings (0 if overlapping now, +inf beyond the horizon), every pair.
* ``drac_m_s2``: closing speed^2 / (2 gap) [m/s2] for laterally overlapping, closing pairs with gap > 0;
  0 for pairs not in a closing conflict; NaN in contact (gap <= 0 and closing: counted as a collision).
* ``footprint_overlap``: the oriented rectangles intersect now.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from cosim.measures.following import car_following
from cosim.measures.geometry import overlap_and_time_to_touch
from cosim.measures.parameters import TTC2D_HORIZON_S
from cosim.measures.tables import (check_step_length, ego_row_of_neighbours, require_columns,
                                   sorted_ego_steps)

EGO_INPUT_COLUMNS = ("time_s", "x_m", "y_m", "heading_rad", "speed_m_s", "length_m", "width_m")
NEIGHBOUR_INPUT_COLUMNS = ("time_s", "vehicle_id", "x_m", "y_m", "heading_rad", "speed_m_s",
                           "length_m", "width_m")

PAIRWISE_COLUMNS: tuple[str, ...] = (
    "time_s",
    "vehicle_id",
    "neighbour_ahead",
    "lateral_overlap",
    "gap_m",
    "centre_distance_m",
    "closing_speed_m_s",
    "ttc_s",
    "ttc2d_s",
    "drac_m_s2",
    "footprint_overlap",
    "same_way",
)


def pairwise_arrays(ego: pd.DataFrame, ego_row: np.ndarray, neighbours: pd.DataFrame, *,
                    ttc2d_horizon_s: float) -> dict[str, np.ndarray]:
    """The measures of :data:`PAIRWISE_COLUMNS` (except time and id) as arrays, one per neighbour row.

    ``ego_row[k]`` is the row of ``ego`` at neighbour row ``k``'s step.
    """
    names = ("x_m", "y_m", "heading_rad", "speed_m_s", "length_m", "width_m")
    ego_values = {name: ego[name].to_numpy(dtype=float)[ego_row] for name in names}
    nb_values = {name: neighbours[name].to_numpy(dtype=float) for name in names}
    following = car_following(ego_values, nb_values)
    body = ("x_m", "y_m", "heading_rad", "length_m", "width_m", "speed_m_s")  # the geometry's order
    footprint, ttc2d = overlap_and_time_to_touch(
        *(ego_values[k] for k in body), *(nb_values[k] for k in body), horizon_s=ttc2d_horizon_s)
    return {
        "neighbour_ahead": following["ego_follows"],
        "lateral_overlap": following["lateral_overlap"],
        "gap_m": following["gap_m"],
        "centre_distance_m": np.hypot(nb_values["x_m"] - ego_values["x_m"],
                                      nb_values["y_m"] - ego_values["y_m"]),
        "closing_speed_m_s": following["closing_speed_m_s"],
        "ttc_s": following["ttc_s"],
        "ttc2d_s": ttc2d,
        "drac_m_s2": following["drac_m_s2"],
        "footprint_overlap": footprint,
        "same_way": following["same_way"],
    }


def pairwise_measures(ego_steps: pd.DataFrame, neighbour_steps: pd.DataFrame, *, step_length_s: float,
                      ttc2d_horizon_s: float = TTC2D_HORIZON_S) -> pd.DataFrame:
    """One row per neighbour row, in its order, with the columns of :data:`PAIRWISE_COLUMNS`.

    Inputs are the tables of ``cosim.schema`` (``EGO_STEP_COLUMNS``, ``NEIGHBOUR_STEP_COLUMNS``);
    ``step_length_s`` [s] matches rows of the two tables by step.
    """
    step_length_s = check_step_length(step_length_s)
    require_columns(ego_steps, EGO_INPUT_COLUMNS, source="ego_steps")
    require_columns(neighbour_steps, NEIGHBOUR_INPUT_COLUMNS, source="neighbour_steps")
    ego, ego_steps_index = sorted_ego_steps(ego_steps, step_length_s)
    rows, _ = ego_row_of_neighbours(neighbour_steps, ego_steps_index, step_length_s)
    measures = pairwise_arrays(ego, rows, neighbour_steps, ttc2d_horizon_s=ttc2d_horizon_s)
    table = pd.DataFrame({"time_s": neighbour_steps["time_s"].to_numpy(),
                          "vehicle_id": neighbour_steps["vehicle_id"].to_numpy(), **measures})
    return table.loc[:, list(PAIRWISE_COLUMNS)]

