"""Our measures against SUMO's SSM device, per (step, neighbour), on real closed-loop runs.

Following encounters. SSM (``cosim.measures.ssm``) logs the ego's encounters with TTC = gap /
(v_follower - v_leader), gap = leader's back minus follower's front position along their shared lane
(back = front - length), speeds after the step. We recompute ours with
:func:`cosim.measures.pairwise.pairwise_measures` from the stored tables. SSM rows of type 2/3 (following,
ego follower/leader) with ego and foe on the same lane are compared where our definition also sees a
car-following pair (same way, lateral overlap of the outlines).

Time alignment (measured, see ``SSM_TIME_OFFSET_STEPS``): SSM's row at ``time`` t is the state after the
step t -> t + dt, which our tables log at ``time_s`` t + dt (before the next step). A shift of 0 or 2
steps gives median differences of 0.15-3 s; a shift of 1 gives 0.003 s. The ego's lane and lane position
must then agree too (checked). SSM's last row (state at the end time) has no logged counterpart.

Where the two differ, and why. The speeds are the same SUMO doubles, so the closing speed is the same;
the one systematic difference is the gap. Ours is the distance the follower's *outline* can move along
its heading before touching the leader's outline; SSM's takes lane positions, i.e. the body as an
untilted box along the lane. A vehicle whose heading deviates by ``a`` from its lane (SUMO tilts vehicles
that move sideways: one stopped at the end of the acceleration lane at 15 deg, the ego during its lane
change) reaches L (1 - cos a) + W |sin a| / 2 less or more along the lane at its back and
W |sin a| / 2 at its front than that box, when the follower's path covers the whole width; when it
covers only part of a turned body (the lane-changing ego half across the line), the first contact is on
that body's side, up to a body length further forward (measured: 2.26 m on issue 15's highway run, ego
turned 5 deg, the follower in the ego's target lane). So we require: ours = SSM's TTC x (our gap / SSM's
gap) within 0.05 s (SSM's gap from its own lane positions: the gap is the only difference; TTCs compared
up to 100 s), raw agreement within 0.05 s where both vehicles are within 1 deg of their lane, and
|our gap - SSM's gap| beyond the full-width tilt bound (plus the follower's path along its heading, not
the lane: gap (1/cos a - 1)) only with a turned body and by at most a body length more.
The runs ask SUMO for 4 decimals (``--sumo-arg precision=4``, composing with ``--ssm``).

Adjacent-lane encounters (type 4). SSM gives them no TTC. Ours sees a car-following conflict where an
outline reaches across: the lane-changing ego turned by ~5 deg (issue 15's highway example) or a neighbour
turned into the ego's lane. Checked: every such row has a body turned by more than 0.5 deg from its lane,
or centres closer than the half-width sum (sublane positions overlapping across a lane line).

Crossing and merging encounters (types 5-17, 20). SSM estimates conflict entry times along both routes
to a conflict point; ours measures crossing traffic by TTC_2D (constant headings) and PET, and never by
car-following TTC. Checked: SSM's crossing rows are all pairs whose headings differ by 30 deg or more
(so ours gives them no car-following TTC: issue 15's oncoming car scored as car following cannot
recur), and in a crossing's phases (12-17) neither gives a TTC. PETs: on intersection runs whose left
turn crosses oncoming traffic, every PET of ours has an SSM PET for the same foe and each SSM PET within
our horizon has ours, within 0.6 s (``test_crossing_pets_agree_with_ssm`` says why they differ).
Reported: SSM merging rows with a finite TTC where ours has none (SSM extrapolates along the route
through the junction; a straight-line TTC_2D does not).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import sumolib

from cosim.errors import InputError
from cosim.experiment.runner import RunSpec, run
from cosim.experiment.scenario import load_scenario
from cosim.experiment.store import EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE
from cosim.measures.encroachment import post_encroachment
from cosim.measures.pairwise import pairwise_measures
from cosim.measures.ssm import (ENCOUNTER_FOLLOWING_FOLLOWER, ENCOUNTER_FOLLOWING_LEADER, SSM_PET_COLUMNS,
                                SSM_STEP_COLUMNS, SSM_TIME_OFFSET_STEPS, read_ssm_pets, read_ssm_steps)
from cosim.sumo.netbuild import net_file

STEP_LENGTH_S = 0.1           # [s] step of the bundled scenarios
TTC_TOLERANCE_S = 0.05        # [s] required agreement (SSM prints 4 decimals here)
LANE_POSITION_TOLERANCE_M = 0.006  # [m] SSM prints lane positions with 4 decimals here
SSM_PRECISION_ARGS = ("precision=4",)  # --sumo-arg: SSM writes with SUMO's output precision
TURNED_RAD = math.radians(0.5)  # a body this far from its lane's direction is "turned"
ANY_TURN_RAD = 1e-6  # [rad] a body turned by more than this reaches across its upright extent
COMPARED_UP_TO_S = 100.0  # [s] TTCs compared as min(TTC, this): beyond, 4-decimal lane positions over a
#                            closing speed near 0 leave more than the tolerance
SAME_WAY_RAD = math.radians(30.0)  # cosim.measures.following.SAME_WAY_MAX_ANGLE_RAD
ALIGNED_HEADING_RAD = math.radians(1.0)  # both vehicles this close to their lane: no tilt term needed
CRITICAL_TTC_S = 10.0         # [s] the comparison must include TTCs below this ...
MIN_CRITICAL_ROWS = 100       # ... in at least this many rows over all runs
MIN_ROWS_PER_RUN = 50         # and every run must compare at least this many rows
MIN_ALIGNED_ROWS = 100        # rows compared without the tilt term, over all runs
PET_KEYS = ("x_m", "y_m", "heading_rad", "length_m", "width_m")

# (scenario, planner, seed, duration [s]): runs whose ego has TTCs below 10 s with a same-lane leader or
# follower (measured: minimum TTC 2.16 s, 6.36 s and 1.93 s; warm-up 60 s on both networks), issue 15's
# highway run (adjacent-lane encounters of the turned ego) and an intersection run (crossing, merging).
RUNS = (("ramp", "ttc-double-quintic", 1, 120.0),
        ("highway", "ttc-double-quintic", 4, 150.0),
        ("ramp", "sumo", 1, 120.0),
        ("highway", "ttc-double-quintic", 3, 100.0),
        ("intersection", "ttc-double-quintic", 1, 140.0))
ADJACENT_RUN = ("highway", "ttc-double-quintic", 3, 100.0)
CROSSING_RUN = ("intersection", "ttc-double-quintic", 1, 140.0)
ENCOUNTER_ADJACENT = 4
ENCOUNTERS_MERGING = (5, 6, 7, 8)
ENCOUNTERS_CROSSING = (9, 10, 11, 20)  # crossing, crossing leader / follower, oncoming
ENCOUNTERS_CONFLICT_AREA = (12, 13, 14, 15, 16, 17)  # a crossing's phases: ego / foe / both entered, left
# intersection runs (scenario, planner, density [veh/h/lane], seed, duration [s]) whose left turn crosses
# oncoming traffic close enough for SSM to write PETs (measured: 6 PETs of 0.83-5.20 s), besides CROSSING_RUN's
PET_RUNS = (("intersection", "ttc-double-quintic", 800.0, 1, 140.0),
            ("intersection", "ttc-double-quintic", 800.0, 2, 140.0),
            ("intersection", "sumo", 800.0, 1, 140.0),
            ("intersection", "ttc-double-quintic", 1600.0, 3, 140.0))
PET_TOLERANCE_S = 0.6  # [s] |our PET - SSM's| (measured at most 0.53 s; see test_crossing_pets_agree_with_ssm)
MIN_PETS_COMPARED = 6
PET_HORIZON_S = 5.0  # [s] cosim.measures.encroachment.PET_HORIZON_S: ours ends there


# --- the parser, on hand-written files --------------------------------------------------------------------

_SSM_TEXT = """<?xml version="1.0" encoding="UTF-8"?>
<SSMLog>
    <conflict begin="1.00" end="1.20" ego="ego" foe="a">
        <timeSpan values="1.00 1.10 1.20"/>
        <typeSpan values="2 2 18"/>
        <egoLane values="e_0 e_0 e_1"/>
        <egoLanePosition values="10.00 12.00 14.00"/>
        <foeLane values="e_0 e_0 e_0"/>
        <foeLanePosition values="30.00 31.00 32.00"/>
        <TTCSpan values="15.00 NA 0.00"/>
        <minTTC time="1.20" position="NA" type="2" value="0.00" speed="1.00"/>
        <DRACSpan values="0.05 NA NA"/>
    </conflict>
    <conflict begin="2.00" end="2.00" ego="ego" foe="b">
        <timeSpan values="2.00"/>
        <typeSpan values="3"/>
        <TTCSpan values="4.25"/>
    </conflict>
