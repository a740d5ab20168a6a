"""The outcome summary: per scenario, planner x density values of the headline measures, each with its CI,
and the paired comparison of every planner with the baseline, corrected for multiple testing.

Statistics follow the kind of each measure (:data:`OUTCOME_MEASURES`):

* **binary** (mission success) and **any** (collisions: a run with at least one): the share of runs with a
  95 % Wilson score interval (``scipy.stats.binomtest(k, n).proportion_ci(method="wilson")``); paired
  comparison: difference of the shares (planner - baseline, percentage points) with Newcombe's
  Wilson-based interval for paired proportions (Newcombe 1998, method 10) and the exact McNemar test
  (two-sided binomial test of the discordant pairs against 1/2).
* **exposure** (TET, TIT, HDV emergency brakes: zero in most runs, a long tail in the others): the share
  of runs with any exposure (Wilson interval) and the mean over the exposed runs; the paired comparison
  is the mean difference of the per-run values with the paired t interval and the Wilcoxon signed-rank
  test (zero differences dropped), which does not assume normal differences.
* **continuous** (min TTC capped at 10 s, min PET capped at 5 s where the run table has it, time loss,
  throughput): the mean with the t interval clipped to
  the measure's physical range; paired t test and interval of the mean difference.

A difference that is the same in every paired seed is reported as "constant" with its value and no
p-value (a test of a zero-variance sample is undefined, not p = 0); a comparison without any non-zero
difference gets no p-value either. Benjamini-Hochberg (``scipy.stats.false_discovery_control``) controls
the false-discovery rate in two families: the comparisons pooled over densities (pairs matched on density
and seed; the headline answers, ``family`` "pooled") and the comparisons per density ("per density"),
each across all scenarios, configs, planners and measures. Intervals are per comparison (unadjusted).
With one density only the per-density family exists and the headline uses it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from .load import STATUS_OK
from .measures import OPTIONAL_MEASURE_COLUMNS, PET_CAP_S, TTC_CAP_S, prepare_values
from .paired import compare_pair

ALPHA = 0.05  # false-discovery rate of the significance marks
POOLED = "all"  # density label of the rows pooled over densities


@dataclass(frozen=True)
class OutcomeMeasure:
    """One column of the outcome summary: how it is summarised and which direction is better."""

    column: str
    kind: str  # "binary", "any", "exposure" or "continuous" (module docstring)
    label: str
    higher_is_better: bool
    low: float = 0.0  # physical range, for clipping intervals
    high: float = math.inf


OUTCOME_MEASURES: tuple[OutcomeMeasure, ...] = (
    OutcomeMeasure("mission_success", "binary", "mission success", True, 0.0, 1.0),
    OutcomeMeasure("collisions", "any", "runs with a collision", False, 0.0, 1.0),
    OutcomeMeasure("tet_3s_s", "exposure", "TET@3s", False),
    OutcomeMeasure("tit_3s_s2", "exposure", "TIT@3s", False),
    OutcomeMeasure("min_ttc_s", "continuous", "min TTC", True, 0.0, TTC_CAP_S),
    OutcomeMeasure("min_pet_s", "continuous", "min PET", True, 0.0, PET_CAP_S),
    OutcomeMeasure("hdv_emergency_brakes", "exposure", "HDV hard brakes within 100 m", False),
    OutcomeMeasure("hdv_brakes_caused", "exposure", "HDV hard brakes caused", False),
    OutcomeMeasure("ego_time_loss_s", "continuous", "ego time loss", False),
    OutcomeMeasure("throughput_veh_h", "continuous", "throughput", True),
)
MEASURE_BY_COLUMN: dict[str, OutcomeMeasure] = {measure.column: measure for measure in OUTCOME_MEASURES}


def wilson(successes: int, n: int, confidence_level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of ``successes / n`` from scipy (NaN for ``n == 0``)."""
    if n == 0:
        return math.nan, math.nan
    interval = stats.binomtest(int(successes), int(n)).proportion_ci(confidence_level, method="wilson")
    return float(interval.low), float(interval.high)


