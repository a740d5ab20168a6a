"""One run's safety and comfort summary: a pure function of its per-step tables and event lists.

Per-step ego measures (``EGO_MEASURE_COLUMNS``, one row per ego step) take, over the neighbours at that
step, the minimum TTC, TTC_2D and gap (gap only over laterally overlapping neighbours) and the maximum
DRAC. Summary definitions (columns of ``cosim.schema``):

* ``min_ttc_s``, ``min_ttc2d_s``: minimum over the run (+inf: never in conflict). Car-following TTC
  only between vehicles going the same way (:mod:`cosim.measures.following`); TTC_2D over all pairs.
* ``min_ttc2d_crossing_s``: minimum TTC_2D over pairs whose headings differ by 30 degrees or more
  (crossing, merging at an angle, oncoming), +inf without one.
* ``min_pet_s``: minimum post-encroachment time over crossing and merging encounters
  (:mod:`cosim.measures.encroachment`), +inf without one.
* ``share_ttc_below_{1,2,3}s``: fraction of ego steps whose minimum TTC is below 1, 2, 3 s.
* ``tet_*``, ``tit_*``: :mod:`cosim.measures.exposure` on the per-step minimum TTC (ego-centred).
* ``max_drac_m_s2``: maximum over pairs (0 without a closing conflict).
* ``min_gap_m``: minimum over laterally overlapping pairs; ``mean_gap_m``: mean over the steps that have
  a laterally overlapping neighbour of that step's minimum gap (both NaN if no step has one).
* ``collisions``: distinct unordered vehicle pairs from SUMO's reports and our footprint overlaps.
* ``hdv_emergency_brakes``: :func:`cosim.measures.events.emergency_brake_episodes` (every HDV within
  100 m of the ego); ``hdv_brakes_caused``: :func:`cosim.measures.events.brakes_caused_episodes` (only
  HDVs whose leader is the ego while they brake, and whose braking the ego's motion asks for: a demand
  of at least ``caused_demand_m_s2``, :func:`cosim.measures.events.follower_demand_m_s2`).
* ``ego_teleports``: passed through.
* comfort columns: :mod:`cosim.measures.comfort`.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd

from cosim.measures.comfort import comfort_summary
from cosim.measures.encroachment import post_encroachment
from cosim.measures.events import (CollisionReport, brakes_caused_episodes, collision_pairs, follower_demand_m_s2,
                                   emergency_brake_episodes, own_collision_pairs)
from cosim.measures.exposure import (per_step_maximum, per_step_minimum, share_below, time_exposed_s,
                                     time_integrated_s2)
from cosim.measures.pairwise import EGO_INPUT_COLUMNS, NEIGHBOUR_INPUT_COLUMNS, pairwise_arrays
from cosim.measures.parameters import EXPOSURE_TAUS_S, TTC_SHARE_THRESHOLDS_S, MeasureParameters
from cosim.measures.tables import (check_step_length, contiguous_segments, ego_row_of_neighbours,
                                   require_columns, sorted_ego_steps)
from cosim.schema import COMFORT_SUMMARY_COLUMNS, CROSSING_SUMMARY_COLUMNS, SAFETY_SUMMARY_COLUMNS

EGO_MEASURE_COLUMNS: tuple[str, ...] = (
    "time_s",
    "min_ttc_s",
    "min_ttc2d_s",
    "min_gap_m",
    "max_drac_m_s2",
    "leaders",     # laterally overlapping neighbours ahead
    "followers",   # laterally overlapping neighbours behind
)


def _tau_name(tau_s: float) -> str:
    return f"{tau_s:g}".replace(".", "_") + "s"


def _ego_measure_arrays(ego: pd.DataFrame, rows: np.ndarray,
                        pairs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    n_steps = len(ego)
    overlap, ahead = pairs["lateral_overlap"], pairs["neighbour_ahead"]
    return {
        "time_s": ego["time_s"].to_numpy(dtype=float),
        "min_ttc_s": per_step_minimum(pairs["ttc_s"], rows, n_steps),
        "min_ttc2d_s": per_step_minimum(pairs["ttc2d_s"], rows, n_steps),
        "min_gap_m": per_step_minimum(pairs["gap_m"], rows, n_steps, empty=np.nan),
        "max_drac_m_s2": per_step_maximum(pairs["drac_m_s2"], rows, n_steps),
        "leaders": np.bincount(rows[overlap & ahead], minlength=n_steps),
        "followers": np.bincount(rows[overlap & ~ahead], minlength=n_steps),
    }


def _prepare(ego_steps: pd.DataFrame, neighbour_steps: pd.DataFrame, step_length_s: float,
             parameters: MeasureParameters):
    require_columns(ego_steps, EGO_INPUT_COLUMNS + ("route_d_m",), source="ego_steps")
    require_columns(neighbour_steps, NEIGHBOUR_INPUT_COLUMNS + ("accel_m_s2", "rel_s_m", "rel_d_m"),
                    source="neighbour_steps")
    ego, ego_step = sorted_ego_steps(ego_steps, step_length_s)
    rows, neighbour_step = ego_row_of_neighbours(neighbour_steps, ego_step, step_length_s)
    pairs = pairwise_arrays(ego, rows, neighbour_steps, ttc2d_horizon_s=parameters.ttc2d_horizon_s)
    return ego, ego_step, rows, neighbour_step, pairs


def ego_step_measures(ego_steps: pd.DataFrame, neighbour_steps: pd.DataFrame, *, step_length_s: float,
                      parameters: MeasureParameters = MeasureParameters()) -> pd.DataFrame:
    """Per ego step (time order): the columns of :data:`EGO_MEASURE_COLUMNS` (see module docstring)."""
    step_length_s = check_step_length(step_length_s)
    ego, _, rows, _, pairs = _prepare(ego_steps, neighbour_steps, step_length_s, parameters)
    return pd.DataFrame(_ego_measure_arrays(ego, rows, pairs)).loc[:, list(EGO_MEASURE_COLUMNS)]


def _finite_min(values: np.ndarray, empty: float) -> float:
    valid = values[~np.isnan(values)]
    return float(valid.min()) if valid.size else empty


def _demand_of_the_ego(ego: pd.DataFrame, rows: np.ndarray, neighbour_steps: pd.DataFrame,
                       step_length_s: float) -> np.ndarray:
    """Per neighbour row, the deceleration [m/s2] the ego's motion asks of it as the ego's follower
    (:func:`follower_demand_m_s2` at the bumper gap; only meaningful for rows behind the ego). The ego's
    acceleration is its logged ``accel_m_s2``, else the difference of its speeds."""
    if not len(ego):
        return np.zeros(len(neighbour_steps))
    speed = ego["speed_m_s"].to_numpy(dtype=float)
    accel = (ego["accel_m_s2"].to_numpy(dtype=float) if "accel_m_s2" in ego
             else np.gradient(speed, step_length_s) if len(speed) > 1 else np.zeros(1))
    gap = -neighbour_steps["rel_s_m"].to_numpy(dtype=float) - 0.5 * (
        ego["length_m"].to_numpy(dtype=float)[rows] + neighbour_steps["length_m"].to_numpy(dtype=float))
    return follower_demand_m_s2(neighbour_steps["speed_m_s"].to_numpy(dtype=float), gap, speed[rows], accel[rows])


def _min_pet(ego: pd.DataFrame, ego_step: np.ndarray, neighbours: pd.DataFrame, neighbour_step: np.ndarray,
             step_length_s: float) -> float:
    keys = ("x_m", "y_m", "heading_rad", "length_m", "width_m")
    table = post_encroachment(ego_step, {k: ego[k].to_numpy(dtype=float) for k in keys}, neighbour_step,
                              neighbours["vehicle_id"].to_numpy(),
                              {k: neighbours[k].to_numpy(dtype=float) for k in keys},
                              step_length_s=step_length_s)
    return float(table["pet_s"].min()) if len(table) else float("inf")


def summarise(ego_steps: pd.DataFrame, neighbour_steps: pd.DataFrame, *, step_length_s: float,
              ego_id: str, sumo_collisions: Iterable[CollisionReport] = (), ego_teleports: int = 0,
              parameters: MeasureParameters = MeasureParameters()) -> dict[str, float | int]:
    """Every column of ``SAFETY_SUMMARY_COLUMNS``, ``COMFORT_SUMMARY_COLUMNS`` and
    ``CROSSING_SUMMARY_COLUMNS`` for one run.

    ``ego_steps``/``neighbour_steps``: the run's tables (``cosim.schema``), any row order; times on the
    grid of ``step_length_s`` [s]. ``ego_id``: the ego's SUMO id (pairs our own footprint overlaps with
    SUMO's reports). ``sumo_collisions``: SUMO's per-step (time [s], id1, id2) reports.
    ``ego_teleports``: number of ego teleports SUMO reported.
    """
    step_length_s = check_step_length(step_length_s)
    ego, ego_step, rows, neighbour_step, pairs = _prepare(ego_steps, neighbour_steps, step_length_s, parameters)
    per_step = _ego_measure_arrays(ego, rows, pairs)
    min_ttc = per_step["min_ttc_s"]
    crossing = ~pairs["same_way"]
    summary: dict[str, float | int] = {
        "min_ttc_s": float(min_ttc.min()),
        "min_ttc2d_s": float(np.nanmin(per_step["min_ttc2d_s"], initial=np.inf)),
        "min_ttc2d_crossing_s": float(np.nanmin(pairs["ttc2d_s"][crossing], initial=np.inf)),
        "min_pet_s": _min_pet(ego, ego_step, neighbour_steps, neighbour_step, step_length_s),
    }
    for threshold in TTC_SHARE_THRESHOLDS_S:
        summary[f"share_ttc_below_{threshold:g}s"] = share_below(min_ttc, threshold)
    for tau in EXPOSURE_TAUS_S:
        summary[f"tet_{_tau_name(tau)}_s"] = time_exposed_s(min_ttc, tau, step_length_s)
        summary[f"tit_{_tau_name(tau)}_s2"] = time_integrated_s2(min_ttc, tau, step_length_s)
    step_gaps = per_step["min_gap_m"]
    summary["max_drac_m_s2"] = float(np.nanmax(pairs["drac_m_s2"], initial=0.0))
    summary["min_gap_m"] = _finite_min(step_gaps, np.nan)
    summary["mean_gap_m"] = float(np.nanmean(step_gaps)) if np.any(~np.isnan(step_gaps)) else float("nan")
    vehicle_id = neighbour_steps["vehicle_id"].to_numpy()
    own = own_collision_pairs(ego_id, vehicle_id, pairs["footprint_overlap"])
    summary["collisions"] = len(collision_pairs(sumo_collisions, own))
    summary["hdv_emergency_brakes"] = emergency_brake_episodes(
        vehicle_id, neighbour_step, neighbour_steps["accel_m_s2"].to_numpy(dtype=float),
        pairs["centre_distance_m"],
        decel_m_s2=parameters.emergency_decel_m_s2, radius_m=parameters.emergency_radius_m)
    ego_width = float(ego["width_m"].iloc[0]) if len(ego) else 0.0
    summary["hdv_brakes_caused"] = brakes_caused_episodes(
        vehicle_id, neighbour_step, neighbour_steps["accel_m_s2"].to_numpy(dtype=float),
        neighbour_steps["rel_s_m"].to_numpy(dtype=float), neighbour_steps["rel_d_m"].to_numpy(dtype=float), neighbour_steps["width_m"].to_numpy(dtype=float),
        ego_width, decel_m_s2=parameters.emergency_decel_m_s2,
        demand_m_s2=_demand_of_the_ego(ego, rows, neighbour_steps, step_length_s),
        min_demand_m_s2=parameters.caused_demand_m_s2)
    summary["ego_teleports"] = int(ego_teleports)
    summary.update(comfort_summary(ego["route_d_m"].to_numpy(dtype=float), ego["x_m"].to_numpy(dtype=float),
                                   ego["y_m"].to_numpy(dtype=float), contiguous_segments(ego_step),
                                   step_length_s, parameters))
    return {column: summary[column]
            for column in SAFETY_SUMMARY_COLUMNS + COMFORT_SUMMARY_COLUMNS + CROSSING_SUMMARY_COLUMNS}
