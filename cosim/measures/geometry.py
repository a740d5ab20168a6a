"""Oriented rectangles in the global frame: overlap now, and the exact time until they first touch.

A vehicle is a rectangle of ``length`` x ``width`` [m] centred at ``(x, y)`` [m] with its long axis
along ``heading`` [rad] (mathematical angle, 0 = east, counter-clockwise). All functions are vectorised
over equal-shape arrays (one element per vehicle pair).

Method (separating axes): two rectangles overlap exactly when, on each of the four axes given by their
edge directions (two per rectangle), the projection of the centre offset is shorter than the sum of the
two half-extents. So the set of centre offsets ``p = c_b - c_a`` at which they overlap is the intersection
of four open slabs ``|p . n_k| < R_k``. With both vehicles at constant velocity along their constant
headings, ``p(t) = p0 + w t`` is a straight line and each slab is crossed during one open time interval;
the rectangles overlap during the intersection of the four intervals. Its start is the first touching
time: exact, with no sampling.
"""

from __future__ import annotations

import numpy as np

ArrayLike = np.ndarray | float


def _encounter(x_a, y_a, heading_a, length_a, width_a, speed_a, x_b, y_b, heading_b, length_b, width_b,
               speed_b) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]:
    """Per axis (a's long, a's lateral, b's long, b's lateral), each of shape (4, n) with n pairs:
    the centre offset's projection [m], the slab half-width R_k [m] and the projection's rate [m/s].

    With delta = heading_b - heading_a, a rectangle's half-extent on the other's long axis is
    L/2 |cos delta| + W/2 |sin delta| and on its lateral axis L/2 |sin delta| + W/2 |cos delta|.
    """
    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (
        x_a, y_a, heading_a, length_a, width_a, speed_a, x_b, y_b, heading_b, length_b, width_b, speed_b)))
    shape = arrays[0].shape
    x_a, y_a, heading_a, length_a, width_a, speed_a, x_b, y_b, heading_b, length_b, width_b, speed_b = (
        a.ravel() for a in arrays)
    cos_a, sin_a, cos_b, sin_b = np.cos(heading_a), np.sin(heading_a), np.cos(heading_b), np.sin(heading_b)
    cos_delta = np.abs(cos_a * cos_b + sin_a * sin_b)
    sin_delta_signed = cos_a * sin_b - sin_a * cos_b
    sin_delta = np.abs(sin_delta_signed)
    dx, dy = x_b - x_a, y_b - y_a
    projection = np.stack([dx * cos_a + dy * sin_a, -dx * sin_a + dy * cos_a,
                           dx * cos_b + dy * sin_b, -dx * sin_b + dy * cos_b])
    half_la, half_wa, half_lb, half_wb = 0.5 * length_a, 0.5 * width_a, 0.5 * length_b, 0.5 * width_b
    radius = np.stack([half_la + half_lb * cos_delta + half_wb * sin_delta,
                       half_wa + half_lb * sin_delta + half_wb * cos_delta,
                       half_lb + half_la * cos_delta + half_wa * sin_delta,
                       half_wb + half_la * sin_delta + half_wa * cos_delta])
    signed_cos = cos_a * cos_b + sin_a * sin_b
    rate = np.stack([speed_b * signed_cos - speed_a, speed_b * sin_delta_signed,
                     speed_b - speed_a * signed_cos, speed_a * sin_delta_signed])
    return projection, radius, rate, shape


def _overlap(projection: np.ndarray, radius: np.ndarray) -> np.ndarray:
    return np.all(np.abs(projection) < radius, axis=0)


