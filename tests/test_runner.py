"""Closed-loop runs of the bundled scenarios (``cosim run`` and ``cosim.experiment.runner.run``).

Every planner drives the ego on every bundled scenario at the scenario's default density for seed 1; each
run is made once per module (``RunCache``) and shared by the tests: mission success, no collisions,
vehicle conservation, table layout, the time grid, lateral tracking of the plan, and the ``sumo``
baseline's rows. One ``cosim run ramp --json`` through the CLI doubles as the reproducibility check against
the same spec run by the library. Bad input is checked without SUMO: ``LibsumoKernel.start`` fails the test
if anything reaches it.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd
import pytest

from cosim.cli import main
from cosim.experiment.run_summary import RUN_FILE
from cosim.experiment.runner import SUMO_PLANNER, RunResult, RunSpec, planner_names, run
from cosim.experiment.scenario import EGO_ID, load_scenario
from cosim.experiment.store import EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE, SUMMARY_FILE, read_json
from cosim.schema import EGO_RUNNER_COLUMNS, EGO_STEP_COLUMNS, EGO_STYLE_COLUMNS, NEIGHBOUR_STEP_COLUMNS, RUN_ID_COLUMNS
from cosim.sumo.libsumo_kernel import LibsumoKernel

SCENARIOS: tuple[str, ...] = ("ramp", "highway", "intersection")
PLANNERS: tuple[str, ...] = planner_names()
CONTROLLED: tuple[str, ...] = tuple(name for name in PLANNERS if name != SUMO_PLANNER)
SEED = 1
STEP_LENGTH_S = 0.1          # [s] step of the bundled scenarios
GRID_TOLERANCE_S = 1e-6      # [s] a time counts as on the step grid within this
# [m] Peak |executed - planned| lateral offset on normal edges. With the sublane model SUMO executes the
# commanded ``changeSublane`` move exactly (DESIGN 4: 0.000 m), i.e. to ~1e-14 m here, except that a requested
# move below ~1e-4 m is occasionally not executed in that step (measured: isolated single steps with
# |error| = 8.7e-5 to 9.7e-5 m at the tail of a manoeuvre; the next step catches up, since ``track``
# commands the move from the measured offset). 1 mm is ten times that dead band and far below anything a
# driver in the next lane could react to (lateral resolution 0.8-3.2 m), yet a controller that lagged by
# even one step of a lane change (~0.1 m at 1.6 m/s lateral speed) fails it.
TRACKING_TOLERANCE_M = 1e-3
CLI_KEYS = ("collisions", "min_ttc_s", "min_gap_m", "throughput_veh_h", "inserted", "demanded", "mission_success",
            "max_lat_jerk_m_s3", "rms_lat_jerk_m_s3", "wall_s", "sim_s")

# The sumo baseline's ego starts its own overtaking change before the mission's trigger gap (measured: seed 1,
# 1000 veh/h/lane, leader's rear 67.7 m ahead at t = 62.5 s); OvertakeMission takes the original lane from
# where the leader is first seen, so that overtake counts too.


class RunCache:
    """Runs of ``(scenario, planner, seed)`` made on first request and kept for the module."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._results: dict[tuple[str, str, int], RunResult] = {}

    def get(self, scenario: str, planner: str, seed: int = SEED) -> RunResult:
        key = (scenario, planner, seed)
        if key not in self._results:
            self._results[key] = run(RunSpec(scenario, planner=planner, seed=seed),
                                     self.root / f"{scenario}-{planner}-seed{seed}")
        return self._results[key]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> RunCache:
    return RunCache(tmp_path_factory.mktemp("runs"))


