"""Safety residuals of the double-quintic transition problem at its collocation times (DESIGN 3, eqs. 21-22).

Frame: planning lane frame (``s`` along, ``d`` lateral, left positive), centre positions, velocities in
[m/s]. Everything here is vectorised over obstacles x samples, arrays of shape (obstacles, samples).

* :class:`SampledMotion`: the ego's longitudinal motion and the obstacles' predicted motion at the
  collocation times; :func:`sample_motion` computes it for many problems at once (one evaluation of the
  speed plan and one prediction per obstacle over the concatenated times, then :meth:`SampledMotion.window`).
* ``clearance`` model: the longitudinal urgency w_i(t) = (T_safe - TTC_long,i)_+ (+ distance term) and
  the lateral-clearance hinge e_i = w_i + slope_i (d - d_i) with slope_i = -w_i side_i / W_i.
* ``euclidean`` model: e_i = T_safe - TTC_i with the paper's TTC = r^2 / (-r . dr/dt) = r / (-dr/dt), and
  its gradients in the ego's lateral position and speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.planning.obstacles import ObstacleState, predict_many
from cosim.planning.parameters import PlannerParameters
from cosim.planning.trajectory import PiecewisePolynomial

RESIDUAL_FLOOR = -1e3  # [s] residual used for pairs that are not closing (TTC = inf)


@dataclass(frozen=True)
class SampledMotion:
    """Ego s [m], ds/dt [m/s] of shape (samples,); obstacle centres and velocities, (obstacles, samples)."""

    ego_s: np.ndarray
    ego_vs: np.ndarray
    obstacle_s: np.ndarray
    obstacle_d: np.ndarray
    obstacle_vs: np.ndarray
    obstacle_vd: np.ndarray

    def window(self, start: int, stop: int) -> "SampledMotion":
        """The samples ``start:stop`` (one problem's times out of a batch)."""
        return SampledMotion(self.ego_s[start:stop], self.ego_vs[start:stop], self.obstacle_s[:, start:stop],
                             self.obstacle_d[:, start:stop], self.obstacle_vs[:, start:stop],
                             self.obstacle_vd[:, start:stop])


def sample_motion(longitudinal: PiecewisePolynomial, obstacles: tuple[ObstacleState, ...],
                  times: np.ndarray) -> SampledMotion:
    """The ego speed plan and the constant-acceleration obstacle predictions at ``times`` [s]."""
    return SampledMotion(longitudinal.evaluate(times, 0), longitudinal.evaluate(times, 1),
                         *predict_many(obstacles, times))


def longitudinal_urgency(parameters: PlannerParameters, motion: SampledMotion, ego_length: float,
                         obstacle_lengths: np.ndarray) -> np.ndarray:
    """w_i(t_k) [s] of the clearance model: (T_safe - bumper gap / closing speed)_+ (+ distance term)."""
    ds = motion.obstacle_s - motion.ego_s
    gap = np.abs(ds) - 0.5 * (ego_length + obstacle_lengths[:, None])
    closing = np.where(ds >= 0, motion.ego_vs - motion.obstacle_vs, motion.obstacle_vs - motion.ego_vs)
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where(closing > 0, np.maximum(gap, 0.0) / closing, np.inf)
    urgency = np.maximum(parameters.t_safe_s - ttc, 0.0)
    if parameters.safe_distance_m > 0:
        urgency = urgency + np.maximum(parameters.safe_distance_m - gap, 0.0) / np.maximum(motion.ego_vs, 1.0)
    return urgency


def clearance_residuals(urgency: np.ndarray, slope: np.ndarray, motion: SampledMotion,
                        d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(e, de/dd) of the clearance hinge for ego lateral positions ``d`` [m] (samples,)."""
    urgent = urgency > 0
    e = np.where(urgent, urgency + slope * (d - motion.obstacle_d), RESIDUAL_FLOOR)
    return e, np.where(urgent, slope, 0.0)


def euclidean_residuals(parameters: PlannerParameters, motion: SampledMotion, d: np.ndarray,
                        vd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(e, de/dd, de/dd') of T_safe - TTC (eq. 21) for ego lateral position ``d`` and speed ``vd``."""
    dx, dy = motion.obstacle_s - motion.ego_s, motion.obstacle_d - d
    wx, wy = motion.obstacle_vs - motion.ego_vs, motion.obstacle_vd - vd
    q = dx * wx + dy * wy
    r2 = dx * dx + dy * dy
    closing = q < -1e-9
    safe_q = np.where(closing, q, -1.0)
    e = np.where(closing, parameters.t_safe_s + r2 / safe_q, RESIDUAL_FLOOR)
    e = np.maximum(e, RESIDUAL_FLOOR)
    g_d = np.where(closing, (-2.0 * dy * safe_q + r2 * wy) / safe_q ** 2, 0.0)
    g_v = np.where(closing, r2 * dy / safe_q ** 2, 0.0)
    if parameters.safe_distance_m > 0:
        r = np.sqrt(r2)
        speed = np.maximum(motion.ego_vs, 1.0)
        e_dist = (parameters.safe_distance_m - r) / speed
        use = e_dist > e
        e = np.where(use, e_dist, e)
        g_d = np.where(use, dy / np.maximum(r, 1e-9) / speed, g_d)
        g_v = np.where(use, 0.0, g_v)
    return e, g_d, g_v


__all__ = ["RESIDUAL_FLOOR", "SampledMotion", "clearance_residuals", "euclidean_residuals",
           "longitudinal_urgency", "sample_motion"]