</SSMLog>
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "ssm.xml"
    path.write_text(text, encoding="utf-8")
    return path


def test_parser_reads_every_step_and_turns_na_into_nan(tmp_path: Path) -> None:
    table = read_ssm_steps(_write(tmp_path, _SSM_TEXT))
    assert tuple(table.columns) == SSM_STEP_COLUMNS
    assert table["time_s"].tolist() == [1.0, 1.1, 1.2, 2.0]
    assert table["foe_id"].tolist() == ["a", "a", "a", "b"]
    assert table["encounter_type"].tolist() == [2, 2, 18, 3]
    assert table["encounter_type"].dtype == np.int64
    np.testing.assert_array_equal(table["ssm_ttc_s"], [15.0, np.nan, 0.0, 4.25])
    np.testing.assert_array_equal(table["ssm_drac_m_s2"], [0.05, np.nan, np.nan, np.nan])  # b: no DRACSpan
    assert table["ego_lane"].tolist() == ["e_0", "e_0", "e_1", ""]  # b: lanes not written
    np.testing.assert_array_equal(table["foe_lane_pos_m"], [30.0, 31.0, 32.0, np.nan])


def test_parser_of_a_file_without_conflicts_is_empty(tmp_path: Path) -> None:
    table = read_ssm_steps(_write(tmp_path, "<SSMLog>\n</SSMLog>\n"))
    assert len(table) == 0 and tuple(table.columns) == SSM_STEP_COLUMNS


