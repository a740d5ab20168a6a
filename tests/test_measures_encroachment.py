"""Post-encroachment time and crossing conflicts against hand-computed right-angle crossings."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from cosim.measures import summarise
from cosim.measures.encroachment import PET_COLUMNS, post_encroachment
from cosim.measures.synthetic import ego_table, neighbour_table

DT = 0.1  # [s]
KEYS = ("x_m", "y_m", "heading_rad", "length_m", "width_m")


def crossing(nb_start_y_m: float, *, nb_heading: float = math.pi / 2, n_steps: int = 80,
             nb_x_m: float = 50.0) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Ego (5 x 1.8 m) east along y = 0 from x = 0 at 10 m/s; a car (5 x 1.8 m) along x = nb_x_m from
    y = nb_start_y_m at 10 m/s in direction nb_heading (north by default)."""
    time = np.arange(n_steps) * DT
    ego = ego_table(time, x_m=10.0 * time, speed_m_s=10.0, lane_pos_m=10.0 * time)
    y = nb_start_y_m + 10.0 * time * math.sin(nb_heading)
    x = nb_x_m + 10.0 * time * math.cos(nb_heading)
    nb = neighbour_table(time, "car", x_m=x, y_m=y, heading_rad=nb_heading, speed_m_s=10.0)
    return ego, nb


def pet(ego: pd.DataFrame, nb: pd.DataFrame) -> pd.DataFrame:
    return post_encroachment(np.rint(ego["time_s"] / DT).astype(int), {k: ego[k].to_numpy() for k in KEYS},
                             np.rint(nb["time_s"] / DT).astype(int), nb["vehicle_id"].to_numpy(),
                             {k: nb[k].to_numpy() for k in KEYS}, step_length_s=DT)


def test_right_angle_crossing_pet() -> None:
    # The car (first) clears the square [49.1, 50.9] x [-0.9, 0.9] when its back passes y = 0.9, centre
    # y = 3.4, at t = 2.34 s; the ego's front reaches x = 49.1 (centre 46.6) at t = 4.66 s: continuous PET
    # 2.32 s. On the 0.1 s grid the last car outline reaching below y = 0.9 is at t = 2.3 s and the first
    # ego outline reaching beyond x = 49.1 at t = 4.7 s: PET 2.4 s (the grid samples PET from above).
    table = pet(*crossing(-20.0))
    assert tuple(table.columns) == PET_COLUMNS and len(table) == 1
    row = table.iloc[0]
    assert row["pet_s"] == pytest.approx(2.4) and not row["ego_first"]
    assert (row["ego_time_s"], row["neighbour_time_s"]) == (pytest.approx(4.7), pytest.approx(2.3))
    assert row["conflict_angle_rad"] == pytest.approx(math.pi / 2)


def test_ego_first_and_collision() -> None:
    # the car starts further south: it enters the square after the ego has left -> ego first
    late = pet(*crossing(-60.0)).iloc[0]
    assert late["ego_first"] and late["pet_s"] > 0.0
    # outlines meeting at one step: PET 0 (the car's centre reaches y = 0 at t = 5.0 s, the ego's x = 50)
    assert pet(*crossing(-50.0)).iloc[0]["pet_s"] == 0.0


def test_same_way_and_far_encounters_have_no_pet() -> None:
    # a car following the ego on its path 10 m behind re-occupies its ground after ~1 s: car following
    time = np.arange(50) * DT
    ego = ego_table(time, x_m=10.0 * time, speed_m_s=10.0)
    follower = neighbour_table(time, "f", x_m=10.0 * time - 10.0, speed_m_s=10.0)
    assert len(pet(ego, follower)) == 0
    # a crossing more than the 5 s horizon apart is no conflict
    assert len(pet(*crossing(-120.0, n_steps=150))) == 0


def test_summary_scores_oncoming_traffic_with_ttc2d_not_car_following() -> None:
    # a car coming head-on along the ego's own line, 120 m away, both at 10 m/s, logged for 4.9 s:
    # the fronts are 115 m apart, closing at 20 m/s: TTC_2D 5.75 s at t = 0 and 0.85 s at t = 4.9 s.
    ego, nb = crossing(0.0, nb_heading=math.pi, nb_x_m=120.0, n_steps=50)
    nb["y_m"] = 0.0
    result = summarise(ego, nb, step_length_s=DT, ego_id="ego")
    assert result["min_ttc2d_crossing_s"] == pytest.approx(0.85)
    assert result["min_ttc_s"] == math.inf and result["tet_3s_s"] == 0.0 and math.isnan(result["min_gap_m"])
    assert result["min_pet_s"] == math.inf and result["collisions"] == 0
    # the same car 2.0 m to the side (> (1.8 + 1.8)/2) passes: nothing at all
    nb["y_m"] = 2.0
    passing = summarise(ego, nb, step_length_s=DT, ego_id="ego")
    assert passing["min_ttc2d_crossing_s"] == math.inf and passing["min_pet_s"] == math.inf


def test_summary_reports_the_crossing_pet() -> None:
    crossed = summarise(*crossing(-20.0), step_length_s=DT, ego_id="ego")
    assert crossed["min_pet_s"] == pytest.approx(2.4) and crossed["collisions"] == 0
    assert crossed["min_ttc_s"] == math.inf
    # at their constant speeds the two never touch (2.3 s apart): TTC_2D sees nothing, PET the near miss
    assert crossed["min_ttc2d_crossing_s"] == math.inf
