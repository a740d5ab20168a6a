"""Discrete events of a run: collisions (deduplicated by vehicle pair) and HDV hard-braking episodes."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd

from cosim.errors import InputError

CollisionReport = tuple[float, str, str]  # (time [s], vehicle id, vehicle id) as SUMO reports it


def collision_pairs(sumo_collisions: Iterable[CollisionReport],
                    own_pairs: Iterable[tuple[str, str]] = ()) -> set[frozenset[str]]:
    """The distinct unordered vehicle pairs that collided at least once during the run.

    ``sumo_collisions`` are SUMO's per-step reports (it repeats a collision every step while the bodies
    overlap); ``own_pairs`` our own footprint-overlap detections. A pair found by both, in either order,
    at any number of steps, is one collision.
    """
    pairs: set[frozenset[str]] = set()
    for index, report in enumerate(sumo_collisions):
        try:
            _time, first, second = report
        except (TypeError, ValueError):
            raise InputError(f"entry {index} is {report!r}, expected (time_s, id1, id2)",
                             field="sumo_collisions") from None
        pairs.add(frozenset((str(first), str(second))))
    for first, second in own_pairs:
        pairs.add(frozenset((str(first), str(second))))
    return pairs


def own_collision_pairs(ego_id: str, vehicle_id: np.ndarray,
                        footprint_overlap: np.ndarray) -> set[tuple[str, str]]:
    """(ego, neighbour) for every neighbour whose footprint overlapped the ego's at some step."""
    return {(ego_id, str(v)) for v in pd.unique(np.asarray(vehicle_id)[np.asarray(footprint_overlap, bool)])}


DECEL_TOLERANCE_M_S2 = 1e-6  # [m/s2] rounding of SUMO's reported accelerations, see emergency_brake_episodes


def emergency_brake_episodes(vehicle_id: np.ndarray, step: np.ndarray, accel_m_s2: np.ndarray,
                             distance_m: np.ndarray, *, decel_m_s2: float, radius_m: float) -> int:
    """Number of distinct (vehicle, episode) in which a neighbour brakes harder than ``decel_m_s2``.

    A row is hard braking when ``accel_m_s2 < -(decel_m_s2 + DECEL_TOLERANCE_M_S2)`` and ``distance_m <=
    radius_m`` (centre distance to the ego [m]); the tolerance keeps a driver braking at exactly its own
    decel of 4.5 m/s2, which SUMO reports as -4.500000000000002, from counting as braking harder than that. An
    episode is a maximal run of such rows of one vehicle at consecutive steps; a step without such a row
    (braking eased, or the vehicle out of range) ends it.
    """
    braking = (np.asarray(accel_m_s2, float) < -(decel_m_s2 + DECEL_TOLERANCE_M_S2)) \
        & (np.asarray(distance_m, float) <= radius_m)
    return _episode_count(vehicle_id, step, braking)


def _episode_count(vehicle_id: np.ndarray, step: np.ndarray, braking: np.ndarray) -> int:
    """Number of maximal runs of ``braking`` rows of one vehicle at consecutive steps (rows in any order)."""
    if len(vehicle_id) == 0:
        return 0
    codes, _ = pd.factorize(np.asarray(vehicle_id))
    step = np.asarray(step, dtype=np.int64)
    braking = np.asarray(braking, bool)
    order = np.lexsort((step, codes))
    codes, step, braking = codes[order], step[order], braking[order]
    continues = np.zeros(codes.shape, dtype=bool)
    continues[1:] = (codes[1:] == codes[:-1]) & (step[1:] - step[:-1] <= 1) & braking[:-1]
    return int(np.count_nonzero(braking & ~continues))