def call_cli(argv: list[str]) -> tuple[int, str, str]:
    """``cosim.cli.main(argv)`` in this process; returns (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def cli_ramp(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, str, Path]:
    """``cosim run ramp --planner ttc-double-quintic --seed 1 --json`` (exit code, stdout, stderr, out dir)."""
    out_dir = tmp_path_factory.mktemp("cli") / "ramp"
    code, stdout, stderr = call_cli(["run", "ramp", "--planner", "ttc-double-quintic", "--seed", str(SEED),
                                     "--json", "--out", str(out_dir)])
    return code, stdout, stderr, out_dir


def plain_cells(planners: tuple[str, ...] = PLANNERS) -> list[Any]:
    return [pytest.param(s, p, id=f"{s}-{p}") for s in SCENARIOS for p in planners]


# --- the CLI --------------------------------------------------------------------------------------------

@pytest.mark.sumo
def test_cli_run_prints_the_summary_and_writes_the_files(cli_ramp: tuple[int, str, str, Path]) -> None:
    code, stdout, stderr, out_dir = cli_ramp
    assert code == 0, stderr
    printed = json.loads(stdout)
    missing = [key for key in CLI_KEYS if key not in printed]
    assert not missing, f"--json output lacks {missing}"
    assert printed["status"] == "ok", printed["error"]
    assert printed["mission_success"] is True
    assert printed["collisions"] == 0
    assert printed["sim_s"] == pytest.approx(load_scenario("ramp").settings.run.duration_s)
    for name in (EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE, SUMMARY_FILE, RUN_FILE):
        assert (out_dir / name).is_file(), name
    stored = read_json(out_dir / SUMMARY_FILE)
    assert set(stored) == set(printed)
    for key in ("collisions", "inserted", "demanded", "mission_success", "min_gap_m", "throughput_veh_h"):
        assert stored[key] == printed[key], key
    assert len(pd.read_parquet(out_dir / EGO_STEPS_FILE)) > 0


# --- outcome of every planner on every scenario ---------------------------------------------------------

@pytest.mark.sumo
@pytest.mark.parametrize(("scenario", "planner"), plain_cells())
def test_mission_is_accomplished(runs: RunCache, scenario: str, planner: str) -> None:
    summary = runs.get(scenario, planner).summary
    assert summary["status"] == "ok", summary["error"]
    assert summary["mission_success"], (
        f"{scenario}/{planner}: mission failed (ego rows {len(runs.get(scenario, planner).ego_steps)}, "
        f"collisions {summary['collisions']}, fallbacks {summary['planner_fallbacks']})")
    assert 0.0 < summary["mission_time_s"] < summary["sim_s"]


@pytest.mark.sumo
@pytest.mark.parametrize(("scenario", "planner"), plain_cells(CONTROLLED))
def test_controlled_ego_does_not_collide(runs: RunCache, scenario: str, planner: str) -> None:
    summary = runs.get(scenario, planner).summary
    assert summary["status"] == "ok", summary["error"]
    assert summary["collisions"] == 0, f"min gap {summary['min_gap_m']} m, min TTC {summary['min_ttc_s']} s"


@pytest.mark.sumo
@pytest.mark.parametrize(("scenario", "planner"), plain_cells())
def test_vehicles_are_conserved(runs: RunCache, scenario: str, planner: str) -> None:
    s = runs.get(scenario, planner).summary
    assert s["status"] == "ok", s["error"]
    assert s["inserted"] == s["arrived"] + s["running"], s
    assert 0 < s["inserted"] <= s["demanded"]
    assert s["ego_teleports"] == 0


# --- the logged tables ----------------------------------------------------------------------------------

def on_grid(times: pd.Series) -> bool:
    steps = times.to_numpy() / STEP_LENGTH_S
    return bool(np.all(np.abs(steps - np.round(steps)) < GRID_TOLERANCE_S / STEP_LENGTH_S))


@pytest.mark.sumo
@pytest.mark.parametrize(("scenario", "planner"), plain_cells())
def test_tables_have_the_schema_and_the_step_grid(runs: RunCache, scenario: str, planner: str) -> None:
    result = runs.get(scenario, planner)
    ego, neighbours = result.ego_steps, result.neighbour_steps
    # the schema's columns first; the runner adds only its documented columns, then the run's identity
    assert tuple(ego.columns) == EGO_STEP_COLUMNS + EGO_STYLE_COLUMNS + EGO_RUNNER_COLUMNS + RUN_ID_COLUMNS
    assert tuple(neighbours.columns) == NEIGHBOUR_STEP_COLUMNS + RUN_ID_COLUMNS
    for frame in (ego, neighbours):
        assert frame[["scenario", "planner", "config", "seed"]].drop_duplicates().values.tolist() == \
            [[scenario, planner, "default", SEED]]
    assert len(ego) > 0 and len(neighbours) > 0
    assert on_grid(ego["time_s"]) and on_grid(neighbours["time_s"])
    # one ego row per step while the ego is in the network: consecutive, no gaps, no repeats
    assert np.allclose(np.diff(ego["time_s"].to_numpy()), STEP_LENGTH_S, atol=GRID_TOLERANCE_S)
    run_settings = load_scenario(scenario).settings.run
    assert run_settings.warmup_s - GRID_TOLERANCE_S <= ego["time_s"].iloc[0] \
        <= run_settings.warmup_s + run_settings.ego_insert_timeout_s
    # neighbours are logged only at ego steps, and the ego is never its own neighbour
    assert set(np.round(neighbours["time_s"] / STEP_LENGTH_S)) <= set(np.round(ego["time_s"] / STEP_LENGTH_S))
    assert EGO_ID not in set(neighbours["vehicle_id"])
    # the files hold the same tables as the returned frames
    pd.testing.assert_frame_equal(pd.read_parquet(result.out_dir / EGO_STEPS_FILE), ego)


@pytest.mark.sumo
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_sumo_baseline_rows_are_not_controlled(runs: RunCache, scenario: str) -> None:
    ego = runs.get(scenario, SUMO_PLANNER).ego_steps
    assert set(ego["planner_state"]) == {"sumo"}
    assert ego["plan_d_m"].isna().all()
    assert (ego["replanned"] == 0).all() and (ego["planner_fallback"] == 0).all()
    normal = ~ego["edge_id"].str.startswith(":")
    assert np.isfinite(ego.loc[normal, "route_d_m"]).all()


@pytest.mark.sumo
@pytest.mark.parametrize(("scenario", "planner"), plain_cells(CONTROLLED))
def test_ego_tracks_its_plan_laterally(runs: RunCache, scenario: str, planner: str) -> None:
    ego = runs.get(scenario, planner).ego_steps
    # Row alignment. EgoController.command at time t logs route_d_m = the measured offset at t and
    # plan_d_m = plan.d(t), and commands the move to plan.d(t + dt) for the coming step. So the value commanded
    # for the step that ends at t is plan.d(t) as logged in row t itself (plan_d_m of the *same* row), not
    # plan_d_m of the previous row (that is plan.d(t - dt), one step of the manoeuvre behind, and differs by
    # up to a lane width where a plan ends and the reference lane switches). Rows where the comparison is
    # void: a replan at t starts the new plan from the measured state (plan_d_m = route_d_m by construction);
    # on an edge change the plan is re-expressed in the new edge's lanes (same); on internal junction edges
    # route_d_m is NaN and the kernel holds the lateral position.
    same_edge = ego["edge_id"].eq(ego["edge_id"].shift())
    compared = (same_edge & ~ego["edge_id"].str.startswith(":") & (ego["replanned"] == 0)
                & np.isfinite(ego["route_d_m"]) & np.isfinite(ego["plan_d_m"]))
    error = (ego["route_d_m"] - ego["plan_d_m"])[compared].to_numpy()
    manoeuvring = compared & ego["planner_state"].isin(["lane_change", "abort"])
    assert manoeuvring.sum() > 10, f"only {manoeuvring.sum()} compared rows during a lane change"
    rms, peak = float(np.sqrt(np.mean(error ** 2))), float(np.max(np.abs(error)))
    assert peak < TRACKING_TOLERANCE_M, (
        f"{scenario}/{planner}: lateral tracking error over {compared.sum()} steps: RMS {rms:.3g} m, "
        f"peak {peak:.3g} m (tolerance {TRACKING_TOLERANCE_M} m)")


# --- reproducibility ------------------------------------------------------------------------------------

def same_value(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@pytest.mark.sumo
def test_same_spec_gives_the_same_run_and_another_seed_does_not(
        runs: RunCache, cli_ramp: tuple[int, str, str, Path]) -> None:
    code, _stdout, stderr, cli_dir = cli_ramp
    assert code == 0, stderr
    library = runs.get("ramp", "ttc-double-quintic")
    first, second = read_json(cli_dir / SUMMARY_FILE), read_json(library.out_dir / SUMMARY_FILE)
    assert set(first) == set(second)
    differing = {key: (first[key], second[key]) for key in first
                 if key != "wall_s" and not same_value(first[key], second[key])}
    assert not differing, f"two runs of the same spec differ in {differing}"
    first_events, second_events = read_json(cli_dir / RUN_FILE), read_json(library.out_dir / RUN_FILE)
    differing = {key: (first_events[key], second_events.get(key)) for key in first_events
                 if key not in ("wall_s", "sumo_command") and not same_value(first_events[key], second_events.get(key))}
    assert not differing, f"run.json of two runs of the same spec differ in {differing}"
    # the command lines differ only in the run folder they name
    assert [arg.replace(str(cli_dir.resolve()), "RUN") for arg in first_events["sumo_command"]] == \
        [arg.replace(str(library.out_dir.resolve()), "RUN") for arg in second_events["sumo_command"]]
    pd.testing.assert_frame_equal(pd.read_parquet(cli_dir / EGO_STEPS_FILE), library.ego_steps, check_exact=True)
    pd.testing.assert_frame_equal(pd.read_parquet(cli_dir / NEIGHBOUR_STEPS_FILE), library.neighbour_steps,
                                  check_exact=True)
    other = runs.get("ramp", "ttc-double-quintic", seed=SEED + 1)
    assert other.summary["status"] == "ok", other.summary["error"]
    assert not other.ego_steps.equals(library.ego_steps), "seed 2 gave the same ego table as seed 1"
    assert not other.neighbour_steps.equals(library.neighbour_steps)


# --- bad input: exit 2, one line, before SUMO starts ----------------------------------------------------

RAMP_ROUTE = '["ramp_in", "merge", "hw_out"]'
MERGE_MISSION = '[mission]\nkind = "merge"\nedge = "merge"\n'


def scenario_file(folder: Path, name: str, text: str) -> str:
    path = folder / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


BAD_INPUTS: dict[str, tuple[Callable[[Path], list[str]], tuple[str, ...]]] = {
    # case: (arguments after "run", given a scratch folder; words the error line must contain)
    "unknown-scenario": (lambda _: ["nowhere"], ("nowhere", "unknown scenario")),
    "missing-network": (lambda folder: [scenario_file(folder, "missing_net", (
        f'network = "no_such.net.xml"\n[ego]\nroute = {RAMP_ROUTE}\n{MERGE_MISSION}'))],
        ("missing_net.toml", "network", "no_such.net.xml", "not found")),
    "route-edge-missing": (lambda folder: [scenario_file(folder, "bad_route", (
        f'network = "ramp"\n[ego]\nroute = ["ramp_in", "no_such_edge"]\n{MERGE_MISSION}'))],
        ("bad_route.toml", "ego.route", "no_such_edge")),
    "negative-density": (lambda _: ["ramp", "--density", "-5"], ("density", "-5")),
    "unknown-planner": (lambda _: ["ramp", "--planner", "warp"], ("--planner", "warp")),
    "unknown-key": (lambda folder: [scenario_file(folder, "unknown_key", (
        f'network = "ramp"\n[ego]\nroute = {RAMP_ROUTE}\ncolour = "red"\n{MERGE_MISSION}'))],
        ("unknown_key.toml", "ego.colour", "unknown key")),
}
@pytest.fixture
def sumo_must_not_start(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(self: LibsumoKernel, *args: Any, **kwargs: Any) -> None:
        raise AssertionError("SUMO was started for bad input")
    monkeypatch.setattr(LibsumoKernel, "start", refuse)


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_is_one_error_line_and_exit_2(case: str, tmp_path: Path, sumo_must_not_start: None) -> None:
    arguments, words = BAD_INPUTS[case]
    code, stdout, stderr = call_cli(["run", *arguments(tmp_path), "--json", "--out", str(tmp_path / "out")])
    assert code == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("cosim: error:"), lines[0]
    absent = [word for word in words if word not in lines[0]]
    assert not absent, f"error line {lines[0]!r} does not name {absent}"
    assert stdout == ""
    assert not (tmp_path / "out" / SUMMARY_FILE).exists()


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_without_json_is_one_stderr_line(case: str, tmp_path: Path, sumo_must_not_start: None) -> None:
    arguments, _words = BAD_INPUTS[case]
    code, _stdout, stderr = call_cli(["run", *arguments(tmp_path), "--out", str(tmp_path / "out")])
    assert code == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cosim: error:"), stderr
