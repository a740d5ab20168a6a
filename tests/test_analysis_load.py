"""Reading results folders: every bad input names what is missing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.errors import ReportError
from analysis.load import load_results, require_measures, require_planner
from analysis.synthetic import SyntheticSpec, synthetic_runs

SPEC = SyntheticSpec(seeds=(0, 1, 2), failed=frozenset({("sumo", 600.0, 1)}))


def _write(folder: Path, frame: pd.DataFrame, name: str = "summary.csv") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    if name.endswith(".parquet"):
        frame.to_parquet(folder / name)
    else:
        frame.to_csv(folder / name, index=False)
    return folder


def test_csv_and_parquet_load_the_same_runs_and_keep_failed_ones(tmp_path: Path) -> None:
    frame = synthetic_runs(SPEC)
    from_csv = load_results(_write(tmp_path / "csv", frame))
    from_parquet = load_results(_write(tmp_path / "parquet", frame, "summary.parquet"))
    assert len(from_csv.runs) == len(frame) == 27
    assert from_csv.failed[["planner", "density_veh_h_lane", "seed"]].values.tolist() == [["sumo", 600.0, 1]]
    assert "synthetic failure" in from_csv.failed["error"].iloc[0]
    assert len(from_csv.ok) == 26
    assert np.isinf(from_csv.runs["min_ttc_s"]).sum() == np.isinf(frame["min_ttc_s"]).sum() > 0
    pd.testing.assert_frame_equal(from_csv.runs, from_parquet.runs, check_dtype=False)


def test_parquet_is_preferred_when_both_tables_exist(tmp_path: Path) -> None:
    frame = synthetic_runs(SPEC)
    _write(tmp_path, frame.iloc[:5], "summary.csv")
    _write(tmp_path, frame, "summary.parquet")
    results = load_results(tmp_path)
    assert results.source.name == "summary.parquet" and len(results.runs) == len(frame)


def test_missing_and_empty_folders(tmp_path: Path) -> None:
    with pytest.raises(ReportError, match="does not exist"):
        load_results(tmp_path / "nowhere")
    with pytest.raises(ReportError, match="is empty"):
        load_results(tmp_path)
    (tmp_path / "runs.txt").write_text("x")
    with pytest.raises(ReportError, match="no summary table .*summary.parquet or summary.csv"):
        load_results(tmp_path)
    with pytest.raises(ReportError, match="is not a folder"):
        load_results(tmp_path / "runs.txt")


def test_missing_columns_are_named(tmp_path: Path) -> None:
    frame = synthetic_runs(SPEC).drop(columns=["min_ttc_s", "config"])
    with pytest.raises(ReportError, match="missing column\\(s\\) min_ttc_s, config"):
        load_results(_write(tmp_path, frame))


def test_bad_values_are_reported(tmp_path: Path) -> None:
    frame = synthetic_runs(SPEC)
    frame.loc[0, "status"] = "done"
    with pytest.raises(ReportError, match="status has value\\(s\\) \\['done'\\]"):
        load_results(_write(tmp_path / "status", frame))
    frame = synthetic_runs(SPEC).astype({"tet_3s_s": object})
    frame.loc[2, "tet_3s_s"] = "fast"
    with pytest.raises(ReportError, match="tet_3s_s has a non-numeric value 'fast'"):
        load_results(_write(tmp_path / "numeric", frame))
    frame = synthetic_runs(SPEC)
    with pytest.raises(ReportError, match="has no rows"):
        load_results(_write(tmp_path / "empty", frame.iloc[:0]))
    duplicated = pd.concat([frame, frame.iloc[[0]]])
    with pytest.raises(ReportError, match="more than one ok run for scenario=onramp"):
        load_results(_write(tmp_path / "duplicate", duplicated))
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "summary.parquet").write_bytes(b"not parquet")
    with pytest.raises(ReportError, match="cannot read the summary table"):
        load_results(tmp_path / "broken")


def test_empty_config_gets_the_default_label(tmp_path: Path) -> None:
    frame = synthetic_runs(SPEC)
    frame["config"] = ""
    results = load_results(_write(tmp_path, frame))
    assert set(results.runs["config"]) == {"default"}


def test_planner_and_measure_requirements(tmp_path: Path) -> None:
    results = load_results(_write(tmp_path, synthetic_runs(SPEC)))
    require_planner(results, "quintic")
    with pytest.raises(ReportError, match="baseline planner 'bezier' not in the data \\(planners: quintic, sumo, ttc-double-quintic\\)"):
        require_planner(results, "bezier")
    assert require_measures(["min_ttc_s"]) == ("min_ttc_s",)
    with pytest.raises(ReportError, match="unknown measure\\(s\\) ttc"):
        require_measures(["ttc"])
    with pytest.raises(ReportError, match="no measures"):
        require_measures([])
    assert issubclass(ReportError, ValueError)


def test_analysis_imports_only_the_schema_of_cosim() -> None:
    import subprocess
    import sys

    code = (
        "import sys, analysis.report, analysis.figures, analysis.paired, analysis.stats;"
        "print(sorted(m for m in sys.modules if m.startswith(('cosim', 'libsumo', 'traci', 'sumolib'))))"
    )
    output = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert output.strip() == "['cosim', 'cosim.jsonio', 'cosim.schema']"
