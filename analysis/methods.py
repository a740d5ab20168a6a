"""The report's Methods section and the figure captions, written for the reader of the report (what was
simulated, what each measure means, which tests and why); implementation notes stay in the docstrings."""

from __future__ import annotations

import html
from pathlib import Path

import pandas as pd

from .adequacy import ABSOLUTE_PRECISION
from .load import STATUS_OK
from .measures import TTC_CAP_S, axis_label

MEASURES_DOC = "docs/measures.md"  # measure definitions (relative to the repository root)

WHY_TTC_ZERO = (
    "Gap and TTC are taken between the vehicles' true outlines (rectangles turned with the body, as SUMO "
    "turns a car that moves sideways), the same outlines that count collisions (with SUMO's own reports). "
    "So a minimum TTC of 0 s or a negative minimum gap appears only where two outlines overlapped, i.e. "
    "in a run with a collision counted (a gap of exactly 0, outlines touching along an edge, gives TTC 0 "
    "without one). Earlier versions measured in the lane frame from the centres ± half the width, which "
    "gave TTC 0 and negative gaps without contact (a car merging diagonally beside a stopped ego)."
)


def contact_note(runs: pd.DataFrame) -> str:
    """:data:`WHY_TTC_ZERO` plus what these runs show: how many ok runs have a minimum TTC of 0 or a
    minimum gap <= 0, and how many of those have no collision counted (then their summaries were made
    by other measure code, or the outlines only touched), each named by planner, density and seed."""
    needed = {"min_ttc_s", "min_gap_m", "collisions", "status"}
    if not needed <= set(runs.columns):
        return WHY_TTC_ZERO
    ok = runs[runs["status"] == STATUS_OK]
    ttc = pd.to_numeric(ok["min_ttc_s"], errors="coerce")
    gap = pd.to_numeric(ok["min_gap_m"], errors="coerce")
    contact = ok[(ttc <= 0.0) | (gap <= 0.0)]
    if contact.empty:
        return WHY_TTC_ZERO + " In these runs neither appears."
    without = contact[~(pd.to_numeric(contact["collisions"], errors="coerce") > 0)]
    verb = "has" if len(contact) == 1 else "have"
    text = (f"{WHY_TTC_ZERO} In these runs: {len(contact)} of {len(ok)} ok runs {verb} a minimum TTC of 0 s "
            f"or a minimum gap ≤ 0")
    if without.empty:
        return text + (", with a collision counted." if len(contact) == 1 else ", every one with a collision counted.")
    named = "; ".join(f"{r.scenario} {r.planner} {r.density_veh_h_lane:g} veh/h/lane seed {r.seed}"
                      for r in without.head(5).itertuples())
    more = f" and {len(without) - 5} more" if len(without) > 5 else ""
    return (text + f", {len(without)} of them without a collision ({named}{more}): outlines that only "
            f"touched, or summaries made by older measure code (cosim sweep EXPERIMENT --resummarise "
            f"recomputes them from the stored logs).")


def measures_doc_link() -> str:
    """A link to the measure definitions: the file of this installation when it exists, else its name."""
    path = Path(__file__).resolve().parents[1] / MEASURES_DOC
    if path.is_file():
        return f"<a href='{html.escape(path.as_uri())}'>{MEASURES_DOC}</a>"
    return f"<code>{MEASURES_DOC}</code> in the cosim repository"


def _paragraphs(*texts: str) -> str:
    return "".join(f"<p>{html.escape(text)}</p>".replace(_LINK, measures_doc_link()) for text in texts)


_LINK = "@MEASURES_DOC@"