@pytest.mark.parametrize("text, field", [
    (_SSM_TEXT.replace('<timeSpan values="2.00"/>', ""), "timeSpan"),
    (_SSM_TEXT.replace('<TTCSpan values="15.00 NA 0.00"/>', '<TTCSpan values="15.00 NA"/>'), "TTCSpan"),
    (_SSM_TEXT.replace('<egoLane values="e_0 e_0 e_1"/>', '<egoLane values="e_0"/>'), "egoLane"),
    (_SSM_TEXT.replace('values="2 2 18"', 'values="2 x 18"'), "typeSpan"),
    (_SSM_TEXT.replace('ego="ego" foe="b"', 'ego="ego"'), "conflict"),
    (_SSM_TEXT.replace("</SSMLog>", ""), None),
])
def test_parser_rejects_malformed_files_naming_file_and_element(tmp_path: Path, text: str,
                                                                field: str | None) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as error:
        read_ssm_steps(path)
    assert str(path) in str(error.value)
    if field is not None:
        assert field in str(error.value)


def test_parser_names_a_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        read_ssm_steps(tmp_path / "absent.xml")
    with pytest.raises(InputError, match="not found"):
        read_ssm_pets(tmp_path / "absent.xml")


def test_pet_parser_reads_the_conflicts_with_a_pet(tmp_path: Path) -> None:
    text = _SSM_TEXT.replace('<DRACSpan values="0.05 NA NA"/>', '<DRACSpan values="0.05 NA NA"/>\n'
                             '        <PET time="NA" position="NA" type="NA" value="NA" speed="NA"/>')
    text = text.replace('<TTCSpan values="4.25"/>', '<TTCSpan values="4.25"/>\n'
                        '        <PET time="2.0699" position="1.0,2.0" type="17" value="3.6717" speed="12.3"/>')
    table = read_ssm_pets(_write(tmp_path, text))
    assert tuple(table.columns) == SSM_PET_COLUMNS and len(table) == 1
    assert table.iloc[0].to_dict() == {"ego_id": "ego", "foe_id": "b", "pet_s": 3.6717, "time_s": 2.0699,
                                       "encounter_type": 17}
    assert read_ssm_pets(_write(tmp_path, _SSM_TEXT)).empty
    with pytest.raises(InputError, match="PET"):
        read_ssm_pets(_write(tmp_path, text.replace('value="3.6717"', 'value="x"')))


# --- the cross-check on closed-loop runs ------------------------------------------------------------------

class LaneHeadings:
    """Direction of a lane at a position [rad, mathematical angle], from the run's network file: that of
    the lane shape's segment holding the position (positions beyond either end take the end segment)."""

    def __init__(self, scenario: str) -> None:
        self.net = sumolib.net.readNet(str(net_file(load_scenario(scenario).network)), withInternal=True)
        self._segments: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def _lane(self, lane_id: str) -> tuple[np.ndarray, np.ndarray]:
        if lane_id not in self._segments:
            shape = np.asarray(self.net.getLane(lane_id).getShape(), dtype=float)
            step = np.diff(shape, axis=0)
            starts = np.concatenate([[0.0], np.cumsum(np.hypot(step[:, 0], step[:, 1]))[:-1]])
            self._segments[lane_id] = (starts, np.arctan2(step[:, 1], step[:, 0]))
        return self._segments[lane_id]

    def at(self, lane_ids: np.ndarray, positions_m: np.ndarray) -> np.ndarray:
        headings = np.empty(len(lane_ids))
        for k, (lane, position) in enumerate(zip(lane_ids, positions_m)):
            starts, angles = self._lane(lane)
            headings[k] = angles[max(int(np.searchsorted(starts, position, side="right")) - 1, 0)]
        return headings


