"""Writing results atomically: a file is first written beside its target, then renamed over it, so a
reader never sees a half-written result (POSIX rename is atomic within one file system)."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

import pandas as pd

from cosim.jsonio import from_json, json_text

EGO_STEPS_FILE = "ego_steps.parquet"
NEIGHBOUR_STEPS_FILE = "neighbour_steps.parquet"
SUMMARY_FILE = "summary.json"


def _atomic(target: Path, write: Callable[[Path], None]) -> Path:
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(handle)
    try:
        write(Path(temporary))
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return target


def write_json(target: str | Path, payload: Any) -> Path:
    """Write ``payload`` atomically as JSON (:func:`cosim.jsonio.json_text`: NaN as null, +-inf as "inf"/"-inf")."""
    text = json_text(payload)
    return _atomic(Path(target), lambda path: path.write_text(text, encoding="utf-8"))


def write_parquet(target: str | Path, table: pd.DataFrame) -> Path:
    return _atomic(Path(target), lambda path: table.to_parquet(path, index=False))


def read_json(source: str | Path, *, null: Any = math.nan) -> Any:
    """Read a file of :func:`write_json`: "inf"/"-inf" (and an older file's "nan") back to floats, null to
    ``null`` (NaN, as written; pass ``null=None`` for a file whose nulls mean "not set")."""
    return from_json(json.loads(Path(source).read_text(encoding="utf-8")), null=null)


__all__ = ["EGO_STEPS_FILE", "NEIGHBOUR_STEPS_FILE", "SUMMARY_FILE", "read_json", "write_json",
           "write_parquet"]
