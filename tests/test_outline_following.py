"""Car following between oriented outlines (``cosim.measures.following``, ``geometry.path_interval``)
against hand-computed rectangles, and invariants that any correct outline gap must satisfy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.measures.following import SAME_WAY_MAX_ANGLE_RAD, car_following
from cosim.measures.geometry import path_interval, rectangles_overlap

L, W = 5.0, 1.8  # [m] SUMO's passenger car


def pair(ego: tuple[float, ...], nb: tuple[float, ...]) -> dict[str, float]:
    """car_following of one pair given (x, y, heading, speed[, length, width]) each."""
    def values(v: tuple[float, ...]) -> dict[str, np.ndarray]:
        x, y, heading, speed, *size = v
        length, width = size if size else (L, W)
        return {k: np.array([value], dtype=float) for k, value in zip(
            ("x_m", "y_m", "heading_rad", "speed_m_s", "length_m", "width_m"),
            (x, y, heading, speed, length, width))}
    return {k: v[0] for k, v in car_following(values(ego), values(nb)).items()}


def test_turned_ego_reaches_into_the_next_lane_as_in_issue_15() -> None:
    # Ego turned 4.71 deg at the origin, a car 10 m ahead with its centre 1.955 m to the left (> 1.8 m,
    # so centre +- W/2 sees no overlap). Ego corners: front-left (2.5 cos a - 0.9 sin a,
    # 2.5 sin a + 0.9 cos a) = (2.4176, 1.1022), above the car's right side y = 1.055: they overlap
    # laterally. First contact moving along the heading (cos a, sin a): either the car's rear-right corner
    # (7.5, 1.055) meets the ego's front edge after 7.5 cos a + 1.055 sin a - 2.5 = 5.0612 m, or the ego's
    # front-left corner meets the car's rear edge x = 7.5 after (7.5 - 2.4176) / cos a = 5.0996 m.
    a = math.radians(4.71)
    expected = 7.5 * math.cos(a) + 1.055 * math.sin(a) - 2.5
    assert abs(-7.5 * math.sin(a) + 1.055 * math.cos(a)) < W / 2  # that corner lies in the ego's strip
    turned = pair((0.0, 0.0, a, 20.0), (10.0, 1.955, 0.0, 15.0))
    assert turned["same_way"] and turned["ego_follows"] and turned["lateral_overlap"]
    assert turned["gap_m"] == pytest.approx(expected, abs=1e-9)
    assert turned["ttc_s"] == pytest.approx(expected / 5.0, abs=1e-9)
    assert turned["drac_m_s2"] == pytest.approx(25.0 / (2 * expected), abs=1e-9)
    upright = pair((0.0, 0.0, 0.0, 20.0), (10.0, 1.955, 0.0, 15.0))
    assert not upright["lateral_overlap"] and math.isnan(upright["gap_m"]) and upright["ttc_s"] == math.inf


def test_cut_in_behind_the_ego_is_a_follower() -> None:
    # A car 12 m behind, 1.961 m to the left, heading a = -4.5 deg (cutting in), 8 m/s faster. Its
    # front-right corner reaches 1.961 + 2.5 sin a - 0.9 cos a = 0.8676 m from the ego's axis (< 0.9 m):
    # it follows the ego. In its own frame the ego's rear-left corner (-2.5, 0.9) lies at longitudinal
    # 9.5 cos a + (0.9 - 1.961) sin a ahead of its centre and lateral -9.5 sin a + (0.9 - 1.961) cos a
    # (-0.312 m, inside its width), so its front edge meets that corner after the longitudinal - 2.5 =
    # 7.0540 m; its front-right corner would meet the ego's rear edge only after 7.1003 m.
    a = math.radians(-4.5)
    c, s = math.cos(a), math.sin(a)
    assert abs(1.961 + 2.5 * s - 0.9 * c) < W / 2
    assert abs(-9.5 * s + (0.9 - 1.961) * c) < W / 2
    expected = 9.5 * c + (0.9 - 1.961) * s - 2.5
    row = pair((0.0, 0.0, 0.0, 20.0), (-12.0, 1.961, a, 28.0))
    assert row["same_way"] and not row["ego_follows"] and row["lateral_overlap"]
    assert row["gap_m"] == pytest.approx(expected, abs=1e-9)
    assert row["closing_speed_m_s"] == pytest.approx(8.0)
    assert row["ttc_s"] == pytest.approx(expected / 8.0, abs=1e-9)


def test_diagonal_merger_beside_a_stopped_ego_is_no_contact() -> None:
    # Ego stopped at the origin; a car at (5, 1.7) heading 15 deg moving on. Upright boxes would say
    # |d| = 1.7 < 1.8 overlapping with bumper gap 5 - 5 = 0: TTC 0 "in contact". The outlines do not touch:
    # the car's rear edge runs from its rear-right corner (5 - 2.5 cos 15 + 0.9 sin 15,
    # 1.7 - 2.5 sin 15 - 0.9 cos 15) = (2.8181, 0.1837) along (-sin 15, cos 15); the ego's front-left
    # corner (2.5, 0.9), moving along +x, meets it first, where the edge crosses y = 0.9.
    c, s = math.cos(math.radians(15.0)), math.sin(math.radians(15.0))
    corner_x, corner_y = 5.0 - 2.5 * c + 0.9 * s, 1.7 - 2.5 * s - 0.9 * c
    meet_x = corner_x - s * (0.9 - corner_y) / c
    row = pair((0.0, 0.0, 0.0, 0.0), (5.0, 1.7, math.radians(15.0), 6.0))
    assert not rectangles_overlap(0, 0, 0, L, W, 5.0, 1.7, math.radians(15.0), L, W)
    assert row["lateral_overlap"] and row["gap_m"] == pytest.approx(meet_x - 2.5, abs=1e-9)
    assert 0.0 < row["gap_m"] < corner_x - 2.5
    assert row["ttc_s"] == math.inf  # it drives away from the stopped ego


@pytest.mark.parametrize("heading_deg, same_way", [(29.9, True), (30.1, False), (90.0, False), (180.0, False)])
def test_only_vehicles_going_the_same_way_car_follow(heading_deg: float, same_way: bool) -> None:
    # a car straight ahead in the ego's lane, pointing at heading_deg: car following below 30 deg only
    row = pair((0.0, 0.0, 0.0, 20.0), (20.0, 0.0, math.radians(heading_deg), 5.0))
    assert row["same_way"] == same_way and row["lateral_overlap"] == same_way
    assert (row["ttc_s"] < math.inf) == same_way
    assert SAME_WAY_MAX_ANGLE_RAD == pytest.approx(math.radians(30.0))


def test_oncoming_car_beside_a_stopped_turning_ego_is_not_car_following() -> None:
    # issue 15's intersection case: the ego stopped, turned 30 deg into its left turn, an oncoming car
    # 3.2 m to the side: no car-following TTC whatever the lateral offset.
    row = pair((0.0, 0.0, math.radians(30.0), 0.0), (8.0, 3.2, math.pi, 12.0))
    assert not row["same_way"] and not row["lateral_overlap"] and row["ttc_s"] == math.inf


def random_pairs(n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    xf, yf = rng.uniform(-5, 5, n), rng.uniform(-5, 5, n)
    hf = rng.uniform(-math.pi, math.pi, n)
    xl, yl = xf + rng.uniform(-15, 15, n), yf + rng.uniform(-4, 4, n)
    hl = hf + rng.uniform(-0.6, 0.6, n)
    lf, wf, ll, wl = rng.uniform(3, 12, n), rng.uniform(1.5, 2.6, n), rng.uniform(3, 12, n), rng.uniform(1.5, 2.6, n)
    return xf, yf, hf, lf, wf, xl, yl, hl, ll, wl


def test_path_gap_is_where_the_moved_follower_first_touches() -> None:
    # Oracle: moving the follower by (gap - eps) along its heading leaves the outlines apart (when the gap is
    # positive), by (gap + eps) they overlap; the gap is negative exactly when they overlap now.
    xf, yf, hf, lf, wf, xl, yl, hl, ll, wl = random_pairs(4000, 3)
    enter, leave = path_interval(xf, yf, hf, lf, wf, xl, yl, hl, ll, wl)
    hit = enter < leave
    assert hit.sum() > 1000 and (~hit).sum() > 500
    now = rectangles_overlap(xf, yf, hf, lf, wf, xl, yl, hl, ll, wl)
    np.testing.assert_array_equal(now, hit & (enter < 0) & (leave > 0))
    eps = 1e-6
    enter, leave = np.where(hit, enter, 0.0), np.where(hit, leave, 0.0)
    for distance, expected in ((enter - eps, False), (enter + eps, True), (0.5 * (enter + leave), True),
                               (leave + eps, False)):
        sel = hit & (leave - enter > 4 * eps)
        d = distance[sel]
        moved = rectangles_overlap(xf[sel] + d * np.cos(hf[sel]), yf[sel] + d * np.sin(hf[sel]), hf[sel],
                                   lf[sel], wf[sel], xl[sel], yl[sel], hl[sel], ll[sel], wl[sel])
        assert (moved == expected).all()
    # a follower whose strip misses the leader never touches it, however far it moves
    miss = ~hit
    for d in (-30.0, -10.0, 0.0, 10.0, 30.0):
        moved = rectangles_overlap(xf[miss] + d * np.cos(hf[miss]), yf[miss] + d * np.sin(hf[miss]), hf[miss],
                                   lf[miss], wf[miss], xl[miss], yl[miss], hl[miss], ll[miss], wl[miss])
        assert not moved.any()


def test_pair_measures_do_not_depend_on_which_vehicle_is_the_ego() -> None:
    xf, yf, hf, lf, wf, xl, yl, hl, ll, wl = random_pairs(3000, 5)
    rng = np.random.default_rng(6)
    vf, vl = rng.uniform(0, 30, xf.size), rng.uniform(0, 30, xf.size)
    a = {"x_m": xf, "y_m": yf, "heading_rad": hf, "speed_m_s": vf, "length_m": lf, "width_m": wf}
    b = {"x_m": xl, "y_m": yl, "heading_rad": hl, "speed_m_s": vl, "length_m": ll, "width_m": wl}
    forward, backward = car_following(a, b), car_following(b, a)
    np.testing.assert_array_equal(forward["ego_follows"], ~backward["ego_follows"])
    for name in ("same_way", "lateral_overlap", "gap_m", "closing_speed_m_s", "ttc_s", "drac_m_s2"):
        np.testing.assert_allclose(forward[name].astype(float), backward[name].astype(float), rtol=0,
                                   atol=1e-9, err_msg=name)
    assert forward["lateral_overlap"].sum() > 300


def test_rigid_motion_of_the_whole_scene_changes_nothing() -> None:
    xf, yf, hf, lf, wf, xl, yl, hl, ll, wl = random_pairs(2000, 8)
    turn, shift = 1.234, (250.0, -80.0)
    c, s = math.cos(turn), math.sin(turn)

    def moved(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return c * x - s * y + shift[0], s * x + c * y + shift[1]

    base = path_interval(xf, yf, hf, lf, wf, xl, yl, hl, ll, wl)
    other = path_interval(*moved(xf, yf), hf + turn, lf, wf, *moved(xl, yl), hl + turn, ll, wl)
    for first, second in zip(base, other):
        finite = np.isfinite(first)
        np.testing.assert_array_equal(finite, np.isfinite(second))
        np.testing.assert_allclose(first[finite], second[finite], atol=1e-9)
