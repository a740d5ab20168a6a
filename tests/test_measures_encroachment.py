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


def arc(time_s: np.ndarray, lag_s: float, *, radius_m: float = 8.0, speed_m_s: float = 7.0,
        offset_m: float = 0.0) -> dict[str, np.ndarray]:
    """A car on the left-turning circular arc of ``radius_m`` [m] around (0, radius_m) at ``speed_m_s``,
    ``lag_s`` [s] behind the arc's start point at t = 0 (straight along +x before it, straight along +y after
    the quarter turn), ``offset_m`` [m] outward of the arc's centre line."""
    s = speed_m_s * (time_s - lag_s)  # [m] path position; the turn is 0 <= s <= pi r / 2
    quarter = 0.5 * math.pi * radius_m
    angle = np.clip(s, 0.0, quarter) / radius_m
    r = radius_m + offset_m
    x = np.where(s < 0.0, s, np.where(s <= quarter, r * np.sin(angle), r))
    y = np.where(s < 0.0, -offset_m, np.where(s <= quarter, radius_m - r * np.cos(angle), radius_m + s - quarter))
    return {"x_m": x, "y_m": y, "heading_rad": angle, "speed_m_s": np.full(time_s.shape, speed_m_s)}


def test_a_car_following_the_ego_through_a_tight_turn_has_no_pet() -> None:
    # as on the intersection's left turn (radius 12 m, 7.5 m at its tightest): a follower 1.2 s behind the
    # ego on the same 8 m arc re-occupies the ego's ground 1.2 s later while the two bodies point ~30 deg
    # apart (the body angle gave PET 0.5 s; measured on the bundled intersection: PETs of 1.0-3.9 s at
    # 30-36 deg, every one a car on the ego's own turn). Same path, so
    # car following, not a crossing: no PET. A car crossing the arc's exit at a right angle still has one.
    time = np.arange(120) * DT
    ego = ego_table(time, **arc(time, 3.0))
    follower = neighbour_table(time, "f", **arc(time, 4.2))
    assert len(pet(ego, follower)) == 0
    aside = neighbour_table(time, "g", **arc(time, 4.2, offset_m=0.3))  # off the centre line in its lane
    assert len(pet(ego, aside)) == 0
    # ego leaves the arc at (8, 8) heading north at t = 3 + 4pi/7 = 4.80 s; a car going east along y = 12
    # reaches x = 8 at t = 7.0 s: a crossing
    crosser = neighbour_table(time, "c", x_m=-41.0 + 7.0 * time, y_m=12.0, heading_rad=0.0, speed_m_s=7.0)
    crossing_row = pet(ego, crosser)
    assert len(crossing_row) == 1 and crossing_row.iloc[0]["conflict_angle_rad"] == pytest.approx(math.pi / 2)
    assert 0.0 < crossing_row.iloc[0]["pet_s"] < 3.0


def brute_force_pet(ego: pd.DataFrame, nb: pd.DataFrame, horizon_s: float = 5.0) -> dict[str, float]:
    """Every (ego step, neighbour row) pair within the horizon tested, and the path angle from the ego step
    nearest to each neighbour row within twice the horizon: the definition of post_encroachment without
    its screening."""
    from cosim.measures.following import SAME_WAY_MAX_ANGLE_RAD, heading_difference
    from cosim.measures.geometry import rectangles_overlap

    e = {k: ego[k].to_numpy(float) for k in KEYS}
    ego_step = np.rint(ego["time_s"].to_numpy() / DT).astype(int)
    best: dict[str, float] = {}
    for row in nb.itertuples():
        step = round(row.time_s / DT)
        searched = np.abs(ego_step - step) <= 2 * round(horizon_s / DT)
        distance = np.where(searched, np.hypot(e["x_m"] - row.x_m, e["y_m"] - row.y_m), np.inf)
        if not searched.any():
            continue
        nearest = np.argmin(distance)
        if heading_difference(e["heading_rad"][nearest], row.heading_rad) < SAME_WAY_MAX_ANGLE_RAD:
            continue
        close = np.abs(ego_step - step) <= round(horizon_s / DT)
        hit = close & rectangles_overlap(e["x_m"], e["y_m"], e["heading_rad"], e["length_m"], e["width_m"],
                                         row.x_m, row.y_m, row.heading_rad, row.length_m, row.width_m)
        if hit.any():
            pet_s = float(np.abs(ego_step[hit] - step).min()) * DT
            best[row.vehicle_id] = min(best.get(row.vehicle_id, math.inf), pet_s)
    return best


def test_screening_finds_what_testing_every_pair_finds() -> None:
    # the ego turns left on the arc; 40 cars cross its path at random angles, speeds and times, some
    # just within the 5 s horizon, plus followers on its own arc: the screened search (blocks of offsets,
    # bounding boxes) must give exactly the PETs of testing every pair
    rng = np.random.default_rng(7)
    time = np.arange(160) * DT
    ego = ego_table(time, **arc(time, 4.0))
    tables = [neighbour_table(time, f"follow{k}", **arc(time, 4.0 + lag)) for k, lag in enumerate((0.9, 1.6, 3.0))]
    for k in range(40):
        heading = rng.uniform(-math.pi, math.pi)
        speed = rng.uniform(2.0, 15.0)
        point = np.array([rng.uniform(-10.0, 9.0), rng.uniform(-2.0, 20.0)])  # a point near the ego's path
        at = rng.uniform(0.0, 16.0)  # [s] when the car passes that point
        x = point[0] + speed * (time - at) * math.cos(heading)
        y = point[1] + speed * (time - at) * math.sin(heading)
        tables.append(neighbour_table(time, f"c{k}", x_m=x, y_m=y, heading_rad=heading, speed_m_s=speed))
    nb = pd.concat(tables, ignore_index=True)
    expected = brute_force_pet(ego, nb)
    table = pet(ego, nb)
    assert len(expected) >= 10 and any(value >= 4.5 for value in expected.values())  # the test bites
    assert not any(name.startswith("follow") for name in expected)
    assert dict(zip(table["vehicle_id"], np.round(table["pet_s"], 6))) == pytest.approx(expected)


@pytest.mark.parametrize("delay_s, expected_s", [(2.4, 4.8), (2.5, 4.9), (2.6, 5.0), (2.7, None)])
@pytest.mark.parametrize("ego_first", [False, True])
def test_pets_at_the_edge_of_the_horizon(delay_s: float, expected_s: float | None, ego_first: bool) -> None:
    # test_right_angle_crossing_pet's crossing (PET 2.4 s, the car first) with the ego delay_s later;
    # swapped (the car as the ego and the ego as the car): the ego first by the same PET
    ego, nb = crossing(-20.0, n_steps=160)
    ego["x_m"] -= 10.0 * delay_s
    if ego_first:
        ego, nb = (ego_table(nb["time_s"], **{k: nb[k] for k in ("x_m", "y_m", "heading_rad", "speed_m_s")}),
                   neighbour_table(ego["time_s"], "car", **{k: ego[k] for k in ("x_m", "y_m", "heading_rad", "speed_m_s")}))
    table = pet(ego, nb)
    if expected_s is None:
        assert len(table) == 0
    else:
        assert len(table) == 1 and table.iloc[0]["pet_s"] == pytest.approx(expected_s)
        assert bool(table.iloc[0]["ego_first"]) == ego_first
