"""CLI start-up: wall time of ``cosim --help`` over a bare ``python -c pass`` measured in the same run.

Usage: .venv/bin/python benchmarks/cli_startup.py [--repetitions 15] [--installed VENV/bin/cosim]

Each repetition starts both commands as fresh processes, alternating which goes first so that machine noise
hits both; one untimed warm-up of each first (the file cache). ``cosim --help`` is run as the console script
runs it (``from cosim.cli import main; main()``) from this checkout, or, with ``--installed``, as that console
script of an installed cosim (e.g. a wheel's venv) against that venv's ``python -c pass``. Printed: the median wall time of each,
their ratio and the median difference (what cosim adds to the interpreter's own start), the load average
before and after, and which heavy modules building the parser imports (none is expected). Issue 16's
target is ``cosim --help`` under 0.5 s; the figures are printed with whether it is met, never asserted.
Times are wall clock on a shared machine: compare the ratio and the difference, not absolute numbers
across runs.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TARGET_S = 0.5  # [s] issue 16: cosim --help
HEAVY = ("numpy", "pandas", "scipy", "cvxpy", "matplotlib", "libsumo", "traci", "sumolib", "pyarrow", "distributed")
BASELINE = [sys.executable, "-c", "pass"]
HELP = [sys.executable, "-c", "import sys; from cosim.cli import main; sys.exit(main(['--help']))"]


def wall_s(command: list[str]) -> float:
    started = time.perf_counter()
    subprocess.run(command, cwd=REPO, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - started


def heavy_imports() -> list[str]:
    code = ("import sys; import cosim.cli; cosim.cli.build_parser(); "
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True, capture_output=True, text=True)
    return done.stdout.split()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repetitions", type=int, default=15)
    parser.add_argument("--installed", type=Path, metavar="VENV/bin/cosim",
                        help="time this console script instead of the checkout")
    args = parser.parse_args()
    if args.installed is not None:
        global BASELINE, HELP
        BASELINE = [str(args.installed.parent / "python"), "-c", "pass"]
        HELP = [str(args.installed), "--help"]
    load_before = os.getloadavg()[0]
    wall_s(BASELINE), wall_s(HELP)  # warm-up
    baseline, cosim = [], []
    for repetition in range(args.repetitions):
        pair = [(baseline, BASELINE), (cosim, HELP)]
        for times, command in pair if repetition % 2 == 0 else reversed(pair):
            times.append(wall_s(command))
    load_after = os.getloadavg()[0]
    median_baseline, median_cosim = statistics.median(baseline), statistics.median(cosim)
    added = statistics.median(c - b for c, b in zip(cosim, baseline))
    print(f"{args.repetitions} repetitions; {os.cpu_count()} CPU(s), load average {load_before:.2f} before, "
          f"{load_after:.2f} after")
    print(f"python -c pass: median {median_baseline:.3f} s (min {min(baseline):.3f}, max {max(baseline):.3f})")
    print(f"cosim --help:   median {median_cosim:.3f} s (min {min(cosim):.3f}, max {max(cosim):.3f}); "
          f"target < {TARGET_S} s: {'met' if median_cosim < TARGET_S else 'NOT met'}")
    print(f"ratio cosim --help / python -c pass: {median_cosim / median_baseline:.1f}; "
          f"cosim adds {added:.3f} s (median of the paired differences)")
    if args.installed is not None:
        return
    heavy = heavy_imports()
    print(f"heavy modules imported by building the parser: {', '.join(heavy) if heavy else 'none'}")


if __name__ == "__main__":
    main()
