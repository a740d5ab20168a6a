"""A view of a style sweep's results in which every configuration is a "planner", so that ``cosim report``
pairs the styles with each other on common seeds (its paired statistics match planners within a
configuration; a style sweep varies the configuration at one planner).

Usage: python scripts/style_pairs.py RESULTS_DIR VIEW_DIR
       cosim report VIEW_DIR --baseline adaptive

VIEW_DIR gets ``summary.parquet`` and ``summary.csv`` with ``planner`` = the run's configuration (the style)
and ``config`` = the planner's name, and ``runs`` as a link to RESULTS_DIR/runs (the report reads the per-run
tables from there by key). Nothing in RESULTS_DIR changes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    source, view = Path(argv[0]).resolve(), Path(argv[1])
    table = pd.read_parquet(source / "summary.parquet")
    if table["planner"].nunique() != 1:
        print(f"expected one planner in {source}, got {sorted(table['planner'].unique())}", file=sys.stderr)
        return 2
    view.mkdir(parents=True, exist_ok=True)
    relabelled = table.assign(planner=table["config"].astype(str), config=table["planner"].astype(str))
    relabelled.to_parquet(view / "summary.parquet", index=False)
    relabelled.to_csv(view / "summary.csv", index=False)
    runs = view / "runs"
    if not runs.exists():
        runs.symlink_to(source / "runs", target_is_directory=True)
    print(f"{len(relabelled)} runs, styles {sorted(relabelled['planner'].unique())}: {view}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
