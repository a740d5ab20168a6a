"""The per-run measures the analysis summarises: their units, labels and the rule for infinite values.

Rule for non-finite values (applied identically by :mod:`analysis.stats` and :mod:`analysis.paired`):

* Time-to-collision minima (``min_ttc_s``, ``min_ttc2d_s``, ``min_ttc2d_crossing_s``) are ``inf`` when no
  conflict ever happened. They are **capped** at ``TTC_CAP_S`` = 10 s: every value above the cap (``inf``
  included) is replaced by the cap, and the number of capped values is reported (``n_capped``). The
  minimum post-encroachment time ``min_pet_s`` (``inf``: no crossing encounter) is capped the same way at
  ``PET_CAP_S`` = 5 s, the largest PET that counts as an encounter. A TTC above 10 s carries no safety
  meaning (exposure thresholds are 1.5 s and 3 s), so the cap keeps the safest runs in the sample instead
  of dropping them, which would bias the mean towards danger.
* Any other measure: ``+inf`` / ``-inf`` values are **reported separately** (``n_infinite``) and left out
  of the statistics; ``NaN`` (a measure that does not apply to a run, e.g. the mission time of a failed
  mission) is left out and counted as ``n_missing``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.schema import (
    COMFORT_SUMMARY_COLUMNS,
    OUTCOME_SUMMARY_COLUMNS,
    SAFETY_SUMMARY_COLUMNS,
    THROUGHPUT_SUMMARY_COLUMNS,
)

TTC_CAP_S = 10.0  # [s] upper cap for minimum time-to-collision values (inf = no conflict)
PET_CAP_S = 5.0  # [s] upper cap for minimum post-encroachment times (inf = no encounter; SSAM's maximum PET)
OPTIONAL_MEASURE_COLUMNS: tuple[str, ...] = ("min_ttc2d_crossing_s", "min_pet_s", "hdv_brakes_caused")
"""Measures of newer run tables (crossing and merging conflicts, braking the ego causes, docs/measures.md);
used when present."""

MEASURE_COLUMNS: tuple[str, ...] = (
    SAFETY_SUMMARY_COLUMNS + COMFORT_SUMMARY_COLUMNS + OUTCOME_SUMMARY_COLUMNS + THROUGHPUT_SUMMARY_COLUMNS
)
"""Every numeric per-run measure a report may summarise."""

CAPS: dict[str, float] = {"min_ttc_s": TTC_CAP_S, "min_ttc2d_s": TTC_CAP_S, "min_ttc2d_crossing_s": TTC_CAP_S,
                          "min_pet_s": PET_CAP_S}
"""Measure -> upper cap (same unit as the measure)."""

DEFAULT_MEASURES: tuple[str, ...] = (
    "min_ttc_s",
    "tet_3s_s",
    "tit_3s_s2",
    "tet_1_5s_s",
    "min_gap_m",
    "max_drac_m_s2",
    "collisions",
    "max_lat_jerk_m_s3",
    "rms_lat_jerk_m_s3",
    "max_lat_acc_m_s2",
    "mission_success",
    "throughput_veh_h",
)

# Unit suffixes of cosim.schema column names, longest first so "_m_s2" wins over "_s2".
_UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_m_s3", "m/s³"),
    ("_m_s2", "m/s²"),
    ("_veh_h", "veh/h"),
    ("_m_s", "m/s"),
    ("_1_m", "1/m"),
    ("_s2", "s²"),
    ("_s", "s"),
    ("_m", "m"),
)

_LABELS: dict[str, str] = {
    "min_ttc_s": "min TTC",
    "min_ttc2d_s": "min TTC (2-D)",
    "min_ttc2d_crossing_s": "min TTC (2-D, crossing)",
    "min_pet_s": "min PET",
    "share_ttc_below_1s": "share of steps with TTC < 1 s",
    "share_ttc_below_2s": "share of steps with TTC < 2 s",
    "share_ttc_below_3s": "share of steps with TTC < 3 s",
    "tet_1_5s_s": "TET@1.5s",
    "tet_3s_s": "TET@3s",
    "tit_1_5s_s2": "TIT@1.5s",
    "tit_3s_s2": "TIT@3s",
    "max_drac_m_s2": "max DRAC",
    "min_gap_m": "min gap",
    "mean_gap_m": "mean gap",
    "collisions": "collisions",
    "hdv_emergency_brakes": "HDV hard brakes within 100 m",
    "hdv_brakes_caused": "HDV hard brakes caused",
    "ego_teleports": "ego teleports",
    "max_lat_jerk_m_s3": "peak lateral jerk",
    "rms_lat_jerk_m_s3": "RMS lateral jerk",
    "max_lat_acc_m_s2": "peak lateral acceleration",
    "max_curvature_1_m": "peak curvature",
    "mean_curvature_1_m": "mean curvature",
    "manoeuvre_s": "manoeuvre duration",
    "mission_success": "mission success",
    "mission_time_s": "mission time",
    "ego_travel_time_s": "ego travel time",
    "ego_time_loss_s": "ego time loss",
    "planner_fallbacks": "planner fallbacks",
    "throughput_veh_h": "throughput",
    "inserted": "vehicles inserted",
    "demanded": "vehicles demanded",
    "mean_speed_m_s": "mean speed",
}


def measure_unit(measure: str) -> str:
    """Unit of a measure read from its column-name suffix ("" for counts and shares)."""
    if measure.startswith("share_") or measure == "mission_success":
        return "share"
    for suffix, unit in _UNIT_SUFFIXES:
        if measure.endswith(suffix):
            return unit
    return ""


def measure_label(measure: str) -> str:
    """Human-readable name of a measure (without unit)."""
    return _LABELS.get(measure, measure.replace("_", " "))


def axis_label(measure: str) -> str:
    """Axis label with the unit in brackets, e.g. ``"min TTC [s]"``."""
    unit = measure_unit(measure)
    return f"{measure_label(measure)} [{unit}]" if unit else measure_label(measure)


@dataclass(frozen=True)
class PreparedValues:
    """Values of one measure after the non-finite rule, aligned with the input.

    ``values`` has the same length as the input; entries left out of the statistics are NaN and
    ``usable`` marks the others.
    """

    values: np.ndarray
    usable: np.ndarray
    n_missing: int
    n_capped: int
    n_infinite: int
    rule: str


def prepare_values(measure: str, raw: np.ndarray) -> PreparedValues:
    """Apply the module's non-finite rule to the raw values of ``measure`` (see module docstring)."""
    values = np.asarray(raw, dtype=float).copy()
    missing = np.isnan(values)
    cap = CAPS.get(measure)
    n_capped = 0
    n_infinite = 0
    if cap is not None:
        above = ~missing & (values > cap)
        n_capped = int(above.sum())
        values[above] = cap
        negative_infinite = values == -np.inf
        n_infinite = int(negative_infinite.sum())
        values[negative_infinite] = np.nan
        rule = f"values above {cap:g} {measure_unit(measure)} (inf = no conflict) capped at {cap:g}"
    else:
        infinite = np.isinf(values)
        n_infinite = int(infinite.sum())
        values[infinite] = np.nan
        rule = "infinite values reported separately (n_infinite), NaN counted as missing"
    usable = np.isfinite(values)
    return PreparedValues(values, usable, int(missing.sum()), n_capped, n_infinite, rule)
