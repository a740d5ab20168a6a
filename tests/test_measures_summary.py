"""summarise: end-to-end on runs built so that every summary value is known by hand."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from cosim.errors import InputError
from cosim.measures import summarise
from cosim.measures.synthetic import ego_table, neighbour_table, synthetic_run
from cosim.schema import COMFORT_SUMMARY_COLUMNS, CROSSING_SUMMARY_COLUMNS, SAFETY_SUMMARY_COLUMNS

DT = 0.1  # [s]
TTC_SERIES = [math.inf, 3.0, 2.0, 1.0, 0.5, 1.5, 4.0, 0.0]  # wanted per-step minimum TTC [s]
EGO_SPEED, LEADER_SPEED = 20.0, 15.0  # [m/s]: closing at 5 m/s


def ttc_series_run() -> tuple[pd.DataFrame, pd.DataFrame]:
    """Ego 5 m long at 20 m/s; at each step a 4 m leader at 15 m/s with gap = 5 m/s x TTC_SERIES[k].

    Step 0 has no neighbour (TTC inf). A second neighbour in the next lane (3.2 m to the left,
    no lateral overlap) is always present and never counts.
    """
    time = np.arange(len(TTC_SERIES)) * DT
    ego_x = EGO_SPEED * DT * np.arange(len(TTC_SERIES))  # 2 m per step, exact in binary
    ego = ego_table(time, x_m=ego_x, speed_m_s=EGO_SPEED, length_m=5.0, width_m=1.8)
    k = np.arange(1, len(TTC_SERIES))
    gap = 5.0 * np.array(TTC_SERIES[1:])
    rel_s = gap + 4.5
    leader = neighbour_table(time[k], "lead", x_m=ego_x[k] + rel_s, rel_s_m=rel_s,
                             speed_m_s=LEADER_SPEED, rel_vs_m_s=LEADER_SPEED, length_m=4.0, width_m=1.8)
    side = neighbour_table(time, "side", x_m=ego_x + 2.0, y_m=3.2, rel_s_m=2.0, rel_d_m=3.2,
                           speed_m_s=EGO_SPEED, rel_vs_m_s=EGO_SPEED)
    return ego, pd.concat([leader, side], ignore_index=True)


def test_returns_exactly_the_schema_columns() -> None:
    ego, nb = ttc_series_run()
    result = summarise(ego, nb, step_length_s=DT, ego_id="ego")
    assert tuple(result) == SAFETY_SUMMARY_COLUMNS + COMFORT_SUMMARY_COLUMNS + CROSSING_SUMMARY_COLUMNS


def test_exposure_gaps_and_drac_of_a_known_ttc_series() -> None:
    ego, nb = ttc_series_run()
    result = summarise(ego, nb, step_length_s=DT, ego_id="ego")
    assert result["min_ttc_s"] == 0.0
    assert (result["share_ttc_below_1s"], result["share_ttc_below_2s"], result["share_ttc_below_3s"]) == \
        pytest.approx((2 / 8, 4 / 8, 5 / 8))
    assert result["tet_1_5s_s"] == pytest.approx(0.4)
    assert result["tit_1_5s_s2"] == pytest.approx(0.3)
    assert result["tet_3s_s"] == pytest.approx(0.6)
    assert result["tit_3s_s2"] == pytest.approx(1.0)
    # gaps 15, 10, 5, 2.5, 7.5, 20, 0 m over the 7 steps with a leader
    assert result["min_gap_m"] == pytest.approx(0.0, abs=1e-12)
    assert result["mean_gap_m"] == pytest.approx(60.0 / 7)
    # DRAC = 5^2 / (2 gap), largest at the smallest positive gap 2.5 m; gap 0 is contact (excluded)
    assert result["max_drac_m_s2"] == pytest.approx(5.0)
    assert result["collisions"] == 0  # bumpers touching at gap 0 is not an overlap
    assert result["hdv_emergency_brakes"] == 0
    assert result["max_lat_jerk_m_s3"] == 0.0 and result["manoeuvre_s"] == 0.0
    assert result["max_curvature_1_m"] == 0.0


def test_row_order_does_not_matter_and_inputs_are_not_modified() -> None:
    ego, nb = ttc_series_run()
    expected = summarise(ego, nb, step_length_s=DT, ego_id="ego")
    ego_copy, nb_copy = ego.copy(), nb.copy()
    shuffled = summarise(ego.sample(frac=1.0, random_state=1), nb.sample(frac=1.0, random_state=2),
                         step_length_s=DT, ego_id="ego")
    assert shuffled == expected
    pd.testing.assert_frame_equal(ego, ego_copy)
    pd.testing.assert_frame_equal(nb, nb_copy)


def test_collisions_merge_sumo_reports_with_own_footprint_overlaps() -> None:
    time = np.arange(5) * DT
    ego = ego_table(time, x_m=10.0 * time, speed_m_s=10.0)
    # "a" overlaps the ego's footprint at steps 2-3 (centres 3 m apart, 5 m cars), "b" never does
    rel_s = np.array([20.0, 10.0, 3.0, 3.0, 8.0])
    a = neighbour_table(time, "a", x_m=10.0 * time + rel_s, rel_s_m=rel_s)
    b = neighbour_table(time, "b", x_m=10.0 * time, y_m=6.4, rel_d_m=6.4)
    sumo = [(0.2, "a", "veh_ego"), (0.3, "veh_ego", "a"), (0.3, "b", "c"), (0.4, "c", "b")]
    result = summarise(ego, pd.concat([a, b]), step_length_s=DT, ego_id="veh_ego", sumo_collisions=sumo)
    assert result["collisions"] == 2  # {ego, a} once from both sources, {b, c}
    own_only = summarise(ego, pd.concat([a, b]), step_length_s=DT, ego_id="veh_ego")
    assert own_only["collisions"] == 1


def test_crossing_traffic_ttc2d_without_car_following_conflict() -> None:
    # ego east at 10 m/s; a car heading north at 10 m/s from 30 m ahead, 35 m to the right
    # -> rectangles touch after 3.15 s (see test_measures_geometry); no lateral overlap -> TTC inf
    ego = ego_table([0.0], speed_m_s=10.0, length_m=5.0, width_m=2.0)
    crossing = neighbour_table([0.0], "x", x_m=30.0, y_m=-35.0, heading_rad=math.pi / 2, speed_m_s=10.0,
                               length_m=5.0, width_m=2.0, rel_s_m=30.0, rel_d_m=-35.0, rel_vd_m_s=10.0)
    result = summarise(ego, crossing, step_length_s=DT, ego_id="ego")
    assert result["min_ttc2d_s"] == pytest.approx(3.15)
    assert result["min_ttc_s"] == math.inf
    assert math.isnan(result["min_gap_m"]) and math.isnan(result["mean_gap_m"])


def test_emergency_brakes_within_range_of_the_ego() -> None:
    time = np.arange(6) * DT
    ego = ego_table(time)
    near = neighbour_table(time, "near", x_m=50.0, rel_s_m=50.0, accel_m_s2=[0, -5, -5, 0, -6, 0])
    far = neighbour_table(time, "far", x_m=150.0, rel_s_m=150.0, accel_m_s2=-8.0)
    result = summarise(ego, pd.concat([near, far]), step_length_s=DT, ego_id="ego", ego_teleports=1)
    assert result["hdv_emergency_brakes"] == 2
    assert result["ego_teleports"] == 1


def test_comfort_of_a_quintic_route_offset() -> None:
    shift, duration = 3.2, 4.0
    time = np.round(np.arange(0.0, 6.0 + DT / 2, DT), 10)
    tau = np.clip((time - 1.0) / duration, 0.0, 1.0)
    d = shift * (10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5)
    ego = ego_table(time, x_m=20.0 * time, y_m=d, speed_m_s=20.0, route_d_m=d)
    result = summarise(ego, neighbour_table([], []), step_length_s=DT, ego_id="ego")
    exact = shift * (60 / duration ** 3 - 540 * DT / duration ** 4 + 900 * DT ** 2 / duration ** 5)
    assert result["max_lat_jerk_m_s3"] == pytest.approx(exact, rel=1e-9)
    assert result["min_ttc_s"] == math.inf and result["share_ttc_below_3s"] == 0.0
    assert result["max_drac_m_s2"] == 0.0 and result["collisions"] == 0


def test_bad_inputs_are_input_errors() -> None:
    ego, nb = ttc_series_run()
    with pytest.raises(InputError, match="route_d_m"):
        summarise(ego.drop(columns="route_d_m"), nb, step_length_s=DT, ego_id="ego")
    with pytest.raises(InputError, match="time_s"):
        summarise(ego, nb.assign(time_s=nb["time_s"] + 0.05), step_length_s=DT, ego_id="ego")
    with pytest.raises(InputError, match="time_s"):
        summarise(pd.concat([ego, ego.iloc[:1]]), nb, step_length_s=DT, ego_id="ego")
    with pytest.raises(InputError, match="no rows"):
        summarise(ego.iloc[:0], nb.iloc[:0], step_length_s=DT, ego_id="ego")


def test_synthetic_run_summary_is_finite_where_defined() -> None:
    ego, nb = synthetic_run(300, 10, seed=4)
    result = summarise(ego, nb, step_length_s=DT, ego_id="ego")
    shares = [result[f"share_ttc_below_{k}s"] for k in (1, 2, 3)]
    assert 0.0 <= shares[0] <= shares[1] <= shares[2] <= 1.0
    assert result["tet_1_5s_s"] <= result["tet_3s_s"] <= 300 * DT
    assert result["tit_1_5s_s2"] <= result["tit_3s_s2"]
    # the ego's quintic change (3.2 m in 4 s) inside the run
    assert result["max_lat_jerk_m_s3"] <= 60 * 3.2 / 4.0 ** 3
    assert result["max_lat_acc_m_s2"] == pytest.approx(5.7735 * 3.2 / 16, rel=0.01)
