"""Validated planner parameters (frozen; loaded from TOML through :func:`cosim.config.load_dataclass`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PlannerParameters:
    """Weights, safety threshold, comfort bounds and search ranges of the planners.

    ``ttc-double-quintic`` searches the start delay, duration and speed change of every transition
    (:mod:`cosim.planning.search`) and refines the lateral junction state by SCP. The baselines keep the
    nominal timing at the ego's constant acceleration (the paper's comparison) unless ``baseline_search``
    is true: then they get the same search, constraints and cost with their own lateral curve (a fair
    comparison of the curves), without the junction refinement. The weights are those of the normalised
    cost of :mod:`cosim.planning.search` (dimensionless terms).
    """

    t_safe_s: float = 2.5                 # [s] TTC threshold T_safe of eq. (22)
    safe_distance_m: float = 0.0          # [m] distance below which a distance penalty applies (0 = off)
    lambda_jerk: float = 1.0              # lambda1 of eq. (25) [1/(m^2 s^-5)]
    lambda_ttc: float = 5.0               # lambda2 of eq. (25)
    lambda_time: float | None = None      # lambda_T of the time term (delay + T + lost time) / T_nom;
                                          # None = 5 lambda1, which makes T_nom optimal when nothing is active
    lambda_longitudinal: float = 1.0      # weight of the speed change's jerk integral / J_nom
    lambda_progress: float = 1.0          # weight of the progress lost (s behind the desired speed) / T_nom
    ttc_model: str = "clearance"          # "clearance" (car-following TTC with lateral overlap, as a
                                          # lateral-clearance hinge) or "euclidean" (the paper's eq. 21)
    clearance_margin_m: float = 0.3       # [m] extra lateral clearance of the "clearance" model
    max_lat_acc_m_s2: float = 3.0         # [m/s2] a_y max of eq. (5) (about 0.3 g, a common comfort limit)
    max_lat_jerk_m_s3: float = 6.0        # [m/s3] j_y max of eq. (5)
    max_curvature_1_m: float = 0.1        # [1/m] kappa max of eq. (5) (= tan(delta_max) / wheelbase)
    duration_scales: tuple[float, ...] = (0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5)  # T / T_nominal searched
    start_delays_s: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0)  # [s] delays of
                                          # each transition searched (rounded to sample_dt_s; each second
                                          # costs lambda_T / T_nom, like duration)
    speed_changes_m_s: tuple[float, ...] = (0.0, -2.0, -4.0, -6.0, -9.0, -14.0, 2.0, 4.0)  # [m/s] target
                                          # speed minus the ego's speed of the quartic speed changes searched
                                          # (clipped at standstill)
    max_long_accel_m_s2: float = 2.0      # [m/s2] hard bound of a planned speed change
    max_long_decel_m_s2: float = 4.0      # [m/s2] (a safe-braking limit, not an emergency brake)
    max_long_jerk_m_s3: float = 10.0      # [m/s3] (firm braking; SUMO's drivers brake with unbounded jerk)
    collision_margin_m: float = 1.0       # [m] a plan keeps its body's box this far from any obstacle's along
    lateral_margin_m: float = 0.2         # [m] ... and this far across the lane (else it is no plan)
    tail_s: float = 1.0                   # [s] the evaluation window reaches this far past the longest
                                          # candidate (or over the hold that follows the transition)
    baseline_search: bool = False         # baselines get the same timing/speed search (see class docstring)
    junction_ratios: tuple[float, ...] = (0.5, 0.35, 0.65)                # T_s / T searched
    samples_per_segment: int = 21         # collocation points per quintic segment (penalty, bounds)
    max_obstacles: int = 8                # nearest obstacles considered by the optimiser
    max_iterations: int = 15              # sequential convex steps per (T, T_s)
    tolerance: float = 1e-6               # relative cost decrease that ends the iteration
    trust_radius_m: float = 1.0           # [m] initial trust region on sampled lateral positions
    sample_dt_s: float = 0.1              # [s] evaluation step for reported measures
    solver: str = "ACTIVE_SET"            # convex-step solver: ACTIVE_SET (dense, exact, no cvxpy) or a
                                          # cvxpy solver name (CLARABEL or OSQP) for the DPP problem

    def __post_init__(self) -> None:
        positive = ("t_safe_s", "max_lat_acc_m_s2", "max_lat_jerk_m_s3", "max_curvature_1_m",
                    "trust_radius_m", "sample_dt_s", "tolerance", "max_long_accel_m_s2", "max_long_decel_m_s2",
                    "max_long_jerk_m_s3")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        for name in ("lambda_jerk", "lambda_ttc", "safe_distance_m", "clearance_margin_m", "lambda_longitudinal", "lambda_progress",
                     "collision_margin_m", "lateral_margin_m", "tail_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.lambda_time is not None and not (math.isfinite(self.lambda_time) and self.lambda_time >= 0):
            raise ValueError(f"lambda_time must be >= 0 or omitted, got {self.lambda_time!r}")
        if self.ttc_model not in ("euclidean", "clearance"):
            raise ValueError(f"ttc_model must be 'euclidean' or 'clearance', got {self.ttc_model!r}")
        if not self.duration_scales or any(not s > 0 for s in self.duration_scales):
            raise ValueError("duration_scales must be a non-empty list of positive numbers")
        if not self.start_delays_s or any(not (math.isfinite(d) and d >= 0) for d in self.start_delays_s):
            raise ValueError("start_delays_s must be a non-empty list of numbers >= 0")
        if not self.junction_ratios or any(not 0 < r < 1 for r in self.junction_ratios):
            raise ValueError("junction_ratios must be numbers strictly between 0 and 1")
        if not self.speed_changes_m_s or any(not math.isfinite(v) for v in self.speed_changes_m_s):
            raise ValueError("speed_changes_m_s must be a non-empty list of finite numbers")
        if self.samples_per_segment < 3 or self.max_obstacles < 1 or self.max_iterations < 1:
            raise ValueError("samples_per_segment >= 3, max_obstacles >= 1 and max_iterations >= 1 are required")
        if self.solver.upper() not in ("ACTIVE_SET", "CLARABEL", "OSQP"):
            raise ValueError(f"solver must be ACTIVE_SET, CLARABEL or OSQP, got {self.solver!r}")

    def replace(self, **changes: object) -> "PlannerParameters":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)