def _overlap_interval(projection: np.ndarray, radius: np.ndarray,
                      rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, last): the open interval of the line parameter during which all four slabs hold.

    Empty (``first >= last``) when the line never enters the overlap region. A slab that is never
    crossed (zero rate) holds for all parameters (inside now) or for none.
    """
    moving = rate != 0.0
    safe_rate = np.where(moving, rate, 1.0)
    t_low = (-radius - projection) / safe_rate
    t_high = (radius - projection) / safe_rate
    inside = np.abs(projection) < radius
    enter = np.where(moving, np.minimum(t_low, t_high), np.where(inside, -np.inf, np.inf))
    leave = np.where(moving, np.maximum(t_low, t_high), np.where(inside, np.inf, -np.inf))
    return enter.max(axis=0), leave.min(axis=0)


def _time_to_touch(projection: np.ndarray, radius: np.ndarray, rate: np.ndarray,
                   horizon_s: float) -> np.ndarray:
    first, last = _overlap_interval(projection, radius, rate)
    touches = (first < last) & (last > 0.0) & (first <= horizon_s)
    ttc = np.where(touches, np.maximum(first, 0.0), np.inf)
    invalid = np.isnan(projection).any(0) | np.isnan(rate).any(0) | np.isnan(radius).any(0)
    return np.where(invalid, np.nan, ttc)


def rectangles_overlap(x_a: ArrayLike, y_a: ArrayLike, heading_a: ArrayLike, length_a: ArrayLike,
                       width_a: ArrayLike, x_b: ArrayLike, y_b: ArrayLike, heading_b: ArrayLike,
                       length_b: ArrayLike, width_b: ArrayLike) -> np.ndarray:
    """True where the two footprints' interiors intersect now (touching edges do not count).

    The four slabs of :func:`_encounter` at rest (no rates), without stacking them: the same numbers."""
    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (
        x_a, y_a, heading_a, length_a, width_a, x_b, y_b, heading_b, length_b, width_b)))
    x_a, y_a, heading_a, length_a, width_a, x_b, y_b, heading_b, length_b, width_b = arrays
    cos_a, sin_a, cos_b, sin_b = np.cos(heading_a), np.sin(heading_a), np.cos(heading_b), np.sin(heading_b)
    cos_delta = np.abs(cos_a * cos_b + sin_a * sin_b)
    sin_delta = np.abs(cos_a * sin_b - sin_a * cos_b)
    dx, dy = x_b - x_a, y_b - y_a
    half_la, half_wa, half_lb, half_wb = 0.5 * length_a, 0.5 * width_a, 0.5 * length_b, 0.5 * width_b
    overlap = np.abs(dx * cos_a + dy * sin_a) < half_la + half_lb * cos_delta + half_wb * sin_delta
    overlap &= np.abs(-dx * sin_a + dy * cos_a) < half_wa + half_lb * sin_delta + half_wb * cos_delta
    overlap &= np.abs(dx * cos_b + dy * sin_b) < half_lb + half_la * cos_delta + half_wa * sin_delta
    overlap &= np.abs(-dx * sin_b + dy * cos_b) < half_wb + half_la * sin_delta + half_wa * cos_delta
    return overlap


def time_to_touch(x_a: ArrayLike, y_a: ArrayLike, heading_a: ArrayLike, length_a: ArrayLike,
                  width_a: ArrayLike, speed_a: ArrayLike, x_b: ArrayLike, y_b: ArrayLike,
                  heading_b: ArrayLike, length_b: ArrayLike, width_b: ArrayLike, speed_b: ArrayLike,
                  *, horizon_s: float) -> np.ndarray:
    """TTC_2D [s]: time until the rectangles first touch, each moving at ``speed`` [m/s] along its heading.

    0 when they overlap now, +inf when they do not touch within ``(0, horizon_s]`` (or only graze:
    a contact interval of zero length), NaN where an input is NaN.
    """
    projection, radius, rate, shape = _encounter(x_a, y_a, heading_a, length_a, width_a, speed_a,
                                                 x_b, y_b, heading_b, length_b, width_b, speed_b)
    return _time_to_touch(projection, radius, rate, horizon_s).reshape(shape)


def overlap_and_time_to_touch(x_a: ArrayLike, y_a: ArrayLike, heading_a: ArrayLike, length_a: ArrayLike,
                              width_a: ArrayLike, speed_a: ArrayLike, x_b: ArrayLike, y_b: ArrayLike,
                              heading_b: ArrayLike, length_b: ArrayLike, width_b: ArrayLike,
                              speed_b: ArrayLike, *, horizon_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(:func:`rectangles_overlap`, :func:`time_to_touch`) computed together."""
    projection, radius, rate, shape = _encounter(x_a, y_a, heading_a, length_a, width_a, speed_a,
                                                 x_b, y_b, heading_b, length_b, width_b, speed_b)
    return (_overlap(projection, radius).reshape(shape),
            _time_to_touch(projection, radius, rate, horizon_s).reshape(shape))


