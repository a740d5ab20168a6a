"""The controller's car-following check on turned outlines, with the definitions the run is measured by.

Frame: the plan frame (``s`` along the lane, ``d`` across, left positive, body centres [m]) read as a plane;
each body is its ``length`` x ``width`` [m] rectangle along its velocity, heading atan2(d', s') (SUMO turns
a body that moves sideways, so a lane-changing car reaches (L/2) sin a further sideways than centre
+- W/2). Gap, lateral overlap and TTC are :func:`cosim.measures.following.car_following` of these outlines:
the follower is the one behind along the bisector of the headings, the gap is the distance it can move
along its heading before its outline touches the leader's (negative when they overlap), TTC = gap /
closing speed of the speeds along the lane (0 with overlap and gap <= 0, +inf without a conflict). So a
plan is accepted on the same outlines its run is measured on (docs/measures.md, "Car following").
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cosim.measures.following import car_following

MIN_HEADING_SPEED_M_S = 1e-9  # [m/s] a body at rest that moves sideways heads sideways (as SUMO turns it)


class OutlineFollowing(NamedTuple):
    """Per sample: the outlines overlap laterally (bool), the gap [m] (NaN without overlap), TTC [s]."""

    overlap: np.ndarray
    gap_m: np.ndarray
    ttc_s: np.ndarray


def outline_following(ego_s: np.ndarray, ego_d: np.ndarray, ego_vs: np.ndarray, ego_vd: np.ndarray,
                      ego_length: float, ego_width: float, obstacle_s: np.ndarray, obstacle_d: np.ndarray,
                      obstacle_vs: np.ndarray, obstacle_vd: np.ndarray, obstacle_length: float | np.ndarray,
                      obstacle_width: float | np.ndarray) -> OutlineFollowing:
    """Car following between the ego's and obstacles' turned outlines at each sample (module docstring);
    positions [m], speeds [m/s] in the plan frame and the obstacles' sizes [m], as arrays that broadcast
    together (e.g. the ego (1, n) against obstacles (m, n) with sizes (m, 1)), or scalars."""
    arrays = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float)) for v in (
        ego_s, ego_d, ego_vs, ego_vd, obstacle_s, obstacle_d, obstacle_vs, obstacle_vd, obstacle_length,
        obstacle_width)))
    shape = arrays[0].shape
    ego_s, ego_d, ego_vs, ego_vd, obstacle_s, obstacle_d, obstacle_vs, obstacle_vd, obstacle_length, \
        obstacle_width = (a.ravel() for a in arrays)   # car_following takes one axis of pairs
    ones = np.ones(ego_s.shape)

    def body(s, d, vs, vd, length, width) -> dict[str, np.ndarray]:  # noqa: ANN001 (arrays)
        return {"x_m": s, "y_m": d, "heading_rad": np.arctan2(vd, np.maximum(vs, MIN_HEADING_SPEED_M_S)),
                "speed_m_s": vs, "length_m": length * ones, "width_m": width * ones}

    result = car_following(body(ego_s, ego_d, ego_vs, ego_vd, ego_length, ego_width),
                           body(obstacle_s, obstacle_d, obstacle_vs, obstacle_vd, obstacle_length, obstacle_width))
    return OutlineFollowing(*(result[k].reshape(shape) for k in ("lateral_overlap", "gap_m", "ttc_s")))


__all__ = ["OutlineFollowing", "outline_following"]