def _tilt(heading_rad: np.ndarray, lane_heading_rad: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * (heading_rad - lane_heading_rad)))


def following_comparison(run_dir: Path, scenario: str) -> tuple[pd.DataFrame, dict[str, int]]:
    """SSM's same-lane following rows joined with our pairwise measures at the aligned step.

    Returns the joined table (our ``time_s``, SSM's columns, ours, the tilt term) and counts of rows left
    out: SSM's last step (no logged counterpart), and pairs that are not laterally overlapping for us.
    """
    ssm = read_ssm_steps(run_dir / "sumo" / "ssm.xml")
    ssm = ssm[ssm["encounter_type"].isin([ENCOUNTER_FOLLOWING_FOLLOWER, ENCOUNTER_FOLLOWING_LEADER])
              & (ssm["ego_lane"] == ssm["foe_lane"])]
    ego = pd.read_parquet(run_dir / EGO_STEPS_FILE)
    neighbours = pd.read_parquet(run_dir / NEIGHBOUR_STEPS_FILE)
    ours = pairwise_measures(ego, neighbours, step_length_s=STEP_LENGTH_S)
    ours["step"] = np.rint(ours["time_s"] / STEP_LENGTH_S).astype(np.int64)
    ours[["foe_heading_rad", "foe_length_m", "foe_width_m"]] = neighbours[["heading_rad", "length_m",
                                                                           "width_m"]].to_numpy()
    ego_columns = ego.assign(step=np.rint(ego["time_s"] / STEP_LENGTH_S).astype(np.int64),
                             our_ego_lane=ego["edge_id"].astype(str) + "_" + ego["lane_index"].astype(str))
    ego_columns = ego_columns.rename(columns={"heading_rad": "ego_heading_rad", "length_m": "ego_length_m",
                                              "width_m": "ego_width_m", "speed_m_s": "ego_speed_m_s",
                                              "lane_pos_m": "our_ego_lane_pos_m"})
    ours = ours.merge(ego_columns[["step", "ego_heading_rad", "ego_length_m", "ego_width_m", "ego_speed_m_s",
                                   "our_ego_lane_pos_m", "our_ego_lane"]], on="step")
    ssm = ssm.assign(step=np.rint(ssm["time_s"] / STEP_LENGTH_S).astype(np.int64) + SSM_TIME_OFFSET_STEPS)
    last_step = int(ours["step"].max()) if len(ours) else -1
    joined = ssm.drop(columns="time_s").merge(ours, left_on=["step", "foe_id"],
                                              right_on=["step", "vehicle_id"], how="left")
    counts = {"ssm_rows": len(ssm), "after_last_logged_step": int((joined["step"] > last_step).sum()),
              "not_in_our_neighbours": int((joined["vehicle_id"].isna() & (joined["step"] <= last_step)).sum())}
    joined = joined[joined["vehicle_id"].notna()].copy()
    overlap = joined["lateral_overlap"].astype(bool)
    counts["not_laterally_overlapping"] = int((~overlap).sum())
    joined = joined[overlap].copy()
    headings = LaneHeadings(scenario)
    ego_tilt = _tilt(joined["ego_heading_rad"].to_numpy(float),
                     headings.at(joined["ego_lane"].to_numpy(), joined["ego_lane_pos_m"].to_numpy(float)))
    foe_tilt = _tilt(joined["foe_heading_rad"].to_numpy(float),
                     headings.at(joined["foe_lane"].to_numpy(), joined["foe_lane_pos_m"].to_numpy(float)))
    assert np.isfinite(ego_tilt).all() and np.isfinite(foe_tilt).all(), "a lane heading could not be evaluated"
    ego_leads = (joined["encounter_type"] == ENCOUNTER_FOLLOWING_LEADER).to_numpy()
    ego_front, foe_front = joined["ego_lane_pos_m"].to_numpy(float), joined["foe_lane_pos_m"].to_numpy(float)
    ego_length, foe_length = joined["ego_length_m"].to_numpy(float), joined["foe_length_m"].to_numpy(float)
    joined["ssm_gap_m"] = np.where(ego_leads, ego_front - ego_length - foe_front, foe_front - foe_length - ego_front)
    width = joined[["ego_width_m", "foe_width_m"]].to_numpy(float)
    follower_tilt = np.where(ego_leads, foe_tilt, ego_tilt)
    joined["tilt_bound_m"] = (ego_length * (1 - np.cos(ego_tilt)) + width[:, 0] * np.abs(np.sin(ego_tilt))
                              + foe_length * (1 - np.cos(foe_tilt)) + width[:, 1] * np.abs(np.sin(foe_tilt))
                              + np.abs(joined["ssm_gap_m"]) * (1 / np.cos(follower_tilt) - 1))
    joined["aligned"] = (np.abs(ego_tilt) < ALIGNED_HEADING_RAD) & (np.abs(foe_tilt) < ALIGNED_HEADING_RAD)
    joined["ego_tilt_rad"], joined["foe_tilt_rad"] = ego_tilt, foe_tilt
    return joined, counts


