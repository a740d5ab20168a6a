"""Obstacles (other vehicles) and their predicted motion over the planning horizon.

Frame: the planning lane frame of :mod:`cosim.planning.trajectory` (``s`` along, ``d`` lateral, left
positive), positions of vehicle centres. Prediction: constant longitudinal acceleration with the speed
clipped to [0, max_speed], constant lateral offset (or constant lateral speed when given, no clipping).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_LENGTH = 4.5   # [m] passenger car
DEFAULT_WIDTH = 1.8    # [m]


@dataclass(frozen=True)
class ObstacleState:
    """Observed state of one other vehicle at plan time 0."""

    s: float                        # [m] centre, along the planning lane
    d: float                        # [m] centre, lateral offset from the planning lane centre
    speed: float                    # [m/s] along the lane
    acceleration: float = 0.0       # [m/s2] along the lane
    lateral_speed: float = 0.0      # [m/s]
    length: float = DEFAULT_LENGTH  # [m]
    width: float = DEFAULT_WIDTH    # [m]
    name: str = ""
    max_speed: float = 70.0         # [m/s] clip of the constant-acceleration prediction

    def __post_init__(self) -> None:
        for field in ("s", "d", "speed", "acceleration", "lateral_speed", "length", "width", "max_speed"):
            value = getattr(self, field)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"obstacle {self.name or '?'}: {field} must be a finite number, got {value!r}")
        if self.speed < 0 or self.length <= 0 or self.width <= 0:
            raise ValueError(f"obstacle {self.name or '?'}: speed must be >= 0 and length, width > 0")


@dataclass(frozen=True)
class PredictedMotion:
    """Predicted centre positions and velocities of one obstacle at the given times."""

    t: np.ndarray
    s: np.ndarray
    d: np.ndarray
    vs: np.ndarray
    vd: np.ndarray


def predict(obstacle: ObstacleState, times: np.ndarray) -> PredictedMotion:
    """Constant-acceleration prediction, speed clipped to [0, max_speed], exact in closed form."""
    t = np.asarray(times, dtype=float)
    v0, a = obstacle.speed, obstacle.acceleration
    if a > 0:
        t_clip = (obstacle.max_speed - v0) / a
    elif a < 0:
        t_clip = v0 / -a
    else:
        t_clip = np.inf
    t_clip = max(t_clip, 0.0)
    tc = np.minimum(t, t_clip)
    v_clip = v0 + a * t_clip if np.isfinite(t_clip) else v0
    s = obstacle.s + v0 * tc + 0.5 * a * tc ** 2 + np.maximum(t - t_clip, 0.0) * v_clip
    vs = np.where(t > t_clip, v_clip, v0 + a * tc)
    d = obstacle.d + obstacle.lateral_speed * t
    vd = np.full_like(t, obstacle.lateral_speed)
    return PredictedMotion(t, s, d, vs, vd)


def predict_many(obstacles: tuple[ObstacleState, ...] | list[ObstacleState],
                 times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(s, d, vs, vd) of every obstacle at ``times``, each (obstacles, times): :func:`predict` for all of them
    at once, with the same operations element by element (so the same numbers)."""
    t = np.asarray(times, dtype=float).reshape(-1)[None, :]
    m = len(obstacles)
    if m == 0:
        empty = np.zeros((0, t.size))
        return empty, empty.copy(), empty.copy(), empty.copy()
    column = (lambda values: np.array(values, dtype=float)[:, None])  # noqa: E731
    v0, a = column([o.speed for o in obstacles]), column([o.acceleration for o in obstacles])
    clips = []
    for o in obstacles:
        if o.acceleration > 0:
            clip = (o.max_speed - o.speed) / o.acceleration
        elif o.acceleration < 0:
            clip = o.speed / -o.acceleration
        else:
            clip = np.inf
        clips.append(max(clip, 0.0))
    t_clip = column(clips)
    v_clip = np.where(np.isfinite(t_clip), v0 + a * np.where(np.isfinite(t_clip), t_clip, 0.0), v0)
    tc = np.minimum(t, t_clip)
    s = column([o.s for o in obstacles]) + v0 * tc + 0.5 * a * tc ** 2 + np.maximum(t - t_clip, 0.0) * v_clip
    vs = np.where(t > t_clip, v_clip, v0 + a * tc)
    lateral = column([o.lateral_speed for o in obstacles])
    d = column([o.d for o in obstacles]) + lateral * t
    return s, d, vs, np.broadcast_to(lateral, s.shape).copy()
