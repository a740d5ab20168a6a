"""Per step and neighbour measures against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from cosim.errors import InputError
from cosim.measures import PAIRWISE_COLUMNS, ego_step_measures, pairwise_measures
from cosim.measures.synthetic import ego_table, neighbour_table

DT = 0.1  # [s]


def one_step(rel_s: list[float], rel_d: list[float], rel_vs: list[float], *, ego_speed: float = 20.0,
             nb_length: float = 4.0, nb_width: float = 2.0) -> pd.DataFrame:
    """Ego 5 x 1.8 m at the origin heading east at ``ego_speed``; neighbours on a straight road."""
    ego = ego_table([0.0], speed_m_s=ego_speed, length_m=5.0, width_m=1.8)
    n = len(rel_s)
    nb = neighbour_table(np.zeros(n), [f"v{k}" for k in range(n)], x_m=rel_s, y_m=rel_d,
                         speed_m_s=rel_vs, rel_s_m=rel_s, rel_d_m=rel_d, rel_vs_m_s=rel_vs,
                         length_m=nb_length, width_m=nb_width)
    return pairwise_measures(ego, nb, step_length_s=DT)


def test_columns_and_row_order() -> None:
    table = one_step([30.0, -20.0], [0.5, 0.0], [15.0, 24.0])
    assert tuple(table.columns) == PAIRWISE_COLUMNS
    assert list(table["vehicle_id"]) == ["v0", "v1"]


def test_closing_leader() -> None:
    # gap = 30 - (5 + 4)/2 = 25.5 m; closing = 20 - 15 = 5 m/s -> TTC 5.1 s, DRAC 25 / 51 m/s2.
    row = one_step([30.0], [0.5], [15.0]).iloc[0]
    assert row["lateral_overlap"] and row["neighbour_ahead"]
    assert row["gap_m"] == pytest.approx(25.5)
    assert row["closing_speed_m_s"] == pytest.approx(5.0)
    assert row["ttc_s"] == pytest.approx(5.1)
    assert row["drac_m_s2"] == pytest.approx(25.0 / 51.0)
    assert row["centre_distance_m"] == pytest.approx(math.hypot(30.0, 0.5))
    assert row["ttc2d_s"] == pytest.approx(5.1)
    assert not row["footprint_overlap"]


def test_opening_leader_has_infinite_ttc_and_zero_drac() -> None:
    row = one_step([30.0], [0.5], [25.0]).iloc[0]
    assert row["gap_m"] == pytest.approx(25.5)
    assert row["closing_speed_m_s"] == pytest.approx(-5.0)
    assert row["ttc_s"] == math.inf
    assert row["drac_m_s2"] == 0.0
    assert row["ttc2d_s"] == math.inf


def test_closing_follower() -> None:
    # behind: gap = 20 - 4.5 = 15.5 m; closing = 24 - 20 = 4 m/s -> TTC 3.875 s, DRAC 16 / 31.
    row = one_step([-20.0], [0.0], [24.0]).iloc[0]
    assert not row["neighbour_ahead"]
    assert row["ttc_s"] == pytest.approx(3.875)
    assert row["drac_m_s2"] == pytest.approx(16.0 / 31.0)
    # the same follower slower than the ego is opening
    assert one_step([-20.0], [0.0], [18.0]).iloc[0]["ttc_s"] == math.inf


def test_lateral_overlap_is_strict_at_half_the_width_sum() -> None:
    # (1.8 + 2.2) / 2 = 2.0 m: 1.999 overlaps, 2.0 (sides touching) and 2.5 do not.
    table = one_step([30.0, 30.0, 30.0], [1.999, 2.0, -2.5], [15.0] * 3, nb_width=2.2)
    assert list(table["lateral_overlap"]) == [True, False, False]
    assert table["ttc_s"].iloc[0] == pytest.approx(5.1)
    assert table["ttc_s"].iloc[1:].tolist() == [math.inf, math.inf]
    assert table["gap_m"].iloc[1:].isna().all()
    assert table["drac_m_s2"].iloc[1:].tolist() == [0.0, 0.0]


def test_bodies_in_contact_have_zero_ttc_and_undefined_drac() -> None:
    # centres 4 m apart with lengths 5 and 4: gap = -0.5 m
    row = one_step([4.0], [0.0], [15.0]).iloc[0]
    assert row["gap_m"] == pytest.approx(-0.5)
    assert row["ttc_s"] == 0.0
    assert math.isnan(row["drac_m_s2"])
    assert row["footprint_overlap"]
    assert row["ttc2d_s"] == 0.0


def test_straddling_ego_has_two_leaders_and_two_followers() -> None:
    # Ego centred on the line between two 3.2 m lanes: vehicles in both lanes sit 1.6 m to each side,
    # within (1.8 + 1.8)/2 = 1.8 m, so all four overlap; one two lanes away (4.8 m) does not.
    ego = ego_table([0.0, 0.1], speed_m_s=20.0, length_m=5.0, width_m=1.8)
    rel_s = [40.0, 25.0, -30.0, -15.0, 10.0]
    rel_d = [1.6, -1.6, 1.6, -1.6, 4.8]
    rel_vs = [10.0, 15.0, 26.0, 19.0, 0.0]
    nb = neighbour_table(np.zeros(5), ["left_lead", "right_lead", "left_follow", "right_follow", "far"],
                         x_m=rel_s, y_m=rel_d, speed_m_s=rel_vs, rel_s_m=rel_s, rel_d_m=rel_d,
                         rel_vs_m_s=rel_vs, length_m=5.0, width_m=1.8)
    table = pairwise_measures(ego, nb, step_length_s=DT).set_index("vehicle_id")
    assert table["lateral_overlap"].tolist() == [True, True, True, True, False]
    # gaps = |rel_s| - 5: 35, 20, 25, 10; closing: 10, 5, 6, -1
    assert table.loc["left_lead", "ttc_s"] == pytest.approx(3.5)
    assert table.loc["right_lead", "ttc_s"] == pytest.approx(4.0)
    assert table.loc["left_follow", "ttc_s"] == pytest.approx(25.0 / 6.0)
    assert table.loc["right_follow", "ttc_s"] == math.inf
    per_step = ego_step_measures(ego, nb, step_length_s=DT)
    first = per_step.iloc[0]
    assert (first["leaders"], first["followers"]) == (2, 2)
    assert first["min_ttc_s"] == pytest.approx(3.5)
    assert first["min_gap_m"] == pytest.approx(10.0)
    assert first["max_drac_m_s2"] == pytest.approx(max(100 / 70, 25 / 40, 36 / 50))
    # the second ego step has no neighbour rows
    second = per_step.iloc[1]
    assert second["min_ttc_s"] == math.inf and math.isnan(second["min_gap_m"])
    assert (second["leaders"], second["followers"], second["max_drac_m_s2"]) == (0, 0, 0.0)


def test_neighbour_without_ego_step_and_missing_column_are_input_errors() -> None:
    ego = ego_table([0.0, 0.1])
    nb = neighbour_table([0.3], ["a"])
    with pytest.raises(InputError, match="time_s"):
        pairwise_measures(ego, nb, step_length_s=DT)
    with pytest.raises(InputError, match="heading_rad"):
        pairwise_measures(ego, neighbour_table([0.1], ["a"]).drop(columns="heading_rad"), step_length_s=DT)
    with pytest.raises(InputError, match="step_length_s"):
        pairwise_measures(ego, neighbour_table([0.1], ["a"]), step_length_s=0.0)


def test_ttc_and_drac_are_the_same_seen_from_either_vehicle() -> None:
    # Swapping the roles (the neighbour becomes the ego) mirrors rel_s and rel_d and swaps the speeds;
    # the pair's gap, TTC, DRAC and TTC_2D must not change.
    rng = np.random.default_rng(11)
    n = 200
    rel_s, rel_d = rng.uniform(-40, 40, n), rng.uniform(-3, 3, n)
    v_ego, v_nb = rng.uniform(0, 30, n), rng.uniform(0, 30, n)
    l_ego, l_nb, w_ego, w_nb = (rng.uniform(3, 12, n), rng.uniform(3, 12, n), rng.uniform(1.5, 2.5, n),
                                rng.uniform(1.5, 2.5, n))

    def measures(rs, rd, ve, vn, le, ln, we, wn) -> pd.DataFrame:
        time = np.arange(n) * DT
        ego = ego_table(time, speed_m_s=ve, length_m=le, width_m=we)
        nb = neighbour_table(time, "v", x_m=rs, y_m=rd, speed_m_s=vn, rel_s_m=rs, rel_d_m=rd,
                             rel_vs_m_s=vn, length_m=ln, width_m=wn)
        return pairwise_measures(ego, nb, step_length_s=DT)

    forward = measures(rel_s, rel_d, v_ego, v_nb, l_ego, l_nb, w_ego, w_nb)
    backward = measures(-rel_s, -rel_d, v_nb, v_ego, l_nb, l_ego, w_nb, w_ego)
    for column in ("lateral_overlap", "gap_m", "closing_speed_m_s", "ttc_s", "drac_m_s2", "ttc2d_s",
                   "footprint_overlap"):
        np.testing.assert_allclose(forward[column].to_numpy(float), backward[column].to_numpy(float),
                                   rtol=1e-12, atol=1e-9, err_msg=column)
    assert forward["lateral_overlap"].any() and (~forward["lateral_overlap"]).any()
    assert np.isfinite(forward["ttc_s"]).any()


def test_negative_gap_and_zero_ttc_only_with_overlapping_outlines() -> None:
    # Random scenes of turned bodies: a negative gap or TTC 0 (other than gap exactly 0) implies that the
    # outlines overlap, and overlapping same-way outlines always give a negative gap and TTC 0.
    rng = np.random.default_rng(21)
    n = 3000
    time = np.arange(n) * DT
    ego = ego_table(time, heading_rad=rng.uniform(-0.15, 0.15, n), speed_m_s=rng.uniform(0, 30, n),
                    length_m=5.0, width_m=1.8)
    nb = neighbour_table(time, "v", x_m=rng.uniform(-9, 9, n), y_m=rng.uniform(-3, 3, n),
                         heading_rad=rng.uniform(-0.3, 0.3, n), speed_m_s=rng.uniform(0, 30, n),
                         length_m=rng.uniform(4, 12, n), width_m=rng.uniform(1.6, 2.5, n))
    table = pairwise_measures(ego, nb, step_length_s=DT)
    overlap = table["footprint_overlap"].to_numpy(bool)
    assert overlap.sum() > 200 and (~overlap & table["lateral_overlap"]).sum() > 200
    np.testing.assert_array_equal((table["gap_m"] < 0).to_numpy(), overlap)
    np.testing.assert_array_equal((table["ttc_s"] == 0).to_numpy(), overlap)
