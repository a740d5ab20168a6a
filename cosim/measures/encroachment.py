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

Only paths that cross or merge at an angle count. The *path angle* of a neighbour row j is the heading
difference between the neighbour at step j and the ego at the step at which the ego's centre passed
nearest to the neighbour's centre (searched within twice the horizon of step j,
``PATH_SEARCH_FACTOR``): the angle between the two paths where they meet. Rows whose path angle is
below ``SAME_WAY_MAX_ANGLE_RAD`` (30 degrees, SSAM's rear-end class) are left out: a vehicle on the
ego's own path "encroaches" on its leader's past ground after one time headway, which is car following,
not a crossing or merging conflict (car-following TTC measures that). The angle is taken along the
path, not between the two bodies at t_i and t_j: in a tight turn (the bundled intersection's left turn,
radius 12 m, 7.5 m at its tightest) a car following the ego on its own arc points 30-36 degrees away from the ego's
earlier body whose ground it reaches, which the body angle took for a conflict at an angle (20
intersection runs: 30 of 53 PETs, 1.0-3.9 s, every one a car on the ego's own turn). A follower
whose position the ego passed more than twice the horizon earlier (an ego creeping slower than about
1 m/s) is judged at the ego's nearest step within that time. ``ego_first`` is whether the ego occupied
the ground first; ``conflict_angle_rad`` the path angle of the neighbour row that gives the PET.

Cost: the rows a triangle inequality leaves (centre within the two outlines' reach plus the ego's travel
within the horizon, of the ego's centre at the same step; a heading difference that the ego's turn
within the path search can bring to 30 degrees) are screened in blocks of step offsets (a block whose
centre offset is farther than the reach plus the ego's travel within the block is skipped), the rest
tested pair by pair, all vectorised; the path angle only for the rows that encroach.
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


def _window_views(values: np.ndarray, window: int) -> np.ndarray:
    """(n, 2 window + 1): the samples at most ``window`` rows away from each sample (edges repeated)."""
    padded = np.pad(values, window, mode="edge")
    return np.lib.stride_tricks.sliding_window_view(padded, 2 * window + 1)


def _largest_turn(heading_rad: np.ndarray, window: int) -> np.ndarray:
    """Per sample: an upper bound [rad] of the heading change to any sample at most ``window`` rows
    away (the range of the unwrapped heading over those samples, which is at least the wrapped change)."""
    if heading_rad.size == 0:
        return np.zeros(0)
    unwrapped = np.unwrap(heading_rad)
    windows = _window_views(unwrapped, window)
    return np.maximum(windows.max(axis=1) - unwrapped, unwrapped - windows.min(axis=1))


def _largest_move(x_m: np.ndarray, y_m: np.ndarray, window: int) -> np.ndarray:
    """Per sample: an upper bound [m] of the distance of the centre from its position at any sample at
    most ``window`` rows away (the length of the polyline of centres between the two, at least the chord)."""
    if x_m.size == 0:
        return np.zeros(0)
    length = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x_m), np.diff(y_m)))])
    index = np.arange(length.size)
    ahead = length[np.minimum(index + window, length.size - 1)] - length
    behind = length - length[np.maximum(index - window, 0)]
    return np.maximum(ahead, behind)


def _empty() -> pd.DataFrame:
    return pd.DataFrame({c: pd.Series(dtype=object if c == "vehicle_id" else bool if c == "ego_first"
                                      else float) for c in PET_COLUMNS})


CHUNK_ELEMENTS = 2_000_000  # (row, offset) pairs handled at once (memory: about 100 bytes each)
PATH_SEARCH_FACTOR = 2  # the path angle's ego step is searched within this many PET horizons of the row
BLOCK_HALF_STEPS = 5  # [steps] the offsets are screened in blocks of 2 x this + 1 around a centre offset


