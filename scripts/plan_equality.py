"""Do two versions of the planners make the same plans? For speed work that must not change any plan.

``dump`` plans a fixed set of requests with several planner configurations and writes what came out (status,
delays, durations, target speeds, feasibility, cost, min TTC, the trajectory sampled every 0.1 s over 14 s);
``compare`` reads two such files and prints, per configuration, the plans whose discrete choices differ, the
largest difference of the sampled trajectories [m] and of the costs (relative).

The requests: the 400 random lane changes of benchmarks/plan_speed.py (seed 3), and 150 more with cars on
their lanes and changing lanes, starts at rest and mid-motion, at 2-30 m/s (seed 11).

Usage (this script in both cases; PYTHONPATH picks the older code, which need not have the script)::

    PYTHONPATH=/path/to/old/checkout python scripts/plan_equality.py dump old.pkl
    python scripts/plan_equality.py dump new.pkl
    python scripts/plan_equality.py compare old.pkl new.pkl
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np

from cosim.errors import PlanningError
from cosim.planning import EgoState, ObstacleState, PlannerParameters, PlanRequest, lane_change, make_planner

CONFIGURATIONS = {
    "ttc-double-quintic": ("ttc-double-quintic", PlannerParameters()),
    "ttc euclidean": ("ttc-double-quintic", PlannerParameters(ttc_model="euclidean")),
    "ttc safe distance 8 m": ("ttc-double-quintic", PlannerParameters(safe_distance_m=8.0)),
    "ttc T_safe 4.5 s": ("ttc-double-quintic", PlannerParameters(t_safe_s=4.5)),
    "quintic searched": ("quintic", PlannerParameters(baseline_search=True)),
    "bspline searched": ("bspline", PlannerParameters(baseline_search=True)),
    "bezier searched": ("bezier", PlannerParameters(baseline_search=True)),
    "double-quintic searched": ("double-quintic", PlannerParameters(baseline_search=True)),
    "quintic": ("quintic", PlannerParameters()),
}
SAMPLE_TIMES = np.linspace(0.0, 14.0, 141)  # [s]


def requests() -> list[PlanRequest]:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from plan_speed import random_cases

    out = list(random_cases(400, 3))
    rng = np.random.default_rng(11)
    for _ in range(150):
        speed = rng.uniform(2.0, 30.0)
        obstacles = tuple(ObstacleState(s=rng.uniform(-50, 50), d=float(rng.choice([0.0, 3.5, 1.7])),
                                        speed=max(0.0, speed + rng.normal(0, 4)), acceleration=rng.normal(0, 0.8),
                                        lateral_speed=float(rng.choice([0.0, 0.0, 0.6, -0.5])))
                          for _ in range(rng.integers(0, 7)))
        ego = EgoState(speed=speed, d=rng.uniform(-0.3, 0.3), lateral_speed=float(rng.choice([0.0, 0.3, -0.2])),
                       lateral_acceleration=float(rng.choice([0.0, 0.1])))
        out.append(PlanRequest(ego, lane_change(3.5, rng.uniform(3, 6)), obstacles))
    return out


def dump(path: str) -> None:
    cases = requests()
    plans: dict[str, list] = {}
    for label, (name, parameters) in CONFIGURATIONS.items():
        planner = make_planner(name, parameters)
        rows = []
        for request in cases:
            try:
                result = planner.plan(request)
            except PlanningError as error:
                rows.append(("error", str(error)))
                continue
            report = result.report
            rows.append((report.status, report.delays_s, report.durations_s, report.target_speeds_m_s,
                         report.feasible, report.cost, report.min_ttc_s, result.trajectory.d(SAMPLE_TIMES),
                         result.trajectory.s(SAMPLE_TIMES)))
        plans[label] = rows
        print(f"{label}: {len(rows)} plans")
    with open(path, "wb") as handle:
        pickle.dump(plans, handle)


def compare(first: str, second: str) -> int:
    with open(first, "rb") as handle:
        a = pickle.load(handle)
    with open(second, "rb") as handle:
        b = pickle.load(handle)
    differing = 0
    for label in a:
        choices, trajectory, cost = 0, 0.0, 0.0
        for x, y in zip(a[label], b.get(label, [])):
            if x[0] == "error" or y[0] == "error" or x[:5] != y[:5]:
                choices += x != y if "error" in (x[0], y[0]) else 1
                continue
            trajectory = max(trajectory, float(np.max(np.abs(x[7] - y[7]))), float(np.max(np.abs(x[8] - y[8]))))
            cost = max(cost, abs(x[5] - y[5]) / max(1.0, abs(x[5])))
        differing += choices
        print(f"{label:>24}: {len(a[label])} plans, {choices} with other choices, largest trajectory difference "
              f"{trajectory:.1e} m, largest relative cost difference {cost:.1e}")
    return 1 if differing else 0


def main(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "dump":
        dump(argv[1])
        return 0
    if len(argv) == 3 and argv[0] == "compare":
        return compare(argv[1], argv[2])
    print(__doc__.split("Usage")[1].strip(" (:"), file=sys.stderr)
    print("usage: plan_equality.py dump OUT.pkl | compare FIRST.pkl SECOND.pkl", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
