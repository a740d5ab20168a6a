"""Car following between oriented outlines: who follows whom, lateral overlap, gap, TTC and DRAC.

Frame: global network coordinates (``x``, ``y`` [m] of the body centre, ``heading`` [rad], mathematical
angle). A body is the ``length`` x ``width`` [m] rectangle along its heading (SUMO turns the body while
it moves sideways, so a lane-changing car reaches (L/2) sin a further sideways than centre +- W/2).
All functions are vectorised over equal-shape arrays, one element per (ego, neighbour) pair.

Definitions (docs/measures.md names their references):

* ``same_way``: the headings differ by less than :data:`SAME_WAY_MAX_ANGLE_RAD` (30 degrees, the
  rear-end / lane-change boundary of FHWA's SSAM conflict-angle classification). Only such pairs can
  be in a car-following conflict; crossing and opposing traffic is measured by TTC_2D and PET.
* ``ego_follows``: the neighbour's centre lies ahead of the ego's along the bisector of the two
  headings, (c_nb - c_ego) . (u_ego + u_nb) >= 0 (symmetric in the two vehicles).
* ``lateral_overlap``: same way, and the strip the follower's outline sweeps along its heading meets
  the leader's outline (strictly; touching sides do not overlap) ahead of the follower's back:
  :func:`cosim.measures.geometry.path_interval` is not empty and ends at a positive distance.
* ``gap_m``: the distance the follower can move along its heading before its outline touches the
  leader's (``enter`` of ``path_interval``); negative exactly when the outlines overlap now; NaN
  without lateral overlap.
* ``closing_speed_m_s``: v_follower - v_leader, each vehicle's speed along its own lane [m/s]
  (SUMO's ``speed``; positive = closing). Defined for every pair, used only with lateral overlap.
* ``ttc_s`` (Hayward's TTC): gap / closing speed for laterally overlapping, closing pairs with a
  positive gap; 0 with lateral overlap and gap <= 0 (outlines overlap: a collision); +inf otherwise.
* ``drac_m_s2``: closing speed^2 / (2 gap) for laterally overlapping, closing pairs with a positive
  gap; NaN for overlapping outlines that close; 0 otherwise.
"""

from __future__ import annotations

import math

import numpy as np

from cosim.measures.geometry import ArrayLike, path_interval

SAME_WAY_MAX_ANGLE_RAD = math.radians(30.0)  # [rad] SSAM rear-end conflict-angle threshold


def heading_difference(heading_a: ArrayLike, heading_b: ArrayLike) -> np.ndarray:
    """|heading_b - heading_a| wrapped to [0, pi] [rad]."""
    delta = np.asarray(heading_b, dtype=float) - np.asarray(heading_a, dtype=float)
    return np.abs(np.arctan2(np.sin(delta), np.cos(delta)))


def car_following(ego: dict[str, np.ndarray], neighbour: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The module's measures for each pair; ``ego``/``neighbour`` map ``x_m``, ``y_m``, ``heading_rad``,
    ``speed_m_s``, ``length_m``, ``width_m`` to equal-shape arrays (units in the names).

    Returns ``same_way``, ``ego_follows``, ``lateral_overlap``, ``gap_m``, ``closing_speed_m_s``,
    ``ttc_s``, ``drac_m_s2``.
    """
    def body(v: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
        return tuple(np.asarray(v[k], dtype=float) for k in ("x_m", "y_m", "heading_rad", "length_m",
                                                               "width_m"))

    ego_body, nb_body = body(ego), body(neighbour)
    ego_speed = np.asarray(ego["speed_m_s"], dtype=float)
    nb_speed = np.asarray(neighbour["speed_m_s"], dtype=float)
    same_way = heading_difference(ego_body[2], nb_body[2]) < SAME_WAY_MAX_ANGLE_RAD
    dx, dy = nb_body[0] - ego_body[0], nb_body[1] - ego_body[1]
    ego_follows = (dx * (np.cos(ego_body[2]) + np.cos(nb_body[2]))
                   + dy * (np.sin(ego_body[2]) + np.sin(nb_body[2]))) >= 0.0
    # one path interval per same-way pair, from its follower's outline
    enter, leave = np.full(same_way.shape, np.inf), np.full(same_way.shape, -np.inf)
    rows = np.flatnonzero(same_way)
    follows = ego_follows[rows]
    follower = [np.where(follows, e[rows], n[rows]) for e, n in zip(ego_body, nb_body)]
    leader = [np.where(follows, n[rows], e[rows]) for e, n in zip(ego_body, nb_body)]
    enter[rows], leave[rows] = path_interval(*follower, *leader)
    overlap = same_way & (enter < leave) & (leave > 0.0)
    gap = np.where(overlap, enter, np.nan)
    closing = np.where(ego_follows, ego_speed - nb_speed, nb_speed - ego_speed)
    conflict = overlap & (closing > 0.0)
    positive = conflict & (gap > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where(positive, gap / closing, np.inf)
        drac = np.where(positive, closing ** 2 / (2.0 * gap), 0.0)
    ttc = np.where(overlap & ~(gap > 0.0), 0.0, ttc)
    drac = np.where(conflict & ~(gap > 0.0), np.nan, drac)
    return {"same_way": same_way, "ego_follows": ego_follows, "lateral_overlap": overlap, "gap_m": gap,
            "closing_speed_m_s": closing, "ttc_s": ttc, "drac_m_s2": drac}


__all__ = ["SAME_WAY_MAX_ANGLE_RAD", "car_following", "heading_difference"]
