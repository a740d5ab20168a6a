"""Driving styles as data and the adaptive style selector (issue 19, cosim/control/styles.py).

Oracles: the selector's rules on a fake clock (entry at once, release after ``hold_s`` below the release
threshold); the closed-form TTC gap / closing speed of constant-speed vehicles; a scripted cut-in on the
fake kernel whose switch times follow from the script (the cut-in is seen one step after it happens, the
release ``hold_s`` after the cutter is gone); each style's values read back from the planner the
controller plans with and from a real run's resolved.json.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from cosim.config import load_dataclass
from cosim.control import ControllerParameters, EgoController, LaneMission, LongitudinalParameters
from cosim.control.styles import (BUNDLED_STYLES, AdaptiveParameters, Risk, StyleSelector, candidate_path,
                                  predicted_risk)
from cosim.errors import InputError
from cosim.experiment.runner import RunSpec, read_resolved, run
from cosim.experiment.scenario import SCENARIO_DIR, read_scenario_file
from cosim.experiment.sweep import load_experiment
from cosim.planning import ObstacleState
from cosim.sumo.fake_kernel import FakeKernel, FakeRoad
from cosim.sumo.kernel import RunOptions

DT_S = 0.1
LANE_WIDTH_M = 3.2


# --- the selector on a fake clock ---------------------------------------------------------------------------

def drive_selector(selector: StyleSelector, schedule: list[tuple[float, Risk]], until_s: float) -> list[tuple[float, str]]:
    """Update every 0.1 s from 0 to ``until_s`` with the risk of the last schedule entry at or before t;
    returns (time, style) at every change."""
    changes, last = [], None
    for i in range(round(until_s / DT_S) + 1):
        t = round(i * DT_S, 10)
        risk = [r for start, r in schedule if start <= t + 1e-9][-1]
        style = selector.update(t, risk)
        if style != last:
            changes.append((t, style))
            last = style
    return changes


def test_selector_goes_up_at_once_and_down_only_after_the_hold() -> None:
    """Defaults: ladder aggressive < baseline < conservative < emergency, entry TTC 8 / 4 / 2 s, release x1.5
    (12 / 6 / 3 s), hold 3 s. TTC 3 s at t = 1 -> conservative at once; TTC 5 s (above the entry 4 s, below
    the release 6 s) keeps it; at t = 5 the risk falls to TTC 20 s; a blip of TTC 10 s at t = 6 (below the
    baseline release of 12 s, above the conservative one) does not reset the hold but caps the way down at
    baseline: baseline at 5 + 3 = 8 s; nothing releases baseline until TTC 20 s has held from 8 s: 11 s."""
    selector = StyleSelector(AdaptiveParameters())
    schedule = [(0.0, Risk()), (1.0, Risk(ttc_s=3.0)), (2.0, Risk(ttc_s=5.0)), (5.0, Risk(ttc_s=20.0)),
                (6.0, Risk(ttc_s=10.0)), (6.1, Risk(ttc_s=20.0))]
    assert drive_selector(selector, schedule, 15.0) == [(0.0, "aggressive"), (1.0, "conservative"),
                                                        (8.0, "baseline"), (11.0, "aggressive")]


def test_a_risk_back_above_the_release_threshold_restarts_the_hold() -> None:
    """Calm from 2 s, the gap back at 5 m (below the conservative release of 8 x 1.5 = 12 m) at 4 s, calm
    again from 4.1 s: the hold counts from 4.1 s, so aggressive at 7.1 s (not 5 s)."""
    selector = StyleSelector(AdaptiveParameters())
    schedule = [(0.0, Risk(gap_m=5.0)), (2.0, Risk()), (4.0, Risk(gap_m=5.0)), (4.1, Risk())]
    assert drive_selector(selector, schedule, 10.0) == [(0.0, "conservative"), (7.1, "aggressive")]


@pytest.mark.parametrize(("risk", "level"), [(Risk(), 0), (Risk(ttc_s=7.9), 1), (Risk(gap_m=7.0), 2),
                                             (Risk(closing_m_s=10.5), 3), (Risk(ttc_s=1.0, gap_m=100.0), 3)])
def test_entry_level_is_the_most_conservative_rung_any_criterion_reaches(risk: Risk, level: int) -> None:
    assert StyleSelector(AdaptiveParameters()).entry_level(risk) == level


def test_predicted_risk_of_constant_speed_vehicles_is_gap_over_closing_speed() -> None:
    """Ego 20 m/s, 5 m long: a leader in its lane 30 m ahead (centres; bumper gap 25 m) at 15 m/s has TTC
    25 / 5 = 5 s now; a car of the next lane 10 m ahead at 10 m/s counts only on the path into that lane:
    the quintic over 4 s overlaps it (|d - 3.2| < 1.8) from u = 0.4569, t = 1.8 s (sampled: 2.0 s), where
    its gap is 10 - 5 - 10 x 2.0 < 0: TTC 0."""
    leader = ObstacleState(30.0, 0.0, 15.0, length=5.0, width=1.8, name="leader")
    beside = ObstacleState(10.0, LANE_WIDTH_M, 10.0, length=5.0, width=1.8, name="beside")
    parameters = AdaptiveParameters()
    keep = predicted_risk((leader, beside), ego_speed_m_s=20.0, ego_length_m=5.0, ego_width_m=1.8,
                          ego_d_m=lambda t: 0.0 * t, parameters=parameters)
    assert keep.ttc_s == pytest.approx(5.0) and keep.gap_m == pytest.approx(25.0) and keep.closing_m_s == 5.0
    path = candidate_path(0.0, LANE_WIDTH_M, 4.0)
    change = predicted_risk((leader, beside), ego_speed_m_s=20.0, ego_length_m=5.0, ego_width_m=1.8,
                            ego_d_m=lambda times: [path(t) for t in times], parameters=parameters)
    assert change.ttc_s == 0.0 and change.gap_m == 0.0


# --- the cut-in on the fake kernel -----------------------------------------------------------------------

CUT_IN_S = 5.0   # [s] the cutter moves into the ego's lane during the step from here
CUT_OUT_S = 6.0  # [s] and back out


def test_a_cut_in_switches_to_a_more_conservative_style_and_back_with_hysteresis() -> None:
    """Ego in lane 0 at 20 m/s keeping its lane; a car in lane 1 whose rear is 10 m ahead of the ego's front
    cuts in at 5.0 s (one step, slowing to 17 m/s) and leaves again at 6.0 s. The controller sees it in its
    lane from 5.1 s: bumper gap 10 - 0.3 m < 15 m and closing speed 3 m/s, TTC 3.2 s < 4 s: conservative
    (entry level 2) at 5.1 s exactly; while it is in the lane its gap stays below the conservative release
    gap (8 x 1.5 = 12 m, checked: the ego brakes and the gap opens, 11.2 m at 6.0 s), so the style holds
    although the TTC is infinite from 5.5 s; the cutter is gone from 6.1 s, and aggressive returns
    hold_s = 3 s later, at 9.1 s. Before the cut-in nothing is on the ego's path: aggressive."""
    kernel = FakeKernel(FakeRoad(length_m=3000.0))
    kernel.start(RunOptions(step_length_s=DT_S))
    kernel.add_vehicle("ego", ["road"], depart_lane_index=0, depart_pos_m=100.0, depart_speed_m_s=20.0)
    kernel.add_vehicle("cutter", ["road"], depart_lane_index=1, depart_pos_m=115.0, depart_speed_m_s=20.0)
    kernel.step()
    kernel.take_over("cutter", max_lateral_speed_m_s=100.0)  # it moves a lane in one step
    parameters = ControllerParameters(longitudinal=LongitudinalParameters(desired_speed_m_s=20.0), style="adaptive")
    controller = EgoController(kernel, "quintic", parameters, LaneMission("ego", target_lane_index=0))
    gaps = []
    for _ in range(round(12.0 / DT_S)):
        t = kernel.time_s
        kernel.set_ego_speed("cutter", 17.0 if t >= CUT_IN_S - 1e-9 else 20.0)
        if abs(t - CUT_IN_S) < 1e-6:
            kernel.shift_ego_laterally("cutter", -LANE_WIDTH_M)
        if abs(t - CUT_OUT_S) < 1e-6:
            kernel.shift_ego_laterally("cutter", LANE_WIDTH_M)
        controller.step()
        ego, cutter = kernel.ego_state("ego"), kernel.ego_state("cutter")
        if cutter.lane_index == 0:
            gaps.append(cutter.lane_pos_m - cutter.length_m - ego.lane_pos_m)  # [m] bumper gap
    styles = pd.DataFrame(controller.rows)[["time_s", "driving_style"]]
    changes = styles[styles["driving_style"] != styles["driving_style"].shift()]
    assert [(round(t, 6), s) for t, s in changes.itertuples(index=False)] == [
        (round(styles["time_s"].iloc[0], 6), "aggressive"), (CUT_IN_S + DT_S, "conservative"),
        (CUT_OUT_S + DT_S + 3.0, "aggressive")]
    assert gaps and max(gaps) < 12.0  # the release gap of conservative was never reached during the cut-in
    assert not kernel.collisions()