def methods_html(runs: pd.DataFrame, baseline: str, confidence_level: float, n_resamples: int) -> str:
    """The Methods section."""
    densities = ", ".join(f"{d:g}" for d in sorted(runs["density_veh_h_lane"].unique()))
    seeds = runs.groupby(["scenario", "density_veh_h_lane", "planner", "config"])["seed"].nunique()
    seed_text = f"{seeds.min()}" if seeds.min() == seeds.max() else f"{seeds.min()} to {seeds.max()}"
    precision = "; ".join(f"{axis_label(m)} ±{p:g}" for m, p in ABSOLUTE_PRECISION.items())
    simulated = (
        f"What was simulated: closed-loop SUMO runs of scenario(s) {', '.join(sorted(runs['scenario'].unique()))}: "
        f"one controlled ego vehicle with a lateral planner ({', '.join(sorted(runs['planner'].unique()))}; "
        f"'sumo' is SUMO's own lane-change model) among human-driven vehicles (HDVs) at demand flows of "
        f"{densities} veh/h/lane, {seed_text} seeds per cell. A seed fixes the traffic SUMO inserts, so runs of "
        f"different planners with the same density and seed see the same traffic until the ego's behaviour "
        f"changes it: they are compared as pairs. Runs whose simulation failed are counted and listed and left "
        f"out of all statistics."
    )
    measures = (
        f"Measures (definitions: {_LINK}): mission success = the ego accomplished "
        f"its mission (for a merge: left the ending lane and settled in a through lane) before the run ended; "
        f"collisions = vehicle pairs SUMO reports or whose footprints overlap; TET@3s = time the ego's time-to-collision (TTC) was below 3 s, TIT@3s "
        f"= the integral of (3 s − TTC) over that time; min TTC = the smallest TTC of the run, capped at "
        f"{TTC_CAP_S:g} s (no conflict counts as {TTC_CAP_S:g} s); min PET (where the run table has it) = the "
        f"smallest post-encroachment time of a crossing or merging encounter, capped at 5 s (no encounter); HDV emergency brakes = episodes in which a human-driven "
        f"vehicle near the ego brakes harder than the emergency threshold; ego time loss = the time the ego lost "
        f"by driving below its free speed; throughput = vehicles crossing the downstream detectors of all lanes per hour."
    )
    statistics = (
        f"Statistics fit the measure. Shares of runs (mission success, runs with a collision) have {confidence_level:.0%} "
        f"Wilson score intervals; a planner is compared with the baseline ({baseline}) by the difference of paired "
        f"shares (Newcombe's interval) and the exact McNemar test, which uses only the seeds where the two "
        f"outcomes differ. Exposure measures (TET, TIT, emergency brakes) are zero in most runs: they are "
        f"summarised as the share of runs with any exposure (Wilson interval) plus the mean over the exposed runs, "
        f"and compared by the paired mean difference (t interval) and the Wilcoxon signed-rank test, which does not "
        f"assume normal differences. Continuous measures have the mean with a t interval clipped to the physical "
        f"range and the paired t test. A difference that is the same in every pair is shown as constant (≡), with "
        f"no p-value: a test needs variation."
    )
    correction = (
        "Multiple comparisons: the outcome summary's p-values are corrected with Benjamini-Hochberg "
        "(scipy.stats.false_discovery_control), controlling the expected share of false discoveries at 5 % "
        "within two families: the comparisons pooled over densities (the answers at the top) and those per "
        "density. ★ marks a BH-adjusted p below 0.05. Intervals are per comparison (not adjusted), so an interval "
        "that excludes 0 next to a non-significant adjusted p is expected. The detailed paired tables also give "
        "Holm-adjusted (family-wise) p-values."
    )
    adequacy = (
        f"Replication adequacy is given for continuous measures only, as the seeds a cell needs for a "
        f"{confidence_level:.0%} CI half-width of: {precision}. Shares and exposure measures have none: their "
        f"precision is that of a share (e.g. ±10 percentage points needs about 100 runs near 50 %)."
    )
    bootstrap = (
        f"The detailed cell statistics add BCa bootstrap intervals ({n_resamples} resamples, fixed seed, so the "
        f"same data give the same interval)."
    )
    return _paragraphs(simulated, measures, statistics, correction, adequacy, bootstrap, contact_note(runs))


FIGURE_CAPTIONS: dict[str, str] = {
    "Mission success vs demand": "Share of runs that accomplished the mission, with 95 % Wilson intervals "
    "(they stay within 0–100 %).",
    "Throughput vs demand": "Vehicles per hour crossing the downstream detectors: the left axis is the total of "
    "all lanes, the right axis the same per lane (total / number of detector lanes). The dashed line is the "
    "demand the runs inserted. 95 % t intervals, clipped at 0.",
    "TTC exposure vs demand": "Left: share of runs with any time below TTC 3 s (95 % Wilson interval). Right: "
    "mean TET@3s over the exposed runs (points: individual runs).",
    "ECDF of minimum TTC": f"Cumulative share of runs whose minimum TTC is at most x, per density; runs with no "
    f"conflict or a minimum of {TTC_CAP_S:g} s or more are drawn at {TTC_CAP_S:g} s.",
    "Minimum gap": "Per-run minimum gap to a laterally overlapping vehicle (the distance the follower can "
    "move along its heading before its outline touches the other's), per density (below 0: the outlines "
    "overlap).",
    "Comfort per planner": "Peak and RMS lateral jerk and peak lateral acceleration of the executed ego path, "
    "per density; every run is a point, the box the quartiles.",
}


CONTACT_NOTE_FIGURES = ("ECDF of minimum TTC", "Minimum gap")  # captions that carry contact_note


def figure_caption(title: str, runs: pd.DataFrame) -> str:
    """The caption of the figure ``title`` drawn from ``runs`` (one scenario's): :data:`FIGURE_CAPTIONS`,
    and for the TTC and gap figures :func:`contact_note` of those runs."""
    caption = FIGURE_CAPTIONS.get(title, "")
    return f"{caption} {contact_note(runs)}" if title in CONTACT_NOTE_FIGURES else caption
