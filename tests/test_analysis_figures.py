"""Every report figure fits its text for the three grids of :func:`analysis.synthetic.report_result_sets`:
no drawn text outside the figure, no title or axis label on another text (matplotlib's drawn text boxes);
the check itself catches a clipped title and a label on a title."""

from __future__ import annotations

from pathlib import Path

import pytest
from matplotlib.figure import Figure

from analysis import figures, traces
from analysis.figure_text import text_problems
from analysis.load import load_results
from analysis.stats import SummaryOptions, summarize_cells
from analysis.synthetic import report_result_sets, write_results


def _report_figures(results_dir: Path) -> dict[str, Figure]:
    """Every figure the report draws for the results folder, by scenario and title."""
    results = load_results(results_dir)
    runs = results.runs
    cells = summarize_cells(runs, figures.FIGURE_MEASURES, SummaryOptions(n_resamples=99))
    colours = figures.planner_colours(runs["planner"])
    drawn: dict[str, Figure] = {}
    for scenario in sorted(runs["scenario"].unique()):
        own = runs[runs["scenario"] == scenario]
        lanes = figures.detector_lanes(results_dir, own)
        for title, figure in figures.scenario_figures(cells[cells["scenario"] == scenario], own, colours, lanes).items():
            drawn[f"{scenario}: {title}"] = figure
        example = traces.scenario_example(results_dir, own, colours)
        if example.figure is not None:
            drawn[f"{scenario}: example"] = example.figure
    return drawn


@pytest.mark.parametrize("name", sorted(report_result_sets()))
def test_no_figure_text_leaves_its_figure_or_runs_into_a_title(name: str, tmp_path: Path) -> None:
    results = write_results(tmp_path / name, report_result_sets()[name])
    drawn = _report_figures(results)
    assert len(drawn) == 7  # 6 figures + the example traces
    problems = {title: text_problems(figure, figures.DPI) for title, figure in drawn.items()}
    assert {title: found for title, found in problems.items() if found} == {}
    for title, figure in drawn.items():
        assert figures.css_size(figure)[0] >= 600, title


def test_the_text_check_catches_a_clipped_title_and_a_label_on_a_title() -> None:
    figure = Figure(figsize=(4, 3), layout="constrained")
    figure.subplots().set_ylabel("label")
    figure.suptitle("a title far too long to fit into a figure four inches wide, cut on both sides")
    assert any("leaves the figure" in problem for problem in text_problems(figure))
    crowded = Figure(figsize=(4, 3))  # no layout engine: a title placed on the x label
    axis = crowded.subplots()
    axis.set_xlabel("x label")
    crowded.text(0.5, 0.02, "a note on the label", ha="center")
    axis.set_title("title")
    axis.title.set_position((0.5, -0.2))
    assert any("overlaps" in problem for problem in text_problems(crowded))