# --- each style's parameters reach the planner ----------------------------------------------------------

def styles_toml(style: str, extra: str = "") -> str:
    base = (SCENARIO_DIR / "highway.toml").read_text(encoding="utf-8")
    table = "[controller]\n"
    assert base.count(table) == 1
    return base.replace(table, f'{table}style = "{style}"\n', 1) + extra


CUSTOM = """
[controller.styles.conservative]
t_safe_s = 5.0
min_gap_m = 9.0
[controller.styles.aggressive]
lane_change_duration_s = 2.5
max_lat_jerk_m_s3 = 7.0
[controller.styles.cautious]
t_safe_s = 6.0
"""


@pytest.mark.parametrize("name", [*BUNDLED_STYLES, "cautious"])
def test_each_styles_values_reach_the_planner_the_controller_plans_with(tmp_path: Path, name: str) -> None:
    path = tmp_path / "styled.toml"
    path.write_text(styles_toml(name, CUSTOM), encoding="utf-8")
    parameters = read_scenario_file(path).controller
    expected = parameters.styles[name]
    bundled = BUNDLED_STYLES.get(name, BUNDLED_STYLES["baseline"])
    written = {"conservative": {"t_safe_s": 5.0, "min_gap_m": 9.0},
               "aggressive": {"lane_change_duration_s": 2.5, "max_lat_jerk_m_s3": 7.0},
               "cautious": {"t_safe_s": 6.0}}.get(name, {})
    for field_name in ("t_safe_s", "min_gap_m", "lane_change_duration_s", "max_lat_acc_m_s2", "max_lat_jerk_m_s3"):
        assert getattr(expected, field_name) == written.get(field_name, getattr(bundled, field_name))
    kernel = FakeKernel(FakeRoad(length_m=2000.0))
    kernel.start(RunOptions(step_length_s=DT_S))
    kernel.add_vehicle("ego", ["road"], depart_lane_index=0, depart_pos_m=50.0, depart_speed_m_s=20.0)
    kernel.step()
    controller = EgoController(kernel, "ttc-double-quintic", parameters, LaneMission("ego", target_lane_index=1))
    controller.step()
    planner = controller.planner.parameters
    assert (planner.t_safe_s, planner.max_lat_acc_m_s2, planner.max_lat_jerk_m_s3) == (
        expected.t_safe_s, expected.max_lat_acc_m_s2, expected.max_lat_jerk_m_s3)
    assert planner.start_delays_s == (0.0,)  # still the loop's planner parameters
    assert (controller.parameters.min_gap_m, controller.parameters.lane_change_duration_s) == (
        expected.min_gap_m, expected.lane_change_duration_s)
    assert controller.t_safe_s == expected.t_safe_s and controller.rows[-1]["driving_style"] == name


