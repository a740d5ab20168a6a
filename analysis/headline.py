"""The answer first: per scenario (and config), three plain sentences from the outcome table of
:mod:`analysis.outcome`, pooled over densities when there are several:

1. **mission success**: the planner that accomplished the mission most often (k/n, %, 95 % Wilson CI),
   then the others, then "How sure": the comparison with the baseline (percentage points, 95 % CI, exact
   McNemar p and its Benjamini-Hochberg adjustment);
2. **conflicts** (safety): the planner with the fewest runs with any time below TTC 3 s (TET@3s > 0) and
   the mean TET@3s of those runs, then the others, then the paired comparison of TET@3s with the baseline
   (Wilcoxon), and the collisions;
3. **efficiency**: the planner with the least mean ego time loss, the others, its paired comparison
   (paired t).

Planners tied for the best value are named together.

A comparison is called significant only when its BH-adjusted p-value is below 0.05; otherwise the
sentence names the largest difference with its CI and says that the data cannot tell.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pandas as pd

from .outcome import ALPHA, MEASURE_BY_COLUMN, POOLED

_UNITS = {"tet_3s_s": "s", "tit_3s_s2": "s²", "ego_time_loss_s": "s", "throughput_veh_h": "veh/h", "min_ttc_s": "s"}


def pct(share: float) -> str:
    """A share as a whole percentage ("–" for NaN)."""
    return "–" if not math.isfinite(share) else f"{100 * share:.0f}%"


def num(value: float, unit: str = "") -> str:
    """A value to 3 significant digits with its unit ("–" for NaN)."""
    if not math.isfinite(value):
        return "–"
    text = f"{value:.3g}"
    return f"{text} {unit}" if unit else text


def p_text(row: pd.Series) -> str:
    """The test, its p-value and the BH-adjusted one, e.g. "exact McNemar p = 0.125, BH-adjusted p = 0.80"."""
    return f"{row['test']} p = {row['p']:.2g}, BH-adjusted p = {row['p_bh']:.2g}"


def share_text(row: pd.Series, noun: str = "") -> str:
    """"11/15 runs (73%, 95% CI 48%–89%)" for a share row of the outcome table (``noun`` "runs")."""
    counted = f"{int(row['k'])}/{int(row['n'])}" + (f" {noun}" if noun else "")
    return f"{counted} ({pct(row['estimate'])}, 95% CI {pct(row['low'])}–{pct(row['high'])})"


def signed(value: float, decimals: int) -> str:
    """``value`` with a sign (a true minus) and ``decimals`` decimals."""
    return f"{value:+.{decimals}f}".replace("-", "−")


def signed2(value: float) -> str:
    """``value`` with a sign and 2 significant digits (whole numbers from 100 up, no exponent)."""
    if not math.isfinite(value):
        return "–"
    text = f"{value:+.0f}" if abs(value) >= 100 else f"{value:+.2g}"
    return text.replace("-", "−")


def difference_text(row: pd.Series) -> str:
    """The paired difference with its CI in the measure's unit (percentage points for shares)."""
    if MEASURE_BY_COLUMN[row["measure"]].kind in ("binary", "any"):
        return (f"{signed(100 * row['diff'], 0)} percentage points (95% CI {signed(100 * row['diff_low'], 0)} to "
                f"{signed(100 * row['diff_high'], 0)})")
    unit = _UNITS.get(row["measure"], "")
    return (f"{signed2(row['diff'])} {unit} (95% CI {signed2(row['diff_low'])} to "
            f"{signed2(row['diff_high'])} {unit})")


def verdict(rows: pd.DataFrame, better: str, worse: str) -> str:
    """The comparisons with the baseline: the significant ones, or the largest and "the data cannot tell"."""
    compared = rows[rows["planner"] != rows["baseline"]]
    compared = compared[compared["diff"].notna()]
    if compared.empty:
        return "no planner shares seeds with the baseline, so none can be compared with it."
    baseline = compared["baseline"].iloc[0]
    significant = compared[compared["significant"]]
    if not significant.empty:
        parts = [
            f"{row['planner']} {better if (row['diff'] > 0) == MEASURE_BY_COLUMN[row['measure']].higher_is_better else worse}"
            f" than {baseline}: {difference_text(row)}, {p_text(row)}, {int(row['n_pairs'])} paired runs"
            for _, row in significant.iterrows()
        ]
        return "significant after correction: " + "; ".join(parts) + "."
    constant = compared[compared["note"].str.startswith("constant")]
    tested = compared[compared["p"].notna()]
    if tested.empty and constant.empty:
        return f"no planner differs from {baseline} in any paired run: the data show no difference."
    if not tested.empty:
        largest = tested.loc[tested["diff"].abs().idxmax()]
        return (f"no difference from {baseline} is significant after correction; the largest is {largest['planner']} "
                f"{difference_text(largest)}, {p_text(largest)}, {int(largest['n_pairs'])} paired runs: the data "
                f"cannot tell.")
    first = constant.iloc[0]
    return f"{first['planner']} differs from {baseline} by the same amount in every paired run ({first['note']})."


