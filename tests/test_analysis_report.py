"""The HTML report and its tables, built from a synthetic results folder with a planted effect."""

from __future__ import annotations

import json
import math
import re
from html import escape as html_escape
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.errors import ReportError
from matplotlib.colors import to_hex

from analysis.figures import (
    FIGURE_MEASURES, exposure_figure, planner_colours, planner_markers, scenario_figures, throughput_figure,
)
from analysis.findings import comparison_sentence, findings
from analysis.load import load_results, validate_runs
from analysis.paired import paired_comparisons
from analysis.report import build_report
from analysis.stats import SummaryOptions, summarize_cells
from analysis.synthetic import SyntheticSpec, synthetic_runs

SPEC = SyntheticSpec(
    densities=(600.0, 1200.0),
    seeds=tuple(range(8)),
    shifts={"ttc-double-quintic": {"tet_3s_s": -0.5}},
    failed=frozenset({("sumo", 1200.0, 3)}),
)
MEASURES = ("tet_3s_s", "min_ttc_s", "mission_success")
OPTIONS = SummaryOptions(n_resamples=999)
SECTIONS = ("outcome", "failures", "figures", "methods", "details")


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("report")
    results_dir = root / "results"
    results_dir.mkdir()
    synthetic_runs(SPEC).to_csv(results_dir / "summary.csv", index=False)
    html_path = build_report(results_dir, root / "out" / "report.html", "quintic", MEASURES, OPTIONS)
    return results_dir, html_path


def _from_json(value: object) -> float:
    if value is None:
        return math.nan
    if value in ("inf", "-inf"):
        return math.inf if value == "inf" else -math.inf
    return float(value)  # type: ignore[arg-type]


def test_report_is_self_contained_with_every_section(report: tuple[Path, Path]) -> None:
    _, html_path = report
    page = html_path.read_text(encoding="utf-8")
    for section in SECTIONS:
        assert f"id='{section}'" in page
    assert len(re.findall(r'src="data:image/png;base64,', page)) == 6  # no per-step tables: no example figure
    assert "No example traces: the results folder has no per-step tables of these runs" in page
    assert not re.search(r'src="(?!data:)', page)  # no external asset; run folders are linked (href)
    assert "SimulationError: synthetic failure" in page
    assert page.index("class='answer'") < page.index("id='outcome'")  # the answer comes first


def test_summary_json_equals_recomputed_statistics(report: tuple[Path, Path]) -> None:
    results_dir, html_path = report
    document = json.loads((html_path.parent / "summary.json").read_text(encoding="utf-8"))
    runs = load_results(results_dir).runs
    cells = summarize_cells(runs, MEASURES, OPTIONS)
    paired = paired_comparisons(runs, MEASURES, "quintic")
    json_cells = pd.DataFrame(document["cells"])
    for measure in MEASURES:
        mine = cells[cells["measure"] == measure].reset_index(drop=True)
        theirs = json_cells[json_cells["measure"] == measure].reset_index(drop=True)
        for column in ("n", "n_failed", "mean", "sd", "ci_t_low", "ci_t_high", "ci_bca_low", "ci_bca_high", "n_needed"):
            np.testing.assert_array_equal(mine[column].to_numpy(float), theirs[column].map(_from_json).to_numpy(float))
    json_paired = pd.DataFrame(document["paired"])
    assert len(json_paired) == len(paired) == 2 * 2 * len(MEASURES)
    for column in ("mean_diff", "ci_low", "ci_high", "p_t", "p_t_holm", "p_wilcoxon_bh", "d_z", "n_unmatched"):
        np.testing.assert_array_equal(paired[column].to_numpy(float), json_paired[column].map(_from_json).to_numpy(float))
    assert document["n_failed"] == 1
    assert [row["seed"] for row in document["failed_runs"] if row["what"] == "run failed"] == [3]
    failed_missions = [row for row in document["failed_runs"] if row["what"] == "mission failed"]
    assert len(failed_missions) == int((runs["status"].eq("ok") & runs["mission_success"].lt(0.5)).sum())
    csv_cells = pd.read_csv(html_path.parent / "summary.csv")
    np.testing.assert_allclose(csv_cells["mean"].to_numpy(float), json_cells["mean"].map(_from_json).to_numpy(float), rtol=1e-12)