def test_the_adaptive_selector_plans_with_each_rungs_style() -> None:
    """Every rung's planner (built when first used, then cached) has that style's values."""
    kernel = FakeKernel(FakeRoad(length_m=2000.0))
    kernel.start(RunOptions(step_length_s=DT_S))
    kernel.add_vehicle("ego", ["road"], depart_lane_index=0, depart_pos_m=50.0, depart_speed_m_s=20.0)
    kernel.step()
    parameters = ControllerParameters(style="adaptive")
    controller = EgoController(kernel, "ttc-double-quintic", parameters, LaneMission("ego", target_lane_index=0))
    built = []
    for time_s, risk in ((0.0, Risk()), (1.0, Risk(ttc_s=7.0)), (2.0, Risk(ttc_s=3.0)), (3.0, Risk(ttc_s=1.0))):
        styled, planner, fitting = controller.styles.at(time_s, lambda risk=risk: risk)
        style = parameters.styles[controller.styles.current]
        assert planner.parameters.t_safe_s == style.t_safe_s and fitting.parameters.max_lat_jerk_m_s3 == \
            style.max_lat_jerk_m_s3 and styled.min_gap_m == style.min_gap_m
        built.append((controller.styles.current, planner))
    assert [name for name, _ in built] == list(AdaptiveParameters().ladder)
    assert controller.styles.at(4.0, lambda: Risk(ttc_s=1.0))[1] is built[-1][1]  # cached


