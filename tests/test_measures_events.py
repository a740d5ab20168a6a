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