def _candidate_rows(ego_values: list[np.ndarray], nb_values: list[np.ndarray], same_row: np.ndarray,
                    window: int, path_reach: int, min_angle_rad: float) -> np.ndarray:
    """The neighbour rows that can encroach on the ego's outline within ``window`` steps at a path angle
    (ego steps within ``path_reach`` steps) of at least ``min_angle_rad``: necessary conditions by the
    triangle inequality (of distances, and of angles); rows at steps without an ego row are all kept."""
    ego_reach = 0.5 * np.hypot(ego_values[3], ego_values[4])
    nb_reach = 0.5 * np.hypot(nb_values[3], nb_values[4])
    possible = same_row < 0
    at = np.flatnonzero(~possible)
    row = same_row[at]
    turn = _largest_turn(ego_values[2], path_reach)
    move = _largest_move(ego_values[0], ego_values[1], window)
    close = (np.hypot(ego_values[0][row] - nb_values[0][at], ego_values[1][row] - nb_values[1][at])
             < ego_reach[row] + nb_reach[at] + move[row])
    turned = heading_difference(ego_values[2][row], nb_values[2][at]) + turn[row] >= min_angle_rad
    possible[at] = close & turned
    return np.flatnonzero(possible)


def _near_pairs(rows: np.ndarray, row_step: np.ndarray, ego_values: list[np.ndarray],
                nb_values: list[np.ndarray], lookup: np.ndarray, first: int,
                window: int) -> tuple[np.ndarray, np.ndarray]:
    """(index into ``rows``, step offset) of every pair whose centres are within the two outlines' reach
    (a superset of the pairs whose outlines meet), offsets -window..window. Offsets are screened in
    blocks: a block whose centre offset has the ego farther from the row than the reach plus the ego's
    travel within the block is skipped whole (triangle inequality)."""
    half = BLOCK_HALF_STEPS
    move = _largest_move(ego_values[0], ego_values[1], half)
    ego_reach = 0.5 * np.hypot(ego_values[3], ego_values[4]).max(initial=0.0)
    reach = ego_reach + 0.5 * np.hypot(nb_values[3][rows], nb_values[4][rows])
    centres = np.arange(-window + half, window + half + 1, 2 * half + 1)
    centre_row = lookup[row_step[:, None] + centres[None, :] - first]
    safe = np.where(centre_row >= 0, centre_row, 0)
    gap = np.hypot(ego_values[0][safe] - nb_values[0][rows][:, None], ego_values[1][safe] - nb_values[1][rows][:, None])
    keep = (centre_row < 0) | (gap < reach[:, None] + move[safe])
    index, block = np.nonzero(keep)
    offset = (centres[block][:, None] + np.arange(-half, half + 1)[None, :]).ravel()
    index = np.repeat(index, 2 * half + 1)
    inside = np.abs(offset) <= window
    index, offset = index[inside], offset[inside]
    ego_row = lookup[row_step[index] + offset - first]
    present = ego_row >= 0
    index, offset, ego_row = index[present], offset[present], ego_row[present]
    dx = ego_values[0][ego_row] - nb_values[0][rows[index]]
    dy = ego_values[1][ego_row] - nb_values[1][rows[index]]
    near = dx * dx + dy * dy < reach[index] ** 2
    return index[near], offset[near]


def _first_encroachment(rows: np.ndarray, row_step: np.ndarray, ego_values: list[np.ndarray],
                        nb_values: list[np.ndarray], lookup: np.ndarray, first: int,
                        window: int) -> tuple[np.ndarray, np.ndarray]:
    """Per neighbour row of ``rows``: whether its outline meets the ego's at some step offset within the
    window, and the offset of the smallest |offset| (the later one first on a tie: the ego after the
    neighbour)."""
    index, offset = _near_pairs(rows, row_step, ego_values, nb_values, lookup, first, window)
    ego_row = lookup[row_step[index] + offset - first]
    hit = rectangles_overlap(*(v[ego_row] for v in ego_values), *(v[rows[index]] for v in nb_values))
    index, offset = index[hit], offset[hit]
    priority = 2 * np.abs(offset) - (offset > 0)  # 0, +1, -1, +2, -2, ...
    none = np.iinfo(np.int64).max
    best = np.full(len(rows), none)
    np.minimum.at(best, index, priority)
    found = best < none
    magnitude = (best + 1) // 2
    return found, np.where(found, np.where(best % 2 == 1, magnitude, -magnitude), 0)