@pytest.mark.parametrize("style", ["conservative", "adaptive"])
def test_a_runs_resolved_settings_hold_the_style(tmp_path: Path, style: str) -> None:
    """A real (short) SUMO run: resolved.json holds the style, every style's resolved values and, for a
    fixed style, that style's values in the fields the controller plans with; ego_steps logs the style."""
    path = tmp_path / "styled.toml"
    path.write_text(styles_toml(style, CUSTOM), encoding="utf-8")
    result = run(RunSpec(str(path), duration_s=75.0), tmp_path / "run")  # the ego departs by 68.3 s (seeds 1-3)
    assert result.summary["status"] == "ok", result.summary.get("error")
    controller = read_resolved(tmp_path / "run")["settings"]["controller"]
    assert controller["style"] == style
    assert controller["styles"]["conservative"] == {"t_safe_s": 5.0, "min_gap_m": 9.0, "lane_change_duration_s": 4.0,
                                                   "max_lat_acc_m_s2": 2.0, "max_lat_jerk_m_s3": 4.0}
    assert controller["styles"]["cautious"]["t_safe_s"] == 6.0
    if style == "conservative":
        assert (controller["planner"]["t_safe_s"], controller["min_gap_m"], controller["planner"]["max_lat_acc_m_s2"]) \
            == (5.0, 9.0, 2.0)
    steps = pd.read_parquet(tmp_path / "run" / "ego_steps.parquet")
    assert len(steps) and set(steps["driving_style"]) <= set(AdaptiveParameters().ladder) | {"cautious"}
    if style == "conservative":
        assert set(steps["driving_style"]) == {"conservative"}


# --- bad configuration ---------------------------------------------------------------------------------------

@pytest.mark.parametrize(("extra", "field", "expected"), [
    ('[controller.styles.conservative]\nt_safe_s = -1.0\n', "controller.styles.conservative.t_safe_s",
     "positive finite number"),
    ('[controller.styles.baseline]\ntsafe = 3.0\n', "controller.styles.baseline.tsafe", "unknown key"),
    ('[controller.styles.baseline]\nmin_gap_m = "far"\n', "controller.styles.baseline.min_gap_m", "expected"),
    (('[controller.adaptive]\nladder = ["baseline", "sporty"]\nenter_ttc_s = [3.0]\nenter_gap_m = [5.0]\n'
     'enter_closing_m_s = [5.0]\n'), "controller.adaptive.ladder", "unknown style 'sporty'"),
    ('[controller.adaptive]\nenter_ttc_s = [2.0, 4.0, 8.0]\n', "controller.adaptive.enter_ttc_s", "decreasing"),
    ('[controller.adaptive]\nhold_s = -1.0\n', "controller.adaptive.hold_s", ">= 0"),
])
def test_a_bad_style_table_is_one_line_naming_file_field_and_expectation(tmp_path: Path, extra: str, field: str,
                                                                         expected: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(styles_toml("baseline", extra), encoding="utf-8")
    with pytest.raises(InputError) as caught:
        read_scenario_file(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: {field}: ") and expected in message and "\n" not in message


def test_an_unknown_style_name_is_an_error_naming_the_field(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(styles_toml("sporty"), encoding="utf-8")
    with pytest.raises(InputError, match=r"controller\.style: unknown style 'sporty'"):
        read_scenario_file(path)
    with pytest.raises(InputError, match="style"):
        load_dataclass(ControllerParameters, {"style": "adaptive", "styles": {"adaptive": {}}})


def test_an_experiment_configuration_with_an_unknown_style_stops_the_sweep(tmp_path: Path) -> None:
    path = tmp_path / "exp.toml"
    path.write_text('scenarios = ["ramp"]\ndensities_veh_h_lane = [800.0]\nplanners = ["quintic"]\nseeds = 1\n'
                    '[configs.fast]\nstyle = "sporty"\n', encoding="utf-8")
    with pytest.raises(InputError, match=r"configs\.fast\.style: unknown style 'sporty'"):
        load_experiment(path)
    path.write_text('scenarios = ["ramp"]\ndensities_veh_h_lane = [800.0]\nplanners = ["quintic", "sumo"]\nseeds = 1\n'
                    '[configs.calm]\nstyle = "conservative"\nlambda_ttc = 2.0\n', encoding="utf-8")
    runs = load_experiment(path).runs
    quintic = next(r.spec for r in runs if r.spec.planner == "quintic")
    assert quintic.style == "conservative" and quintic.planner_overrides == {"lambda_ttc": 2.0}
    assert next(r.spec for r in runs if r.spec.planner == "sumo").style == ""


def test_cosim_run_style_sets_the_runs_style(tmp_path: Path) -> None:
    """``cosim run ramp --style aggressive``: the bundled ramp (no style of its own) runs with the aggressive
    style's values (T_safe 1.5 s in the planner), as resolved.json says; a scenario's own style name
    works the same way, an unknown one is a one-line error (tests/test_reliability.py)."""
    import contextlib
    import io
    from cosim.cli import main
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", "ramp", "--style", "aggressive", "--duration", "63", "--out", str(tmp_path / "run")])
    assert code == 0
    controller = read_resolved(tmp_path / "run")["settings"]["controller"]
    assert controller["style"] == "aggressive" and controller["planner"]["t_safe_s"] == 1.5
    assert set(pd.read_parquet(tmp_path / "run" / "ego_steps.parquet")["driving_style"]) == {"aggressive"}