def ego_led_rows(step: np.ndarray, rel_s_m: np.ndarray, rel_d_m: np.ndarray, width_m: np.ndarray,
                 ego_width_m: float, rows: np.ndarray) -> np.ndarray:
    """Which of the neighbour rows ``rows`` (a boolean mask over the table) have the ego as their leader:
    the neighbour is behind the ego (``rel_s_m < 0``), overlaps it laterally (``|rel_d_m|`` below the half
    widths' sum) and no other neighbour of the same step lies between the two overlapping it laterally.
    ``rel_s_m``, ``rel_d_m`` [m] are the ego-frame offsets of each row (front-bumper lateral positions)."""
    step = np.asarray(step, dtype=np.int64)
    rel_s, rel_d = np.asarray(rel_s_m, float), np.asarray(rel_d_m, float)
    width = np.asarray(width_m, float)
    led = np.asarray(rows, bool) & (rel_s < 0.0) & (np.abs(rel_d) < 0.5 * (width + ego_width_m))
    by_step: dict[int, np.ndarray] = {}
    for i in np.flatnonzero(led):
        same = by_step.get(int(step[i]))
        if same is None:
            same = by_step[int(step[i])] = np.flatnonzero(step == step[i])
        between = same[(rel_s[same] > rel_s[i]) & (rel_s[same] < 0.0)
                       & (np.abs(rel_d[same] - rel_d[i]) < 0.5 * (width[same] + width[i]))]
        led[i] = between.size == 0
    return led


def follower_demand_m_s2(follower_speed_m_s: np.ndarray, gap_m: np.ndarray, leader_speed_m_s: np.ndarray,
                         leader_accel_m_s2: np.ndarray) -> np.ndarray:
    """Deceleration [m/s2] (>= 0) a follower at bumper gap ``gap_m`` needs so as not to reach its leader if
    the leader keeps braking as it brakes now (a leader that accelerates is taken at constant speed): the
    constant-acceleration heuristic (Kesting, Treiber & Helbing 2010, eq. 2.5) read as a demand, with
    a_l = min(leader acceleration, 0). Where a braking leader stops first (v_l (v_f - v_l) <= 2 s |a_l|):
    v_f^2 |a_l| / (v_l^2 + 2 s |a_l|), the stop behind the leader's stopping point; else
    (v_f - v_l)^2 Theta(v_f - v_l) / (2 s) + |a_l| (for a_l = 0 the DRAC of Almqvist et al. 1991); inf at a
    gap <= 0."""
    v_f, s = np.asarray(follower_speed_m_s, float), np.asarray(gap_m, float)
    v_l, a_l = np.asarray(leader_speed_m_s, float), np.minimum(np.asarray(leader_accel_m_s2, float), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        stops_first = (a_l < 0.0) & (v_l * (v_f - v_l) <= -2.0 * s * a_l)
        stopping = v_f * v_f * -a_l / (v_l * v_l - 2.0 * s * a_l)
        closing = np.maximum(v_f - v_l, 0.0) ** 2 / (2.0 * s) - a_l
        demand = np.where(stops_first, stopping, closing)
    return np.where(s > 0.0, np.maximum(demand, 0.0), np.inf)


def brakes_caused_episodes(vehicle_id: np.ndarray, step: np.ndarray, accel_m_s2: np.ndarray,
                           rel_s_m: np.ndarray, rel_d_m: np.ndarray, width_m: np.ndarray, ego_width_m: float,
                           *, decel_m_s2: float, demand_m_s2: np.ndarray | None = None,
                           min_demand_m_s2: float = 0.0) -> int:
    """Hard-braking episodes (:func:`emergency_brake_episodes`) of HDVs whose leader is the ego while they
    brake (:func:`ego_led_rows`) and, with ``demand_m_s2`` (per row, :func:`follower_demand_m_s2` towards
    the ego), whose braking the ego's motion asks for: a demand of at least ``min_demand_m_s2``. The braking
    the ego causes, unlike the count within a radius, which also holds drivers braking for their own
    leaders or their own speed schedules (without the demand, a driver 48 m behind the ego closing at
    4.6 m/s, a demand of 0.2 m/s2, counted 17 episodes of braking at 5.5 m/s2 in one run)."""
    accel = np.asarray(accel_m_s2, float)
    hard = accel < -(decel_m_s2 + DECEL_TOLERANCE_M_S2)
    if demand_m_s2 is not None:
        hard &= np.asarray(demand_m_s2, float) >= min_demand_m_s2
    return _episode_count(vehicle_id, step, ego_led_rows(step, rel_s_m, rel_d_m, width_m, ego_width_m, hard))