def test_planted_effect_becomes_a_finding_with_its_numbers(report: tuple[Path, Path]) -> None:
    results_dir, html_path = report
    document = json.loads((html_path.parent / "summary.json").read_text(encoding="utf-8"))
    paired = paired_comparisons(load_results(results_dir).runs, MEASURES, "quintic")
    row = paired[(paired["planner"] == "ttc-double-quintic") & (paired["measure"] == "tet_3s_s")
                 & (paired["density_veh_h_lane"] == 1200.0)].iloc[0]
    assert row["p_t_holm"] < 0.05
    expected = (f"At 1200 veh/h/lane (onramp, config default), ttc-double-quintic lowers TET@3s by "
                f"{abs(row['mean_diff']):.3g} s (95% CI of the reduction [{-row['ci_high']:.3g}, {-row['ci_low']:.3g}] s, "
                f"Holm-adjusted paired-t p = {row['p_t_holm']:.2g}")
    assert any(sentence.startswith(expected) for sentence in document["findings"])
    assert not any("sumo lowers TET@3s" in sentence or "sumo raises TET@3s" in sentence for sentence in document["findings"])
    assert expected.replace("'", "&#x27;") in html_path.read_text(encoding="utf-8")


def test_report_refuses_bad_input_before_writing(tmp_path: Path, report: tuple[Path, Path]) -> None:
    results_dir, _ = report
    with pytest.raises(ReportError, match="baseline planner 'bezier' not in the data"):
        build_report(results_dir, tmp_path / "a" / "report.html", "bezier", MEASURES, OPTIONS)
    assert not (tmp_path / "a").exists()
    with pytest.raises(ReportError, match="unknown measure"):
        build_report(results_dir, tmp_path / "b" / "report.html", "quintic", ("speed",), OPTIONS)


def test_served_equals_demanded_line_and_labels_with_units() -> None:
    runs = validate_runs(synthetic_runs(SPEC), Path("synthetic"))
    cells = summarize_cells(runs, ("throughput_veh_h", "tet_3s_s", "tit_3s_s2"), OPTIONS)
    colours = planner_colours(runs["planner"])
    axis = throughput_figure(cells, runs, colours).axes[0]
    served = next(line for line in axis.get_lines() if line.get_label() == "demanded (inserted) flow")
    ok = runs[runs["status"] == "ok"]
    expected = (ok["demanded"] * 3600 / ok["sim_s"]).groupby(ok["density_veh_h_lane"]).mean()
    np.testing.assert_allclose(served.get_ydata(), expected.to_numpy())
    assert axis.get_xlabel() == "demand [veh/h/lane]" and axis.get_ylabel() == "throughput, all lanes [veh/h]"
    labels = [a.get_ylabel() for a in exposure_figure(runs, colours).axes]
    assert labels == ["share of runs with TET@3s > 0", "TET@3s of exposed runs [s]"]


def test_planner_colours_are_stable_and_distinct() -> None:
    few = planner_colours(["quintic", "sumo"])
    many = planner_colours(["quintic", "sumo", "ttc-double-quintic", "alpha", "beta"])
    assert few["quintic"] == many["quintic"] and few["sumo"] == many["sumo"]
    assert len(set(many.values())) == len(many)


# --- `cosim report` on bad input: exit code 2 and one line on stderr naming what is missing ---------------

