"""`cosim plan` end to end through the console entry point: table keys, JSON, figures, errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.schema import PLAN_STUDY_COLUMNS

COSIM = [sys.executable, "-m", "cosim.cli"]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*COSIM, *args], capture_output=True, text=True, timeout=300)


def test_plan_json_has_every_key_and_the_paper_rows(tmp_path: Path) -> None:
    done = run("plan", "lane-change-jerk", "--json", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    rows = {(row["config"], row["planner"]): row for row in json.loads(done.stdout)}
    planners = {"ttc-double-quintic", "double-quintic", "quintic", "bezier", "bspline"}
    assert set(rows) == {(config, name) for config in ("free-duration", "fixed-T5") for name in planners}
    for row in rows.values():
        assert set(PLAN_STUDY_COLUMNS) <= set(row)
        assert {"jerk", "safety", "time", "longitudinal", "total"} <= set(row["cost_terms"]) or \
            row["planner"] != "ttc-double-quintic"
    quintic = rows["fixed-T5", "quintic"]
    # the paper's traditional column (Table 6) to three significant figures
    assert f"{quintic['max_lat_jerk_m_s3']:.3g}" == "8.64"
    assert f"{quintic['rms_lat_jerk_m_s3']:.3g}" == "4.02"
    assert 0.0123 <= quintic["max_curvature_1_m"] < 0.0124
    # at equal duration (T = 5 s, no conflict) the improved planner is the closed form: nothing beats the
    # minimum-jerk bound 720 D^2 / T^5 (RMS >= 3.86 m/s3)
    fixed = rows["fixed-T5", "ttc-double-quintic"]
    assert fixed["duration_s"] == 5.0
    assert fixed["rms_lat_jerk_m_s3"] == pytest.approx(quintic["rms_lat_jerk_m_s3"], rel=1e-9)
    # with a free duration it stretches T to meet the comfort bounds: lower jerk, labelled as such
    free = rows["free-duration", "ttc-double-quintic"]
    assert free["ttc_violations"] == 0 and free["duration_s"] > 5.0
    assert free["max_lat_jerk_m_s3"] <= 6.0 + 1e-9 and free["rms_lat_jerk_m_s3"] < quintic["rms_lat_jerk_m_s3"]
    figures = sorted(p.name for p in tmp_path.glob("*.png"))
    assert {"lane-change-jerk-free-duration-trajectory.png", "lane-change-jerk-fixed-T5-ttc.png",
            "lane-change-jerk-fixed-T5-jerk.png", "lane-change-jerk-free-duration-gap.png"} <= set(figures)
    assert json.loads((tmp_path / "plan.json").read_text())[0]["planner"] == "ttc-double-quintic"


def test_plan_ablation_covers_five_configurations_on_two_scenarios() -> None:
    done = run("plan", "ablation", "--planner", "ttc-double-quintic", "--json")
    assert done.returncode == 0, done.stderr
    rows = json.loads(done.stdout)
    assert {(r["case"], r["config"]) for r in rows} == {
        (case, config) for case in ("consecutive", "overtaking")
        for config in ("baseline", "conservative-ttc", "aggressive-ttc", "large-safe-distance", "fast-lane-change")}
    by_key = {(r["case"], r["config"]): r for r in rows}
    for row in rows:  # every configuration stays within the default comfort bounds
        assert row["max_lat_jerk_m_s3"] <= 6.0 + 1e-6 and row["max_lat_acc_m_s2"] <= 3.0 + 1e-6
    # a higher TTC threshold can only add penalty: the optimal cost cannot fall
    for case in ("consecutive", "overtaking"):
        assert by_key[(case, "conservative-ttc")]["cost"] >= by_key[(case, "baseline")]["cost"] - 1e-6
        assert by_key[(case, "aggressive-ttc")]["cost"] <= by_key[(case, "baseline")]["cost"] + 1e-6


@pytest.mark.parametrize("args,needle", [
    (("plan", "no-such-case"), "unknown case"),
    (("plan", "overtaking", "--planner", "no-such-planner"), "unknown planner"),
    (("plan",), "required"),
    (("frobnicate",), "invalid choice"),
])
def test_bad_input_gives_one_line_error_and_exit_2(args: tuple[str, ...], needle: str) -> None:
    done = run(*args)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cosim: error:") and needle in lines[0]
    assert "Traceback" not in done.stderr


def test_version_debug_anywhere_and_the_light_planner_names() -> None:
    """``--version`` names cosim and SUMO; ``--debug`` after the subcommand is accepted (and shows the
    traceback); the names the parser offers without importing the planners are the planners'."""
    from cosim.names import PLANNER_NAMES
    from cosim.planning import PLANNERS

    assert PLANNER_NAMES == tuple(PLANNERS)
    done = run("--version")
    assert done.returncode == 0 and done.stdout.startswith("cosim ") and "eclipse-sumo" in done.stdout
    for anywhere in (("run", "ramp", "--version"), ("sweep", "--version"), ("scenario", "check", "--version")):
        after = run(*anywhere)
        assert (after.returncode, after.stdout, after.stderr) == (0, done.stdout, ""), anywhere
    done = run("plan", "no-such-case", "--debug")
    assert done.returncode != 0 and "Traceback" in done.stderr and "unknown case" in done.stderr


def test_the_help_and_the_default_planner_path_import_no_heavy_module() -> None:
    """``cosim --help`` stays fast (issue 16: < 0.5 s, benchmarks/cli_startup.py) because building the parser
    imports none of the numerical or SUMO libraries; ``cosim plan`` with the default solver never imports
    cvxpy (0.8 s to import; only the CLARABEL/OSQP solvers need it)."""
    code = ("import sys, io, contextlib; started = set(sys.modules); from cosim.cli import build_parser, main; "
            "build_parser(); heavy = ('numpy', 'pandas', 'scipy', 'cvxpy', 'matplotlib', 'libsumo', 'traci', "
            "'sumolib', 'importlib.metadata'); print(' '.join(m for m in heavy if m in set(sys.modules) - started)); "
            "out = io.StringIO(); contextlib.redirect_stdout(out).__enter__(); code = main(['plan', 'consecutive']); "
            "print('cvxpy' in sys.modules, 'numpy' in sys.modules, code, file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "", done.stdout  # nothing heavy before a command runs
    assert done.stderr.strip().splitlines()[-1] == "False True 0", done.stderr[-2000:]


def test_sweep_seeds_option_is_parsed_like_runseeds() -> None:
    from cosim.cli import parse_seeds
    from cosim.errors import InputError

    assert parse_seeds("0:3") == (0, 1, 2)
    assert parse_seeds("5,9") == (5, 9)
    for bad in ("3:3", "a:b", "1,,2"):
        with pytest.raises(InputError, match="--seeds"):
            parse_seeds(bad)


def test_plan_half_lane_moves_half_a_lane_without_conflict(tmp_path: Path) -> None:
    done = run("plan", "half-lane", "--json", "-o", str(tmp_path))
    assert done.returncode == 0, done.stderr
    rows = {row["planner"]: row for row in json.loads(done.stdout)}
    improved = rows["ttc-double-quintic"]
    assert improved["feasible"] and improved["ttc_violations"] == 0
    # the braking car ahead (predicted to stop) makes the planner slow down: a speed below the start
    assert improved["target_speeds_m_s"][0] < 22.0
    plan = json.loads((tmp_path / "plan.json").read_text())
    assert {row["case"] for row in plan} == {"half-lane"}
    assert (tmp_path / "half-lane-paper-trajectory.png").is_file()
