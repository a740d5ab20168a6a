"""The one way cosim writes JSON (summary.json, run.json, resolved.json, the manifest, plan.json, the report's
summary.json and every ``--json`` output) and reads its own JSON back.

JSON has no NaN or infinity: NaN is written as ``null`` (so pandas reads a measure column as float, and a
missing measure looks the same in every file), +-inf as the strings ``"inf"``/``"-inf"`` (an infinite TTC
means "no encounter", which is not missing). numpy scalars and arrays become Python numbers and lists.
Standard library only: :mod:`analysis` imports this and the schema, nothing else of cosim.
"""

from __future__ import annotations

import json
import math
from typing import Any

INFINITIES = {"inf": math.inf, "-inf": -math.inf}


def json_ready(value: Any) -> Any:
    """``value`` with NaN -> None, +-inf -> "inf"/"-inf", numpy values -> Python ones, tuples -> lists and
    dictionary keys -> strings, ready for ``json.dumps(..., allow_nan=False)``."""
    if hasattr(value, "tolist") and not isinstance(value, (list, dict, str)):
        value = value.tolist()  # a numpy scalar (a Python number) or array (a list)
    if isinstance(value, float):
        if math.isnan(value):
            return None
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return value
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value


def json_text(payload: Any, *, indent: int | None = 2) -> str:
    """``payload`` as JSON text (see :func:`json_ready`), ending in a newline; a value JSON cannot hold raises
    TypeError/ValueError instead of writing non-standard JSON."""
    return json.dumps(json_ready(payload), indent=indent, allow_nan=False) + "\n"


def from_json(value: Any, *, null: Any = math.nan) -> Any:
    """The inverse of :func:`json_ready` on parsed JSON: "inf"/"-inf" (and the "nan" older files wrote) back to
    floats, and ``null`` to ``null`` (NaN by default: in measures and run records a null is a NaN; pass
    ``null=None`` where a null means "not set", as in ``resolved.json``)."""
    if isinstance(value, str):
        if value in INFINITIES:
            return INFINITIES[value]
        return math.nan if value == "nan" else value
    if value is None:
        return null
    if isinstance(value, dict):
        return {k: from_json(v, null=null) for k, v in value.items()}
    if isinstance(value, list):
        return [from_json(v, null=null) for v in value]
    return value


__all__ = ["from_json", "json_ready", "json_text"]
