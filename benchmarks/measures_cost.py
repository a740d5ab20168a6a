"""Cost of a run's measures as a share of the run: ``summarise_run`` on its stored tables vs ``wall_s``.

Usage: python benchmarks/measures_cost.py [--scenario ramp] [--density 1200] [--planner ttc-double-quintic]
       [--seed 1] [--duration S] [--repeats 5] [--out DIR]

Runs one closed-loop simulation (default: the ramp at 1200 veh/h/lane, the scenario's duration), reads
its stored tables and run.json back (``cosim.experiment.run_summary.read_run``) and times
``summarise_run`` on them (median of ``--repeats`` after one warm-up call; reading the Parquet files is
not included). Prints that time, the run's wall time (``wall_s`` of its summary, which includes SUMO, the
controller and the runner's own summary) and the share. Target (issue 15): under 2%. Never asserted.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from cosim.experiment.run_summary import read_run, summarise_run
from cosim.experiment.runner import RunSpec, run

TARGET_SHARE = 0.02  # [-] measures should cost less than this share of a run's wall time (issue 15)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="ramp")
    parser.add_argument("--density", type=float, default=1200.0, help="[veh/h/lane]")
    parser.add_argument("--planner", default="ttc-double-quintic")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--duration", type=float, default=None, help="[s] default: the scenario's")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", default=None, help="run folder to keep (default: a temporary one)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="measures_cost_") as scratch:
        folder = Path(args.out) if args.out else Path(scratch) / "run"
        summary = run(RunSpec(args.scenario, planner=args.planner, density_veh_h_lane=args.density,
                              seed=args.seed, duration_s=args.duration), folder).summary
        ego, neighbours, events = read_run(folder)
    if summary["status"] != "ok":
        print(f"run failed: {summary['error']}")
        return
    summarise_run(ego, neighbours, events)  # warm-up (imports, caches)
    timings = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        summarise_run(ego, neighbours, events)
        timings.append(time.perf_counter() - start)
    measures_s, wall_s = statistics.median(timings), float(summary["wall_s"])
    share = measures_s / wall_s
    print(f"{args.scenario} at {args.density:g} veh/h/lane, {args.planner}, seed {args.seed}: "
          f"{summary['sim_s']:g} s simulated, {len(ego)} ego steps, {len(neighbours)} neighbour rows")
    print(f"  summarise_run: median {measures_s * 1e3:.1f} ms (min {min(timings) * 1e3:.1f} ms) over "
          f"{args.repeats} repeats = {measures_s / max(len(ego), 1) * 1e6:.1f} us per ego step")
    print(f"  run wall time: {wall_s:.2f} s")
    print(f"  measures / wall time: {100 * share:.2f}% (target < {100 * TARGET_SHARE:.0f}%: "
          f"{'met' if share < TARGET_SHARE else 'NOT met'})")


if __name__ == "__main__":
    main()