def encounter_comparison(run_dir: Path, scenario: str) -> pd.DataFrame:
    """Every SSM row (all encounter types) joined with our pairwise measures of that foe at that step,
    with the heading difference of the pair, each body's turn from its lane and the upright overlap test
    (|rel_d| below the half-width sum)."""
    ssm = read_ssm_steps(run_dir / "sumo" / "ssm.xml")
    ego = pd.read_parquet(run_dir / EGO_STEPS_FILE)
    neighbours = pd.read_parquet(run_dir / NEIGHBOUR_STEPS_FILE)
    ours = pairwise_measures(ego, neighbours, step_length_s=STEP_LENGTH_S)
    ours["step"] = np.rint(ours["time_s"] / STEP_LENGTH_S).astype(np.int64)
    ours[["foe_heading_rad", "rel_d_m", "foe_width_m"]] = neighbours[["heading_rad", "rel_d_m", "width_m"]].to_numpy()
    ego_columns = ego.assign(step=np.rint(ego["time_s"] / STEP_LENGTH_S).astype(np.int64))
    ego_columns = ego_columns.rename(columns={"heading_rad": "ego_heading_rad", "width_m": "ego_width_m"})
    ours = ours.merge(ego_columns[["step", "ego_heading_rad", "ego_width_m"]], on="step")
    ssm = ssm.assign(step=np.rint(ssm["time_s"] / STEP_LENGTH_S).astype(np.int64) + SSM_TIME_OFFSET_STEPS)
    joined = ssm.drop(columns="time_s").merge(ours, left_on=["step", "foe_id"], right_on=["step", "vehicle_id"])
    joined["pair_turn_rad"] = np.abs(_tilt(joined["foe_heading_rad"].to_numpy(float),
                                           joined["ego_heading_rad"].to_numpy(float)))
    headings = LaneHeadings(scenario)
    for who in ("ego", "foe"):
        joined[f"{who}_turn_rad"] = np.abs(_tilt(joined[f"{who}_heading_rad"].to_numpy(float), headings.at(
            joined[f"{who}_lane"].to_numpy(), joined[f"{who}_lane_pos_m"].to_numpy(float))))
    joined["upright_overlap"] = joined["rel_d_m"].abs() < 0.5 * (joined["ego_width_m"] + joined["foe_width_m"])
    return joined


@pytest.fixture(scope="module")
def run_dirs(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple, Path]:
    root = tmp_path_factory.mktemp("ssm_runs")
    folders = {}
    for scenario, planner, seed, duration in RUNS:
        out = root / f"{scenario}-{planner}-{seed}"
        summary = run(RunSpec(scenario, planner=planner, seed=seed, duration_s=duration, ssm=True,
                              sumo_args=SSM_PRECISION_ARGS), out).summary
        assert summary["status"] == "ok", summary["error"]
        folders[(scenario, planner, seed, duration)] = out
    return folders


@pytest.fixture(scope="module")
def comparisons(run_dirs) -> dict[tuple, tuple[pd.DataFrame, dict[str, int]]]:
    return {key: following_comparison(folder, key[0]) for key, folder in run_dirs.items()}


def _listing(rows: pd.DataFrame, value: pd.Series, limit: int = 15) -> str:
    worst = rows.assign(value=value).sort_values("value", ascending=False).head(limit)
    return "\n".join(f"  t={r.time_s:.1f} s foe {r.foe_id} type {r.encounter_type}: ours {r.ttc_s:.4f} s, "
                     f"SSM {r.ssm_ttc_s:.2f} s, closing {r.closing_speed_m_s:.4g} m/s, |diff| {r.value:.4g}"
                     for r in worst.itertuples())


@pytest.mark.sumo
@pytest.mark.parametrize("key", RUNS, ids=[f"{s}-{p}-seed{n}" for s, p, n, _ in RUNS])
def test_time_alignment_puts_the_ego_in_the_same_place(comparisons, key) -> None:
    joined, _ = comparisons[key]
    assert (joined["ego_lane"] == joined["our_ego_lane"]).all()
    offset = np.abs(joined["ego_lane_pos_m"] - joined["our_ego_lane_pos_m"])
    assert offset.max() <= LANE_POSITION_TOLERANCE_M, f"max |ego lane position difference| {offset.max():.4f} m"


