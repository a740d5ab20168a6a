"""Perception: the kernel's neighbours as planner obstacles in the planning lane frame of the manoeuvre.

Frame (``cosim.planning.trajectory``): ``s`` [m] along the reference lane, measured from the ego's centre
at plan time (the ego is at ``s = 0``); ``d`` [m] lateral offset from the centre line of the reference lane
(the lane the current manoeuvre started in), left positive. The kernel gives each neighbour relative to
the ego's centre in the ego's lane frame (``rel_s_m``; ``rel_d_m`` between front-bumper centres, i.e.
SUMO's lateral positions, the frame of the ego's own offset), so an obstacle's ``d`` is the ego's offset from
the reference lane plus ``rel_d_m``. On a straight road this is exact; on a curved road it is
the first-order (small-angle) approximation, good for the few hundred metres a plan spans.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

from cosim.planning.obstacles import ObstacleState
from cosim.sumo.kernel import NeighbourState

ONCOMING_SPEED_M_S = -0.5  # [m/s] a neighbour slower than this along the ego's lane drives the other way


def footprint(neighbour: NeighbourState) -> tuple[float, float, float]:
    """(lateral offset [m] of the body centre from the ego's front-bumper lateral position, length [m],
    width [m]) of the lane-aligned box that covers the neighbour's turned body: its centre lies (L/2) sin(a)
    to the side of its front (``rel_d_m``), and the box spans L |cos a| + W |sin a| along the lane and
    L |sin a| + W |cos a| across it, a = ``rel_heading_rad`` (upright: the body itself). Measured: SUMO's
    driver pivoting at 1.4 m/s with its body turned 23 degrees reached 1 m into the ego's lane, which an
    upright box at its lateral position did not see; the ego drove into its rear."""
    a = neighbour.rel_heading_rad
    c, s = abs(math.cos(a)), abs(math.sin(a))
    length, width = neighbour.length_m, neighbour.width_m
    return (float(neighbour.rel_d_m - 0.5 * length * math.sin(a)), float(length * c + width * s),
            float(length * s + width * c))


def neighbour_to_obstacle(neighbour: NeighbourState, ego_offset_m: float,
                          acceleration_m_s2: float | None = None) -> ObstacleState:
    """One neighbour as an :class:`ObstacleState`; ``ego_offset_m`` [m] is the ego's offset from the
    reference lane centre. Speed is clipped at 0 m/s (the planner's prediction needs speed >= 0); the
    acceleration is ``acceleration_m_s2`` if given (a filtered value, :class:`AccelerationFilter`), else
    the neighbour's last-step acceleration; :func:`cosim.planning.predict` holds it over the horizon."""
    rel_d, length, width = footprint(neighbour)
    return ObstacleState(
        s=float(neighbour.rel_s_m),
        d=float(ego_offset_m + rel_d),
        speed=max(0.0, float(neighbour.rel_vs_m_s)),
        acceleration=float(neighbour.accel_m_s2 if acceleration_m_s2 is None else acceleration_m_s2),
        lateral_speed=float(neighbour.rel_vd_m_s),
        length=length,
        width=width,
        name=neighbour.vehicle_id,
    )


def usable(neighbour: NeighbourState) -> bool:
    """Whether a neighbour's state is finite (position, velocity, acceleration, size); a vehicle with a
    NaN or infinite value (a broken sensor, a SUMO glitch) is not planned against and not followed."""
    values = (neighbour.rel_s_m, neighbour.rel_d_m, neighbour.rel_vs_m_s, neighbour.rel_vd_m_s,
              neighbour.accel_m_s2, neighbour.length_m, neighbour.width_m)
    return all(math.isfinite(v) for v in values) and neighbour.length_m > 0 and neighbour.width_m > 0


def perceive(neighbours: Sequence[NeighbourState], ego_offset_m: float,
             accelerations: Mapping[str, float] | None = None) -> tuple[ObstacleState, ...]:
    """Obstacles of every neighbour driving in the ego's direction (oncoming traffic, with
    ``rel_vs_m_s`` below ``ONCOMING_SPEED_M_S``, cannot be in a car-following conflict and is dropped).
    ``accelerations``: vehicle id -> acceleration [m/s2] to predict with (default: last step's)."""
    accelerations = accelerations or {}
    return tuple(neighbour_to_obstacle(n, ego_offset_m, accelerations.get(n.vehicle_id)) for n in neighbours
                 if usable(n) and n.rel_vs_m_s >= ONCOMING_SPEED_M_S)


class AccelerationFilter:
    """Exponential smoothing of each neighbour's acceleration with time constant ``time_constant_s`` [s].

    SUMO's Krauss drivers (sigma > 0) dither their acceleration from step to step; held for a 5 s
    prediction, one step's -1.5 m/s2 turns a steady follower into a braking one and back, and gap
    acceptance flips with it. The filtered value a <- a + (dt / tau) (a_step - a) keeps the trend."""

    def __init__(self, time_constant_s: float = 1.0) -> None:
        self.time_constant_s = time_constant_s
        self.values: dict[str, float] = {}

    def update(self, neighbours: Sequence[NeighbourState], step_s: float) -> dict[str, float]:
        weight = min(1.0, step_s / self.time_constant_s)
        fresh = {}
        for n in neighbours:
            if not math.isfinite(n.accel_m_s2):
                continue
            previous = self.values.get(n.vehicle_id)
            measured = float(n.accel_m_s2)
            fresh[n.vehicle_id] = measured if previous is None else previous + weight * (measured - previous)
        self.values = fresh
        return fresh


__all__ = ["AccelerationFilter", "ONCOMING_SPEED_M_S", "neighbour_to_obstacle", "perceive", "usable"]