def newcombe_paired(planner: np.ndarray, baseline: np.ndarray, confidence_level: float = 0.95) -> tuple[float, float]:
    """Interval of ``mean(planner) - mean(baseline)`` for paired 0/1 outcomes (Newcombe 1998, method 10)."""
    n = planner.size
    if n == 0:
        return math.nan, math.nan
    a = int(np.sum((planner == 1) & (baseline == 1)))
    b = int(np.sum((planner == 1) & (baseline == 0)))
    c = int(np.sum((planner == 0) & (baseline == 1)))
    d = n - a - b - c
    p1, p2 = (a + b) / n, (a + c) / n
    l1, u1 = wilson(a + b, n, confidence_level)
    l2, u2 = wilson(a + c, n, confidence_level)
    denominator = (a + b) * (c + d) * (a + c) * (b + d)
    phi = (a * d - b * c) / math.sqrt(denominator) if denominator > 0 else 0.0
    lower = (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2
    upper = (u1 - p1) ** 2 - 2 * phi * (u1 - p1) * (p2 - l2) + (p2 - l2) ** 2
    difference = p1 - p2
    return max(-1.0, difference - math.sqrt(max(lower, 0.0))), min(1.0, difference + math.sqrt(max(upper, 0.0)))


def mcnemar_exact(planner: np.ndarray, baseline: np.ndarray) -> tuple[float, int]:
    """(two-sided exact McNemar p, number of discordant pairs); p is NaN without discordant pairs."""
    b = int(np.sum((planner == 1) & (baseline == 0)))
    c = int(np.sum((planner == 0) & (baseline == 1)))
    if b + c == 0:
        return math.nan, 0
    return float(stats.binomtest(b, b + c, 0.5).pvalue), b + c


def _usable(measure: OutcomeMeasure, raw: np.ndarray) -> np.ndarray:
    """Finite per-run values (TTC capped); ``any`` measures become 0/1."""
    prepared = prepare_values(measure.column, raw)
    values = prepared.values[prepared.usable]
    return (values > 0).astype(float) if measure.kind == "any" else values


def cell_values(measure: OutcomeMeasure, raw: np.ndarray, confidence_level: float = 0.95) -> dict[str, float]:
    """Estimate and interval of one cell (see module docstring); ``k`` counts runs with a 1 / any exposure."""
    values = _usable(measure, raw)
    n = values.size
    result = dict(n=float(n), k=math.nan, estimate=math.nan, low=math.nan, high=math.nan, exposed_mean=math.nan)
    if n == 0:
        return result
    if measure.kind in ("binary", "any", "exposure"):
        k = int(np.sum(values > 0))
        low, high = wilson(k, n, confidence_level)
        result.update(k=float(k), estimate=k / n, low=low, high=high)
        if measure.kind == "exposure" and k:
            result["exposed_mean"] = float(values[values > 0].mean())
        return result
    mean = float(values.mean())
    low = high = math.nan
    if n >= 2:
        sd = float(values.std(ddof=1))
        half = float(stats.t.ppf(0.5 + confidence_level / 2, n - 1)) * sd / math.sqrt(n)
        low, high = max(measure.low, mean - half), min(measure.high, mean + half)
    result.update(estimate=mean, low=low, high=high)
    return result


def paired_values(
    measure: OutcomeMeasure, planner: pd.Series, baseline: pd.Series, confidence_level: float = 0.95
) -> dict[str, object]:
    """The paired comparison of one measure; both series hold matched runs in the same order."""
    if measure.kind in ("binary", "any"):
        usable = np.isfinite(planner.to_numpy(float)) & np.isfinite(baseline.to_numpy(float))
        own = (planner.to_numpy(float)[usable] > 0).astype(float)
        base = (baseline.to_numpy(float)[usable] > 0).astype(float)
        p_value, discordant = mcnemar_exact(own, base)
        low, high = newcombe_paired(own, base, confidence_level)
        return dict(n_pairs=int(own.size), diff=float(own.mean() - base.mean()) if own.size else math.nan,
                    diff_low=low, diff_high=high, p=p_value, test="exact McNemar",
                    note="" if discordant else "no discordant pair")
    row = compare_pair(planner.reset_index(drop=True), baseline.reset_index(drop=True), measure.column,
                       confidence_level)
    exposure = measure.kind == "exposure"
    p_value = float(row["p_wilcoxon"] if exposure else row["p_t"])
    note = str(row["note"])
    if "all differences" in note or row["n_pairs"] < 2:
        p_value = math.nan
    if note == "all differences equal":
        note = f"constant: {row['mean_diff']:+.3g} in all {row['n_pairs']} pairs"
    return dict(n_pairs=int(row["n_pairs"]), diff=float(row["mean_diff"]), diff_low=float(row["ci_low"]),
                diff_high=float(row["ci_high"]), p=p_value, test="Wilcoxon signed-rank" if exposure else "paired t",
                note=note)


def _group_rows(ok: pd.DataFrame, scenario: str, config: str, density: object, baseline: str,
                measures: Sequence[OutcomeMeasure], confidence_level: float) -> list[dict[str, object]]:
    """Rows of one (scenario, config, density or POOLED) group: every planner x measure."""
    rows: list[dict[str, object]] = []
    base = ok[ok["planner"] == baseline].set_index(["density_veh_h_lane", "seed"])
    for planner, own_rows in ok.groupby("planner", sort=True):
        own = own_rows.set_index(["density_veh_h_lane", "seed"])
        common = own.index.intersection(base.index).sort_values()
        for measure in measures:
            row: dict[str, object] = dict(scenario=scenario, config=config, density=density, planner=planner,
                                          baseline=baseline, measure=measure.column, kind=measure.kind)
            row.update(cell_values(measure, own_rows[measure.column].to_numpy(float), confidence_level))
            comparison = dict(n_pairs=0, diff=math.nan, diff_low=math.nan, diff_high=math.nan, p=math.nan,
                              test="", note="")
            if planner != baseline and len(common):
                comparison = paired_values(measure, own.loc[common, measure.column], base.loc[common, measure.column],
                                           confidence_level)
            elif planner != baseline:
                comparison["note"] = "no seed shared with the baseline"
            row.update(comparison)
            rows.append(row)
    return rows


def outcome_table(
    runs: pd.DataFrame, baseline: str, measures: Sequence[OutcomeMeasure] = OUTCOME_MEASURES,
    confidence_level: float = 0.95, alpha: float = ALPHA,
) -> pd.DataFrame:
    """One row per (scenario, config, density or ``POOLED``, planner, measure); see module docstring.

    ``runs`` is the full results table (only ok runs count). Columns: the cell's ``n``, ``k``,
    ``estimate``, ``low``, ``high``, ``exposed_mean``; the comparison's ``n_pairs``, ``diff``,
    ``diff_low``, ``diff_high``, ``p``, ``test``, ``note``; ``family``, ``family_size``, ``p_bh`` and
    ``significant`` (``p_bh < alpha``).
    """
    ok = runs[runs["status"] == STATUS_OK]
    measures = [m for m in measures if m.column not in OPTIONAL_MEASURE_COLUMNS or m.column in runs.columns]
    rows: list[dict[str, object]] = []
    for (scenario, config), group in ok.groupby(["scenario", "config"], sort=True):
        for density, at_density in group.groupby("density_veh_h_lane", sort=True):
            rows += _group_rows(at_density, scenario, config, float(density), baseline, measures, confidence_level)
        if group["density_veh_h_lane"].nunique() > 1:
            rows += _group_rows(group, scenario, config, POOLED, baseline, measures, confidence_level)
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    table["family"] = np.where(table["density"].astype(str) == POOLED, "pooled", "per density")
    table["p_bh"] = math.nan
    table["family_size"] = 0
    for family, members in table.groupby("family"):
        p_values = members["p"].to_numpy(float)
        finite = np.isfinite(p_values)
        adjusted = np.full(p_values.shape, math.nan)
        if finite.any():
            adjusted[finite] = stats.false_discovery_control(p_values[finite], method="bh")
        table.loc[members.index, "p_bh"] = adjusted
        table.loc[members.index, "family_size"] = int(finite.sum())
    table["significant"] = table["p_bh"].lt(alpha)
    return table
