"""The safety report: one self-contained HTML file plus the tables behind every number in it.

``build_report`` writes, in the folder of ``out_html``:

* ``out_html``: the answer first (per scenario: mission success, conflicts, efficiency, how sure), then the
  sections Outcome summary, Failures, Figures, Methods and the collapsed Detailed tables (paired
  comparisons, cell statistics, replication adequacy, every finding). Figures are embedded PNGs at
  ``figures.DPI`` (no external assets); run folders are linked relative to the report;
* ``summary.csv``: the cell statistics (one row per cell and measure), ``paired.csv``: the paired
  comparisons, ``outcome.csv``: the outcome summary, ``failed_runs.csv``: failed runs and failed missions;
* ``summary.json``: all of the above plus the headline, the findings, the settings and, per scenario, the
  example runs of the trace figure (``example_runs``). Non-finite numbers are written as JSON ``null``
  (NaN) or the strings ``"inf"`` / ``"-inf"``.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from cosim.jsonio import json_ready, json_text

from . import figures, page, traces
from .adequacy import adequacy_table
from .failures import failure_summary, failure_table
from .findings import findings
from .headline import headline
from .load import load_results, require_measures, require_planner
from .measures import DEFAULT_MEASURES, axis_label
from .methods import figure_caption, methods_html
from .outcome import outcome_table
from .paired import paired_comparisons
from .stats import SummaryOptions, summarize_cells
from .summary_table import outcome_html

__all__ = ["DEFAULT_MEASURES", "build_report", "records"]

_CELL_COLUMNS_SHOWN = (
    "scenario", "density_veh_h_lane", "planner", "config", "note", "n_runs", "n_failed", "n", "n_capped",
    "n_infinite", "n_missing", "mean", "sd", "median", "ci_t_low", "ci_t_high", "ci_bca_low", "ci_bca_high",
    "ci_wilson_low", "ci_wilson_high",
)
_PAIRED_COLUMNS_SHOWN = (
    "scenario", "density_veh_h_lane", "config", "planner", "note", "n_pairs", "n_unmatched", "n_dropped",
    "mean_diff", "ci_low", "ci_high", "p_t", "p_t_holm", "p_t_bh", "p_wilcoxon", "p_wilcoxon_holm", "p_wilcoxon_bh",
    "d_z", "rank_biserial",
)
_ADEQUACY_COLUMNS_SHOWN = (
    "scenario", "density_veh_h_lane", "planner", "config", "measure", "n", "sd", "half_width", "target", "seeds_needed",
)
_OPTIONAL_COLUMNS = ("ci_wilson_low", "ci_wilson_high", "n_capped", "n_infinite", "n_missing", "n_unmatched", "n_dropped")
"""Columns left out of a table when they are empty (NaN) or zero in all of its rows."""
_P_COLUMNS = ("p_t", "p_t_holm", "p_t_bh", "p_wilcoxon", "p_wilcoxon_holm", "p_wilcoxon_bh", "d_z")
_SECTIONS = (
    ("outcome", "Outcome summary"), ("failures", "Failures"), ("figures", "Figures"), ("methods", "Methods"),
    ("details", "Detailed tables"),
)


def records(frame: pd.DataFrame) -> list[dict[str, object]]:
    """Rows of a table as JSON-ready dictionaries (:func:`cosim.jsonio.json_ready`)."""
    return [json_ready(row) for row in frame.to_dict("records")]


def _image(title: str, figure: Figure) -> str:
    png = figures.figure_png(figure)
    width, height = figures.css_size(figure)
    encoded = base64.b64encode(png).decode("ascii")
    return (f'<img alt="{html.escape(title)}" width="{width}" height="{height}" '
            f'src="data:image/png;base64,{encoded}">')


def _figures_html(cells: pd.DataFrame, runs: pd.DataFrame, results_dir: Path,
                  progress: Callable[[str], None]) -> tuple[str, dict[str, object]]:
    """The Figures section and, per scenario, the example runs it shows (for summary.json)."""
    colours = figures.planner_colours(runs["planner"])
    parts = []
    examples: dict[str, object] = {}
    scenarios = sorted(runs["scenario"].unique())
    for number, scenario in enumerate(scenarios, 1):
        progress(f"figures of scenario {scenario} ({number}/{len(scenarios)})")
        parts.append(f"<h3>Scenario {html.escape(scenario)}</h3>")
        scenario_cells = cells[cells["scenario"] == scenario]
        scenario_runs = runs[runs["scenario"] == scenario]
        lanes = figures.detector_lanes(results_dir, scenario_runs)
        for title, figure in figures.scenario_figures(scenario_cells, scenario_runs, colours, lanes).items():
            caption = html.escape(figure_caption(title, scenario_runs))
            parts.append(f"<figure><h4>{html.escape(title)}</h4>{_image(title, figure)}<figcaption>{caption}"
                         f"</figcaption></figure>")
        example = traces.scenario_example(results_dir, scenario_runs, colours)
        title = "Example run: lateral offset, TTC and gap over time"
        image = _image(title, example.figure) if example.figure is not None else ""
        parts.append(f"<figure><h4>{html.escape(title)}</h4>{image}<figcaption>{html.escape(example.caption)}"
                     f"</figcaption></figure>")
        if example.choice is not None:
            examples[scenario] = {
                "density_veh_h_lane": example.choice.density_veh_h_lane, "seed": example.choice.seed,
                "keys": list(example.choice.runs["key"]), "drawn": example.figure is not None,
            }
    return "".join(parts), examples


def side_files_folder(out_html: Path, results_folder: Path) -> Path:
    """Where the report's tables go: beside the HTML file, or, when that is the results folder itself
    (whose ``summary.csv`` is the sweep's run table), in ``<stem>_tables/`` there, so no input is ever
    overwritten."""
    folder = out_html.parent
    return folder / f"{out_html.stem}_tables" if folder.resolve() == results_folder.resolve() else folder


def build_report(
    results_dir: str | Path,
    out_html: str | Path,
    baseline: str,
    measures: Sequence[str] = DEFAULT_MEASURES,
    options: SummaryOptions = SummaryOptions(),
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Write the report of a results folder and return the path of the HTML file.

    Raises :class:`ReportError` for bad input (see :mod:`analysis.load`). The tables go to
    :func:`side_files_folder`. ``progress`` receives a line as each stage starts (``cosim report`` prints
    them on stderr).
    """
    progress = progress or (lambda _: None)
    results = load_results(results_dir)
    require_planner(results, baseline)
    requested = require_measures(measures)
    out_path = Path(out_html)
    out_dir = side_files_folder(out_path, results.source.parent)
    out_dir.mkdir(parents=True, exist_ok=True)
    out_path.parent.mkdir(parents=True, exist_ok=True)

    runs = results.runs
    summary_measures = tuple(dict.fromkeys((*requested, *figures.FIGURE_MEASURES)))
    progress(f"statistics of {len(runs)} runs ({len(summary_measures)} measures, {options.n_resamples} bootstrap "
             "resamples per cell)")
    cells = summarize_cells(runs, summary_measures, options)
    progress(f"paired comparisons and outcomes against {baseline}")
    paired = paired_comparisons(runs, requested, baseline, options.confidence_level)
    outcome = outcome_table(runs, baseline, confidence_level=options.confidence_level)
    answers = headline(outcome)
    failures = failure_table(runs, results.source.parent, out_path.parent)  # links relative to the HTML file
    sentences = findings(cells[cells["measure"].isin(requested)], paired, results.failed, len(runs), runs=runs)
    figures_html, examples = _figures_html(cells, runs, results.source.parent, progress)
    progress(f"writing {out_path} and its tables")

    cells.to_csv(out_dir / "summary.csv", index=False)
    paired.to_csv(out_dir / "paired.csv", index=False)
    outcome.to_csv(out_dir / "outcome.csv", index=False)
    failures.to_csv(out_dir / "failed_runs.csv", index=False)
    document = {
        "source": str(results.source), "baseline": baseline, "measures": list(requested), "options": asdict(options),
        "n_runs": len(runs), "n_failed": len(results.failed), "n_failed_missions": int((failures["what"] == "mission failed").sum()),
        "headline": answers, "findings": sentences, "outcome": records(outcome), "cells": records(cells),
        "paired": records(paired), "failed_runs": records(failures), "example_runs": examples,
    }
    (out_dir / "summary.json").write_text(json_text(document, indent=1), encoding="utf-8")

    body = _body(results.source, runs, failures, baseline, requested, cells, paired, outcome, answers, sentences,
                 options, figures_html)
    document_html = (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>Safety report</title>"
        f"<style>{page.STYLE}</style></head><body>{body}</body></html>"
    )
    out_path.write_text(document_html, encoding="utf-8")
    return out_path


def _table(frame: pd.DataFrame, columns: Sequence[str], constant: Sequence[str]) -> str:
    return page.html_table(frame, page.shown_columns(columns, constant, page.empty_columns(frame, _OPTIONAL_COLUMNS)))


def _paired_shown(paired: pd.DataFrame) -> pd.DataFrame:
    """The paired table as shown: no p-value or d_z for a difference that is the same in every pair."""
    shown = paired.copy()
    constant = shown["note"].astype(str).str.contains("all differences", regex=False)
    for column in _P_COLUMNS:
        shown[column] = shown[column].astype(object).where(~constant, "no test")
    shown["note"] = shown["note"].astype(str).str.replace("all differences equal", "constant difference: no test")
    return shown


def _answers_html(answers: Sequence[dict[str, str]], failures: pd.DataFrame, runs: pd.DataFrame) -> str:
    """The first screen: per scenario (and config) the three answers, then the failure count."""
    several = len({(a["scenario"], a["config"]) for a in answers}) > 1 or any(a["config"] != "default" for a in answers)
    parts = []
    for answer in answers:
        config = f", config {html.escape(answer['config'])}" if several else ""
        parts.append(
            f"<h3>Scenario {html.escape(answer['scenario'])}{config} <small>({html.escape(answer['scope'])}; "
            f"baseline {html.escape(answer['baseline'])})</small></h3><ul>"
            f"<li><b>Mission success.</b> {html.escape(answer['mission'])}</li>"
            f"<li><b>Conflicts (safety).</b> {html.escape(answer['conflicts'])}</li>"
            f"<li><b>Efficiency.</b> {html.escape(answer['efficiency'])}</li></ul>"
        )
    parts.append(f"<p><b>Failures.</b> {html.escape(failure_summary(failures, runs))} Each is listed with its "
                 f"reason under <a href='#failures'>Failures</a>.</p>")
    return "<div class='answer'>" + "".join(parts) + "</div>"


def _failures_html(failures: pd.DataFrame) -> str:
    if failures.empty:
        return "<p>Every run ran and accomplished its mission.</p>"
    rows = []
    for _, row in failures.iterrows():
        folder = html.escape(str(row["folder"]))
        rows.append(
            f"<tr><td class='text'>{html.escape(row['what'])}</td><td class='text'>{html.escape(row['scenario'])}</td>"
            f"<td>{row['density_veh_h_lane']:g}</td><td class='text'>{html.escape(row['planner'])}</td>"
            f"<td class='text'>{html.escape(row['config'])}</td><td>{int(row['seed'])}</td>"
            f"<td class='text long'>{html.escape(row['reason'])}</td>"
            f"<td class='text'><a href='{folder}/'>{html.escape(row['key'])}</a></td>"
            f"<td class='text long'><code>{html.escape(row['animate'])}</code></td></tr>"
        )
    head = ("<tr><th>what</th><th>scenario</th><th>demand<br>veh/h/lane</th><th>planner</th><th>config</th>"
            "<th>seed</th><th>reason (from the controller's per-step log)</th><th>run folder</th><th>replay</th></tr>")
    return f"<div class='scroll'><table class='failures'>{head}{''.join(rows)}</table></div>"


def _details(title: str, content: str) -> str:
    return f"<details><summary>{html.escape(title)}</summary>{content}</details>"


def _body(
    source: Path, runs: pd.DataFrame, failures: pd.DataFrame, baseline: str, requested: Sequence[str],
    cells: pd.DataFrame, paired: pd.DataFrame, outcome: pd.DataFrame, answers: Sequence[dict[str, str]],
    sentences: Sequence[str], options: SummaryOptions, figures_html: str,
) -> str:
    """The HTML body: the answers, then the sections of ``_SECTIONS`` in order."""
    scenarios = sorted(runs["scenario"].unique())
    configs = sorted(runs["config"].unique())
    constant = [name for name, values in (("scenario", scenarios), ("config", configs)) if len(values) == 1]
    every_row = "; ".join(f"{name} {html.escape(str(runs[name].iloc[0]))}" for name in constant)
    every_row_note = f"<p>Every row: {every_row}.</p>" if constant else ""
    overview = (
        f"<p class='scope'>{len(runs)} runs of {html.escape(', '.join(scenarios))}: planners "
        f"{html.escape(', '.join(sorted(runs['planner'].unique())))}"
        + (f", configs {html.escape(', '.join(configs))}" if len(configs) > 1 else "")
        + f"; demand {', '.join(f'{d:g}' for d in sorted(runs['density_veh_h_lane'].unique()))} veh/h/lane; "
        f"{runs['seed'].nunique()} seed(s). Source: {html.escape(str(source))}.</p>"
    )
    legend = ("<p class='legend'>Each cell: the planner's value and 95% CI; below it, against the baseline "
              "(first row of each demand): the baseline's value, the paired difference Δ (planner − baseline) "
              "with its 95% CI and, last, the Benjamini-Hochberg-adjusted p-value of the paired test. <b>★</b> significant after correction "
              "(p<sub>BH</sub> &lt; 0.05); <b>≡</b> the same difference in every pair (no test). Hover a "
              "difference for its test.</p>")
    outcome_sections = "".join(
        (f"<h3>Scenario {html.escape(scenario)}" + (f", config {html.escape(config)}" if len(configs) > 1 else "")
         + "</h3>" + outcome_html(outcome, scenario, config))
        for scenario, config in outcome[["scenario", "config"]].drop_duplicates().itertuples(index=False)
    )
    cell_sections = "".join(
        f"<h4>{html.escape(axis_label(measure))}</h4>"
        + _table(cells[cells["measure"] == measure], _CELL_COLUMNS_SHOWN, constant)
        for measure in requested
    )
    shown_paired = _paired_shown(paired) if not paired.empty else paired
    paired_sections = "".join(
        f"<h4>{html.escape(axis_label(measure))}: planner − {html.escape(baseline)}</h4>"
        + _table(shown_paired[shown_paired["measure"] == measure], _PAIRED_COLUMNS_SHOWN, constant)
        for measure in (requested if not paired.empty else ())
    )
    adequacy = adequacy_table(cells[cells["measure"].isin(requested)])
    details = "".join((
        _details("Every finding as a sentence", "<ul>" + "".join(f"<li>{html.escape(s)}</li>" for s in sentences) + "</ul>"),
        _details(f"Paired comparisons against {baseline} (all requested measures)",
                 every_row_note + page.glossary(page.PAIRED_GLOSSARY) + (paired_sections or "<p>(none)</p>")),
        _details("Cell statistics", every_row_note + page.glossary(page.CELL_GLOSSARY) + cell_sections),
        _details("Replication adequacy (continuous measures)",
                 every_row_note + page.glossary(page.ADEQUACY_GLOSSARY)
                 + _table(adequacy, _ADEQUACY_COLUMNS_SHOWN, constant)),
    ))
    contents = {
        "outcome": legend + outcome_sections,
        "failures": _failures_html(failures),
        "figures": figures_html,
        "methods": methods_html(runs, baseline, options.confidence_level, options.n_resamples),
        "details": details,
    }
    navigation = "<nav>" + "".join(f"<a href='#{key}'>{title}</a>" for key, title in _SECTIONS) + "</nav>"
    sections = "".join(f"<h2 id='{key}'>{title}</h2>{contents[key]}" for key, title in _SECTIONS)
    return f"<h1>Safety report</h1>{overview}{_answers_html(answers, failures, runs)}{navigation}{sections}"