@pytest.mark.sumo
@pytest.mark.parametrize("key", RUNS, ids=[f"{s}-{p}-seed{n}" for s, p, n, _ in RUNS])
def test_car_following_ttc_agrees_with_ssm(comparisons, key) -> None:
    joined, counts = comparisons[key]
    ours_finite, ssm_finite = np.isfinite(joined["ttc_s"]), np.isfinite(joined["ssm_ttc_s"])
    one_sided = joined[ours_finite != ssm_finite]
    assert one_sided.empty, "finite on one side only (pair, time):\n" + _listing(one_sided, one_sided["gap_m"])
    both = joined[ours_finite & ssm_finite]
    capped = both["ttc_s"] <= COMPARED_UP_TO_S
    expected = (both["ssm_ttc_s"] * both["gap_m"] / both["ssm_gap_m"]).where(capped, COMPARED_UP_TO_S)
    difference = (both["ttc_s"].clip(upper=COMPARED_UP_TO_S) - expected.clip(upper=COMPARED_UP_TO_S)).abs()
    raw = (both["ttc_s"] - both["ssm_ttc_s"]).abs().where(capped, 0.0)
    gap_difference = (both["gap_m"] - both["ssm_gap_m"]).abs()
    worst = both.assign(value=gap_difference).sort_values("value").iloc[-1]
    report = (f"{key}: {len(both)} rows compared ({int((both['ttc_s'] < CRITICAL_TTC_S).sum())} below "
              f"{CRITICAL_TTC_S:g} s, {both['foe_id'].nunique()} foes), left out {counts}; max |diff| with SSM's "
              f"TTC rescaled to our gap {difference.max():.4f} s, raw {raw.max():.4g} s; |gap diff| max "
              f"{gap_difference.max():.4f} m (t={worst['time_s']:.1f} s, foe {worst['foe_id']}, turned "
              f"{math.degrees(max(abs(worst['ego_tilt_rad']), abs(worst['foe_tilt_rad']))):.2f} deg), "
              f"{int((gap_difference > both['tilt_bound_m'] + LANE_POSITION_TOLERANCE_M).sum())} rows beyond the "
              f"full-overlap tilt bound, "
              f"aligned rows max {gap_difference[both['aligned']].max():.4f} m")
    print(report)
    assert len(both) >= MIN_ROWS_PER_RUN, report
    assert not difference.isna().any()
    bad = difference > TTC_TOLERANCE_S
    assert not bad.any(), report + "\ndisagreements:\n" + _listing(both[bad], difference[bad])
    aligned = both["aligned"]
    bad_raw = aligned & (raw > TTC_TOLERANCE_S)
    assert not bad_raw.any(), report + "\naligned disagreements:\n" + _listing(both[bad_raw], raw[bad_raw])
    # beyond the bound only where a turned body is seen partly by the follower's path: first contact on
    # its side, up to a body length from its back
    beyond = gap_difference > both["tilt_bound_m"] + LANE_POSITION_TOLERANCE_M
    turned = (both["ego_tilt_rad"].abs() > TURNED_RAD) | (both["foe_tilt_rad"].abs() > TURNED_RAD)
    length = both[["ego_length_m", "foe_length_m"]].max(axis=1)
    unexplained = beyond & (~turned | (gap_difference > length + both["tilt_bound_m"]))
    assert not unexplained.any(), report + "\nunexplained gap differences:\n" + _listing(
        both[unexplained], gap_difference[unexplained])


@pytest.mark.sumo
def test_comparison_covers_critical_and_aligned_encounters(comparisons) -> None:
    compared = pd.concat([joined[np.isfinite(joined["ttc_s"]) & np.isfinite(joined["ssm_ttc_s"])]
                          for joined, _ in comparisons.values()])
    critical = int((compared["ttc_s"] < CRITICAL_TTC_S).sum())
    aligned = int(compared["aligned"].sum())
    assert critical >= MIN_CRITICAL_ROWS, f"only {critical} compared rows with TTC < {CRITICAL_TTC_S:g} s"
    assert aligned >= MIN_ALIGNED_ROWS, f"only {aligned} compared rows with both vehicles aligned"


