"""Transition shapes sampled where the search reads them: on the window grid and at the comfort points.

A *shape* is a list of polynomial pieces (duration [s], normalised coefficients, lowest power first) starting
at time 0 of the transition; after its end the lateral offset holds and its derivatives are 0. Offsets in
[m], speeds [m/s], accelerations [m/s2], jerks [m/s3], times [s] from the transition's start.

:class:`Shape` is one shape on the window grid, delayed by each candidate start delay;
:class:`ShapeBatch` is several one-piece shapes of one degree (the closed forms of all candidate durations)
made in a few array operations; :func:`comfort_values` and :func:`batch_comfort` give the lateral
acceleration and jerk at the comfort points (COMFORT_POINTS equally spaced, and every break).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from cosim.planning.parameters import PlannerParameters

Piece = tuple[float, np.ndarray]

COMFORT_POINTS = 41          # points per transition at which the comfort bounds are checked
COMFORT_TOLERANCE = 1e-6     # [m/s2, m/s3] a shape meets a bound to within this (the convex step's feasibility)


def sample_pieces(pieces: list[Piece], times: np.ndarray, orders: tuple[int, ...],
                  sorted_times: bool = False) -> list[np.ndarray]:
    """Derivatives of consecutive pieces starting at 0 at ``times`` [s] (held after the end: position kept,
    derivatives 0), as :meth:`PiecewisePolynomial.evaluate` but without its generality: one power matrix per
    piece and one product per order (the search calls this for every duration it evaluates).
    ``sorted_times``: the times increase, so each piece's samples are a slice (found by bisection) rather
    than a mask; the same samples either way."""
    out = [np.zeros(times.shape) for _ in orders]
    start = 0.0
    count = len(pieces)
    for index, (duration, c) in enumerate(pieces):
        end = start + duration
        last = index == count - 1
        if sorted_times:
            first = 0 if count == 1 else int(np.searchsorted(times, start, side="left"))
            stop = int(np.searchsorted(times, end, side="right" if last else "left"))
            inside: slice | np.ndarray = slice(first, stop)
        elif count == 1:
            inside = times <= end
        else:
            inside = (times >= start) & ((times <= end) if last else (times < end))
        u = (times[inside] - start) / duration
        powers = np.vander(u, c.size, increasing=True)   # u^0 .. u^(size-1), by repeated products
        for slot, order in enumerate(orders):
            if order < c.size:
                out[slot][inside] = powers[:, : c.size - order] @ (c[order:] * _DERIVATIVE_FACTORS[order, order: c.size]) \
                    / duration ** order
        start = end
    if 0 in orders:
        after = slice(int(np.searchsorted(times, start, side="right")), None) if sorted_times else times > start
        if times[after].size:
            out[orders.index(0)][after] = float(np.sum(pieces[-1][1]))
    return out


_MAX_SIZE = 16  # coefficients of the highest-degree piece any planner makes (degree 15)
_DERIVATIVE_FACTORS = np.array([[math.perm(i, order) for i in range(_MAX_SIZE)] for order in range(4)], dtype=float)


@dataclass(frozen=True)
class Comfort:
    """A transition shape's lateral acceleration at its comfort points, and whether its acceleration and
    jerk meet a_max and j_max there."""

    times: np.ndarray       # [s] from the transition's start
    acc: np.ndarray         # [m/s2] absolute values
    within_bounds: bool

    @classmethod
    def of(cls, pieces: list[Piece], parameters: PlannerParameters) -> "Comfort":
        times = comfort_times(pieces)
        acc, jerk = comfort_values(pieces)
        within = bool((acc <= parameters.max_lat_acc_m_s2 + COMFORT_TOLERANCE).all()
                      and (jerk <= parameters.max_lat_jerk_m_s3 + COMFORT_TOLERANCE).all())
        return cls(times, acc, within)


def comfort_times(pieces: list[Piece]) -> np.ndarray:
    """[s] COMFORT_POINTS equally spaced over the pieces, and every break: where comfort bounds are checked."""
    return _comfort_times(tuple(duration for duration, _ in pieces))


@lru_cache(maxsize=256)
def _comfort_times(durations: tuple[float, ...]) -> np.ndarray:
    breaks = [0.0]
    for duration in durations:
        breaks.append(breaks[-1] + duration)
    total = breaks[-1]
    # np.linspace(0, total, COMFORT_POINTS) exactly (its arange * step, last point set to the end), without its
    # overhead: this runs for every shape the search checks
    times = _COMFORT_STEPS * (total / (COMFORT_POINTS - 1))
    times[-1] = total
    inner = breaks[1:-1]
    if len(inner) == 1:  # a double quintic: insert its junction unless it is a point already
        index = int(np.searchsorted(times, inner[0]))
        return times if index < times.size and times[index] == inner[0] else np.insert(times, index, inner[0])
    return np.unique(np.concatenate([times, breaks])) if inner else times


_COMFORT_STEPS = np.arange(float(COMFORT_POINTS))


def comfort_values(pieces: list[Piece], times: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Absolute lateral acceleration [m/s2] and jerk [m/s3] of the pieces at ``times`` (default:
    :func:`comfort_times`); at a break, of the piece that starts there. The default-time values are
    remembered per shape (read-only arrays): a planner's shape check and the search's comfort check ask for
    the same shape one after the other."""
    if times is not None:
        acc, jerk = sample_pieces(pieces, times, (2, 3))
        return np.abs(acc), np.abs(jerk)
    key = tuple((duration, c.tobytes()) for duration, c in pieces)
    found = _COMFORT_VALUES.get(key)
    if found is None:
        acc, jerk = sample_pieces(pieces, comfort_times(pieces), (2, 3), sorted_times=True)
        found = (np.abs(acc), np.abs(jerk))
        for array in found:
            array.flags.writeable = False
        _COMFORT_VALUES[key] = found
        if len(_COMFORT_VALUES) > COMFORT_CACHE_SIZE:
            _COMFORT_VALUES.pop(next(iter(_COMFORT_VALUES)))
    return found


