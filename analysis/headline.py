"""The answer first: per scenario (and config), three plain sentences from the outcome table of
:mod:`analysis.outcome`, pooled over densities when there are several:

1. **mission success**: every planner's share of runs that accomplished the mission (k/n, %, 95 % Wilson
   CI), best first, then the comparison with the baseline (percentage points, 95 % CI, exact McNemar p
   and its Benjamini-Hochberg adjustment);
2. **conflicts** (safety): the share of runs with any time below TTC 3 s (TET@3s > 0) and the mean TET@3s
   of those runs, fewest first, then the paired comparison of TET@3s with the baseline (Wilcoxon), and
   the collisions;
3. **efficiency**: the mean ego time loss, least first, then its paired comparison (paired t).

A comparison is called significant only when its BH-adjusted p-value is below 0.05; otherwise the
sentence names the largest difference with its CI and says that the data cannot tell.
"""

from __future__ import annotations

import math

import pandas as pd

from analysis.outcome import ALPHA, MEASURE_BY_COLUMN, POOLED

HEADLINE_MEASURES: tuple[tuple[str, str], ...] = (
    ("mission_success", "Mission success (did the ego merge / complete its mission?)"),
    ("tet_3s_s", "Conflicts (safety)"),
    ("ego_time_loss_s", "Efficiency"),
)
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


def share_text(row: pd.Series) -> str:
    """"11/15 (73%, 95% CI 48–89%)" for a share row of the outcome table."""
    return f"{int(row['k'])}/{int(row['n'])} ({pct(row['estimate'])}, 95% CI {pct(row['low'])}–{pct(row['high'])})"


def signed(value: float, decimals: int) -> str:
    """``value`` with a sign (a true minus) and ``decimals`` decimals."""
    return f"{value:+.{decimals}f}".replace("-", "−")


def decimals_for(value: float) -> int:
    """Decimals that show 3 significant digits of ``value`` (at least 0, at most 3)."""
    if not math.isfinite(value) or value == 0:
        return 2
    return int(min(3, max(0, 2 - math.floor(math.log10(abs(value))))))


def difference_text(row: pd.Series) -> str:
    """The paired difference with its CI in the measure's unit (percentage points for shares)."""
    if MEASURE_BY_COLUMN[row["measure"]].kind in ("binary", "any"):
        return (f"{signed(100 * row['diff'], 0)} percentage points (95% CI {signed(100 * row['diff_low'], 0)} to "
                f"{signed(100 * row['diff_high'], 0)})")
    unit = _UNITS.get(row["measure"], "")
    places = decimals_for(row["diff"])
    return (f"{signed(row['diff'], places)} {unit} (95% CI {signed(row['diff_low'], places)} to "
            f"{signed(row['diff_high'], places)} {unit})")


def verdict(rows: pd.DataFrame, better: str, worse: str) -> str:
    """The comparisons with the baseline: the significant ones, or the largest and "the data cannot tell"."""
    compared = rows[rows["planner"] != rows["baseline"]]
    compared = compared[compared["diff"].notna()]
    if compared.empty:
        return "No planner shares seeds with the baseline, so none can be compared with it."
    baseline = compared["baseline"].iloc[0]
    significant = compared[compared["significant"]]
    if not significant.empty:
        parts = [
            f"{row['planner']} {better if (row['diff'] > 0) == MEASURE_BY_COLUMN[row['measure']].higher_is_better else worse}"
            f" than {baseline}: {difference_text(row)}, {p_text(row)}, {int(row['n_pairs'])} paired runs"
            for _, row in significant.iterrows()
        ]
        return "Significant after correction: " + "; ".join(parts) + "."
    constant = compared[compared["note"].str.startswith("constant")]
    tested = compared[compared["p"].notna()]
    if tested.empty and constant.empty:
        return f"No planner differs from {baseline} in any paired run: the data show no difference."
    if not tested.empty:
        largest = tested.loc[tested["diff"].abs().idxmax()]
        return (f"No difference from {baseline} is significant after correction; the largest is {largest['planner']} "
                f"{difference_text(largest)}, {p_text(largest)}, {int(largest['n_pairs'])} paired runs: the data "
                f"cannot tell.")
    first = constant.iloc[0]
    return f"{first['planner']} differs from {baseline} by the same amount in every paired run ({first['note']})."


def _ranked(rows: pd.DataFrame, higher_is_better: bool) -> pd.DataFrame:
    return rows.sort_values(["estimate", "planner"], ascending=[not higher_is_better, True])


def mission_sentence(rows: pd.DataFrame) -> str:
    """Sentence 1 of the module docstring from the ``mission_success`` rows of one group."""
    ranked = _ranked(rows, True)
    listing = "; ".join(f"{row['planner']} {share_text(row)}" for _, row in ranked.iterrows())
    return f"Runs that accomplished the mission: {listing}. " + verdict(rows, "succeeded more often", "succeeded less often")


def conflict_sentence(rows: pd.DataFrame, collisions: pd.DataFrame) -> str:
    """Sentence 2 of the module docstring from the ``tet_3s_s`` and ``collisions`` rows of one group."""
    ranked = _ranked(rows, False)
    listing = "; ".join(
        f"{row['planner']} {share_text(row)}"
        + (f", mean {num(row['exposed_mean'], 's')} when exposed" if math.isfinite(row["exposed_mean"]) else "")
        for _, row in ranked.iterrows()
    )
    hit = collisions[collisions["k"] > 0]
    crash = ("No run had a collision" if hit.empty else
             "Runs with a collision: " + ", ".join(f"{row['planner']} {int(row['k'])}/{int(row['n'])}" for _, row in hit.iterrows()))
    return (f"Runs with any time below TTC 3 s (TET@3s > 0): {listing}. "
            + verdict(rows, "had less conflict exposure", "had more conflict exposure") + f" {crash}.")


def efficiency_sentence(rows: pd.DataFrame) -> str:
    """Sentence 3 of the module docstring from the ``ego_time_loss_s`` rows of one group."""
    ranked = _ranked(rows, False)
    listing = "; ".join(
        f"{row['planner']} {num(row['estimate'], 's')} (95% CI {num(row['low'])}–{num(row['high'], 's')})"
        for _, row in ranked.iterrows()
    )
    return f"Mean ego time loss per run: {listing}. " + verdict(rows, "lost less time", "lost more time")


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


__all__ = ["ALPHA", "HEADLINE_MEASURES", "headline", "verdict"]
