"""One transition of the TTC-penalised double quintic for a fixed timing (duration T, junction T_s).

Decision variables (DESIGN 3): two quintic segments, 12 normalised coefficients ``p``. Start state (3),
end state at rest (3) and C2 continuity at the junction (3) are linear equalities ``A p = b``; their
solutions are ``p = p0 + N z`` with ``N`` an orthonormal basis of the null space of ``A`` (3 columns), so the
free junction state is exactly the 3-vector ``z``. The objective (eqs. 25-26, 6) is

    J(z) = lambda1 * int (d''')^2 dt                       (exact Gram matrix, quadratic in z)
         + lambda2 * sum_i int e_i(t)_+^2 dt               (trapezoid rule at collocation points)

with hard comfort bounds |d''| <= min(a_max, kappa_max v^2) and |d'''| <= j_max at the collocation
points (curvature of a lane change is d''/v^2 to first order, eq. 5). The safety residual e_i is:

* ``euclidean`` model: T_safe - TTC_i with the paper's TTC = r / (-dr/dt) (eq. 21), plus
  (d_safe - r)/v when a safe distance is set. Not convex in z: linearised at each step (Gauss-Newton on
  the hinge), so the step is a convex QP.
* ``clearance`` model: car-following TTC with lateral overlap, as a lateral-clearance hinge
  e_i = w_i(t) * (W_i - side_i (d - d_i))_+ / W_i, where w_i = (T_safe - TTC_long,i)_+ (+ distance term)
  is the longitudinal urgency (independent of d), W_i = (w_ego + w_i)/2 + margin the clearance that
  removes the overlap, and side_i the passing side fixed from the closed-form path. Exactly convex.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from cosim.planning.base import EgoState, LateralState
from cosim.planning.obstacles import ObstacleState
from cosim.planning.parameters import PlannerParameters
from cosim.planning.polynomials import derivative_row, falling_factorial, jerk_gram, quintic_coefficients
from cosim.planning.safety import trapezoid_weights
from cosim.planning.safety_residuals import (RESIDUAL_FLOOR, SampledMotion, clearance_residuals,
                                             euclidean_residuals, longitudinal_urgency, sample_motion)
from cosim.planning.trajectory import PiecewisePolynomial

__all__ = ["RESIDUAL_FLOOR", "Linearisation", "TransitionProblem", "collocation_times"]


@dataclass(frozen=True)
class Linearisation:
    """Safety residual rows e(z) ~ offset + gradient @ z, already scaled by sqrt(lambda2 * weight)."""

    gradient: np.ndarray   # (rows, 3)
    offset: np.ndarray     # (rows,)


class TransitionProblem:
    """The fixed-timing problem in the 3 free variables z (see module docstring).

    Methods ending in ``_of`` take the 12 coefficients ``p`` directly (used to screen closed forms
    without building the null space); the others take ``z``.
    """

    def __init__(self, parameters: PlannerParameters, ego: EgoState, longitudinal: PiecewisePolynomial,
                 obstacles: tuple[ObstacleState, ...], start: LateralState, target_d: float,
                 start_time: float, duration: float, junction_ratio: float,
                 motion: SampledMotion | None = None) -> None:
        """``motion``: the ego and obstacle motion at ``self.times`` if already sampled (see :meth:`batch`)."""
        self.parameters = parameters
        self.ego = ego
        self.start = start
        self.target_d = target_d
        self.start_time = start_time
        self.duration = duration
        self.junction_ratio = junction_ratio
        h1, h2 = junction_ratio * duration, (1.0 - junction_ratio) * duration
        self.segment_durations = (h1, h2)
        k = parameters.samples_per_segment
        self.local_times = collocation_times(duration, junction_ratio, k)
        self.times = start_time + self.local_times
        self.weights = np.concatenate([h1 * _unit_weights(k), h2 * _unit_weights(k)])
        self._timing = _timing(k, h1, h2)
        self.basis = self._timing.basis  # rows of d and 3 derivatives
        self.gram = self._timing.gram
        self.obstacles = obstacles
        self.motion = motion if motion is not None else sample_motion(longitudinal, obstacles, self.times)
        self.ego_s, self.ego_vs = self.motion.ego_s, self.motion.ego_vs
        curvature_limit = parameters.max_curvature_1_m * np.maximum(self.ego_vs, 0.1) ** 2
        self.acc_limit = np.minimum(parameters.max_lat_acc_m_s2, curvature_limit)
        self.jerk_limit = np.full(2 * k, parameters.max_lat_jerk_m_s3)
        self.closed_form = self.closed_form_coefficients()
        self.sides = self._passing_sides()

    @classmethod
    def batch(cls, parameters: PlannerParameters, ego: EgoState, longitudinal: PiecewisePolynomial,
              obstacles: tuple[ObstacleState, ...], start: LateralState, target_d: float,
              timings: list[tuple[float, float, float]]) -> list["TransitionProblem"]:
        """One problem per (start time, duration, junction ratio), sampling all their motion in one pass."""
        k = parameters.samples_per_segment
        times = [t0 + collocation_times(duration, ratio, k) for t0, duration, ratio in timings]
        motion = sample_motion(longitudinal, obstacles, np.concatenate(times)) if times else None
        return [cls(parameters, ego, longitudinal, obstacles, start, target_d, t0, duration, ratio,
                    motion.window(2 * k * i, 2 * k * (i + 1)) if motion is not None else None)
                for i, (t0, duration, ratio) in enumerate(timings)]

    # --- equality constraints and their null space (built only when the SCP needs them) -------------
    @cached_property
    def _equalities(self) -> tuple[np.ndarray, np.ndarray]:
        """Particular solution p0 and orthonormal null-space basis N (12 x 3) of the 9 equalities.

        Rows: start state of segment 1, rest at the target at the end of segment 2, C2 continuity at the
        junction. One SVD A = U S V' (of the timing's A, :func:`_timing`) gives both: p0 = V_9 S^-1 U' b
        (minimum norm) and N = the last 3 rows of V'.
        """
        u, singular, vt = self._timing.svd
        b = np.array([*self.start, self.target_d, 0.0, 0.0, 0.0, 0.0, 0.0])
        return vt[:9].T @ ((u.T @ b) / singular), self._timing.null_basis

    @property
    def particular(self) -> np.ndarray:
        return self._equalities[0]

    @property
    def null_basis(self) -> np.ndarray:
        return self._equalities[1]

    @cached_property
    def _jerk_factor(self) -> np.ndarray:
        """sqrt(lambda1) R with R^T R = the jerk Gram matrix (rows act on coefficients 3..5 per segment)."""
        return np.sqrt(self.parameters.lambda_jerk) * self._timing.jerk_factor

    @property
    def jerk_factor_z(self) -> np.ndarray:
        return self._jerk_factor @ self.null_basis

    @property
    def jerk_factor_offset(self) -> np.ndarray:
        return self._jerk_factor @ self.particular

    @property
    def basis_z(self) -> list[np.ndarray]:
        return self._timing.basis_z

    @cached_property
    def basis_offset(self) -> list[np.ndarray]:
        return [b @ self.particular for b in self.basis]

    @cached_property
    def closed_form_z(self) -> np.ndarray:
        return self.project(self.closed_form)

    # --- helpers ------------------------------------------------------------------------------------
    def closed_form_coefficients(self) -> np.ndarray:
        """The single closed-form quintic over T, written as two segments split at T_s."""
        h1, h2 = self.segment_durations
        q = quintic_coefficients(self.start, (self.target_d, 0.0, 0.0), self.duration)
        junction = tuple(float(value) for value in _state_rows(self.junction_ratio, self.duration) @ q)
        return np.concatenate([quintic_coefficients(self.start, junction, h1),
                               quintic_coefficients(junction, (self.target_d, 0.0, 0.0), h2)])

    def project(self, coefficients: np.ndarray) -> np.ndarray:
        return self.null_basis.T @ (coefficients - self.particular)

    def coefficients(self, z: np.ndarray) -> np.ndarray:
        return self.particular + self.null_basis @ z

    def lateral(self, z: np.ndarray, order: int = 0) -> np.ndarray:
        return self.basis_offset[order] + self.basis_z[order] @ z

    def lateral_of(self, p: np.ndarray, order: int = 0) -> np.ndarray:
        return self.basis[order] @ p

    def _passing_sides(self) -> np.ndarray:
        """+1 / -1 per obstacle: the side of it the closed-form path is on where the urgency peaks."""
        if not self.obstacles:
            return np.zeros(0)
        d = self.lateral_of(self.closed_form)
        direction = np.sign(self.target_d - self.start[0]) or 1.0
        urgency, motion = self.urgencies, self.motion
        nearest = np.argmin(np.abs(motion.obstacle_s - motion.ego_s), axis=1)
        k = np.where(np.any(urgency > 0, axis=1), np.argmax(urgency, axis=1), nearest)
        offset = d[k] - motion.obstacle_d[np.arange(len(self.obstacles)), k]
        return np.where(np.abs(offset) > 1e-6, np.sign(offset), direction)

    @cached_property
    def urgencies(self) -> np.ndarray:
        """Longitudinal urgency w_i(t_k) of the clearance model [s], shape (obstacles, samples)."""
        lengths = np.array([o.length for o in self.obstacles])
        return longitudinal_urgency(self.parameters, self.motion, self.ego.length, lengths)

    @cached_property
    def _clearance_slopes(self) -> np.ndarray:
        """d e_i / d d_ego of the clearance hinge, -w_i side_i / W_i, shape (obstacles, samples) [s/m]."""
        widths = np.array([0.5 * (self.ego.width + o.width) + self.parameters.clearance_margin_m
                           for o in self.obstacles])
        return (-self.urgencies * self.sides[:, None]) / widths[:, None]

    # --- safety residuals ---------------------------------------------------------------------------
    def residuals(self, z: np.ndarray) -> np.ndarray:
        """Unscaled safety residuals e_i(t_k), shape (obstacles * samples,); the penalty uses e_+."""
        return self._residuals_and_gradients(self.coefficients(z), with_gradient=False)[0]

    def _residuals_and_gradients(self, p: np.ndarray, *, with_gradient: bool
                                 ) -> tuple[np.ndarray, np.ndarray | None]:
        """Residuals e_i(t_k) flattened obstacle-major, and (optionally) their gradients in z, (rows, 3)."""
        if not self.obstacles:
            return np.zeros(0), (np.zeros((0, 3)) if with_gradient else None)
        d = self.lateral_of(p, 0)
        if self.parameters.ttc_model == "clearance":
            e, g_d = clearance_residuals(self.urgencies, self._clearance_slopes, self.motion, d)
            g_v = None
        else:
            e, g_d, g_v = euclidean_residuals(self.parameters, self.motion, d, self.lateral_of(p, 1))
        if not with_gradient:
            return e.ravel(), None
        gradient = g_d[:, :, None] * self.basis_z[0][None]
        if g_v is not None:
            gradient = gradient + g_v[:, :, None] * self.basis_z[1][None]
        return e.ravel(), gradient.reshape(-1, 3)

    def linearise(self, z: np.ndarray) -> Linearisation:
        """Scaled affine model of the residuals at z: sqrt(lambda2 w_k) * (e(z) + g (z' - z))."""
        e, g = self._residuals_and_gradients(self.coefficients(z), with_gradient=True)
        assert g is not None
        scale = np.sqrt(self.parameters.lambda_ttc * np.tile(self.weights, len(self.obstacles)))
        return Linearisation(gradient=scale[:, None] * g, offset=scale * (e - g @ z))

    # --- objective ----------------------------------------------------------------------------------
    def jerk_integral(self, z: np.ndarray) -> float:
        return self.jerk_integral_of(self.coefficients(z))

    def jerk_integral_of(self, p: np.ndarray) -> float:
        return float(p @ self.gram @ p)

    def safety_penalty(self, z: np.ndarray) -> float:
        """sum_i int e_i(t)_+^2 dt (trapezoid), unweighted by lambda2 [s^3]."""
        return self.safety_penalty_of(self.coefficients(z))

    def safety_penalty_of(self, p: np.ndarray) -> float:
        if not self.obstacles:
            return 0.0
        e = self._residuals_and_gradients(p, with_gradient=False)[0]
        e = np.maximum(e, 0.0).reshape(len(self.obstacles), -1)
        return float(np.sum(e ** 2 @ self.weights))

    def cost(self, z: np.ndarray) -> float:
        """lambda1 * jerk integral + lambda2 * safety penalty (the time term is added by the caller)."""
        return self.cost_of(self.coefficients(z))

    def cost_of(self, p: np.ndarray) -> float:
        params = self.parameters
        return params.lambda_jerk * self.jerk_integral_of(p) + params.lambda_ttc * self.safety_penalty_of(p)

    def bound_violation(self, z: np.ndarray) -> float:
        """Largest excess of |d''| or |d'''| over its bound at the collocation points (<= 0 means feasible)."""
        return self.bound_violation_of(self.coefficients(z))

    def bound_violation_of(self, p: np.ndarray) -> float:
        acc = np.abs(self.lateral_of(p, 2)) - self.acc_limit
        jerk = np.abs(self.lateral_of(p, 3)) - self.jerk_limit
        return float(max(acc.max(), jerk.max()))

    def pieces(self, z: np.ndarray) -> list[tuple[float, np.ndarray]]:
        p = self.coefficients(z)
        h1, h2 = self.segment_durations
        return [(h1, p[:6]), (h2, p[6:])]

    def junction_state(self, z: np.ndarray) -> tuple[float, float, float]:
        p = self.coefficients(z)
        return tuple(float(v) for v in _state_rows(1.0, self.segment_durations[0]) @ p[:6])  # type: ignore


@dataclass(frozen=True)
class _Timing:
    """What a problem's matrices owe to its timing (samples per segment, h1, h2) alone: made once per timing
    (the search asks for the same durations and junction ratios again, the SCP refinement after the bounded
    shapes, the closed loop every cycle). The arrays are read-only: they are shared."""

    basis: list[np.ndarray]        # (2 k, 12) rows of d and its first 3 derivatives at the collocation points
    gram: np.ndarray               # (12, 12) jerk Gram matrix of both segments
    svd: tuple[np.ndarray, np.ndarray, np.ndarray]   # U, S, V' of the (9, 12) equality matrix
    null_basis: np.ndarray         # (12, 3)
    basis_z: list[np.ndarray]      # basis @ null_basis
    jerk_factor: np.ndarray        # (6, 12) R with R^T R = gram


@lru_cache(maxsize=256)
def _timing(samples: int, h1: float, h2: float) -> _Timing:
    basis = [_segment_basis(samples, order, h1, h2) for order in range(4)]
    gram = np.zeros((12, 12))
    gram[:6, :6] = _UNIT_GRAM / h1 ** 5
    gram[6:, 6:] = _UNIT_GRAM / h2 ** 5
    a = np.zeros((9, 12))
    a[:3, :6], a[3:6, 6:] = _state_rows(0.0, h1), _state_rows(1.0, h2)
    a[6:, :6], a[6:, 6:] = _state_rows(1.0, h1), -_state_rows(0.0, h2)
    svd = np.linalg.svd(a)
    null_basis = svd[2][9:].T.copy()
    factor = np.zeros((6, 12))
    for block, h in enumerate((h1, h2)):  # chol(G(h)) = chol(G(1)) h^-5/2
        factor[3 * block: 3 * block + 3, 6 * block + 3: 6 * block + 6] = _UNIT_JERK_FACTOR / h ** 2.5
    timing = _Timing(basis, gram, svd, null_basis, [b @ null_basis for b in basis], factor)
    for array in (*timing.basis, timing.gram, *timing.svd, timing.null_basis, *timing.basis_z, timing.jerk_factor):
        array.flags.writeable = False
    return timing


def collocation_times(duration: float, junction_ratio: float, samples: int) -> np.ndarray:
    """Local times [s] of the collocation points: ``samples`` equally spaced on each segment."""
    h1, h2 = junction_ratio * duration, (1.0 - junction_ratio) * duration
    u = _unit_times(samples)
    return np.concatenate([h1 * u, h1 + h2 * u])


@lru_cache(maxsize=16)
def _unit_times(samples: int) -> np.ndarray:
    return np.linspace(0.0, 1.0, samples)


@lru_cache(maxsize=16)
def _unit_weights(samples: int) -> np.ndarray:
    """Trapezoid weights on [0, 1] (a segment of duration h has h times these)."""
    return trapezoid_weights(_unit_times(samples))


_UNIT_GRAM = jerk_gram(1.0)                                   # G(h) = G(1) / h^5
_UNIT_JERK_FACTOR = np.linalg.cholesky(_UNIT_GRAM[3:, 3:]).T  # upper factor of its nonzero block
_POWERS = np.maximum(np.arange(6)[None, :] - np.arange(3)[:, None], 0)          # exponent of u, (3, 6)
_FACTORS = np.array([[falling_factorial(i, m) for i in range(6)] for m in range(3)], dtype=float)


def _state_rows(u: float, duration: float) -> np.ndarray:
    """(3, 6) rows of (d, d', d'') at normalised time u of a quintic of ``duration`` [s] (derivative_row)."""
    return _FACTORS * u ** _POWERS / np.array([[1.0], [duration], [duration * duration]])


@lru_cache(maxsize=64)
def _unit_basis(samples: int, order: int) -> np.ndarray:
    """Rows of the ``order``-th derivative in normalised time at ``samples`` equally spaced u in [0, 1]."""
    return derivative_row(_unit_times(samples), order, 5, 1.0)


def _segment_basis(samples: int, order: int, h1: float, h2: float) -> np.ndarray:
    """Block-diagonal (2 samples, 12) map from both segments' coefficients to the derivative values."""
    unit = _unit_basis(samples, order)
    out = np.zeros((2 * samples, 12))
    out[:samples, :6] = unit / h1 ** order
    out[samples:, 6:] = unit / h2 ** order
    return out
