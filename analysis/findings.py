"""Plain-language findings, generated only from computed tables (runs, cell summaries, paired comparisons).

Every sentence quotes values of those tables, in this order:

1. collisions: how many ok runs had one, and which (planner, density, seed);
2. the paired comparisons whose differences vary between seeds and whose Holm-adjusted paired-t p-value
   is below ``alpha``, with the CI, both adjusted p-values and d_z; when the Wilcoxon test does not agree
   at ``alpha`` the sentence says so;
3. the comparisons whose difference is the same non-zero value in every paired seed (note "all
   differences equal"): reported as such, without a p-value, since they did not vary with the seed;
4. the counts behind 2 and 3, the smallest p-value the exact Wilcoxon test can give with the seeds at
   hand (``2 / 2^n`` for ``n`` non-zero differences), failed runs and replication adequacy of the
   continuous measures against absolute targets (:mod:`analysis.adequacy`; none for shares and
   zero-inflated exposure measures).

The wording is neutral ("lowers" / "raises"): whether lower is better depends on the measure.
"""

from __future__ import annotations

import pandas as pd

from .adequacy import adequacy_table
from .load import STATUS_OK
from .measures import measure_label, measure_unit

ALPHA = 0.05  # family-wise significance level of the findings
ALL_EQUAL_NOTE = "all differences equal"  # note of analysis.paired for a constant non-zero difference
ALL_ZERO_NOTE = "all differences zero"
_LISTED_COLLISIONS = 5  # runs with collisions named one by one before "and N more"


def _number(value: float) -> str:
    return f"{value:.3g}"


def _p(value: float) -> str:
    return f"{value:.2g}"


def _unit(measure: str) -> str:
    unit = measure_unit(measure)
    return "" if unit in ("", "share") else f" {unit}"


def _where(row: pd.Series) -> str:
    return f"At {row['density_veh_h_lane']:g} veh/h/lane ({row['scenario']}, config {row['config']})"


def comparison_sentence(row: pd.Series, alpha: float = ALPHA) -> str:
    """One sentence for one tested paired comparison row (see :mod:`analysis.paired` for the columns)."""
    unit = _unit(row["measure"])
    lowers = row["mean_diff"] < 0
    verb = "lowers" if lowers else "raises"
    low, high = (-row["ci_high"], -row["ci_low"]) if lowers else (row["ci_low"], row["ci_high"])
    change = "reduction" if lowers else "increase"
    sentence = (
        f"{_where(row)}, {row['planner']} {verb} {measure_label(row['measure'])} by {_number(abs(row['mean_diff']))}{unit} "
        f"(95% CI of the {change} [{_number(low)}, {_number(high)}]{unit}, Holm-adjusted paired-t p = "
        f"{_p(row['p_t_holm'])}, Holm-adjusted Wilcoxon p = {_p(row['p_wilcoxon_holm'])}, d_z = "
        f"{_number(row['d_z'])}, {int(row['n_pairs'])} paired seeds) against {row['baseline']}."
    )
    if row["p_wilcoxon_holm"] >= alpha:
        sentence += f" The Wilcoxon signed-rank test does not confirm it at {alpha:g}."
    return sentence


def constant_difference_sentence(rows: pd.DataFrame) -> str:
    """One sentence for the constant-difference comparisons of one (scenario, density, config, planner)."""
    first = rows.iloc[0]
    parts = [
        f"{measure_label(row['measure'])} {row['mean_diff']:+.3g}{_unit(row['measure'])}"
        for _, row in rows.sort_values("measure").iterrows()
    ]
    return (
        f"{_where(first)}, {first['planner']} differs from {first['baseline']} by the same amount in all "
        f"{int(first['n_pairs'])} paired seeds: {', '.join(parts)} (the difference did not vary with the seed, "
        f"so no significance test applies)."
    )


def collision_sentence(runs: pd.DataFrame) -> str:
    """How many ok runs had at least one collision, naming them (planner, density, seed)."""
    ok = runs[runs["status"] == STATUS_OK]
    hit = ok[ok["collisions"] > 0].sort_values(["planner", "density_veh_h_lane", "seed"])
    if hit.empty:
        return f"No ok run had a collision (0 of {len(ok)})."
    named = [
        f"{row['planner']} at {row['density_veh_h_lane']:g} veh/h/lane, seed {int(row['seed'])}"
        + (f" ({int(row['collisions'])} collisions)" if row["collisions"] > 1 else "")
        for _, row in hit.head(_LISTED_COLLISIONS).iterrows()
    ]
    more = f" and {len(hit) - _LISTED_COLLISIONS} more" if len(hit) > _LISTED_COLLISIONS else ""
    return f"{len(hit)} of {len(ok)} ok runs had at least one collision: {'; '.join(named)}{more}."