def _slab(projection: np.ndarray, radius: np.ndarray, rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The open interval of s with |projection + rate s| < radius (all s or none when rate is 0)."""
    moving = rate != 0.0
    safe = np.where(moving, rate, 1.0)
    first, second = (-radius - projection) / safe, (radius - projection) / safe
    inside = np.abs(projection) < radius
    low = np.where(moving, np.minimum(first, second), np.where(inside, -np.inf, np.inf))
    high = np.where(moving, np.maximum(first, second), np.where(inside, np.inf, -np.inf))
    return low, high


def path_interval(x_f: ArrayLike, y_f: ArrayLike, heading_f: ArrayLike, length_f: ArrayLike,
                  width_f: ArrayLike, x_l: ArrayLike, y_l: ArrayLike, heading_l: ArrayLike,
                  length_l: ArrayLike, width_l: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Where along its path the follower's outline overlaps the (standing) leader's: (enter, leave) [m].

    The follower ``f`` is moved along the straight line of its heading by a signed distance ``s`` [m]
    (positive = forwards); its outline overlaps the leader's ``l`` exactly for ``enter < s < leave``.
    So ``enter`` is the gap: the distance the follower can move along its path before its outline
    touches the leader's; it is negative (minus the distance it would have to back up) when they
    overlap now. No overlap anywhere on the line (the leader lies outside the strip the follower's
    outline sweeps): ``enter = +inf``, ``leave = -inf``. NaN where an input is NaN.

    The module's four slabs with the follower moving at unit speed and the leader standing: the centre
    offset's projections change at rate -1 (follower's long axis), 0 (its lateral axis), -cos delta and
    +sin delta (the leader's long and lateral axes), delta = heading_l - heading_f.
    """
    x_f, y_f, heading_f, length_f, width_f, x_l, y_l, heading_l, length_l, width_l = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (x_f, y_f, heading_f, length_f, width_f, x_l, y_l, heading_l,
                                               length_l, width_l)))
    cos_f, sin_f, cos_l, sin_l = np.cos(heading_f), np.sin(heading_f), np.cos(heading_l), np.sin(heading_l)
    cos_delta = cos_f * cos_l + sin_f * sin_l
    sin_delta = cos_f * sin_l - sin_f * cos_l
    abs_cos, abs_sin = np.abs(cos_delta), np.abs(sin_delta)
    dx, dy = x_l - x_f, y_l - y_f
    half_lf, half_wf, half_ll, half_wl = 0.5 * length_f, 0.5 * width_f, 0.5 * length_l, 0.5 * width_l
    low_1, high_1 = _slab(dx * cos_f + dy * sin_f, half_lf + half_ll * abs_cos + half_wl * abs_sin,
                          np.full(dx.shape, -1.0))
    low_2, high_2 = _slab(-dx * sin_f + dy * cos_f, half_wf + half_ll * abs_sin + half_wl * abs_cos,
                          np.zeros(dx.shape))
    low_3, high_3 = _slab(dx * cos_l + dy * sin_l, half_ll + half_lf * abs_cos + half_wf * abs_sin, -cos_delta)
    low_4, high_4 = _slab(-dx * sin_l + dy * cos_l, half_wl + half_lf * abs_sin + half_wf * abs_cos, sin_delta)
    enter = np.maximum(np.maximum(low_1, low_2), np.maximum(low_3, low_4))
    leave = np.minimum(np.minimum(high_1, high_2), np.minimum(high_3, high_4))
    hit = enter < leave
    invalid = np.isnan(dx) | np.isnan(dy) | np.isnan(cos_delta) | np.isnan(half_lf + half_wf + half_ll + half_wl)
    return (np.where(invalid, np.nan, np.where(hit, enter, np.inf)),
            np.where(invalid, np.nan, np.where(hit, leave, -np.inf)))
