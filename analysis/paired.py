"""Paired comparisons of each planner against a baseline planner on common seeds.

Pairing: ok runs of a planner and of the baseline are matched on (scenario, density, config, seed). Seeds
with an ok run on one side only are dropped and counted (``n_unmatched``, listed in ``unmatched_seeds``);
pairs where either value is unusable under :func:`analysis.measures.prepare_values` are dropped and
counted (``n_dropped``). Differences are ``planner - baseline`` in the unit of the measure.

Per comparison:

* mean difference with the paired t interval ``mean(d) +- t(1 - alpha/2, n - 1) * sd(d) / sqrt(n)``;
* "all differences equal" means equal up to rounding (:func:`analysis.stats.all_equal`, relative to the
  largest magnitude of the paired values); such differences are set exactly to their common value, and
  to zero when that value is itself rounding noise;
* paired t p-value (two-sided). When all differences are equal (``sd(d) == 0``) the t statistic is 0/0
  or +-inf; the rule is p = 1 for all-zero differences and no p-value (NaN, note "all differences
  equal") for a constant non-zero difference: the test needs variation, and the difference is reported
  as constant instead;
* Wilcoxon signed-rank p-value (``scipy.stats.wilcoxon``, zero differences dropped (``"wilcox"``),
  exact distribution for small samples without ties, normal approximation otherwise); all-zero
  differences give p = 1;
* effect sizes: ``d_z = mean(d) / sd(d)`` (0 for all-zero differences, +-inf for a constant non-zero
  difference) and the matched-pairs rank-biserial correlation ``(R+ - R-) / (R+ + R-)`` over the ranks
  of the non-zero ``|d|`` (Kerby 2014), positive when the planner's values are larger;
* multiple-comparison control across the whole returned table: Holm (family-wise) and
  Benjamini-Hochberg (false discovery rate) adjustments of both p-value columns, the family being all
  comparisons with a finite p-value (``family_size``); Benjamini-Hochberg is
  ``scipy.stats.false_discovery_control``.

Fewer than two pairs: no test (NaN p-values, noted); such rows are not part of the family.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from .errors import ReportError
from .load import STATUS_OK
from .measures import measure_unit, prepare_values
from .multiplicity import benjamini_hochberg_adjust, holm_adjust
from .stats import all_equal

PAIR_GROUP_COLUMNS: tuple[str, ...] = ("scenario", "density_veh_h_lane", "config")
CORRECTION_METHODS = "Holm (family-wise error) and Benjamini-Hochberg (false discovery rate)"


def paired_t(differences: np.ndarray, confidence_level: float) -> tuple[float, float, float]:
    """(CI low, CI high, two-sided p) of the mean of paired differences; see module rules."""
    n = differences.size
    if n < 2:
        return math.nan, math.nan, math.nan
    mean = float(differences.mean())
    sd = float(differences.std(ddof=1))
    if sd == 0:
        return mean, mean, 1.0 if mean == 0 else math.nan
    standard_error = sd / math.sqrt(n)
    half = float(stats.t.ppf(0.5 + confidence_level / 2, n - 1)) * standard_error
    p_value = float(2 * stats.t.sf(abs(mean) / standard_error, n - 1))
    return mean - half, mean + half, p_value


def wilcoxon_p(differences: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired differences (1 when all are zero)."""
    if differences.size < 2:
        return math.nan
    if np.all(differences == 0):
        return 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # small-sample warnings of the normal approximation
        result = stats.wilcoxon(differences, zero_method="wilcox", method="auto")
    return float(result.pvalue)


def rank_biserial(differences: np.ndarray) -> float:
    """Matched-pairs rank-biserial correlation over the non-zero differences (0 if there are none)."""
    nonzero = differences[differences != 0]
    if nonzero.size == 0:
        return 0.0
    ranks = stats.rankdata(np.abs(nonzero))
    positive = float(ranks[nonzero > 0].sum())
    negative = float(ranks[nonzero < 0].sum())
    return (positive - negative) / (positive + negative)


def effect_size_dz(differences: np.ndarray) -> float:
    """Paired Cohen's d_z = mean(d) / sd(d); see module rules for sd(d) == 0."""
    if differences.size < 2:
        return math.nan
    mean = float(differences.mean())
    sd = float(differences.std(ddof=1))
    if sd == 0:
        return 0.0 if mean == 0 else math.copysign(math.inf, mean)
    return mean / sd