def _path_angle(rows: np.ndarray, row_step: np.ndarray, ego_values: list[np.ndarray], lookup: np.ndarray,
                first: int, nb_values: list[np.ndarray], reach: int) -> np.ndarray:
    """Per neighbour row: the heading difference [rad] to the ego at the step, at most ``reach`` steps
    from the row's, whose centre is nearest to the row's centre (NaN: no ego step there)."""
    offsets = np.arange(-reach, reach + 1)
    angle = np.full(len(rows), np.nan)
    chunk = max(1, CHUNK_ELEMENTS // len(offsets))
    for start in range(0, len(rows), chunk):
        part = slice(start, start + chunk)
        ego_row = lookup[row_step[part][:, None] + offsets[None, :] - first]
        present = ego_row >= 0
        safe = np.where(present, ego_row, 0)
        dx = ego_values[0][safe] - nb_values[0][rows[part]][:, None]
        dy = ego_values[1][safe] - nb_values[1][rows[part]][:, None]
        distance = np.where(present, dx * dx + dy * dy, np.inf)
        nearest = np.argmin(distance, axis=1)
        along = np.arange(distance.shape[0])
        angle[part] = np.where(present[along, nearest],
                               heading_difference(ego_values[2][safe[along, nearest]], nb_values[2][rows[part]]),
                               np.nan)
    return angle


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
    window = int(np.floor(horizon_s / step_length_s + 1e-9))
    if len(ego_step) == 0 or len(neighbour_step) == 0:
        return _empty()
    margin = max(window + 2 * BLOCK_HALF_STEPS + 1, PATH_SEARCH_FACTOR * window)  # [steps] farthest offset read
    first = int(min(ego_step[0], neighbour_step.min())) - margin
    lookup = np.full(int(max(ego_step[-1], neighbour_step.max())) + margin - first + 1, -1)
    lookup[ego_step - first] = np.arange(len(ego_step))
    candidates = _candidate_rows(ego_values, nb_values, lookup[neighbour_step - first], window,
                                 PATH_SEARCH_FACTOR * window, min_angle_rad)
    chunk = max(1, CHUNK_ELEMENTS // (2 * window + 1))
    found_rows, found_offsets = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
    for start in range(0, len(candidates), chunk):
        rows = candidates[start:start + chunk]
        found, offset = _first_encroachment(rows, neighbour_step[rows], ego_values, nb_values, lookup, first, window)
        found_rows.append(rows[found])
        found_offsets.append(offset[found])
    nb_rows, k = np.concatenate(found_rows), np.concatenate(found_offsets)
    angle = _path_angle(nb_rows, neighbour_step[nb_rows], ego_values, lookup, first, nb_values,
                        PATH_SEARCH_FACTOR * window)
    at_angle = angle >= min_angle_rad
    nb_rows, k, angle = nb_rows[at_angle], k[at_angle], angle[at_angle]
    if not len(nb_rows):
        return _empty()
    rows = lookup[neighbour_step[nb_rows] + k - first]
    table = pd.DataFrame({
        "vehicle_id": np.asarray(vehicle_id)[nb_rows],
        "pet_s": np.abs(k) * step_length_s,
        "ego_time_s": ego_step[rows] * step_length_s,
        "neighbour_time_s": neighbour_step[nb_rows] * step_length_s,
        "ego_first": k < 0,
        "conflict_angle_rad": angle,
    })
    order = table.sort_values(["vehicle_id", "pet_s", "neighbour_time_s"], kind="stable")
    return order.drop_duplicates("vehicle_id").reset_index(drop=True).loc[:, list(PET_COLUMNS)]


__all__ = ["PET_COLUMNS", "PET_HORIZON_S", "post_encroachment"]