@pytest.mark.sumo
def test_adjacent_lane_encounters_where_an_outline_reaches_across(run_dirs) -> None:
    rows = []
    for key, folder in run_dirs.items():
        joined = encounter_comparison(folder, key[0])
        adjacent = joined[joined["encounter_type"] == ENCOUNTER_ADJACENT]
        assert adjacent["ssm_ttc_s"].isna().all(), f"{key}: SSM gave an adjacent-lane TTC"
        rows.append(adjacent[adjacent["lateral_overlap"].astype(bool)].assign(run=str(key)))
    seen = pd.concat(rows)
    turned = (seen["ego_turn_rad"] > TURNED_RAD) | (seen["foe_turn_rad"] > TURNED_RAD)
    # any rotation reaches (L/2) sin(turn) across: 2.25 m x sin(0.3 deg) = 0.012 m, enough for a neighbour
    # 1.805 m to the side of the 1.8 m overlap limit; so only untilted bodies must overlap upright
    tilted = (seen["ego_turn_rad"] > ANY_TURN_RAD) | (seen["foe_turn_rad"] > ANY_TURN_RAD)
    unexplained = seen[~tilted & ~seen["upright_overlap"]]
    print(f"adjacent-lane rows where ours car-follows: {len(seen)} ({int(turned.sum())} with a body turned "
          f"> 0.5 deg, {int((~turned).sum())} with untilted bodies overlapping across the lane line), "
          f"{int(np.isfinite(seen['ttc_s']).sum())} with a finite TTC (min {seen['ttc_s'].min():.2f} s)")
    assert unexplained.empty, unexplained[["run", "foe_id", "gap_m", "rel_d_m", "ego_turn_rad"]].to_string()
    in_issue_run = seen[seen["run"] == str(ADJACENT_RUN)]
    assert (np.isfinite(in_issue_run["ttc_s"]) & (in_issue_run["ego_turn_rad"] > TURNED_RAD)).any(), \
        "issue 15's highway run shows no adjacent-lane conflict of the turned ego"


@pytest.mark.sumo
def test_crossing_encounters_are_not_car_following(run_dirs) -> None:
    joined = encounter_comparison(run_dirs[CROSSING_RUN], CROSSING_RUN[0])
    crossing = joined[joined["encounter_type"].isin(ENCOUNTERS_CROSSING)]
    merging = joined[joined["encounter_type"].isin(ENCOUNTERS_MERGING)]
    assert len(crossing) > 50, f"only {len(crossing)} crossing rows"  # enough for the checks below to bite
    assert (crossing["pair_turn_rad"] >= SAME_WAY_RAD).all(), crossing["pair_turn_rad"].min()
    assert not np.isfinite(crossing["ttc_s"]).any()
    ssm_only = merging[np.isfinite(merging["ssm_ttc_s"]) & ~np.isfinite(merging["ttc_s"])
                       & ~np.isfinite(merging["ttc2d_s"])]
    ego, neighbours = (pd.read_parquet(run_dirs[CROSSING_RUN] / name) for name in (EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE))
    pets = post_encroachment(np.rint(ego.sort_values("time_s")["time_s"] / STEP_LENGTH_S).astype(int).to_numpy(),
                             {k: ego.sort_values("time_s")[k].to_numpy(float) for k in PET_KEYS},
                             np.rint(neighbours["time_s"] / STEP_LENGTH_S).astype(int).to_numpy(),
                             neighbours["vehicle_id"].to_numpy(),
                             {k: neighbours[k].to_numpy(float) for k in PET_KEYS}, step_length_s=STEP_LENGTH_S)
    ssm_foes = set(joined["foe_id"])
    print(f"{CROSSING_RUN}: {len(crossing)} crossing/oncoming rows, all >= 30 deg apart, none car-following; "
          f"{len(merging)} merging rows, {len(ssm_only)} with an SSM TTC (min {ssm_only['ssm_ttc_s'].min():.2f} s) "
          f"where ours has neither TTC nor TTC_2D; our PETs: "
          + ", ".join(f"{r.vehicle_id} {r.pet_s:.1f} s at {np.degrees(r.conflict_angle_rad):.0f} deg"
                      for r in pets.itertuples()))
    assert len(pets) > 0 and set(pets["vehicle_id"]) <= set(neighbours["vehicle_id"])
    assert set(pets.loc[pets["pet_s"] < 5.0, "vehicle_id"]) <= ssm_foes, "a PET conflict SSM never saw"


def _our_pets(run_dir: Path) -> pd.DataFrame:
    ego, neighbours = (pd.read_parquet(run_dir / name) for name in (EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE))
    ego = ego.sort_values("time_s")
    return post_encroachment(np.rint(ego["time_s"] / STEP_LENGTH_S).astype(int).to_numpy(),
                             {k: ego[k].to_numpy(float) for k in PET_KEYS},
                             np.rint(neighbours["time_s"] / STEP_LENGTH_S).astype(int).to_numpy(),
                             neighbours["vehicle_id"].to_numpy(),
                             {k: neighbours[k].to_numpy(float) for k in PET_KEYS}, step_length_s=STEP_LENGTH_S)


