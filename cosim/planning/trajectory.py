"""Trajectories: piecewise-polynomial lateral motion d(t) over a longitudinal motion s(t).

Frame: ``s`` [m] along the reference lane (the lane the manoeuvre starts in), ``d`` [m] lateral offset of
the vehicle centre from that lane's centre line, left positive. Time ``t`` [s] is absolute plan time.
Derivatives are exact (polynomial differentiation), so jerk is not a finite-difference estimate.
Outside its time span a piecewise polynomial is extended by holding its end state (position constant,
derivatives zero before the start and after the end; documented because it is only exact when the motion
starts and ends at rest, which every manoeuvre here does laterally).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.planning.polynomials import falling_factorial


@dataclass(frozen=True)
class PiecewisePolynomial:
    """Polynomial pieces on ``breaks[k] <= t <= breaks[k+1]``.

    ``coefficients[k]`` are ascending coefficients in the normalised local time
    ``u = (t - breaks[k]) / (breaks[k+1] - breaks[k])`` (see :mod:`cosim.planning.polynomials`).
    Pieces may have any degree (shorter rows are zero-padded).
    """

    breaks: np.ndarray
    coefficients: np.ndarray

    def __post_init__(self) -> None:
        breaks = np.asarray(self.breaks, dtype=float)
        coeffs = np.atleast_2d(np.asarray(self.coefficients, dtype=float))
        if breaks.ndim != 1 or breaks.size != coeffs.shape[0] + 1:
            raise ValueError("breaks must have one more entry than there are pieces")
        if np.any(np.diff(breaks) <= 0.0):
            raise ValueError("break times must be strictly increasing")
        if not (np.all(np.isfinite(breaks)) and np.all(np.isfinite(coeffs))):
            raise ValueError("piecewise polynomial has non-finite breaks or coefficients")
        object.__setattr__(self, "breaks", breaks)
        object.__setattr__(self, "coefficients", coeffs)

    @classmethod
    def from_pieces(cls, start_time: float,
                    pieces: list[tuple[float, np.ndarray]]) -> "PiecewisePolynomial":
        """Build from consecutive (duration [s], normalised coefficients) pieces starting at ``start_time``."""
        if not pieces:
            raise ValueError("at least one piece is needed")
        width = max(len(c) for _, c in pieces)
        coeffs = np.zeros((len(pieces), width))
        breaks = [start_time]
        for k, (duration, c) in enumerate(pieces):
            coeffs[k, : len(c)] = c
            breaks.append(breaks[-1] + duration)
        return cls(np.array(breaks), coeffs)

    @classmethod
    def constant(cls, value: float, start_time: float, end_time: float) -> "PiecewisePolynomial":
        """A constant ``value`` on [start_time, end_time]."""
        return cls(np.array([start_time, end_time]), np.array([[value]]))

    @property
    def start_time(self) -> float:
        return float(self.breaks[0])

    @property
    def end_time(self) -> float:
        return float(self.breaks[-1])

    def evaluate(self, t: float | np.ndarray, order: int = 0) -> np.ndarray:
        """The ``order``-th time derivative at time(s) ``t`` (0 = position, 1 velocity, 2 acc, 3 jerk)."""
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        tc = np.minimum(np.maximum(t_arr, self.breaks[0]), self.breaks[-1])   # np.clip, without its overhead
        k = np.minimum(np.maximum(np.searchsorted(self.breaks, tc, side="right") - 1, 0), len(self.breaks) - 2)
        h = self.breaks[k + 1] - self.breaks[k]
        u = (tc - self.breaks[k]) / h
        coeffs = self.coefficients[k]
        degree = coeffs.shape[1] - 1
        out = np.zeros_like(tc)
        for i in range(order, degree + 1):
            out += coeffs[:, i] * falling_factorial(i, order) * u ** (i - order)
        out /= h ** order
        if order > 0:
            out = np.where((t_arr < self.breaks[0]) | (t_arr > self.breaks[-1]), 0.0, out)
        return out if np.ndim(t) else out[0]

    def state(self, t: float) -> tuple[float, float, float]:
        """(position, velocity, acceleration) at time ``t``."""
        return tuple(float(self.evaluate(t, m)) for m in range(3))  # type: ignore[return-value]


def longitudinal_profile(s0: float, speed: float, acceleration: float = 0.0, *,
                         horizon_s: float, max_speed: float = np.inf) -> PiecewisePolynomial:
    """s(t) for constant ``acceleration`` [m/s2] from ``speed`` [m/s], with speed clipped to [0, max_speed].

    Two pieces at most: a quadratic until the speed reaches its clip value, then a linear piece.
    """
    if horizon_s <= 0:
        raise ValueError("horizon must be positive")
    target = max_speed if acceleration > 0 else 0.0
    t_clip = (target - speed) / acceleration if acceleration != 0 else np.inf
    t_clip = float(np.clip(t_clip, 0.0, np.inf))

    def quadratic(h: float, s: float, v: float, a: float) -> np.ndarray:
        return np.array([s, v * h, 0.5 * a * h * h])

    if t_clip >= horizon_s:
        return PiecewisePolynomial.from_pieces(0.0, [(horizon_s, quadratic(horizon_s, s0, speed, acceleration))])
    pieces: list[tuple[float, np.ndarray]] = []
    s1 = s0
    if t_clip > 1e-9:
        pieces.append((t_clip, quadratic(t_clip, s0, speed, acceleration)))
        s1 = s0 + speed * t_clip + 0.5 * acceleration * t_clip ** 2
    rest = horizon_s - t_clip
    pieces.append((rest, quadratic(rest, s1, target, 0.0)))
    return PiecewisePolynomial.from_pieces(0.0, pieces)


@dataclass(frozen=True)
class StraightReferenceLine:
    """A straight reference lane: x = x0 + s cos(psi) - d sin(psi), y = y0 + s sin(psi) + d cos(psi)."""

    x0: float = 0.0
    y0: float = 0.0
    heading_rad: float = 0.0

    def position(self, s: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, sn = np.cos(self.heading_rad), np.sin(self.heading_rad)
        return self.x0 + s * c - d * sn, self.y0 + s * sn + d * c


@dataclass(frozen=True)
class TrajectorySamples:
    """A trajectory sampled at times ``t``; every array has the same length. Units: m, s, rad, 1/m."""

    t: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray
    s_ddot: np.ndarray
    d: np.ndarray
    d_dot: np.ndarray
    d_ddot: np.ndarray
    d_dddot: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray      # path heading in the global frame [rad]
    curvature: np.ndarray    # signed path curvature (x'y'' - y'x'') / (x'^2 + y'^2)^1.5 [1/m]


@dataclass(frozen=True)
class Trajectory:
    """Lateral motion ``lateral`` = d(t) over longitudinal motion ``longitudinal`` = s(t), in a lane frame."""

    lateral: PiecewisePolynomial
    longitudinal: PiecewisePolynomial
    reference: StraightReferenceLine = StraightReferenceLine()

    @property
    def start_time(self) -> float:
        return self.lateral.start_time

    @property
    def end_time(self) -> float:
        return self.lateral.end_time

    def d(self, t: float | np.ndarray, order: int = 0) -> np.ndarray:
        return self.lateral.evaluate(t, order)

    def s(self, t: float | np.ndarray, order: int = 0) -> np.ndarray:
        return self.longitudinal.evaluate(t, order)

    def sample(self, dt: float | None = None, *, times: np.ndarray | None = None) -> TrajectorySamples:
        """Sample at step ``dt`` [s] from start to end (end included) or at explicit ``times``."""
        if times is None:
            if dt is None or not dt > 0:
                raise ValueError("dt must be a positive number of seconds")
            n = int(np.floor((self.end_time - self.start_time) / dt + 1e-9))
            times = np.minimum(self.start_time + dt * np.arange(n + 1), self.end_time)  # no rounding past the end
        t = np.asarray(times, dtype=float)
        s, sd, sdd = (self.s(t, m) for m in range(3))
        d, dd, ddd, dddd = (self.d(t, m) for m in range(4))
        x, y = self.reference.position(s, d)
        # Straight reference: global derivatives are the rotated (s, d) derivatives; the curvature and the
        # heading relative to the lane are rotation invariant.
        heading = self.reference.heading_rad + np.arctan2(dd, sd)
        speed_sq = sd ** 2 + dd ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            curvature = np.where(speed_sq > 1e-12, (sd * ddd - dd * sdd) / speed_sq ** 1.5, 0.0)
        return TrajectorySamples(t, s, sd, sdd, d, dd, ddd, dddd, x, y, heading, curvature)