def _ranked(rows: pd.DataFrame, higher_is_better: bool) -> pd.DataFrame:
    """Best first: by the estimate, then (exposure measures) by the mean over the exposed runs, then name."""
    keys = rows.assign(_second=rows["exposed_mean"].fillna(0.0))
    ordered = keys.sort_values(["estimate", "_second", "planner"], ascending=[not higher_is_better, not higher_is_better, True])
    return ordered.drop(columns="_second")


def _lead(ranked: pd.DataFrame, describe: Callable[[pd.Series], str], each: str) -> tuple[str, str]:
    """(the best planner(s) with ``describe`` of their value, the others); planners whose description is the
    best one's (tied on every value shown) are named together, with ``each`` (e.g. "each") if given."""
    texts = [describe(row) for _, row in ranked.iterrows()]
    same = np.array([text == texts[0] for text in texts])
    tied = ranked[same]
    others = ranked[~same]
    names = " and ".join(tied["planner"]) if len(tied) <= 2 else ", ".join(tied["planner"])
    lead = f"{names}{(' ' + each) if len(tied) > 1 and each else ''}, {describe(tied.iloc[0])}"
    rest = "; ".join(f"{row['planner']} {describe(row)}" for _, row in others.iterrows())
    return lead, rest


def _joined(label: str, lead: str, rest: str, sure: str) -> str:
    then = f" Then: {rest}." if rest else ""
    return f"{label}: {lead}.{then} How sure: {sure}"


def mission_sentence(rows: pd.DataFrame) -> str:
    """Sentence 1 of the module docstring from the ``mission_success`` rows of one group."""
    lead, rest = _lead(_ranked(rows, True), lambda row: share_text(row, "runs"), "")
    return _joined("Most often", lead, rest, verdict(rows, "succeeded more often", "succeeded less often"))


def conflict_sentence(rows: pd.DataFrame, collisions: pd.DataFrame) -> str:
    """Sentence 2 of the module docstring from the ``tet_3s_s`` and ``collisions`` rows of one group."""
    def describe(row: pd.Series) -> str:
        exposed = f", those {num(row['exposed_mean'], 's')} below 3 s on average" if math.isfinite(row["exposed_mean"]) else ""
        return f"{share_text(row, 'runs with TTC below 3 s')}{exposed}"

    lead, rest = _lead(_ranked(rows, False), describe, "")
    hit = collisions[collisions["k"] > 0]
    crash = ("No run had a collision" if hit.empty else
             "Runs with a collision: " + ", ".join(f"{row['planner']} {int(row['k'])}/{int(row['n'])}" for _, row in hit.iterrows()))
    sure = verdict(rows, "had less conflict exposure", "had more conflict exposure")
    return _joined("Fewest", lead, rest, sure) + f" {crash}."


def efficiency_sentence(rows: pd.DataFrame) -> str:
    """Sentence 3 of the module docstring from the ``ego_time_loss_s`` rows of one group."""
    def describe(row: pd.Series) -> str:
        return f"{num(row['estimate'], 's')} lost per run (95% CI {num(row['low'])}–{num(row['high'], 's')})"

    lead, rest = _lead(_ranked(rows, False), describe, "")
    return _joined("Least time lost", lead, rest, verdict(rows, "lost less time", "lost more time"))


def headline_groups(table: pd.DataFrame) -> list[tuple[str, str, pd.DataFrame]]:
    """(scenario, config, rows) per group, the rows being pooled over densities when there are several."""
    groups = []
    for (scenario, config), rows in table.groupby(["scenario", "config"], sort=True):
        pooled = rows[rows["density"] == POOLED]
        groups.append((scenario, config, pooled if not pooled.empty else rows))
    return groups


def headline(table: pd.DataFrame) -> list[dict[str, str]]:
    """Per group: scenario, config, what was pooled and the three sentences (keys ``mission``, ``conflicts``,
    ``efficiency``)."""
    result = []
    for scenario, config, rows in headline_groups(table):
        densities = rows["density"].unique()
        scope = ("pooled over all densities, pairs matched on density and seed" if POOLED in densities
                 else f"at {float(densities[0]):g} veh/h/lane")
        by = {measure: rows[rows["measure"] == measure] for measure in ("mission_success", "tet_3s_s", "collisions",
                                                                         "ego_time_loss_s")}
        result.append(dict(
            scenario=scenario, config=config, scope=scope, baseline=str(rows["baseline"].iloc[0]),
            mission=mission_sentence(by["mission_success"]),
            conflicts=conflict_sentence(by["tet_3s_s"], by["collisions"]),
            efficiency=efficiency_sentence(by["ego_time_loss_s"]),
        ))
    return result


__all__ = ["ALPHA", "headline", "verdict"]
