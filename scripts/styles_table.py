"""The README's driving-style table from a style sweep (``experiments/styles.toml``): per style (the
sweep's configuration), over every run, mission success, runs with an ego collision, the share of runs
whose minimum gap to every HDV stayed above 10 m (the paper's claim for the adaptive selector), the median
minimum gap, the mean mission time and the peak executed lateral jerk; and, paired on common runs
(scenario, density, seed), adaptive's minimum gap and mission time against each fixed style (Wilcoxon
signed-rank, two-sided, with the median paired difference).

Usage: python scripts/styles_table.py RESULTS_DIR
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd
from scipy import stats

GAP_CLAIM_M = 10.0  # [m] the paper's "minimum gap above 10 m to every HDV"
PAIR_KEYS = ["scenario", "density_veh_h_lane", "seed"]


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    table = pd.read_parquet(Path(argv[0]) / "summary.parquet")
    table = table[table["status"] == "ok"]
    print("| style | runs | success | collisions | min gap > 10 m | median min gap [m] | mean mission time [s] | peak jerk [m/s3] |")
    print("|---|---|---|---|---|---|---|---|")
    for style, runs in table.groupby("config"):
        print(f"| {style} | {len(runs)} | {int(runs['mission_success'].sum())} | {int((runs['collisions'] > 0).sum())} | "
              f"{int((runs['min_gap_m'] > GAP_CLAIM_M).sum())} ({(runs['min_gap_m'] > GAP_CLAIM_M).mean():.0%}) | "
              f"{runs['min_gap_m'].median():.1f} | {runs['mission_time_s'].mean():.1f} | "
              f"{runs['max_lat_jerk_m_s3'].max():.1f} |")
    adaptive = table[table["config"] == "adaptive"].set_index(PAIR_KEYS)
    print()
    for style in sorted(set(table["config"]) - {"adaptive"}):
        other = table[table["config"] == style].set_index(PAIR_KEYS)
        for measure in ("min_gap_m", "mission_time_s"):
            pairs = pd.concat([adaptive[measure], other[measure]], axis=1, keys=["a", "b"]).dropna()
            difference = pairs["a"] - pairs["b"]
            p = stats.wilcoxon(pairs["a"], pairs["b"]).pvalue if (difference != 0).any() else 1.0
            print(f"adaptive - {style}, {measure}: median {difference.median():+.2f} over {len(pairs)} pairs, "
                  f"Wilcoxon p = {p:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
