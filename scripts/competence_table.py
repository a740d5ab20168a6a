"""The README's closed-loop table of issue 14's grid (``experiments/competence.toml``) from a results
folder: per scenario and density, mission success of the controlled planners and SUMO's driver with 95 %
Wilson intervals, runs with an ego collision, mean caused and within-100 m hard brakes, median time loss
and the controlled ego's peak executed lateral jerk; then the cells that miss issue 14's targets.

Usage: python scripts/competence_table.py RESULTS_DIR [CONTROLLED_PLANNER]   (default ttc-double-quintic)
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from cosim.analysis.stats import wilson_interval

SUMO = "sumo"
TIME_LOSS_MARGIN = 1.2  # [-] issue 14: median time loss <= SUMO's + 20 %


def success(cell: pd.DataFrame) -> str:
    wins, runs = int(cell["mission_success"].sum()), len(cell)
    low, high = wilson_interval(wins, runs, 0.95)
    return f"{wins}/{runs} [{low:.2f}, {high:.2f}]"


def main(argv: list[str]) -> int:
    if not 1 <= len(argv) <= 2:
        print(__doc__, file=sys.stderr)
        return 2
    table = pd.read_parquet(Path(argv[0]) / "summary.parquet")
    controlled = argv[1] if len(argv) > 1 else "ttc-double-quintic"
    table = table[table["status"] == "ok"]
    others = sorted(set(table["planner"]) - {controlled, SUMO})
    header = ["scenario", "veh/h/lane", f"success {controlled}", "success sumo", *[f"success {o}" for o in others],
              "collisions ttc / sumo", "caused ttc / sumo", "within 100 m ttc / sumo", "time loss ttc / sumo",
              "peak jerk ttc"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    misses = []
    for (scenario, density), cell in table.groupby(["scenario", "density_veh_h_lane"]):
        ego, sumo = cell[cell["planner"] == controlled], cell[cell["planner"] == SUMO]
        row = [scenario, f"{density:g}", success(ego), success(sumo), *[success(cell[cell["planner"] == o]) for o in others],
               f"{int((ego['collisions'] > 0).sum())} / {int((sumo['collisions'] > 0).sum())}",
               f"{ego['hdv_brakes_caused'].mean():.2f} / {sumo['hdv_brakes_caused'].mean():.2f}",
               f"{ego['hdv_emergency_brakes'].mean():.1f} / {sumo['hdv_emergency_brakes'].mean():.1f}",
               f"{ego['ego_time_loss_s'].median():.1f} / {sumo['ego_time_loss_s'].median():.1f}",
               f"{ego['max_lat_jerk_m_s3'].max():.1f}"]
        print("| " + " | ".join(row) + " |")
        label = f"{scenario} {density:g}"
        if ego["mission_success"].sum() < sumo["mission_success"].sum():
            misses.append(f"{label}: success {int(ego['mission_success'].sum())} < SUMO's {int(sumo['mission_success'].sum())}")
        if density <= 1600 and ego["mission_success"].mean() < 0.95:
            misses.append(f"{label}: success below 95 %")
        if (ego["collisions"] > 0).any():
            misses.append(f"{label}: ego collisions in seeds {sorted(ego.loc[ego['collisions'] > 0, 'seed'].tolist())}")
        if ego["hdv_brakes_caused"].mean() > sumo["hdv_brakes_caused"].mean():
            misses.append(f"{label}: caused brakes {ego['hdv_brakes_caused'].mean():.2f} > SUMO's "
                          f"{sumo['hdv_brakes_caused'].mean():.2f}")
        if ego["ego_time_loss_s"].median() > TIME_LOSS_MARGIN * sumo["ego_time_loss_s"].median():
            misses.append(f"{label}: time loss {ego['ego_time_loss_s'].median():.2f} > 1.2 x SUMO's "
                          f"{sumo['ego_time_loss_s'].median():.2f}")
        over = ego[ego["max_lat_jerk_m_s3"] > 6.0 + 1e-6]
        if len(over):
            misses.append(f"{label}: peak jerk above 6 m/s3 in seeds {sorted(over['seed'].tolist())}")
    print()
    print("\n".join(misses) if misses else "every cell meets issue 14's targets")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