COMFORT_CACHE_SIZE = 512
_COMFORT_VALUES: dict[tuple[tuple[float, bytes], ...], tuple[np.ndarray, np.ndarray]] = {}


@dataclass(frozen=True)
class Shape:
    """One transition shape sampled on the window grid, delayed by each of the candidate shifts (rows); the
    delayed rows are made only where they are read (:meth:`rows`), or whole (:attr:`delayed_d`)."""

    d: np.ndarray            # (n,) [m] undelayed
    vd: np.ndarray           # (n,) [m/s]
    shifts: np.ndarray       # (delays,) samples

    @classmethod
    def of(cls, pieces: list[Piece], n: int, dt: float, shifts: list[int]) -> "Shape":
        d, vd = sample_pieces(pieces, dt * np.arange(n), (0, 1), sorted_times=True)
        return cls(d, vd, np.asarray(shifts))

    def rows(self, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d, vd) of every delayed row at the given sample indices, each (delays, len(samples)). A delayed
        shape starts at rest (only rest states are delayed), so repeating sample 0 is exact."""
        index = np.maximum(samples[None, :] - self.shifts[:, None], 0)
        return self.d[index], self.vd[index]

    @property
    def delayed_d(self) -> np.ndarray:
        return self.rows(np.arange(self.d.size))[0]

    @property
    def delayed_vd(self) -> np.ndarray:
        return self.rows(np.arange(self.d.size))[1]


@dataclass(frozen=True)
class ShapeBatch:
    """B transition shapes sampled on the window grid (:class:`Shape` row by row), each delayed by the same
    candidate shifts; a batch of one is a single shape."""

    d: np.ndarray            # (B, n) [m] undelayed
    vd: np.ndarray           # (B, n) [m/s]
    shifts: np.ndarray       # (delays,) samples

    @classmethod
    def of(cls, pieces: list[list[Piece]], n: int, dt: float, shifts: list[int]) -> "ShapeBatch":
        """Several shapes: one-piece shapes of one degree in a few array operations (the same products in the
        same order as :func:`sample_pieces`), anything else shape by shape."""
        if not single_pieces(pieces):
            shapes = [Shape.of(p, n, dt, shifts) for p in pieces]
            return cls(np.array([s.d for s in shapes]), np.array([s.vd for s in shapes]), np.asarray(shifts))
        times = dt * np.arange(n)
        durations = np.array([p[0][0] for p in pieces])
        coefficients = np.array([p[0][1] for p in pieces])                      # (B, size)
        powers = _powers(times[None, :] / durations[:, None], coefficients.shape[1])
        size = coefficients.shape[1]
        after = times[None, :] > durations[:, None]                              # held at the end value
        position = _products(powers, coefficients * _DERIVATIVE_FACTORS[0, :size])
        d = np.where(after, coefficients.sum(axis=1)[:, None], position)
        if size > 1:
            speed = _products(powers[..., : size - 1], coefficients[:, 1:] * _DERIVATIVE_FACTORS[1, 1:size])
            vd = np.where(after, 0.0, speed / durations[:, None])
        else:
            vd = np.zeros(d.shape)
        return cls(d, vd, np.asarray(shifts))

    def rows(self, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d, vd) of every shape's delayed rows at the sample indices, each (B, delays, len(samples)). A
        delayed shape starts at rest (only rest states are delayed), so repeating sample 0 is exact."""
        index = np.maximum(samples[None, :] - self.shifts[:, None], 0)
        return np.take(self.d, index, axis=1), np.take(self.vd, index, axis=1)

    def rows_of(self, samples: np.ndarray, shape_rows: np.ndarray, delay_rows: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """(d, vd) of R (shape, delay) rows at the sample indices, each (R, len(samples))."""
        index = np.maximum(samples[None, :] - self.shifts[delay_rows][:, None], 0)
        return self.d[shape_rows[:, None], index], self.vd[shape_rows[:, None], index]



def single_pieces(pieces: list[list[Piece]]) -> bool:
    """Whether every shape is one polynomial piece, all of one degree (what the batched evaluations take)."""
    return bool(pieces) and all(len(p) == 1 and p[0][1].size == pieces[0][0][1].size for p in pieces)


def batch_comfort(pieces: list[list[Piece]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(comfort times [s], absolute lateral acceleration [m/s2], absolute jerk [m/s3]), each
    (B, COMFORT_POINTS), of one-piece shapes of one degree (:func:`single_pieces`): :func:`comfort_times`
    and :func:`comfort_values` for all of them at once, with the same products in the same order."""
    durations = np.array([p[0][0] for p in pieces])
    coefficients = np.array([p[0][1] for p in pieces])
    size = coefficients.shape[1]
    times = _COMFORT_STEPS[None, :] * (durations[:, None] / (COMFORT_POINTS - 1))
    times[:, -1] = durations
    if size < 3:
        return times, np.zeros(times.shape), np.zeros(times.shape)
    powers = _powers(times / durations[:, None], size)
    acc = _products(powers[..., : size - 2], coefficients[:, 2:] * _DERIVATIVE_FACTORS[2, 2:size]) \
        / durations[:, None] ** 2
    jerk = _products(powers[..., : size - 3], coefficients[:, 3:] * _DERIVATIVE_FACTORS[3, 3:size]) \
        / durations[:, None] ** 3 if size > 3 else np.zeros(times.shape)
    return times, np.abs(acc), np.abs(jerk)


def _products(powers: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """(B, n): each row's powers (B, n, k) times its coefficients (B, k), one matrix-vector product per row
    (the same sums as :func:`sample_pieces`' per-piece products)."""
    return (powers @ coefficients[:, :, None])[..., 0]


def _powers(u: np.ndarray, size: int) -> np.ndarray:
    """u^0 .. u^(size-1) along a new last axis (C-contiguous), by repeated products u^k = u^(k-1) u as
    np.vander makes them (made power by power on whole arrays, then laid out once)."""
    powers = np.empty((size,) + u.shape)
    powers[0] = 1.0
    if size > 1:
        powers[1] = u
    for k in range(2, size):
        np.multiply(powers[k - 1], u, out=powers[k])
    return np.ascontiguousarray(np.moveaxis(powers, 0, -1))
