"""The outcome summary and the answers at the top of the report, on synthetic tables with known answers."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analysis.failures import failure_summary, failure_table, mission_end
from analysis.headline import headline
from analysis.load import validate_runs
from analysis.outcome import MEASURE_BY_COLUMN, mcnemar_exact, newcombe_paired, outcome_table, paired_values
from analysis.report import build_report
from analysis.stats import SummaryOptions
from analysis.synthetic import SyntheticSpec, SyntheticTrace, synthetic_ego_steps, synthetic_runs, write_ego_steps

OPTIONS = SummaryOptions(n_resamples=199)


def _runs_with_failures(failures: dict[str, int], seeds: int = 10, densities: tuple[float, ...] = (1000.0,)) -> pd.DataFrame:
    """Synthetic runs where planner p fails the mission in its first ``failures[p]`` seeds at every density."""
    spec = SyntheticSpec(planners=tuple(failures), densities=densities, seeds=tuple(range(seeds)))
    runs = validate_runs(synthetic_runs(spec), Path("synthetic"))
    runs["mission_success"] = [0.0 if seed < failures[planner] else 1.0
                               for planner, seed in zip(runs["planner"], runs["seed"])]
    return runs


def test_four_of_ten_failed_merges_against_none_are_named_with_their_numbers() -> None:
    runs = _runs_with_failures({"quintic": 4, "sumo": 0})
    table = outcome_table(runs, "quintic")
    row = table[(table["planner"] == "quintic") & (table["measure"] == "mission_success")].iloc[0]
    assert (row["k"], row["n"]) == (6, 10)
    low, high = stats.binomtest(6, 10).proportion_ci(method="wilson")
    assert (row["low"], row["high"]) == pytest.approx((low, high))
    assert (round(low, 2), round(high, 2)) == (0.31, 0.83)
    sumo = table[(table["planner"] == "sumo") & (table["measure"] == "mission_success")].iloc[0]
    assert sumo["diff"] == pytest.approx(0.4) and sumo["p"] == pytest.approx(0.125)  # 4 discordant pairs: 2 / 2^4
    sentence = headline(table)[0]["mission"]
    assert sentence.startswith("Most often: sumo, 10/10 runs (100%, 95% CI 72%–100%). "
                               "Then: quintic 6/10 runs (60%, 95% CI 31%–83%). How sure: no difference from quintic")
    assert "the largest is sumo +40 percentage points" in sentence
    assert "exact McNemar p = 0.12" in sentence and sentence.endswith("the data cannot tell.")


def test_ten_of_twenty_failed_merges_are_significant() -> None:
    runs = _runs_with_failures({"quintic": 10, "sumo": 0}, seeds=20)
    sentence = headline(outcome_table(runs, "quintic"))[0]["mission"]
    assert "quintic 10/20 runs (50%, 95% CI 30%–70%)" in sentence
    assert "How sure: significant after correction: sumo succeeded more often than quintic: +50 percentage points" in sentence
    assert f"exact McNemar p = {2 / 2**10:.2g}" in sentence


def test_pooled_over_densities_pairs_on_density_and_seed() -> None:
    runs = _runs_with_failures({"quintic": 2, "sumo": 0}, seeds=5, densities=(500.0, 1000.0))
    table = outcome_table(runs, "quintic")
    pooled = table[(table["density"] == "all") & (table["planner"] == "sumo") & (table["measure"] == "mission_success")]
    assert pooled.iloc[0]["n_pairs"] == 10 and pooled.iloc[0]["p"] == pytest.approx(2 / 2**4)
    assert headline(table)[0]["scope"].startswith("pooled over all densities")
    assert set(table["family"]) == {"pooled", "per density"}


def test_mcnemar_and_newcombe() -> None:
    planner = np.array([1, 1, 1, 1, 0, 1, 1, 0], dtype=float)
    baseline = np.array([0, 0, 0, 1, 0, 1, 1, 1], dtype=float)
    p_value, discordant = mcnemar_exact(planner, baseline)
    assert discordant == 4 and p_value == pytest.approx(stats.binomtest(3, 4).pvalue)
    low, high = newcombe_paired(planner, baseline)
    assert -1 <= low < 0.25 < high <= 1
    assert math.isnan(mcnemar_exact(baseline, baseline)[0])
    same_low, same_high = newcombe_paired(np.ones(10), np.ones(10))  # no difference: symmetric about 0
    wilson_low = stats.binomtest(10, 10).proportion_ci(method="wilson").low
    assert (same_low, same_high) == pytest.approx((wilson_low - 1, 1 - wilson_low))


def test_a_constant_difference_is_constant_not_p_zero() -> None:
    measure = MEASURE_BY_COLUMN["ego_time_loss_s"]
    result = paired_values(measure, pd.Series([3.0, 4.0, 5.0]), pd.Series([1.0, 2.0, 3.0]))
    assert math.isnan(result["p"]) and result["note"] == "constant: +2 in all 3 pairs"


def test_exposure_share_and_conditional_mean() -> None:
    spec = SyntheticSpec(planners=("quintic", "sumo"), densities=(1000.0,), seeds=tuple(range(4)))
    runs = validate_runs(synthetic_runs(spec), Path("synthetic"))
    runs["tet_3s_s"] = [0.0, 0.0, 2.0, 4.0, 0.0, 0.0, 0.0, 1.0]
    row = outcome_table(runs, "quintic").query("planner == 'quintic' and measure == 'tet_3s_s'").iloc[0]
    assert (row["k"], row["n"], row["estimate"], row["exposed_mean"]) == (2, 4, 0.5, 3.0)


def test_a_stopped_ego_is_explained_from_its_log(tmp_path: Path) -> None:
    steps = synthetic_ego_steps(SyntheticTrace(duration_s=30.0))
    steps.loc[steps["time_s"] >= 80.0, "speed_m_s"] = 0.0
    steps.loc[steps["time_s"] >= 80.0, "planner_state"] = "hold"
    steps.loc[(steps["time_s"] >= 75.0) & (steps["time_s"] < 76.0), "planner_state"] = "yield"
    end = mission_end(steps, sim_end_s=90.0)
    assert (end.ending, end.last_state, end.yield_steps) == ("stopped", "hold", 10)
    assert end.stopped_from_s == pytest.approx(80.0)
    runs = _runs_with_failures({"quintic": 1, "sumo": 0}, seeds=2)
    runs["sim_s"] = 90.0
    key = runs.loc[(runs["planner"] == "quintic") & (runs["seed"] == 0), "key"].iloc[0]
    write_ego_steps(tmp_path, key, steps)
    table = failure_table(runs, tmp_path, tmp_path / "report")
    assert list(table["key"]) == [key]
    assert table.iloc[0]["reason"].startswith("stopped on b lane 1 at ")
    assert "from t = 80.0 s to the end (90 s); controller state 'hold'" in table.iloc[0]["reason"]
    assert table.iloc[0]["folder"] == f"../runs/{key}"
    assert table.iloc[0]["animate"] == f"cosim animate {tmp_path / 'runs' / key} -o {key}.gif"
    assert failure_summary(table, runs).startswith(
        "1 of 4 ok runs did not accomplish the mission: quintic 1 of 2 (1 at 1000 veh/h/lane). 1 stopped and stood "
        "until the end of the run, last on b lane 1 at ")


def test_the_report_opens_with_the_answer(tmp_path: Path) -> None:
    runs = _runs_with_failures({"quintic": 4, "sumo": 0})
    (tmp_path / "results").mkdir()
    runs.to_csv(tmp_path / "results" / "summary.csv", index=False)
    html_path = build_report(tmp_path / "results", tmp_path / "report" / "report.html", "quintic", options=OPTIONS)
    page = html_path.read_text(encoding="utf-8")
    answer = page[page.index("class='answer'"):page.index("<nav>")]
    assert "Most often: sumo, 10/10" in answer and "quintic 6/10 runs (60%, 95% CI 31%–83%)" in answer
    assert "Conflicts (safety)" in answer
    assert ("4 of 20 ok runs did not accomplish the mission: quintic 4 of 10 (4 at 1000 veh/h/lane). "
            "4 have no per-step log. No run failed in the simulation.") in answer
    document = json.loads((html_path.parent / "summary.json").read_text(encoding="utf-8"))
    assert document["n_failed_missions"] == 4 and document["headline"][0]["baseline"] == "quintic"
    assert "<details>" in page and page.index("id='details'") > page.index("id='methods'")


def test_adequacy_uses_absolute_targets_for_continuous_measures_only() -> None:
    from analysis.adequacy import ABSOLUTE_PRECISION, adequacy_table
    from analysis.stats import seeds_needed

    cells = pd.DataFrame({"measure": ["min_ttc_s", "tet_3s_s", "mission_success"], "sd": [2.0, 1.0, 0.5],
                          "ci_t_low": [9.0, 0.0, 0.2], "ci_t_high": [11.0, 1.0, 0.8], "confidence_level": 0.95})
    table = adequacy_table(cells)
    assert list(table["measure"]) == ["min_ttc_s"]  # no adequacy for exposure measures or shares
    target = ABSOLUTE_PRECISION["min_ttc_s"]
    assert table.iloc[0]["seeds_needed"] == seeds_needed(2.0, 10.0, target / 10.0, 0.95)[0] == 64
    assert table.iloc[0]["half_width"] == 1.0


def test_no_wilson_interval_for_a_time_that_is_zero_in_every_run() -> None:
    from analysis.stats import summarize_cells

    runs = _runs_with_failures({"quintic": 2, "sumo": 0}, seeds=5)
    runs["tet_3s_s"] = 0.0
    cells = summarize_cells(runs, ("tet_3s_s", "mission_success"), OPTIONS)
    tet = cells[cells["measure"] == "tet_3s_s"]
    assert tet["ci_wilson_low"].isna().all() and tet["ci_wilson_high"].isna().all()
    success = cells[(cells["measure"] == "mission_success") & (cells["planner"] == "quintic")].iloc[0]
    assert (success["ci_wilson_low"], success["ci_wilson_high"]) == pytest.approx(
        tuple(stats.binomtest(3, 5).proportion_ci(method="wilson")))


def test_planners_are_named_together_only_when_every_shown_value_ties() -> None:
    spec = SyntheticSpec(planners=("quintic", "sumo", "ttc-double-quintic"), densities=(1000.0,), seeds=tuple(range(4)))
    runs = validate_runs(synthetic_runs(spec), Path("synthetic"))
    runs["tet_3s_s"] = [0.0, 0.0, 2.0, 4.0] + [0.0, 0.0, 1.0, 1.0] + [0.0, 0.0, 1.0, 1.0]
    sentence = headline(outcome_table(runs, "quintic"))[0]["conflicts"]
    assert sentence.startswith("Fewest: sumo and ttc-double-quintic, 2/4 runs with TTC below 3 s (50%, 95% CI "
                               "15%–85%), those 1 s below 3 s on average. Then: quintic 2/4 runs")


def test_min_pet_joins_the_summary_when_the_run_table_has_it(tmp_path: Path) -> None:
    runs = _runs_with_failures({"quintic": 0, "sumo": 0}, seeds=4)
    assert "min_pet_s" not in set(outcome_table(runs, "quintic")["measure"])  # older tables: no PET column
    runs["min_pet_s"] = [math.inf, 2.0, 1.0, math.inf, math.inf, 3.0, 2.0, 4.0]
    row = outcome_table(runs, "quintic").query("planner == 'quintic' and measure == 'min_pet_s'").iloc[0]
    assert row["estimate"] == pytest.approx((5.0 + 2.0 + 1.0 + 5.0) / 4)  # inf (no encounter) capped at 5 s
    (tmp_path / "results").mkdir()
    runs.to_csv(tmp_path / "results" / "summary.csv", index=False)
    page = build_report(tmp_path / "results", tmp_path / "out" / "report.html", "quintic", options=OPTIONS).read_text()
    assert "min PET (capped 5 s)" in page
