"""Paired comparisons against a baseline and the multiple-comparison adjustments."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analysis.errors import ReportError
from analysis.load import validate_runs
from analysis.multiplicity import benjamini_hochberg_adjust, holm_adjust
from analysis.paired import compare_pair, paired_comparisons, rank_biserial
from analysis.synthetic import SyntheticSpec, synthetic_runs

MEASURE = "max_lat_jerk_m_s3"  # base 5 + load, scale 0.5, never clipped by the generator


def _runs(spec: SyntheticSpec) -> pd.DataFrame:
    return validate_runs(synthetic_runs(spec), Path("synthetic"))


def test_paired_test_detects_a_small_consistent_effect_that_welch_misses() -> None:
    paired_hits = welch_hits = 0
    replicates = 30
    for replicate in range(replicates):
        spec = SyntheticSpec(
            planners=("quintic", "ttc-double-quintic"), densities=(1200.0,), seeds=tuple(range(20)),
            shifts={"ttc-double-quintic": {MEASURE: -0.1}}, seed_sd=8.0, noise_sd=0.1, random_seed=replicate,
        )
        runs = _runs(spec)
        row = paired_comparisons(runs, [MEASURE], baseline="quintic").iloc[0]
        planner = runs.loc[runs["planner"] == "ttc-double-quintic", MEASURE]
        baseline = runs.loc[runs["planner"] == "quintic", MEASURE]
        welch = stats.ttest_ind(planner, baseline, equal_var=False).pvalue
        paired_hits += row["p_t"] < 0.01 and row["p_wilcoxon"] < 0.01 and row["ci_high"] < 0
        welch_hits += welch < 0.05
    assert paired_hits >= 0.95 * replicates
    assert welch_hits <= 0.2 * replicates


def test_paired_statistics_match_scipy_and_hand_formulas() -> None:
    seeds = pd.Index(range(8), name="seed")
    baseline = pd.Series([3.0, 5.0, 2.0, 8.0, 6.0, 4.0, 7.0, 5.5], index=seeds)
    planner = pd.Series([2.5, 4.0, 2.2, 7.1, 5.0, 3.9, 6.0, 4.0], index=seeds)
    row = compare_pair(planner, baseline, MEASURE, 0.95)
    differences = (planner - baseline).to_numpy()
    reference = stats.ttest_rel(planner, baseline)
    interval = reference.confidence_interval(0.95)
    assert row["p_t"] == pytest.approx(reference.pvalue)
    assert (row["ci_low"], row["ci_high"]) == pytest.approx((interval.low, interval.high))
    assert row["p_wilcoxon"] == pytest.approx(stats.wilcoxon(differences).pvalue)
    assert row["d_z"] == pytest.approx(differences.mean() / differences.std(ddof=1))
    assert row["mean_diff"] == pytest.approx(differences.mean())


def test_rank_biserial_hand_example() -> None:
    # non-zero |d| = 1, 2, 3 get ranks 1, 2, 3; R+ = 1 + 3 = 4, R- = 2 -> (4 - 2) / 6 = 1/3
    assert rank_biserial(np.array([1.0, -2.0, 3.0, 0.0])) == pytest.approx(1 / 3)
    assert rank_biserial(np.array([-1.0, -2.0])) == -1.0


def test_degenerate_differences_follow_the_stated_rules() -> None:
    seeds = pd.Index(range(5), name="seed")
    values = pd.Series([1.0, 2.0, 3.0, 4.0, 5.0], index=seeds)
    zero = compare_pair(values, values, MEASURE, 0.95)
    assert (zero["p_t"], zero["p_wilcoxon"], zero["d_z"], zero["rank_biserial"]) == (1.0, 1.0, 0.0, 0.0)
    assert "all differences zero" in zero["note"]
    shifted = compare_pair(values + 0.5, values, MEASURE, 0.95)
    assert math.isnan(shifted["p_t"]) and shifted["d_z"] == math.inf  # a constant difference: no test, not p = 0
    assert (shifted["ci_low"], shifted["ci_high"]) == (0.5, 0.5)
    assert "all differences equal" in shifted["note"]


def test_infinite_ttc_on_both_sides_pairs_as_zero_difference() -> None:
    seeds = pd.Index(range(4), name="seed")
    planner = pd.Series([np.inf, 2.0, 3.0, np.inf], index=seeds)
    baseline = pd.Series([np.inf, 1.0, 2.0, 4.0], index=seeds)
    row = compare_pair(planner, baseline, "min_ttc_s", 0.95)
    assert row["n_pairs"] == 4
    assert row["mean_diff"] == pytest.approx((0.0 + 1.0 + 1.0 + 6.0) / 4)  # inf capped at 10 s


def test_unmatched_seeds_are_dropped_and_counted() -> None:
    spec = SyntheticSpec(
        planners=("quintic", "sumo"), densities=(600.0,), seeds=tuple(range(10)),
        failed=frozenset({("quintic", 600.0, 5), ("sumo", 600.0, 3)}),
    )
    row = paired_comparisons(_runs(spec), [MEASURE], baseline="quintic").iloc[0]
    assert (row["n_pairs"], row["n_unmatched"], row["unmatched_seeds"]) == (8, 2, "3 5")
    assert (row["n_planner_ok"], row["n_baseline_ok"]) == (9, 9)


def test_table_adjustments_are_holm_and_bh_over_the_whole_table() -> None:
    spec = SyntheticSpec(seeds=tuple(range(8)), shifts={"ttc-double-quintic": {MEASURE: -0.3}})
    table = paired_comparisons(_runs(spec), [MEASURE, "tet_3s_s"], baseline="quintic")
    assert len(table) == 2 * 3 * 2  # planners x densities x measures
    assert (table["family_size"] == len(table)).all()
    np.testing.assert_allclose(table["p_t_holm"], holm_adjust(table["p_t"].to_numpy()))
    np.testing.assert_allclose(table["p_wilcoxon_bh"], benjamini_hochberg_adjust(table["p_wilcoxon"].to_numpy()))
    assert "Holm" in table["correction"].iloc[0] and "Benjamini-Hochberg" in table["correction"].iloc[0]


def test_missing_baseline_raises_report_error() -> None:
    with pytest.raises(ReportError, match="'bezier' not in the data"):
        paired_comparisons(_runs(SyntheticSpec(seeds=(0, 1))), [MEASURE], baseline="bezier")


def test_holm_and_bh_against_hand_computation() -> None:
    p_values = np.array([0.01, 0.04, 0.03, 0.005])
    # Holm: sorted 0.005, 0.01, 0.03, 0.04 -> 4*0.005=0.02, 3*0.01=0.03, 2*0.03=0.06, 1*0.04=0.04 -> cummax 0.06
    np.testing.assert_allclose(holm_adjust(p_values), [0.03, 0.06, 0.06, 0.02])
    # BH: 0.005*4/1=0.02, 0.01*4/2=0.02, 0.03*4/3=0.04, 0.04*4/4=0.04 -> running min from the top
    np.testing.assert_allclose(benjamini_hochberg_adjust(p_values), [0.02, 0.04, 0.04, 0.02])
    np.testing.assert_allclose(holm_adjust(np.array([0.5, 0.6])), [1.0, 1.0])


def test_adjustments_skip_nan_and_bh_agrees_with_scipy() -> None:
    p_values = np.random.default_rng(1).uniform(0, 0.2, 25)
    np.testing.assert_allclose(benjamini_hochberg_adjust(p_values), stats.false_discovery_control(p_values))
    with_nan = np.array([0.01, np.nan, 0.04])
    adjusted = holm_adjust(with_nan)
    assert math.isnan(adjusted[1])
    np.testing.assert_allclose(adjusted[[0, 2]], holm_adjust(np.array([0.01, 0.04])))
    with pytest.raises(ValueError):
        holm_adjust(np.array([1.5]))


def test_differences_equal_up_to_rounding_are_a_constant_difference_not_a_huge_effect() -> None:
    # Logged values whose differences agree to ~1e-16 (as in deterministic low-density runs) must not give
    # d_z ~ 1e16 and p ~ 1e-64: they follow the constant-difference rule.
    seeds = pd.Index(range(5), name="seed")
    baseline = pd.Series([1.1, 2.2, 3.3, 4.4, 5.5], index=seeds)
    planner = baseline + 0.7
    assert (planner - baseline).std() > 0  # float rounding makes the raw differences unequal
    row = compare_pair(planner, baseline, MEASURE, 0.95)
    assert row["note"] == "all differences equal"
    assert math.isnan(row["p_t"]) and (row["d_z"], row["sd_diff"]) == (math.inf, 0.0)
    assert row["mean_diff"] == pytest.approx(0.7, rel=1e-12)
    noise_only = compare_pair(baseline + 1e-15, baseline, MEASURE, 0.95)
    assert noise_only["note"] == "all differences zero" and noise_only["mean_diff"] == 0.0 and noise_only["p_t"] == 1.0
