"""The lateral plan the ego follows (:class:`ActivePlan`) and when its body is inside the target lane.

Frames: a plan's times are plan time [s] (0 at the kernel time ``start_time_s`` the plan was made, moved on
by the clock of :mod:`cosim.control.plan_clock`); its offsets ``d`` [m] are from the centre of the plan's
reference lane (the lane the manoeuvre started in), across the lane, left positive.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from cosim.planning.trajectory import Trajectory

STANDSTILL_LATERAL_SPEED_M_S = 0.2  # [m/s] peak lateral speed of a change out of an ending lane at rest


def inside_time_s(trajectory: Trajectory, from_s: float, target_d_m: float, tolerance_m: float) -> float:
    """Plan time [s] from plan time ``from_s`` until d(t) is within ``tolerance_m`` [m] of ``target_d_m``
    (41 samples to the plan's end); the time to the end if it never is."""
    end = max(trajectory.end_time, from_s)
    times = np.linspace(from_s, end, 41)
    inside = np.abs(np.asarray(trajectory.d(times), dtype=float) - target_d_m) <= tolerance_m
    return float(times[np.argmax(inside)] - from_s) if inside.any() else end - from_s


@dataclass
class ActivePlan:
    """A lateral plan being followed: made at kernel time ``start_time_s`` [s] on edge ``edge_id``, offsets
    from the centre of lane ``reference_lane_index`` plus ``shift_m`` [m] (non-zero after the ego crossed
    onto another edge, whose lanes are numbered differently: :meth:`move_to_edge`), ending at
    ``target_d_m`` [m]; ``origin_d_m`` [m] is the centre of the lane the manoeuvre left (where an abort goes)."""

    trajectory: Trajectory
    start_time_s: float
    reference_lane_index: int
    target_d_m: float
    last_replan_s: float
    edge_id: str = ""
    shift_m: float = 0.0
    origin_d_m: float = 0.0
    given_up_d_m: float | None = None  # [m] an abort's: the target of the change it gave up (to resume)
    exit_by_m: float = math.inf  # [m] odometer by which a change out of an ending lane must have the body
    #                              in the target lane (the lane's end less the lane-end change margin)
    _peak_lateral_speed: float | None = field(default=None, init=False, repr=False)

    @property
    def aborting(self) -> bool:
        return self.target_d_m == self.origin_d_m

    def d_at(self, time_s: float) -> float:
        """Offset [m] from the reference lane centre at kernel time ``time_s`` [s]."""
        return float(self.trajectory.d(time_s - self.start_time_s)) + self.shift_m

    def lateral_state_at(self, time_s: float) -> tuple[float, float]:
        """(lateral speed [m/s], lateral acceleration [m/s2]) of the plan at kernel time ``time_s`` [s]."""
        t = time_s - self.start_time_s
        return float(self.trajectory.d(t, 1)), float(self.trajectory.d(t, 2))

    @property
    def peak_lateral_speed(self) -> float:
        """[m/s] the plan's largest |d'(t)| (101 samples)."""
        if self._peak_lateral_speed is None:
            times = np.linspace(0.0, self.trajectory.end_time, 101)
            self._peak_lateral_speed = float(np.max(np.abs(np.asarray(self.trajectory.d(times, 1), dtype=float))))
        return self._peak_lateral_speed

    @property
    def standstill_rate(self) -> float:
        """Clock rate [-] at which the plan's peak lateral speed is STANDSTILL_LATERAL_SPEED_M_S (at most 1):
        a constant rate stretches the plan in time, so the motion stays as smooth as the plan."""
        peak = self.peak_lateral_speed
        return 1.0 if peak <= STANDSTILL_LATERAL_SPEED_M_S else STANDSTILL_LATERAL_SPEED_M_S / peak

    def remaining_s(self, time_s: float) -> float:
        """Plan time [s] left at kernel time ``time_s`` [s]."""
        return self.trajectory.end_time - (time_s - self.start_time_s)

    def inside_time_s(self, time_s: float, tolerance_m: float) -> float:
        """Plan time [s] from ``time_s`` until the offset is within ``tolerance_m`` [m] of the target (the
        body inside the target lane when the tolerance is half the lane width less half the body's)."""
        return inside_time_s(self.trajectory, time_s - self.start_time_s, self.target_d_m - self.shift_m,
                             tolerance_m)

    def move_to_edge(self, edge_id: str, reference_lane_index: int, shift_m: float,
                     lane_centres_m: Sequence[float]) -> None:
        """Express the plan in the lanes of edge ``edge_id`` the ego crossed onto: offsets from the centre of
        its lane ``reference_lane_index``, the plan's offsets shifted by ``shift_m`` [m] more (so that it
        continues from where the ego is), its target, origin and given-up target snapped to the nearest of
        the new edge's ``lane_centres_m`` [m] (offsets from the new reference lane's centre)."""

        def snap(value: float) -> float:
            return min(lane_centres_m, key=lambda centre: abs(centre - value))

        self.shift_m += shift_m
        self.target_d_m = snap(self.target_d_m + shift_m)
        self.origin_d_m = snap(self.origin_d_m + shift_m)
        if self.given_up_d_m is not None:
            self.given_up_d_m = snap(self.given_up_d_m + shift_m)
        self.reference_lane_index, self.edge_id = reference_lane_index, edge_id


__all__ = ["ActivePlan", "STANDSTILL_LATERAL_SPEED_M_S", "inside_time_s"]
