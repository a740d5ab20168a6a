"""Per-cell summaries of one measure: n, mean, SD, median, t and BCa bootstrap CIs, replication adequacy.

Rules (each is also written into the ``note`` column of the result whenever it applies):

* Non-finite values follow :func:`analysis.measures.prepare_values` (TTC capped, other infinities and
  NaN counted and left out).
* ``n == 0``: every statistic is NaN, note "no usable values". ``n == 1``: mean and median only.
* "All values equal" means equal up to rounding: a spread ``max - min <= 1e-9 * max |value|``
  (``EQUAL_RELATIVE_TOLERANCE``) (floating-point noise of logged values) counts as equal, and such a sample is treated as
  exactly constant (SD 0).
* t interval: ``mean +- t(1 - alpha/2, n - 1) * s / sqrt(n)``; zero width when all values are equal.
* Wilson score interval, for shares of runs only (``mission_success`` and other ``share`` measures whose
  sample is binary: every value 0 or 1; never for a time that happens to be 0 in every run), with
  ``p = k / n`` and ``z = z(1 - alpha/2)``: ``(p + z^2/(2n) +- z sqrt(p(1 - p)/n + z^2/(4n^2))) /
  (1 + z^2/n)`` (``scipy.stats.binomtest(k, n).proportion_ci(method="wilson")``). Unlike the t interval it stays inside [0, 1] and keeps close to nominal coverage for
  shares near 0 or 1; NaN for non-binary samples.
* BCa bootstrap (``scipy.stats.bootstrap(method="BCa")``, resampling with a fresh
  ``numpy.random.default_rng(random_seed)`` per sample so the same input always gives the same interval):
  only for ``n >= 3`` values that are not all equal; all-equal samples get the zero-width interval
  ``[mean, mean]``; if BCa itself is undefined (scipy returns NaN, e.g. a nearly constant binary sample)
  the percentile interval from the same resamples is reported and ``bca_method`` says so.
* Replication adequacy: relative half-width ``h = (t half-width) / |mean|``. The number of seeds needed
  for ``h <= precision`` is the smallest ``n >= 2`` with ``t(1 - alpha/2, n - 1) * s / sqrt(n) <=
  precision * |mean|`` taking the sample SD ``s`` as the true SD (found by search upwards from the normal
  approximation ``n_z = ceil((z * s / (precision * |mean|))^2)``, which is a lower bound since t > z).
  Undefined (NaN, noted) when ``mean == 0`` with ``s > 0`` or when ``n < 2``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np
import pandas as pd
from scipy import stats

from .load import CELL_COLUMNS, STATUS_FAILED, STATUS_OK
from .measures import measure_unit, prepare_values

EQUAL_RELATIVE_TOLERANCE = 1e-9  # spread below this share of the largest magnitude counts as "all equal"


@dataclass(frozen=True)
class SummaryOptions:
    """Settings of every per-cell summary."""

    confidence_level: float = 0.95
    n_resamples: int = 9999  # bootstrap resamples
    random_seed: int = 12345  # seed of the bootstrap generator (fixed: same input -> same CI)
    precision: float = 0.05  # target relative CI half-width for replication adequacy


@dataclass(frozen=True)
class SampleSummary:
    """Summary of one sample of finite values (units are those of the measure)."""

    n: int
    mean: float
    sd: float
    median: float
    ci_t_low: float
    ci_t_high: float
    ci_bca_low: float
    ci_bca_high: float
    bca_method: str
    ci_wilson_low: float
    ci_wilson_high: float
    rel_half_width: float
    n_needed: float
    n_needed_z: float
    note: str


def all_equal(values: np.ndarray, scale: float | None = None) -> bool:
    """True when the spread of ``values`` is at most ``EQUAL_RELATIVE_TOLERANCE * scale``.

    ``scale`` defaults to the largest magnitude of ``values`` (pass the magnitude of the quantities a
    difference was taken of, so that rounding noise of differences near zero also counts as equal).
    """
    if values.size == 0:
        return True
    if scale is None:
        scale = float(np.max(np.abs(values)))
    return float(values.max() - values.min()) <= EQUAL_RELATIVE_TOLERANCE * scale


def wilson_interval(successes: int, n: int, confidence_level: float) -> tuple[float, float]:
    """Wilson score interval of a binomial share ``successes / n`` (NaN for ``n == 0``); see module rules."""
    if n == 0:
        return math.nan, math.nan
    interval = stats.binomtest(int(successes), int(n)).proportion_ci(confidence_level, method="wilson")
    return max(0.0, float(interval.low)), min(1.0, float(interval.high))


def t_interval(values: np.ndarray, confidence_level: float) -> tuple[float, float]:
    """Two-sided t confidence interval of the mean (NaN for fewer than two values)."""
    n = values.size
    if n < 2:
        return math.nan, math.nan
    mean = float(values.mean())
    half = float(stats.t.ppf(0.5 + confidence_level / 2, n - 1) * values.std(ddof=1) / math.sqrt(n))
    return mean - half, mean + half


def seeds_needed(sd: float, mean: float, precision: float, confidence_level: float) -> tuple[float, float]:
    """(t-based, z-based) number of seeds for relative CI half-width ``precision`` (see module rules).

    Returns NaN for both when the relative precision is undefined (``mean == 0`` and ``sd > 0``).
    """
    if not (math.isfinite(sd) and math.isfinite(mean)):
        return math.nan, math.nan
    if sd == 0:
        return 2.0, 2.0
    if mean == 0:
        return math.nan, math.nan
    target = precision * abs(mean)
    z = float(stats.norm.ppf(0.5 + confidence_level / 2))
    n_z = max(2, math.ceil((z * sd / target) ** 2))

    def reaches(n: int) -> bool:
        return float(stats.t.ppf(0.5 + confidence_level / 2, n - 1)) * sd / math.sqrt(n) <= target

    low, high = n_z, n_z
    while not reaches(high):  # grow a bracket, then bisect for the smallest n that reaches the target
        low, high = high + 1, 2 * high
    while low < high:
        middle = (low + high) // 2
        if reaches(middle):
            high = middle
        else:
            low = middle + 1
    return float(high), float(n_z)


def bootstrap_interval(values: np.ndarray, options: SummaryOptions) -> tuple[float, float, str]:
    """BCa interval of the mean (percentile fallback when BCa is undefined); see module rules."""
    if values.size < 3:
        return math.nan, math.nan, "none (n < 3)"
    if np.all(values == values[0]):
        return float(values[0]), float(values[0]), "degenerate (all values equal)"
    common = dict(
        confidence_level=options.confidence_level,
        n_resamples=options.n_resamples,
        vectorized=True,
        axis=-1,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy warns on degenerate BCa; we detect NaN and fall back
        result = stats.bootstrap(
            (values,), np.mean, method="BCa", rng=np.random.default_rng(options.random_seed), **common
        )
        low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
        if math.isfinite(low) and math.isfinite(high):
            return low, high, "BCa"
        result = stats.bootstrap(
            (values,), np.mean, method="percentile", rng=np.random.default_rng(options.random_seed), **common
        )
    return float(result.confidence_interval.low), float(result.confidence_interval.high), "percentile (BCa undefined)"


def summarize_sample(values: np.ndarray, options: SummaryOptions = SummaryOptions()) -> SampleSummary:
    """Summary of a sample of finite values (callers apply the non-finite rule first)."""
    values = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError("summarize_sample needs finite values; apply analysis.measures.prepare_values first")
    n = values.size
    notes: list[str] = []
    if n == 0:
        nan = math.nan
        return SampleSummary(0, nan, nan, nan, nan, nan, nan, nan, "none (n = 0)", nan, nan, nan, nan, nan, "no usable values")
    if all_equal(values):
        values = np.full(n, values[0])
    binary = bool(np.all((values == 0) | (values == 1)))
    ci_wilson_low, ci_wilson_high = (
        wilson_interval(int(values.sum()), n, options.confidence_level) if binary else (math.nan, math.nan)
    )
    mean = float(values.mean())
    median = float(np.median(values))
    sd = float(values.std(ddof=1)) if n >= 2 else math.nan
    if n < 2:
        notes.append("n < 2: no SD, CI or replication estimate")
    elif sd == 0:
        notes.append("all values equal: zero-width CIs")
    ci_t_low, ci_t_high = t_interval(values, options.confidence_level)
    ci_bca_low, ci_bca_high, bca_method = bootstrap_interval(values, options)
    if n == 2:
        notes.append("n < 3: no bootstrap CI")
    rel_half_width = math.nan
    n_needed = n_needed_z = math.nan
    if n >= 2:
        half = (ci_t_high - ci_t_low) / 2
        if mean != 0:
            rel_half_width = half / abs(mean)
        elif half == 0:
            rel_half_width = 0.0
        n_needed, n_needed_z = seeds_needed(sd, mean, options.precision, options.confidence_level)
        if math.isnan(n_needed):
            notes.append("mean is zero: relative precision undefined")
    return SampleSummary(
        n, mean, sd, median, ci_t_low, ci_t_high, ci_bca_low, ci_bca_high, bca_method, ci_wilson_low, ci_wilson_high,
        rel_half_width, n_needed, n_needed_z, "; ".join(notes),
    )


def summarize_cells(
    runs: pd.DataFrame, measures: Sequence[str], options: SummaryOptions = SummaryOptions()
) -> pd.DataFrame:
    """One row per cell (scenario x density x planner x config) and measure.

    ``runs`` holds all runs (ok and failed, as from :func:`analysis.load.load_results`); statistics use
    the ok rows; ``n_runs``, ``n_ok`` and ``n_failed`` count rows of the cell. ``n`` is the number of
    values used after the non-finite rule (``n_ok = n + n_missing + n_infinite``).
    """
    rows: list[dict[str, object]] = []
    for cell, group in runs.groupby(list(CELL_COLUMNS), sort=True):
        ok = group[group["status"] == STATUS_OK]
        for measure in measures:
            prepared = prepare_values(measure, ok[measure].to_numpy(dtype=float))
            summary = summarize_sample(prepared.values[prepared.usable], options)
            if measure_unit(measure) != "share":  # a Wilson interval is for shares of runs, not a 0/1 time
                summary = replace(summary, ci_wilson_low=math.nan, ci_wilson_high=math.nan)
            row: dict[str, object] = dict(zip(CELL_COLUMNS, cell))
            row.update(
                measure=measure,
                unit=measure_unit(measure),
                n_runs=len(group),
                n_ok=len(ok),
                n_failed=int((group["status"] == STATUS_FAILED).sum()),
                n_missing=prepared.n_missing,
                n_capped=prepared.n_capped,
                n_infinite=prepared.n_infinite,
            )
            row.update(asdict(summary))
            row.update(
                confidence_level=options.confidence_level,
                precision=options.precision,
                rule=prepared.rule,
            )
            rows.append(row)
    return pd.DataFrame(rows)