def adequacy_sentence(cells: pd.DataFrame) -> list[str]:
    """Replication adequacy of the continuous measures against their absolute targets
    (:mod:`analysis.adequacy`); nothing when no cell has one."""
    table = adequacy_table(cells)
    table = table[table["seeds_needed"].notna()]
    if table.empty:
        return []
    short = table[table["half_width"] > table["target"]]
    sentence = (f"{len(short)} of {len(table)} cell means of continuous measures have a 95% CI half-width above "
                f"their absolute target")
    if not short.empty:
        worst = short.loc[short["seeds_needed"].idxmax()]
        sentence += (f"; the most demanding ({measure_label(worst['measure'])}, {worst['planner']} at "
                     f"{worst['density_veh_h_lane']:g} veh/h/lane) needs {int(worst['seeds_needed'])} seeds for "
                     f"±{worst['target']:g}{_unit(worst['measure'])} ({int(worst['n'])} values were used)")
    return [sentence + "."]


def findings(
    cells: pd.DataFrame,
    paired: pd.DataFrame,
    failed: pd.DataFrame,
    n_runs: int,
    alpha: float = ALPHA,
    runs: pd.DataFrame | None = None,
) -> list[str]:
    """Findings in report order (see module docstring); ``runs`` (all runs) adds the collision sentence."""
    sentences: list[str] = []
    if runs is not None:
        sentences.append(collision_sentence(runs))
    tested = paired[paired["n_pairs"] >= 2] if not paired.empty else paired
    if not tested.empty:
        constant = tested["note"].str.contains(ALL_EQUAL_NOTE, regex=False)
        zero = tested["note"].str.contains(ALL_ZERO_NOTE, regex=False)
        varying = tested[~constant & ~zero]
        significant = varying[varying["p_t_holm"] < alpha]
        order = ["scenario", "config", "measure", "density_veh_h_lane", "planner"]
        sentences.extend(comparison_sentence(row, alpha) for _, row in significant.sort_values(order).iterrows())
        group = ["scenario", "config", "density_veh_h_lane", "planner"]
        sentences.extend(
            constant_difference_sentence(rows) for _, rows in tested[constant].groupby(group, sort=True)
        )
        n_bh = int((varying["p_t_bh"] < alpha).sum())
        sentences.append(
            f"{len(significant)} of the {len(varying)} paired comparisons whose differences vary between seeds are "
            f"significant at {alpha:g} after Holm correction of the paired-t p-values over all "
            f"{int(tested['p_t'].notna().sum())} tested comparisons ({n_bh} after Benjamini-Hochberg); "
            f"{int(constant.sum())} have the same non-zero difference in every seed (no test) and {int(zero.sum())} no "
            f"difference in any seed."
        )
        most_pairs = int(tested["n_pairs"].max())
        floor = 2.0 / 2.0**most_pairs
        if floor >= alpha:
            sentences.append(
                f"With at most {most_pairs} paired seeds per comparison the exact two-sided Wilcoxon signed-rank test "
                f"cannot give p below 2/2^{most_pairs} = {floor:.3g}, so no Wilcoxon result can reach {alpha:g}: "
                f"the rank test needs more seeds."
            )
    else:
        sentences.append("No paired comparison could be tested (fewer than 2 matched seeds everywhere).")
    if not paired.empty:
        unmatched = paired.drop_duplicates(["scenario", "density_veh_h_lane", "config", "planner"])["n_unmatched"].sum()
        if unmatched:
            sentences.append(f"{int(unmatched)} seed(s) had an ok run on one side of a comparison only and were not paired.")
    if len(failed):
        sentences.append(f"{len(failed)} of {n_runs} runs failed; they are listed in the failed-runs section and excluded from the statistics.")
    else:
        sentences.append(f"None of the {n_runs} runs failed.")
    sentences.extend(adequacy_sentence(cells))
    return sentences
