"""Longitudinal speed profiles of the planners' search: quartic speed changes in the Frenet frame.

Werling et al. (2010, "Optimal trajectory generation for dynamic street scenarios in a Frenet frame")
plan the longitudinal motion towards a target *speed* with a quartic s(t): three start conditions
(s, s', s'') and two end conditions (s' = v1, s'' = 0) at the end of the change. Here one such quartic
is a :class:`SpeedChange` from the ego's state (s0, v0, a0) to speed ``v1`` over ``duration`` [s]; after
it the speed holds. With a0 = 0 the acceleration is 6 dv u (1 - u) / T (u = t / T): peak 1.5 dv / T at
mid-change, jerk 6 dv / T^2 at both ends, integral of squared jerk 12 dv^2 / T^3.

Units: s [m], v [m/s], a [m/s2], t [s]. Coefficients are in powers of the local time tau [s] from the
change's start (``tau_coefficients``), so a profile can be cut anywhere and re-normalised for
:class:`cosim.planning.trajectory.PiecewisePolynomial`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.planning.trajectory import PiecewisePolynomial

MIN_SPEED_CHANGE_S = 1.0  # [s] shortest speed change considered
_STRETCH = 1.25           # each retry lengthens a change that breaks a bound by this factor
_RETRIES = 6


@dataclass(frozen=True)
class SpeedChange:
    """A quartic speed change from (s0, v0, a0) to (v1, 0) over ``duration`` [s], then constant speed."""

    s0: float        # [m]
    v0: float        # [m/s]
    a0: float        # [m/s2]
    v1: float        # [m/s]
    duration: float  # [s]

    @property
    def tau_coefficients(self) -> np.ndarray:
        """s(tau) = sum_i c_i tau^i on [0, duration] (ascending powers of tau [s])."""
        h = self.duration
        delta = self.v1 - self.v0 - self.a0 * h
        c2 = 3.0 * delta / h ** 2 + self.a0 / h   # coefficient of tau^2 in v(tau)
        c3 = (-2.0 * delta - self.a0 * h) / h ** 3  # coefficient of tau^3 in v(tau)
        return np.array([self.s0, self.v0, 0.5 * self.a0, c2 / 3.0, c3 / 4.0])

    def evaluate(self, tau: np.ndarray, order: int = 0) -> np.ndarray:
        """The ``order``-th derivative of s at local times ``tau`` [s] (held at constant speed after the end)."""
        tau = np.asarray(tau, dtype=float)
        c = self.tau_coefficients
        inside = np.minimum(np.maximum(tau, 0.0), self.duration)   # np.clip's values, without its overhead
        value = c[order] * math.perm(order, order) * inside ** 0 if order < 5 else np.zeros_like(inside)
        for i in range(order + 1, 5):
            value = value + c[i] * math.perm(i, order) * inside ** (i - order)
        if order == 0:
            return value + self.v1 * np.maximum(tau - self.duration, 0.0)
        if order == 1:
            return value
        return np.where(tau > self.duration, 0.0, value)

    def jerk_integral(self) -> float:
        """int over the change of (s''')^2 dt [m^2/s^5], exact: the jerk is linear in tau."""
        c = self.tau_coefficients
        j0, j1 = 6.0 * c[3], 6.0 * c[3] + 24.0 * c[4] * self.duration
        return self.duration * (j0 * j0 + j0 * j1 + j1 * j1) / 3.0

    def pieces(self, horizon_s: float) -> list[tuple[float, np.ndarray]]:
        """(duration [s], normalised coefficients) pieces covering [0, horizon_s] (the change, then cruise)."""
        c = self.tau_coefficients
        first = min(self.duration, horizon_s)
        out = [(first, c * first ** np.arange(5))]
        rest = horizon_s - first
        if rest > 1e-9:
            s_end = float(self.evaluate(np.array(first)))
            speed = float(self.evaluate(np.array(first), 1))
            out.append((rest, np.array([s_end, speed * rest])))
        return out


@dataclass(frozen=True)
class LongitudinalBounds:
    """Hard bounds of a speed change (units in the comments)."""

    max_accel_m_s2: float = 2.0   # [m/s2]
    max_decel_m_s2: float = 4.0   # [m/s2]
    max_jerk_m_s3: float = 5.0    # [m/s3]
    max_speed_m_s: float = 70.0   # [m/s]


def speed_change(s0: float, v0: float, a0: float, v1: float, bounds: LongitudinalBounds,
                 *, min_duration_s: float = MIN_SPEED_CHANGE_S) -> SpeedChange | None:
    """The shortest quartic change to ``v1`` [m/s] that meets ``bounds`` (None if none within reach).

    The duration starts from the a0 = 0 closed forms (peak acceleration 1.5 |dv| / T, end jerk 6 |dv| / T^2)
    and is lengthened by 25 % until the sampled acceleration, jerk and speed meet the bounds.
    """
    if v1 < 0.0 or v1 > bounds.max_speed_m_s:
        return None
    dv = abs(v1 - v0)
    limit = bounds.max_accel_m_s2 if v1 >= v0 else bounds.max_decel_m_s2
    duration = max(min_duration_s, 1.5 * dv / limit, math.sqrt(6.0 * dv / bounds.max_jerk_m_s3))
    if a0 == 0.0:  # the closed forms above hold exactly, and the speed moves monotonically from v0 to v1
        return SpeedChange(s0, v0, a0, v1, duration)
    for _ in range(_RETRIES):
        change = SpeedChange(s0, v0, a0, v1, duration)
        if _meets(change, bounds):
            return change
        duration *= _STRETCH
    return None


def _meets(change: SpeedChange, bounds: LongitudinalBounds) -> bool:
    tau = np.linspace(0.0, change.duration, 41)
    speed, accel, jerk = (change.evaluate(tau, m) for m in (1, 2, 3))
    tolerance = 1e-9
    return bool(np.all(speed >= -tolerance) and np.all(speed <= bounds.max_speed_m_s + tolerance)
                and np.all(accel <= bounds.max_accel_m_s2 + tolerance)
                and np.all(accel >= -bounds.max_decel_m_s2 - tolerance)
                and np.all(np.abs(jerk) <= bounds.max_jerk_m_s3 + tolerance))


def profile_from_segments(segments: list[tuple[float, SpeedChange]], horizon_s: float) -> PiecewisePolynomial:
    """s(t) on [0, horizon_s] from speed changes starting at the given plan times [s] (increasing; the first
    at 0). Each one runs until the next starts (cut there, even mid-change) or the horizon ends."""
    pieces: list[tuple[float, np.ndarray]] = []
    for index, (start, change) in enumerate(segments):
        end = segments[index + 1][0] if index + 1 < len(segments) else horizon_s
        if end - start > 1e-9:
            pieces.extend(change.pieces(end - start))
    return PiecewisePolynomial.from_pieces(0.0, pieces)


__all__ = ["LongitudinalBounds", "MIN_SPEED_CHANGE_S", "SpeedChange", "evaluate_changes", "profile_from_segments",
           "speed_change"]


def evaluate_changes(changes: list[SpeedChange], tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(s [m], v [m/s]) of several speed changes at local times ``tau`` [s], each of shape (changes, n)."""
    coefficients = np.array([c.tau_coefficients for c in changes])            # (P, 5)
    ends = np.array([c.duration for c in changes])[:, None]
    inside = np.minimum(np.maximum(tau[None, :], 0.0), ends)                   # (P, n)
    powers = np.empty((5,) + inside.shape)    # 1, x, ..., x^4 by repeated products x^k = x^(k-1) x: a fifth of
    powers[0] = 1.0                           # the time of float powers (made power by power, then laid out
    powers[1] = inside                        # as (P, n, 5) once)
    for k in range(2, 5):
        np.multiply(powers[k - 1], inside, out=powers[k])
    powers = np.ascontiguousarray(np.moveaxis(powers, 0, -1))
    s = np.einsum("pnk,pk->pn", powers, coefficients)
    v = np.einsum("pnk,pk->pn", powers[..., :4], coefficients[:, 1:] * np.arange(1, 5))
    final = np.array([c.v1 for c in changes])[:, None]
    return s + final * np.maximum(tau[None, :] - ends, 0.0), v
