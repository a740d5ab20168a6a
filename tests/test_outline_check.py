"""The controller's TTC check on turned outlines (cosim.control.outline_check, issue 15).

Oracles: closed-form rectangle geometry. A body of length L and width W heading at angle a reaches
(L/2) sin a + (W/2) cos a sideways from its centre; the upright box (centre +- W/2) misses that."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.control.plan_safety import predicted_min_ttc
from cosim.control.outline_check import outline_following
from cosim.planning.base import EgoState
from cosim.planning.obstacles import ObstacleState
from cosim.planning.safety import car_following_ttc
from cosim.planning.trajectory import PiecewisePolynomial, Trajectory

LENGTH, WIDTH = 5.0, 1.8  # [m]


def corners(centre: tuple[float, float], heading: float) -> np.ndarray:
    """(4, 2) corners of a LENGTH x WIDTH rectangle."""
    along, across = np.array([math.cos(heading), math.sin(heading)]), np.array([-math.sin(heading), math.cos(heading)])
    return np.array([np.asarray(centre) + 0.5 * (i * LENGTH * along + j * WIDTH * across)
                     for i, j in ((1, 1), (1, -1), (-1, -1), (-1, 1))])


def inside(points: np.ndarray, centre: tuple[float, float], heading: float) -> bool:
    """Whether any point lies strictly inside the rectangle."""
    offset = points - np.asarray(centre)
    along = offset @ np.array([math.cos(heading), math.sin(heading)])
    across = offset @ np.array([-math.sin(heading), math.cos(heading)])
    return bool(np.any((np.abs(along) < 0.5 * LENGTH) & (np.abs(across) < 0.5 * WIDTH)))


def first_contact(heading: float, car: tuple[float, float]) -> float:
    """[m] How far the ego (centre at the origin, ``heading``) moves along its heading until its outline
    first touches the upright car's: two convex outlines that translate first touch at a corner of one
    inside the other, so a scan in 1 cm steps and a bisection on the corners decide it."""
    def touching(g: float) -> bool:
        centre = (g * math.cos(heading), g * math.sin(heading))
        return inside(corners(centre, heading), car, 0.0) or inside(corners(car, 0.0), centre, heading)
    steps = np.arange(0.0, 40.0, 0.01)
    hit = next(float(g) for g in steps if touching(float(g)))
    low, high = hit - 0.01, hit
    for _ in range(40):
        middle = 0.5 * (low + high)
        low, high = (low, middle) if touching(middle) else (middle, high)
    return high


def test_a_turned_ego_overlaps_a_car_its_upright_box_misses() -> None:
    """Ego at 20 m/s moving left at 1.5 m/s (heading atan(0.075) = 4.29 deg); a car 30 m ahead at 15 m/s
    whose centre is 1.85 m to the left: upright boxes leave 0.05 m between them (no overlap, TTC inf). The
    turned outline reaches (L/2) sin a + (W/2) cos a = 1.0845 m sideways, and the strip it sweeps along its
    heading (the measures' lateral overlap) holds the car: the gap is the distance the ego moves along its
    heading until the outlines first touch (a corner test on the two rectangles), the TTC that gap over
    the closing speed of 5 m/s."""
    heading = math.atan2(1.5, 20.0)
    upright = car_following_ttc(np.array([0.0]), np.array([0.0]), np.array([20.0]), np.array([30.0]),
                                np.array([1.85]), np.array([15.0]), ego_length=LENGTH, ego_width=WIDTH,
                                obs_length=LENGTH, obs_width=WIDTH)
    assert math.isinf(upright[0])
    result = outline_following(0.0, 0.0, 20.0, 1.5, LENGTH, WIDTH, 30.0, 1.85, 15.0, 0.0, LENGTH, WIDTH)
    assert bool(result.overlap[0]) and 0.5 * LENGTH * math.sin(heading) + 0.5 * WIDTH * math.cos(heading) \
        == pytest.approx(1.08445, abs=1e-4)
    gap = first_contact(heading, (30.0, 1.85))
    assert float(result.gap_m[0]) == pytest.approx(gap, abs=1e-6)
    assert float(result.ttc_s[0]) == pytest.approx(gap / 5.0, abs=1e-9)


def test_upright_bodies_give_the_lane_frame_ttc() -> None:
    """Without lateral motion the outlines are the upright boxes: bumper gap / closing speed, and no
    overlap 0.01 m beyond (W_ego + W_car) / 2."""
    inside = outline_following(0.0, 0.0, 20.0, 0.0, LENGTH, WIDTH, 30.0, 1.79, 15.0, 0.0, LENGTH, WIDTH)
    outside = outline_following(0.0, 0.0, 20.0, 0.0, LENGTH, WIDTH, 30.0, 1.81, 15.0, 0.0, LENGTH, WIDTH)
    assert float(inside.ttc_s[0]) == pytest.approx((30.0 - LENGTH) / 5.0, abs=1e-12)
    assert not bool(outside.overlap[0]) and math.isinf(float(outside.ttc_s[0]))


def test_the_controllers_check_sees_the_turned_body() -> None:
    """predicted_min_ttc of a plan moving left at a constant 1.5 m/s, against the car of the first test:
    finite (the outline check), where the upright check of the same plan would see no conflict."""
    lateral = PiecewisePolynomial.from_pieces(0.0, [(3.0, np.array([0.0, 4.5]))])   # d = 1.5 t over 3 s
    longitudinal = PiecewisePolynomial.from_pieces(0.0, [(3.0, np.array([0.0, 60.0]))])  # s = 20 t
    trajectory = Trajectory(lateral, longitudinal)
    car = ObstacleState(s=30.0, d=1.85 + 1.5 * 0.0, speed=15.0, length=LENGTH, width=WIDTH, name="car")
    ego = EgoState(speed=20.0, length=LENGTH, width=WIDTH)
    ttc = predicted_min_ttc(trajectory, (car,), ego, start_s=0.0, end_s=0.05, step_s=0.1)
    first = outline_following(0.0, 0.0, 20.0, 1.5, LENGTH, WIDTH, 30.0, 1.85, 15.0, 0.0, LENGTH, WIDTH)
    assert ttc == pytest.approx(float(first.ttc_s[0]), abs=1e-9)
