"""Planner solve time over many random lane-change cases: median and p99 per planner, ratio to quintic.

Usage: .venv/bin/python benchmarks/plan_speed.py [--cases 300] [--seed 7] [--solvers ACTIVE_SET,CLARABEL] [--repeat 1]

Random cases: ego speed 12-30 m/s, a 3.5 m lane change left or right with nominal duration 3-6 s, and
0-6 obstacles in the start and target lanes within 60 m with speeds around the ego's. Every planner
solves the same cases; the first solve of each planner (cvxpy compilation) is excluded. The
``ttc-double-quintic`` planner runs once per convex-step solver in ``--solvers`` (the first is the
default, PlannerParameters.solver); the others' rows are labelled with the solver. The planners take
turns case by case (each case is planned by every planner before the next case), so a burst of load on a
shared machine falls on all of them alike; with ``--repeat N`` every case is planned in N passes (new
planners and emptied module-level shape caches each pass, so every pass is a first pass) and its time is
the fastest. Times are wall clock (``median_ms`` ...) and this process's CPU
time (``cpu_median_ms``, ``cpu_p99_ms``: what the planner computed, without the time it waited for a
core); the load average at the start and the end is printed. The ``ttc-double-quintic[SOLVER]`` rows plan each
case right after the default row and so find the module-level caches (comfort values, timing matrices)
warm for it; the default row and the closed forms do not. Compare the ratios to the closed-form quintic
printed in the same run, not absolute numbers across runs.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from cosim.errors import PlanningError
from cosim.planning import (PLANNERS, EgoState, ObstacleState, PlannerParameters, PlanRequest, lane_change,
                            make_planner)


def random_cases(count: int, seed: int) -> list[PlanRequest]:
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(count):
        speed = rng.uniform(12.0, 30.0)
        direction = rng.choice([-1.0, 1.0])
        obstacles = []
        for _ in range(rng.integers(0, 7)):
            lane = rng.choice([0.0, 3.5 * direction])
            obstacles.append(ObstacleState(s=rng.uniform(-60.0, 60.0), d=lane,
                                           speed=max(0.0, speed + rng.normal(0.0, 4.0)),
                                           acceleration=rng.normal(0.0, 0.5)))
        cases.append(PlanRequest(EgoState(speed=speed), lane_change(3.5 * direction, rng.uniform(3.0, 6.0)),
                                 tuple(obstacles)))
    return cases


def forget_shapes() -> None:
    """Empty the module-level caches keyed by a case's durations and shapes (comfort points and values, the
    timing matrices of the double quintic), so that every pass meets the cases as the first one did."""
    from cosim.planning import sampled_shapes, transition_problem

    sampled_shapes._comfort_times.cache_clear()
    sampled_shapes._COMFORT_VALUES.clear()
    transition_problem._timing.cache_clear()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=300)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--solvers", default="ACTIVE_SET,CLARABEL",
                        help="comma-separated convex-step solvers of ttc-double-quintic to time")
    parser.add_argument("--repeat", type=int, default=1,
                        help="passes over all cases, each with new planners; a case's time is its fastest pass "
                             "(what the planner costs, without the bursts of other work on a shared machine)")
    args = parser.parse_args()
    if args.cases < 1 or args.repeat < 1:
        parser.error("--cases and --repeat must be at least 1")
    cases = random_cases(args.cases, args.seed)
    runs = []
    for name in PLANNERS:
        if name == "ttc-double-quintic":
            solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
            runs += [(name if i == 0 else f"{name}[{solver}]", name, PlannerParameters(solver=solver))
                     for i, solver in enumerate(solvers)]
        else:
            runs.append((name, name, PlannerParameters()))
    load_before = os.getloadavg()
    labels = [label for label, _, _ in runs]
    wall = {label: np.full((args.repeat, len(cases)), np.inf) for label in labels}
    cpu = {label: np.full((args.repeat, len(cases)), np.inf) for label in labels}
    failures = {label: 0 for label in labels}
    for repetition in range(args.repeat):
        forget_shapes()
        planners = {}
        for label, name, parameters in runs:
            try:
                make_planner(name, parameters).plan(cases[0])  # warm-up: compiles the cvxpy problems
            except PlanningError:
                pass
            planners[label] = make_planner(name, parameters)  # a new planner: no shape of the warm-up kept
        for index, request in enumerate(cases):
            for label, planner in planners.items():
                started, started_cpu = time.perf_counter(), time.process_time()
                try:
                    planner.plan(request)
                except PlanningError:
                    if repetition == 0:
                        failures[label] += 1
                wall[label][repetition, index] = 1e3 * (time.perf_counter() - started)
                cpu[label][repetition, index] = 1e3 * (time.process_time() - started_cpu)
    load_after = os.getloadavg()
    results = {label: times.min(axis=0) for label, times in wall.items()}
    cpu_results = {label: times.min(axis=0) for label, times in cpu.items()}
    base, base_cpu = results["quintic"], cpu_results["quintic"]
    base_median, base_p99 = np.median(base), np.percentile(base, 99)
    passes = f", the fastest of {args.repeat} passes per case" if args.repeat > 1 else ""
    print(f"{args.cases} random cases, seed {args.seed}{passes}; 'x quintic' = ratio to the closed form in this run; "
          f"load average (1/5/15 min) {'/'.join(f'{v:.2f}' for v in load_before)} at the start, "
          f"{'/'.join(f'{v:.2f}' for v in load_after)} at the end, on {os.cpu_count()} cores")
    print(f"{'planner':>32} {'median_ms':>10} {'p99_ms':>8} {'max_ms':>8} {'median x quintic':>17} "
          f"{'p99 x quintic':>14} {'cpu_median_ms':>14} {'cpu_p99_ms':>11} {'cpu x quintic':>14} {'failed':>7}")
    for label, times in results.items():
        median, p99 = np.median(times), np.percentile(times, 99)
        cpu_times = cpu_results[label]
        cpu_median, cpu_p99 = np.median(cpu_times), np.percentile(cpu_times, 99)
        print(f"{label:>32} {median:10.3f} {p99:8.3f} {times.max():8.2f} {median / base_median:17.1f} "
              f"{p99 / base_p99:14.1f} {cpu_median:14.3f} {cpu_p99:11.3f} "
              f"{cpu_median / np.median(base_cpu):6.1f}/{cpu_p99 / np.percentile(base_cpu, 99):<7.1f} "
              f"{failures[label]:7d}")


if __name__ == "__main__":
    main()
