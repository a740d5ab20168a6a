"""Collision deduplication and hard-braking episode counts."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.errors import InputError
from cosim.measures.events import collision_pairs, emergency_brake_episodes, own_collision_pairs


def test_collisions_are_unordered_pairs_counted_once_over_the_run() -> None:
    sumo = [(1.0, "ego", "a"), (1.1, "a", "ego"), (1.2, "ego", "a"), (5.0, "b", "c"), (5.1, "c", "b"),
            (9.0, "ego", "a")]  # ego-a again later: same pair, still one
    own = [("ego", "a"), ("ego", "d"), ("d", "ego")]
    pairs = collision_pairs(sumo, own)
    assert pairs == {frozenset({"ego", "a"}), frozenset({"b", "c"}), frozenset({"ego", "d"})}
    assert len(collision_pairs([], [])) == 0


def test_malformed_collision_report_is_an_input_error() -> None:
    with pytest.raises(InputError, match="sumo_collisions"):
        collision_pairs([(1.0, "a")])


def test_own_pairs_come_from_footprint_overlaps() -> None:
    ids = np.array(["a", "b", "a", "c"])
    overlap = np.array([True, False, True, False])
    assert own_collision_pairs("ego", ids, overlap) == {("ego", "a")}


def test_emergency_brake_episodes() -> None:
    rows = [
        # vehicle a: two episodes separated by a step of mild braking
        *[("a", k, acc, 20.0) for k, acc in enumerate([-1.0, -5.0, -5.0, -1.0, -6.0, -6.0])],
        # vehicle b: hard braking throughout, but 150 m away at step 1 -> two episodes within 100 m
        *[("b", k, -7.0, dist) for k, dist in enumerate([50.0, 150.0, 50.0])],
        # vehicle c: absent from the table at step 2 (out of perception range) -> two episodes
        ("c", 0, -5.0, 30.0), ("c", 1, -5.0, 30.0), ("c", 3, -5.0, 30.0),
        # vehicle d: exactly -4.5 m/s2 is not below the threshold, nor SUMO's rounding of it
        # (-4.500000000000002, a driver braking at its own decel of 4.5); f: 4.51 m/s2 is;
        # e: exactly 100 m counts (one episode)
        ("d", 0, -4.5, 10.0), ("d", 1, -4.500000000000002, 10.0), ("e", 4, -5.0, 100.0), ("f", 0, -4.51, 10.0),
    ]
    order = np.random.default_rng(3).permutation(len(rows))  # row order must not matter
    vid, step, acc, dist = (np.array(col) for col in zip(*[rows[i] for i in order]))
    assert emergency_brake_episodes(vid, step.astype(int), acc.astype(float), dist.astype(float),
                                    decel_m_s2=4.5, radius_m=100.0) == 8
    assert emergency_brake_episodes(np.array([], dtype=object), np.array([], dtype=int), np.array([]),
                                    np.array([]), decel_m_s2=4.5, radius_m=100.0) == 0


def test_brakes_caused_count_only_drivers_whose_leader_is_the_ego() -> None:
    """a: directly behind the ego in its lane, braking at steps 0, 1 and 3 (two episodes); b: behind a in
    the same lane (its leader is a, not the ego); c: in the next lane (3.2 m to the side); d: ahead of the
    ego; e: behind a at step 3 only, when a has moved 3.2 m to the side (e's leader is the ego then)."""
    from cosim.measures.events import brakes_caused_episodes
    rows = [  # (vehicle, step, accel, rel_s, rel_d)
        ("a", 0, -6.0, -10.0, 0.0), ("a", 1, -6.0, -10.0, 0.1), ("a", 2, -1.0, -10.0, 0.0), ("a", 3, -6.0, -9.0, 3.2),
        ("b", 0, -6.0, -20.0, 0.2), ("b", 1, -6.0, -20.0, 0.2),
        ("c", 0, -6.0, -8.0, 3.2), ("d", 0, -6.0, 10.0, 0.0),
        ("e", 3, -6.0, -20.0, 0.0),
    ]
    vid, step, acc, rel_s, rel_d = (np.array(col) for col in zip(*rows))
    width = np.full(len(rows), 1.8)
    count = brakes_caused_episodes(vid, step.astype(int), acc.astype(float), rel_s.astype(float),
                                   rel_d.astype(float), width, 1.8, decel_m_s2=4.5)
    assert count == 2   # a's first episode (steps 0-1) and e at step 3; a at step 3 is beside, not behind


def test_follower_demand_closed_forms() -> None:
    """The deceleration a follower needs not to reach the ego: a leader at constant speed, the DRAC
    (v_f - v_l)^2 / (2 s); an accelerating leader counts as one at constant speed; a braking leader that
    stops first, the stop behind its stopping point v_f^2 |a_l| / (v_l^2 + 2 s |a_l|); a follower slower
    than a steady leader needs nothing; at a gap <= 0, inf."""
    from cosim.measures.events import follower_demand_m_s2
    demand = follower_demand_m_s2(np.array([26.4, 26.4, 20.0, 20.0, 16.0, 20.0]),
                                  np.array([15.3, 15.3, 20.0, 100.0, 14.0, 0.0]),
                                  np.array([18.2, 18.2, 10.0, 20.0, 20.0, 5.0]),
                                  np.array([0.0, 2.0, -4.0, -1.0, 0.0, 0.0]))
    assert demand[0] == pytest.approx(8.2 ** 2 / 30.6) and demand[1] == demand[0]
    # 10 (20 - 10) = 100 <= 2 x 20 x 4 = 160: the leader stops first
    assert demand[2] == pytest.approx(400.0 * 4.0 / (100.0 + 160.0))
    # at the same speed 100 m behind a leader braking at 1 m/s2: 20 x 0 <= 200, it stops first; the follower
    # stops 100 m + 200 m further on: 20^2 / (2 x 300)
    assert demand[3] == pytest.approx(400.0 / 600.0)
    assert demand[4] == 0.0 and demand[5] == np.inf


def test_caused_brakes_need_the_egos_demand() -> None:
    """The same hard brake of a driver whose leader is the ego counts as caused only where the ego's
    motion asks at least the stated deceleration of it (an aggressive driver braking at 5.5 m/s2 48 m
    behind an ego it closes on at 4.6 m/s, a demand of 0.2 m/s2, does not)."""
    from cosim.measures.events import brakes_caused_episodes
    vid, step = np.array(["a", "a", "b"]), np.array([0, 1, 0])
    acc, rel_s, rel_d = np.full(3, -5.5), np.array([-53.4, -53.0, -20.0]), np.zeros(3)
    width = np.full(3, 1.8)
    args = (vid, step, acc, rel_s, rel_d, width, 1.8)
    assert brakes_caused_episodes(*args, decel_m_s2=4.5) == 2  # b, and a's one episode
    demand = np.array([0.2, 0.2, 3.0])
    assert brakes_caused_episodes(*args, decel_m_s2=4.5, demand_m_s2=demand, min_demand_m_s2=1.0) == 1  # b only
