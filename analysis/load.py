"""Read and validate a results folder: one summary row per run (``cosim.schema.RUN_SUMMARY_COLUMNS``).

The folder holds ``summary.parquet`` or ``summary.csv`` (Parquet is preferred when both exist). Failed
runs stay in the table (``status == "failed"`` with ``error``); statistics use ``status == "ok"`` rows
only and count the failed ones per cell.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from cosim.schema import RUN_SUMMARY_COLUMNS

from .errors import ReportError
from .measures import MEASURE_COLUMNS, OPTIONAL_MEASURE_COLUMNS

SUMMARY_FILE_NAMES: tuple[str, ...] = ("summary.parquet", "summary.csv")
EXTRA_COLUMNS: tuple[str, ...] = ("key", "config")
REQUIRED_COLUMNS: tuple[str, ...] = RUN_SUMMARY_COLUMNS + EXTRA_COLUMNS
CELL_COLUMNS: tuple[str, ...] = ("scenario", "density_veh_h_lane", "planner", "config")
"""One cell of the experiment grid: scenario x density x planner x config."""
STATUS_OK = "ok"
STATUS_FAILED = "failed"
DEFAULT_CONFIG = "default"  # label given to runs whose config column is empty
_NAMED_MISSING = 8  # missing columns named one by one in the error message


@dataclass(frozen=True)
class Results:
    """A validated results table and where it came from."""

    source: Path
    runs: pd.DataFrame

    @property
    def ok(self) -> pd.DataFrame:
        """Rows of successful runs (the only rows statistics use)."""
        return self.runs[self.runs["status"] == STATUS_OK]

    @property
    def failed(self) -> pd.DataFrame:
        """Failed runs: key, cell, seed and error, sorted by cell and seed."""
        columns = ["key", *CELL_COLUMNS, "seed", "error"]
        failed = self.runs.loc[self.runs["status"] == STATUS_FAILED, columns]
        return failed.sort_values([*CELL_COLUMNS, "seed"]).reset_index(drop=True)

    @property
    def planners(self) -> list[str]:
        """Planner names in the table, sorted."""
        return sorted(self.runs["planner"].unique())


def find_summary_table(results_dir: Path) -> Path:
    """Path of the summary table inside ``results_dir``; raises :class:`ReportError` if there is none."""
    if not results_dir.exists():
        raise ReportError(f"results folder {results_dir} does not exist")
    if not results_dir.is_dir():
        raise ReportError(f"results folder {results_dir} is not a folder")
    if not any(results_dir.iterdir()):
        raise ReportError(f"results folder {results_dir} is empty (expected {' or '.join(SUMMARY_FILE_NAMES)})")
    for name in SUMMARY_FILE_NAMES:
        candidate = results_dir / name
        if candidate.is_file():
            return candidate
    raise ReportError(f"results folder {results_dir} has no summary table (expected {' or '.join(SUMMARY_FILE_NAMES)})")


def read_table(path: Path) -> pd.DataFrame:
    """Read a Parquet or CSV table; unreadable files raise :class:`ReportError`."""
    try:
        if path.suffix == ".parquet":
            return pd.read_parquet(path)
        return pd.read_csv(path, keep_default_na=True)
    except (OSError, ValueError) as error:  # pyarrow and pandas parse errors derive from these
        raise ReportError(f"{path}: cannot read the summary table ({error})") from error


def _text(column: pd.Series, empty: str) -> pd.Series:
    """A column as str with missing values replaced by ``empty`` (CSV reads empty text as float NaN)."""
    return column.astype(object).where(column.notna(), empty).astype(str)


def validate_runs(frame: pd.DataFrame, source: Path) -> pd.DataFrame:
    """Check columns and values of a results table and return a normalised copy.

    Normalisation: measure columns (and the optional ones of ``OPTIONAL_MEASURE_COLUMNS`` present) become float (``"inf"`` strings parse to inf), ``seed`` int,
    ``density_veh_h_lane`` float, ``scenario``/``planner``/``config``/``status``/``key`` str (an empty
    config becomes ``DEFAULT_CONFIG``).
    """
    missing = [column for column in REQUIRED_COLUMNS if column not in frame.columns]
    if missing:
        named = ", ".join(missing[:_NAMED_MISSING])
        more = f" and {len(missing) - _NAMED_MISSING} more" if len(missing) > _NAMED_MISSING else ""
        hint = "; is it a cosim run-summary table (cosim.schema.RUN_SUMMARY_COLUMNS)?" if more else ""
        raise ReportError(f"{source}: missing column(s) {named}{more}{hint}")
    if frame.empty:
        raise ReportError(f"{source}: the summary table has no rows")
    runs = frame.copy()
    for column in ("scenario", "planner", "status", "key"):
        if runs[column].isna().any():
            raise ReportError(f"{source}: column {column} has empty values")
        runs[column] = runs[column].astype(str)
    runs["config"] = _text(runs["config"], DEFAULT_CONFIG).replace("", DEFAULT_CONFIG)
    runs["error"] = _text(runs["error"], "")
    bad_status = sorted(set(runs["status"]) - {STATUS_OK, STATUS_FAILED})
    if bad_status:
        raise ReportError(f"{source}: column status has value(s) {bad_status}; expected 'ok' or 'failed'")
    optional = [column for column in OPTIONAL_MEASURE_COLUMNS if column in runs.columns]
    for column in ("density_veh_h_lane", "seed", "wall_s", "sim_s", *MEASURE_COLUMNS, *optional):
        numeric = pd.to_numeric(runs[column], errors="coerce")
        not_numeric = numeric.isna() & runs[column].notna()
        if not_numeric.any():
            example = runs.loc[not_numeric, column].iloc[0]
            raise ReportError(f"{source}: column {column} has a non-numeric value {example!r}")
        runs[column] = numeric.astype(float)
    for column in ("density_veh_h_lane", "seed"):
        if runs[column].isna().any():
            raise ReportError(f"{source}: column {column} has empty values")
    runs["seed"] = runs["seed"].astype(int)
    ok = runs[runs["status"] == STATUS_OK]
    duplicated = ok.duplicated([*CELL_COLUMNS, "seed"], keep=False)
    if duplicated.any():
        first = ok.loc[duplicated].iloc[0]
        cell = ", ".join(f"{column}={first[column]}" for column in (*CELL_COLUMNS, "seed"))
        raise ReportError(f"{source}: more than one ok run for {cell}")
    return runs.reset_index(drop=True)


def load_results(results_dir: str | Path) -> Results:
    """Find, read and validate the summary table of a results folder."""
    folder = Path(results_dir)
    path = find_summary_table(folder)
    return Results(source=path, runs=validate_runs(read_table(path), path))


def require_planner(results: Results, planner: str) -> None:
    """Raise :class:`ReportError` if ``planner`` (e.g. the baseline) has no runs in ``results``."""
    if planner not in set(results.runs["planner"]):
        raise ReportError(
            f"{results.source}: baseline planner {planner!r} not in the data (planners: {', '.join(results.planners)})"
        )


def require_measures(measures: Iterable[str]) -> Sequence[str]:
    """Check that every requested measure is a known per-run measure column; return them as a tuple."""
    requested = tuple(measures)
    if not requested:
        raise ReportError("no measures requested")
    unknown = [measure for measure in requested if measure not in MEASURE_COLUMNS]
    if unknown:
        raise ReportError(f"unknown measure(s) {', '.join(unknown)}; expected columns of cosim.schema run summaries")
    return requested
