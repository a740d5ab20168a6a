"""Replication adequacy: how many seeds a cell needs for its 95 % CI half-width to reach a stated absolute
precision, for the measures where a mean with a t interval is the right summary.

It applies to continuous measures whose per-run values are not mostly zero (:data:`ABSOLUTE_PRECISION`).
It is not stated for shares of runs (mission success, collisions: their Wilson interval depends on the
share, not on an SD) nor for zero-inflated exposure measures (TET, TIT, emergency brakes: the SD of a
mostly-zero sample is not a stable basis for a sample size). The rule: the smallest ``n >= 2`` with
``t(0.975, n - 1) * s / sqrt(n) <= precision``, the cell's sample SD ``s`` taken as the true SD
(:func:`analysis.stats.seeds_needed`).
"""

from __future__ import annotations

import math

import pandas as pd

from .stats import seeds_needed

ABSOLUTE_PRECISION: dict[str, float] = {
    "min_ttc_s": 0.5,  # [s]
    "min_gap_m": 1.0,  # [m]
    "max_drac_m_s2": 0.5,  # [m/s²]
    "max_lat_jerk_m_s3": 0.5,  # [m/s³]
    "rms_lat_jerk_m_s3": 0.2,  # [m/s³]
    "max_lat_acc_m_s2": 0.1,  # [m/s²]
    "ego_time_loss_s": 2.0,  # [s]
    "throughput_veh_h": 50.0,  # [veh/h]
}
"""Measure -> target half-width of the 95 % CI of a cell mean, in the measure's unit."""


def adequacy_table(cells: pd.DataFrame) -> pd.DataFrame:
    """Rows of ``cells`` (from :func:`analysis.stats.summarize_cells`) for the measures of
    :data:`ABSOLUTE_PRECISION`, with ``half_width`` (current), ``precision`` (target) and ``seeds_needed``."""
    rows = cells[cells["measure"].isin(ABSOLUTE_PRECISION)].copy()
    if rows.empty:
        return rows.assign(half_width=[], target=[], seeds_needed=[])
    rows["half_width"] = (rows["ci_t_high"] - rows["ci_t_low"]) / 2
    rows["target"] = rows["measure"].map(ABSOLUTE_PRECISION)
    confidence = rows["confidence_level"].astype(float)
    rows["seeds_needed"] = [
        seeds_needed(float(sd), 1.0, float(target), float(level))[0] if math.isfinite(sd) else math.nan
        for sd, target, level in zip(rows["sd"], rows["target"], confidence)
    ]
    return rows
