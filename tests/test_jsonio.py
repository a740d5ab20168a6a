"""NaN is null in every JSON cosim writes (issue 16): one writer (cosim.jsonio) behind summary.json, run.json,
resolved.json, the manifest, plan.json, the report's summary.json and the ``--json`` outputs."""

from __future__ import annotations

import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cosim.experiment.store import read_json, write_json
from cosim.jsonio import from_json, json_ready, json_text

REPO = Path(__file__).resolve().parents[1]


def _summary(min_ttc_s: float, seed: int) -> dict[str, object]:
    return {"scenario": "ramp", "planner": "quintic", "seed": seed, "status": "ok", "error": "",
            "min_ttc_s": min_ttc_s, "mission_time_s": np.float64("nan"), "tet_3s_s": np.float32(0.5),
            "collisions": np.int64(0), "sumo_collisions": [(1.0, "a", "b")]}


def test_a_summary_with_nan_is_written_as_null_and_read_back_as_nan(tmp_path: Path) -> None:
    path = write_json(tmp_path / "summary.json", _summary(math.nan, 1))
    text = path.read_text(encoding="utf-8")
    assert '"min_ttc_s": null' in text and '"mission_time_s": null' in text
    assert not re.search(r"nan|NaN", text, re.IGNORECASE)
    parsed = json.loads(text)
    assert parsed["min_ttc_s"] is None and parsed["collisions"] == 0 and parsed["tet_3s_s"] == 0.5
    back = read_json(path)
    assert math.isnan(back["min_ttc_s"]) and math.isnan(back["mission_time_s"]) and back["error"] == ""
    assert read_json(path, null=None)["min_ttc_s"] is None  # resolved.json: a null is "not set"


def test_pandas_reads_a_measure_with_nulls_as_a_float_column(tmp_path: Path) -> None:
    texts = [write_json(tmp_path / f"{seed}.json", _summary(value, seed)).read_text(encoding="utf-8")
             for seed, value in enumerate((math.nan, 1.5, math.nan))]
    table = pd.read_json(io.StringIO("[" + ",".join(texts) + "]"))
    assert table["min_ttc_s"].dtype == np.float64 and table["min_ttc_s"].isna().tolist() == [True, False, True]
    rows = pd.DataFrame([read_json(tmp_path / f"{seed}.json") for seed in range(3)])
    assert rows["min_ttc_s"].dtype == np.float64 and rows["mission_time_s"].dtype == np.float64


def test_infinities_stay_distinct_from_missing_values() -> None:
    payload = {"min_ttc_s": math.inf, "low": -math.inf, "missing": math.nan, "values": np.array([1.0, np.nan])}
    assert json_ready(payload) == {"min_ttc_s": "inf", "low": "-inf", "missing": None, "values": [1.0, None]}
    back = from_json(json.loads(json_text(payload)))
    assert back["min_ttc_s"] == math.inf and back["low"] == -math.inf and math.isnan(back["missing"])


def test_files_written_before_the_change_with_nan_strings_still_read(tmp_path: Path) -> None:
    path = tmp_path / "summary.json"
    path.write_text('{"min_ttc_s": "nan", "scenario": "ramp"}', encoding="utf-8")
    assert math.isnan(read_json(path)["min_ttc_s"]) and read_json(path)["scenario"] == "ramp"


def test_a_value_json_cannot_hold_is_an_error_not_a_non_standard_file() -> None:
    with pytest.raises(TypeError):
        json_text({"when": object()})


# json.dumps uses that write no cosim output file or stdout (quoting, hashing, the browser's protocol)
NOT_OUTPUT = {"cosim/experiment/authoring.py", "cosim/experiment/scenario.py",  # TOML strings
              "cosim/experiment/sweep.py", "analysis/browser.py"}


def test_every_json_output_goes_through_the_one_writer() -> None:
    """No module but cosim/jsonio.py turns data into JSON text itself (the allowed few use json.dumps for a
    TOML string, a run key's hash and browser messages, checked by their exact uses)."""
    offenders = []
    for path in sorted([*(REPO / "cosim").rglob("*.py"), *(REPO / "analysis").glob("*.py")]):
        name = path.relative_to(REPO).as_posix()
        if name == "cosim/jsonio.py" or name.startswith("cosim/analysis/"):
            continue
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"json\.dumps?\(", line) and name not in NOT_OUTPUT:
                offenders.append(f"{name}:{number}: {line.strip()}")
    assert not offenders, offenders
    sweep = (REPO / "cosim/experiment/sweep.py").read_text(encoding="utf-8")
    assert sweep.count("json.dumps(") == 1 and "hashlib.sha256(json.dumps(payload" in sweep
