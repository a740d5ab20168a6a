"""Post-encroachment time (PET) of the ego and each neighbour whose paths cross or merge.

Allen et al. (1978): PET is the time from the moment the first vehicle leaves the area where the paths
conflict to the moment the second one enters it. Here the conflict area is found from the logged
outlines themselves, not from lane geometry: the ego's outline at step i and a neighbour's outline at
step j *encroach* when the two rectangles (``cosim.measures.geometry.rectangles_overlap``) intersect,
i.e. some ground was occupied by one vehicle at t_i and by the other at t_j. The pair's PET is

    PET = min |t_i - t_j| over encroaching (i, j) with |t_i - t_j| <= horizon,

so 0 means the outlines overlapped at one step (a collision). With a step length h this samples the
continuous PET (the pointwise second entry minus first exit) from above by less than h plus the time
the vehicles need to cover the part of their length the sample misses: in practice within one step.

Only encroachments whose headings differ by at least ``SAME_WAY_MAX_ANGLE_RAD`` (30 degrees, SSAM's
lane-change and crossing classes) count: between vehicles that go the same way every follower
"encroaches" on its leader's past ground after one time headway, which is car following, not a crossing
or merging conflict (car-following TTC measures that). ``ego_first`` is whether the ego occupied the
ground first; ``conflict_angle_rad`` the heading difference at the pair of steps that gives the PET.

Cost: one vectorised rectangle test per (neighbour row, step offset) whose centres are close enough for
the outlines to meet (half diagonals), over offsets 0..horizon / h either way.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from cosim.measures.following import SAME_WAY_MAX_ANGLE_RAD, heading_difference
from cosim.measures.geometry import rectangles_overlap

PET_HORIZON_S = 5.0  # [s] encroachments further apart in time are not conflicts (SSAM's default PET maximum)

PET_COLUMNS: tuple[str, ...] = (
    "vehicle_id",
    "pet_s",               # [s] post-encroachment time of the pair (see module docstring)
    "ego_time_s",          # [s] time of the ego's outline in the encroaching pair of steps
    "neighbour_time_s",    # [s] time of the neighbour's outline
    "ego_first",           # True when the ego occupied the ground first
    "conflict_angle_rad",  # [rad] heading difference at those steps, in [0, pi]
)


def _largest_turn(heading_rad: np.ndarray, window: int) -> np.ndarray:
    """Per sample: an upper bound [rad] of the heading change to any sample at most ``window`` rows
    away (the range of the unwrapped heading over those samples, which is at least the wrapped change)."""
    if heading_rad.size == 0:
        return np.zeros(0)
    unwrapped = np.unwrap(heading_rad)
    padded_high = np.pad(unwrapped, window, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded_high, 2 * window + 1)
    return np.maximum(windows.max(axis=1) - unwrapped, unwrapped - windows.min(axis=1))


def _empty() -> pd.DataFrame:
    return pd.DataFrame({c: pd.Series(dtype=object if c == "vehicle_id" else bool if c == "ego_first"
                                      else float) for c in PET_COLUMNS})


def post_encroachment(ego_step: np.ndarray, ego: dict[str, np.ndarray], neighbour_step: np.ndarray,
                      vehicle_id: np.ndarray, neighbour: dict[str, np.ndarray], *, step_length_s: float,
                      horizon_s: float = PET_HORIZON_S,
                      min_angle_rad: float = SAME_WAY_MAX_ANGLE_RAD) -> pd.DataFrame:
    """One row per neighbour with a crossing or merging encroachment, columns :data:`PET_COLUMNS`.

    ``ego_step``: the ego's integer step indices (sorted, unique); ``ego`` maps ``x_m``, ``y_m``,
    ``heading_rad``, ``length_m``, ``width_m`` to arrays aligned with it. ``neighbour_step``,
    ``vehicle_id`` and ``neighbour`` (same keys) are one entry per neighbour row. Rows are sorted by
    vehicle id.
    """
    keys = ("x_m", "y_m", "heading_rad", "length_m", "width_m")
    ego_values = [np.asarray(ego[k], dtype=float) for k in keys]
    nb_values = [np.asarray(neighbour[k], dtype=float) for k in keys]
    ego_step = np.asarray(ego_step, dtype=np.int64)
    neighbour_step = np.asarray(neighbour_step, dtype=np.int64)
    ego_reach = 0.5 * np.hypot(ego_values[3], ego_values[4])
    nb_reach = 0.5 * np.hypot(nb_values[3], nb_values[4])
    window = int(np.floor(horizon_s / step_length_s + 1e-9))
    best_k = np.zeros(neighbour_step.shape, dtype=np.int64)
    best_row = np.full(neighbour_step.shape, -1)
    if len(ego_step) == 0 or len(neighbour_step) == 0:
        return _empty()
    first = int(min(ego_step[0], neighbour_step.min())) - window
    lookup = np.full(int(max(ego_step[-1], neighbour_step.max())) + window - first + 1, -1)
    lookup[ego_step - first] = np.arange(len(ego_step))
    # a row can only meet the angle condition if its heading differs from the ego's at the same step by
    # at least the angle minus how far the ego turns within the window (triangle inequality of angles)
    same_row = lookup[neighbour_step - first]
    turn = _largest_turn(ego_values[2], window)
    possible = same_row >= 0
    possible[possible] = (heading_difference(ego_values[2][same_row[possible]], nb_values[2][possible])
                          + turn[same_row[possible]]) >= min_angle_rad
    possible |= same_row < 0  # neighbour rows at steps without an ego row: test them all
    best_row[~possible] = -2
    for magnitude in range(window + 1):
        for k in ((0,) if magnitude == 0 else (magnitude, -magnitude)):
            open_rows = np.flatnonzero(best_row == -1)
            row = lookup[neighbour_step[open_rows] + k - first]
            present = row >= 0
            index, row = open_rows[present], row[present]
            e = [v[row] for v in ego_values]
            n = [v[index] for v in nb_values]
            near = np.hypot(e[0] - n[0], e[1] - n[1]) < ego_reach[row] + nb_reach[index]
            near[near] = heading_difference(e[2][near], n[2][near]) >= min_angle_rad
            if not near.any():
                continue
            index, row = index[near], row[near]
            hit = rectangles_overlap(*(v[near] for v in e), *(v[near] for v in n))
            best_k[index[hit]] = k
            best_row[index[hit]] = row[hit]
    found = best_row >= 0
    if not found.any():
        return _empty()
    ids, rows, k = np.asarray(vehicle_id)[found], best_row[found], best_k[found]
    nb_rows = np.flatnonzero(found)
    table = pd.DataFrame({
        "vehicle_id": ids,
        "pet_s": np.abs(k) * step_length_s,
        "ego_time_s": ego_step[rows] * step_length_s,
        "neighbour_time_s": neighbour_step[nb_rows] * step_length_s,
        "ego_first": k < 0,
        "conflict_angle_rad": heading_difference(ego_values[2][rows], nb_values[2][nb_rows]),
    })
    order = table.sort_values(["vehicle_id", "pet_s", "neighbour_time_s"], kind="stable")
    return order.drop_duplicates("vehicle_id").reset_index(drop=True).loc[:, list(PET_COLUMNS)]


__all__ = ["PET_COLUMNS", "PET_HORIZON_S", "post_encroachment"]