@pytest.fixture(scope="module")
def pet_run_dirs(tmp_path_factory: pytest.TempPathFactory, run_dirs) -> dict[tuple, Path]:
    root = tmp_path_factory.mktemp("ssm_pet_runs")
    folders = {(CROSSING_RUN[0], CROSSING_RUN[1], None, CROSSING_RUN[2], CROSSING_RUN[3]): run_dirs[CROSSING_RUN]}
    for scenario, planner, density, seed, duration in PET_RUNS:
        out = root / f"{scenario}-{planner}-{density:g}-{seed}"
        summary = run(RunSpec(scenario, planner=planner, density_veh_h_lane=density, seed=seed, duration_s=duration,
                              ssm=True, sumo_args=SSM_PRECISION_ARGS), out).summary
        assert summary["status"] == "ok", summary["error"]
        folders[(scenario, planner, density, seed, duration)] = out
    return folders


@pytest.mark.sumo
def test_crossing_pets_agree_with_ssm(pet_run_dirs) -> None:
    """Both see the same crossing conflicts, and their PETs differ by the conflict areas' definitions.

    SSM (cosim.measures.ssm): along each path the conflict area begins where the path enters the other's
    lane and is the other vehicle's width long whatever the crossing angle, with entry and exit times
    interpolated within the step. Ours (cosim.measures.encroachment): the ground where the two outlines
    actually overlapped, on the 0.1 s grid (from above, within about one step). Measured: ours 0.13-0.53 s
    longer in 6 of 7 pairs (the oncoming cars at 150-155 deg most), 0.30 s shorter in one (117 deg, the ego
    first, the oncoming car on the junction's slanted internal lane). Every PET of ours has an SSM PET.
    """
    rows = []
    for key, folder in pet_run_dirs.items():
        ssm = read_ssm_pets(folder / "sumo" / "ssm.xml").groupby("foe_id")["pet_s"].min()
        ours = _our_pets(folder).set_index("vehicle_id")
        for foe in sorted(set(ssm.index) | set(ours.index)):
            rows.append({"run": "-".join(str(v) for v in key if v is not None), "foe": foe,
                         "ssm_pet_s": ssm.get(foe, math.nan),
                         "our_pet_s": ours["pet_s"].get(foe, math.nan),
                         "angle_deg": math.degrees(ours["conflict_angle_rad"].get(foe, math.nan)),
                         "ego_first": ours["ego_first"].get(foe, None)})
    table = pd.DataFrame(rows)
    table["difference_s"] = table["our_pet_s"] - table["ssm_pet_s"]
    print("\n" + table.to_string(index=False))
    ours_only = table[table["ssm_pet_s"].isna()]
    assert ours_only.empty, "a PET of ours where SSM saw no crossing conflict:\n" + ours_only.to_string()
    missed = table[table["our_pet_s"].isna() & (table["ssm_pet_s"] < PET_HORIZON_S - PET_TOLERANCE_S)]
    assert missed.empty, "an SSM PET within our horizon that we do not see:\n" + missed.to_string()
    both = table.dropna(subset=["ssm_pet_s", "our_pet_s"])
    assert len(both) >= MIN_PETS_COMPARED, f"only {len(both)} PETs compared"
    assert (both["difference_s"].abs() <= PET_TOLERANCE_S).all(), both.to_string()
    assert (both["difference_s"] > 0).sum() > len(both) / 2  # our outlines cover less ground than SSM's area
    assert (both["angle_deg"] >= 30.0).all()


@pytest.mark.sumo
def test_conflict_area_phases(run_dirs) -> None:
    """SSM's crossing phases (types 12-17, a vehicle in or past the conflict area): ours never gives them a
    car-following TTC while the two go at an angle, and SSM gives none. Measured: the rows where the two
    point the same way are SSM's "ego left the conflict area" (type 14): the ego leaving northwards, the
    crossing car still approaching northwards on the opposite road before its own left turn."""
    joined = encounter_comparison(run_dirs[CROSSING_RUN], CROSSING_RUN[0])
    phases = joined[joined["encounter_type"].isin(ENCOUNTERS_CONFLICT_AREA)]
    assert len(phases) > 50, f"only {len(phases)} conflict-area rows"
    at_angle = phases["pair_turn_rad"] >= SAME_WAY_RAD
    assert not np.isfinite(phases.loc[at_angle, "ttc_s"]).any()
    assert phases["ssm_ttc_s"].isna().all(), "SSM gave a TTC in a crossing phase"
    same_way = phases[~at_angle]
    print(f"{CROSSING_RUN}: {len(phases)} conflict-area rows, {int(at_angle.sum())} at 30 deg or more; "
          f"{len(same_way)} going the same way (types {sorted(same_way['encounter_type'].unique())}), "
          f"{int(np.isfinite(same_way['ttc_s']).sum())} with a car-following TTC of ours")