def compare_pair(
    planner_values: pd.Series, baseline_values: pd.Series, measure: str, confidence_level: float
) -> dict[str, object]:
    """Statistics of one comparison; both series are indexed by seed and hold only matched seeds."""
    planner_prepared = prepare_values(measure, planner_values.to_numpy(dtype=float))
    baseline_prepared = prepare_values(measure, baseline_values.to_numpy(dtype=float))
    usable = planner_prepared.usable & baseline_prepared.usable
    planner = planner_prepared.values[usable]
    baseline = baseline_prepared.values[usable]
    differences = planner - baseline
    notes: list[str] = []
    n_pairs = int(usable.sum())
    scale = float(max(np.abs(planner).max(), np.abs(baseline).max())) if n_pairs else 0.0
    if n_pairs and all_equal(differences, scale):
        common = float(differences.mean())
        differences = np.full(n_pairs, 0.0 if all_equal(np.array([common, 0.0]), scale) else common)
    if n_pairs < 2:
        notes.append("fewer than 2 pairs: no test")
    elif np.all(differences == differences[0]):
        notes.append("all differences zero" if differences[0] == 0 else "all differences equal")
    ci_low, ci_high, p_t = paired_t(differences, confidence_level)
    return dict(
        n_pairs=n_pairs,
        n_dropped=int((~usable).sum()),
        mean_planner=float(planner.mean()) if n_pairs else math.nan,
        mean_baseline=float(baseline.mean()) if n_pairs else math.nan,
        mean_diff=float(differences.mean()) if n_pairs else math.nan,
        sd_diff=float(differences.std(ddof=1)) if n_pairs >= 2 else math.nan,
        ci_low=ci_low,
        ci_high=ci_high,
        p_t=p_t,
        p_wilcoxon=wilcoxon_p(differences),
        d_z=effect_size_dz(differences),
        rank_biserial=rank_biserial(differences) if n_pairs else math.nan,
        note="; ".join(notes),
    )


def paired_comparisons(
    runs: pd.DataFrame, measures: Sequence[str], baseline: str, confidence_level: float = 0.95
) -> pd.DataFrame:
    """One row per (scenario, density, config, planner other than ``baseline``, measure).

    ``runs`` is the full results table; only ok runs are paired, but a planner whose runs in a group all
    failed still gets its rows (with zero pairs), so no comparison disappears. Raises :class:`ReportError` when ``baseline`` has no runs.
    """
    if baseline not in set(runs["planner"]):
        raise ReportError(f"baseline planner {baseline!r} not in the data (planners: {', '.join(sorted(set(runs['planner'])))})")
    rows: list[dict[str, object]] = []
    for group_key, group in runs.groupby(list(PAIR_GROUP_COLUMNS), sort=True):
        ok = group[group["status"] == STATUS_OK]
        base = ok[ok["planner"] == baseline].set_index("seed")
        for planner in sorted(set(group["planner"]) - {baseline}):
            own = ok[ok["planner"] == planner].set_index("seed")
            common = own.index.intersection(base.index).sort_values()
            unmatched = sorted(set(own.index).symmetric_difference(base.index))
            for measure in measures:
                row: dict[str, object] = dict(zip(PAIR_GROUP_COLUMNS, group_key))
                row.update(
                    planner=planner,
                    baseline=baseline,
                    measure=measure,
                    unit=measure_unit(measure),
                    n_planner_ok=len(own),
                    n_baseline_ok=len(base),
                    n_unmatched=len(unmatched),
                    unmatched_seeds=" ".join(str(seed) for seed in unmatched),
                )
                row.update(compare_pair(own.loc[common, measure], base.loc[common, measure], measure, confidence_level))
                rows.append(row)
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    for column in ("p_t", "p_wilcoxon"):
        p_values = table[column].to_numpy(dtype=float)
        table[f"{column}_holm"] = holm_adjust(p_values)
        table[f"{column}_bh"] = benjamini_hochberg_adjust(p_values)
    table["family_size"] = int(table["p_t"].notna().sum())
    table["confidence_level"] = confidence_level
    table["correction"] = CORRECTION_METHODS + " across all comparisons of this table with a finite p-value"
    return table