def _cli(arguments: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    from cosim.cli import main

    code = main(["report", *arguments])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _assert_one_line_error(code: int, out: str, err: str, *expected: str) -> None:
    assert code == 2 and out == ""
    assert err.endswith("\n") and err.count("\n") == 1 and err.startswith("cosim: error: "), err
    for text in expected:
        assert text in err, err


def test_cli_empty_foreign_and_missing_folders(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    _assert_one_line_error(*_cli([str(empty), "-o", str(tmp_path / "o1" / "r.html")], capsys),
                           str(empty), "is empty", "summary.parquet or summary.csv")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("not results")
    pd.DataFrame({"speed": [1.0, 2.0]}).to_csv(foreign / "data.csv", index=False)
    _assert_one_line_error(*_cli([str(foreign), "-o", str(tmp_path / "o2" / "r.html")], capsys),
                           str(foreign), "no summary table", "summary.parquet or summary.csv")
    _assert_one_line_error(*_cli([str(tmp_path / "nowhere")], capsys), "nowhere", "does not exist")
    assert not any((tmp_path / name).exists() for name in ("o1", "o2"))


def test_cli_table_missing_columns_and_foreign_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "results"
    folder.mkdir()
    synthetic_runs(SPEC).drop(columns=["min_ttc_s", "planner"]).to_csv(folder / "summary.csv", index=False)
    _assert_one_line_error(*_cli([str(folder), "-o", str(tmp_path / "o" / "r.html")], capsys),
                           "summary.csv", "missing column(s) planner, min_ttc_s")
    pd.DataFrame({"speed": [1.0], "flow": [2.0]}).to_csv(folder / "summary.csv", index=False)
    code, out, err = _cli([str(folder), "-o", str(tmp_path / "o" / "r.html")], capsys)
    _assert_one_line_error(code, out, err, "missing column(s) scenario, planner", "and 32 more", "cosim run-summary table")
    assert not (tmp_path / "o").exists()


def test_cli_baseline_and_measure_not_in_the_data(report: tuple[Path, Path], tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    results_dir, _ = report
    output = tmp_path / "o" / "r.html"
    _assert_one_line_error(*_cli([str(results_dir), "-o", str(output), "--baseline", "bezier"], capsys),
                           "baseline planner 'bezier' not in the data", "quintic, sumo, ttc-double-quintic")
    _assert_one_line_error(*_cli([str(results_dir), "-o", str(output), "--measures", "speed"], capsys),
                           "unknown measure(s) speed")
    assert not output.parent.exists()


# --- findings: every sentence carries computed values ------------------------------------------------------

def test_findings_separate_constant_differences_and_name_collisions() -> None:
    # noise_sd = 0: each planner's values are the baseline's plus its shift in every seed (a constant
    # difference up to rounding); the sumo shift puts one collision into every sumo run.
    spec = SyntheticSpec(densities=(800.0,), seeds=tuple(range(5)), noise_sd=0.0, no_conflict_share=0.0,
                         shifts={"ttc-double-quintic": {"max_lat_jerk_m_s3": 0.5}, "sumo": {"collisions": 1.0}})
    runs = validate_runs(synthetic_runs(spec), Path("synthetic"))
    measures = ("max_lat_jerk_m_s3", "min_gap_m")
    cells = summarize_cells(runs, measures, OPTIONS)
    paired = paired_comparisons(runs, measures, "quintic")
    sentences = findings(cells, paired, runs.iloc[:0], len(runs), runs=runs)
    assert sentences[0] == ("5 of 15 ok runs had at least one collision: sumo at 800 veh/h/lane, seed 0; sumo at 800 "
                            "veh/h/lane, seed 1; sumo at 800 veh/h/lane, seed 2; sumo at 800 veh/h/lane, seed 3; "
                            "sumo at 800 veh/h/lane, seed 4.")
    row = paired[(paired["planner"] == "ttc-double-quintic") & (paired["measure"] == "max_lat_jerk_m_s3")].iloc[0]
    assert row["note"] == "all differences equal" and row["mean_diff"] == pytest.approx(0.5)
    assert ("At 800 veh/h/lane (onramp, config default), ttc-double-quintic differs from quintic by the same amount "
            "in all 5 paired seeds: peak lateral jerk +0.5 m/s³") in " ".join(sentences)
    assert not any(s.startswith("At 800") and " raises " in s for s in sentences)  # no p-value sentence for it
    n_constant = int((paired["note"] == "all differences equal").sum())
    n_zero = int((paired["note"] == "all differences zero").sum())
    assert n_constant == 1 and n_zero == 3  # sumo's two measures and ttc's min gap equal the baseline's
    assert "0 of the 0 paired comparisons whose differences vary between seeds" in " ".join(sentences)
    assert f"{n_constant} have the same non-zero difference in every seed (no test) and {n_zero} no difference" in " ".join(sentences)
    assert "cannot give p below 2/2^5 = 0.0625" in " ".join(sentences)
    assert sentences[-2] == "None of the 15 runs failed."


def test_wilcoxon_disagreement_is_stated() -> None:
    row = pd.Series(dict(density_veh_h_lane=1000.0, scenario="ramp", config="default", planner="sumo",
                         baseline="quintic", measure="tet_3s_s", unit="s", mean_diff=-1.0, ci_low=-1.5, ci_high=-0.5,
                         p_t_holm=0.01, p_wilcoxon_holm=0.3, d_z=-2.0, n_pairs=6))
    sentence = comparison_sentence(row)
    assert "sumo lowers TET@3s by 1 s (95% CI of the reduction [0.5, 1.5] s" in sentence
    assert sentence.endswith("The Wilcoxon signed-rank test does not confirm it at 0.05.")
    assert "does not confirm" not in comparison_sentence(row.copy().replace({0.3: 0.01}))


# --- figures: one colour and marker per planner everywhere, labelled axes with units -----------------------

def test_every_figure_uses_the_planner_colours_and_unit_labels() -> None:
    spec = SyntheticSpec(planners=("quintic", "double-quintic", "ttc-double-quintic", "sumo"), seeds=tuple(range(5)))
    runs = validate_runs(synthetic_runs(spec), Path("synthetic"))
    cells = summarize_cells(runs, FIGURE_MEASURES, OPTIONS)
    colours = planner_colours(runs["planner"])
    markers = planner_markers(runs["planner"])
    assert len(set(colours.values())) == len(set(markers.values())) == 4
    for title, figure in scenario_figures(cells, runs, colours).items():
        seen: set[str] = set()
        for axis in figure.axes:
            assert axis.get_xlabel(), title  # every panel says what its x axis is
            # errorbar() labels its container, not its data line; step() and plot() label the line.
            labelled = [(str(c.get_label()), c.lines[0]) for c in axis.containers if hasattr(c, "lines")]
            labelled += [(str(line.get_label()), line) for line in axis.get_lines()]
            for planner, line in labelled:
                if planner in colours:
                    seen.add(planner)
                    assert to_hex(line.get_color()) == colours[planner], (title, planner)
                    if line.get_marker() not in ("None", "", None):
                        assert line.get_marker() == markers[planner], (title, planner)
            ticks = [label.get_text() for label in axis.get_xticklabels()]
            if set(ticks) == set(colours):  # box plots: one box per planner, coloured like its lines
                seen.update(ticks)
                faces = [to_hex(patch.get_facecolor()) for patch in axis.patches]
                assert faces == [colours[tick] for tick in ticks], title
        assert seen == set(colours), title
        assert figure.axes[0].get_ylabel(), title
        labels = [axis.get_ylabel() for axis in figure.axes] + [axis.get_xlabel() for axis in figure.axes]
        assert any("[" in label for label in labels), title  # every figure states units
    exposure = exposure_figure(runs, colours)
    assert [axis.get_ylabel() for axis in exposure.axes] == ["share of runs with TET@3s > 0", "TET@3s of exposed runs [s]"]
    assert all(axis.get_xlabel() == "demand [veh/h/lane]" for axis in exposure.axes)


def test_a_report_written_into_the_results_folder_leaves_its_tables_untouched(tmp_path: Path,
                                                                              report: tuple[Path, Path]) -> None:
    """``cosim report RES -o RES/report.html``: the sweep's summary.csv/parquet stay byte-identical; the
    report's own tables go to RES/report_tables/ (issue 16)."""
    import shutil
    results_dir = tmp_path / "results"
    shutil.copytree(report[0], results_dir)
    inputs = {path.name: path.read_bytes() for path in results_dir.iterdir() if path.is_file()}
    html = build_report(results_dir, results_dir / "report.html", "quintic", MEASURES, OPTIONS)
    assert html == results_dir / "report.html" and html.is_file()
    for name, content in inputs.items():
        assert (results_dir / name).read_bytes() == content, name
    assert (results_dir / "report_tables" / "summary.csv").is_file()
    assert (results_dir / "report_tables" / "outcome.csv").is_file()


def test_the_ttc_and_gap_captions_count_contact_runs_and_name_those_without_a_collision(tmp_path: Path) -> None:
    """Issue 15: next to the figures, why a minimum TTC of 0 or a negative gap appears (outlines that
    overlapped, so a collision is counted) and which runs of the report have one without a collision."""
    from analysis.methods import contact_note

    runs = synthetic_runs(SPEC)
    ok = runs.index[runs["status"] == "ok"]
    with_collision, without = ok[0], ok[1]
    runs.loc[with_collision, ["min_ttc_s", "min_gap_m", "collisions"]] = [0.0, -1.2, 1.0]
    runs.loc[without, ["min_ttc_s", "min_gap_m", "collisions"]] = [0.0, 0.4, 0.0]
    named = runs.loc[without]
    name = f"{named['scenario']} {named['planner']} {named['density_veh_h_lane']:g} veh/h/lane seed {named['seed']}"
    note = contact_note(runs)
    assert f"2 of {len(ok)} ok runs" in note and "1 of them without a collision" in note and name in note
    assert "1 of " in contact_note(runs.drop(index=without)) and "has a minimum TTC of 0 s or a minimum gap ≤ 0, with a collision counted" in contact_note(runs.drop(index=without))
    assert "neither appears" in contact_note(runs.drop(index=[with_collision, without]))

    results_dir = tmp_path / "results"
    results_dir.mkdir()
    runs.to_csv(results_dir / "summary.csv", index=False)
    page = build_report(results_dir, tmp_path / "report.html", "quintic", MEASURES, OPTIONS).read_text("utf-8")
    captions = re.findall(r"<h4>(ECDF of minimum TTC|Minimum gap)</h4><img[^>]*><figcaption>(.*?)</figcaption>", page)
    assert [title for title, _ in captions] == ["ECDF of minimum TTC", "Minimum gap"]
    for _, caption in captions:
        assert "outlines" in caption and html_escape(name) in caption
    assert "lane frame from the vehicles" not in page  # the old explanation no longer applies
