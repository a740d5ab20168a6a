"""Gap selection with speed alignment in the target lane (DESIGN 8, issue 14).

Frame: the planning lane frame of :mod:`cosim.control.perception` (``s`` [m] along the lane from the ego's
centre, ``d`` [m] from the reference lane's centre, left positive). The *target lane* is the band of width
``lane_width_m`` centred at ``target_d_m``; a vehicle whose centre is in that band belongs to it.

A **gap** is the free stretch of the target lane between two consecutive vehicles: its *leader* ahead and
its *follower* behind (either may be missing: an open end). Every vehicle is predicted with constant
(filtered) acceleration, clipped at standstill (:func:`cosim.planning.obstacles.predict`). For a gap, an ego
acceleration ``a`` from the set ``accelerations`` (held until the alignment time ``t``, speed kept within
[0, ``max_speed_m_s``]) and ``t`` on the grid 0, ``time_step_s``, ... ``horizon_s``, the ego is *aligned*
with the gap at ``t`` when

* bumper gap to the leader   >= ``standstill_gap_m`` + ``headway_s`` x v_ego(t),
* bumper gap to the follower >= ``standstill_gap_m`` + ``headway_s`` x v_follower(t),
* the follower's IDM deceleration behind the ego (MOBIL's safety criterion, Kesting et al. 2007, with the
  HDV parameters of :class:`FollowerModel`) is at most ``safe_braking_m_s2``, and
* the ego's front can still finish the change before the lane ends: its distance driven by ``t`` plus
  half a change at v_ego(t) (the centre crosses the line about half-way) is at most ``lane_end_m``.

The **cost** of an aligned (gap, a, t) is ``t`` [s] + ``accel_weight_s3_m`` x |a| + ``braking_weight_s3_m``
x (deceleration imposed on the follower). The chosen gap is the cheapest; the controller re-evaluates it
every step, so when the gap beside closes the one behind (or ahead) takes over. :func:`follower_braking`
is also the acceptance test of a change that is about to start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from cosim.errors import InputError
from cosim.planning.obstacles import ObstacleState, predict


@dataclass(frozen=True)
class FollowerModel:
    """IDM parameters assumed for a target-lane follower (SUMO's "normal" HDV vType of routes/vtypes.add.xml:
    accel 2.6 m/s2, decel 4.5 m/s2, tau 1.0 s, minGap 2.5 m); the follower is taken to be at its desired
    speed, so only the IDM interaction term acts: a = -a_max (s* / s)^2."""

    max_accel_m_s2: float = 2.6          # [m/s2]
    comfortable_decel_m_s2: float = 4.5  # [m/s2]
    time_headway_s: float = 1.0          # [s]
    standstill_gap_m: float = 2.5        # [m]


@dataclass(frozen=True)
class GapParameters:
    """Settings of the gap selection (units in the comments)."""

    safe_braking_m_s2: float = 4.0      # [m/s2] MOBIL b_safe: the new follower must never brake harder
    headway_s: float = 0.6              # [s] time gap required before and behind the ego at alignment
    standstill_gap_m: float = 2.0       # [m] bumper gap required at standstill
    horizon_s: float = 10.0             # [s] latest alignment time considered
    time_step_s: float = 0.5            # [s] grid of alignment times
    max_align_accel_m_s2: float = 2.0   # [m/s2] largest ego acceleration used for alignment
    max_align_decel_m_s2: float = 2.0   # [m/s2] largest ego deceleration used for alignment
    accel_weight_s3_m: float = 1.0      # [s / (m/s2)] cost of the alignment acceleration
    braking_weight_s3_m: float = 2.0    # [s / (m/s2)] cost of the deceleration imposed on the follower
    speed_match_time_s: float = 2.0     # [s] time constant of matching the gap's speed once aligned
    speed_alignment: bool = True        # adapt the speed to the chosen gap while waiting (False: the speed
                                        # controller alone, e.g. to test a single acceptance threshold)
    follower: FollowerModel = FollowerModel()

    def __post_init__(self) -> None:
        for name in ("safe_braking_m_s2", "headway_s", "horizon_s", "time_step_s", "max_align_accel_m_s2",
                     "max_align_decel_m_s2", "speed_match_time_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"expected a positive finite number, got {value!r}", field=f"gaps.{name}")
        for name in ("standstill_gap_m", "accel_weight_s3_m", "braking_weight_s3_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"expected a finite number >= 0, got {value!r}", field=f"gaps.{name}")


@dataclass(frozen=True)
class Gap:
    """A gap of the target lane: its leader and follower (None = open end)."""

    leader: ObstacleState | None
    follower: ObstacleState | None

    @property
    def name(self) -> str:
        return f"{self.follower.name if self.follower else '-'}|{self.leader.name if self.leader else '-'}"


@dataclass(frozen=True)
class GapChoice:
    """The chosen gap: aligned at ``time_s`` [s] with ego acceleration ``acceleration_m_s2`` [m/s2]; the
    follower then brakes at ``follower_braking_m_s2`` [m/s2] (>= 0); ``cost`` [s]."""

    gap: Gap
    time_s: float
    acceleration_m_s2: float
    follower_braking_m_s2: float
    cost: float


def lane_vehicles(obstacles: Sequence[ObstacleState], target_d_m: float,
                  lane_width_m: float) -> list[ObstacleState]:
    """Obstacles whose centre is in the target lane, rear to front."""
    inside = [o for o in obstacles if abs(o.d - target_d_m) < 0.5 * lane_width_m]
    return sorted(inside, key=lambda o: o.s)


def enumerate_gaps(vehicles: Sequence[ObstacleState]) -> list[Gap]:
    """The gaps between consecutive vehicles (sorted rear to front), open ends included."""
    if not vehicles:
        return [Gap(None, None)]
    gaps = [Gap(vehicles[0], None)]
    gaps += [Gap(ahead, behind) for behind, ahead in zip(vehicles, vehicles[1:])]
    return gaps + [Gap(None, vehicles[-1])]


def follower_braking(follower_speed_m_s: float, bumper_gap_m: float, ego_speed_m_s: float,
                     model: FollowerModel) -> float:
    """Deceleration [m/s2] (>= 0) the IDM follower must apply behind the ego at bumper gap ``bumper_gap_m``
    [m]: a_max (s* / s)^2 with s* = s0 + max(0, v T + v (v - v_ego) / (2 sqrt(a b))); +inf at a gap <= 0."""
    if bumper_gap_m <= 0.0:
        return math.inf
    v = max(0.0, follower_speed_m_s)
    root = 2.0 * math.sqrt(model.max_accel_m_s2 * model.comfortable_decel_m_s2)
    desired = model.standstill_gap_m + max(0.0, v * model.time_headway_s + v * (v - ego_speed_m_s) / root)
    return model.max_accel_m_s2 * (desired / bumper_gap_m) ** 2


def _ego_motion(speed_m_s: float, accel_m_s2: float, times: np.ndarray,
                max_speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(distance [m], speed [m/s]) of the ego's centre under constant acceleration, speed in [0, v_max]."""
    if accel_m_s2 >= 0.0:
        cap = max(max_speed_m_s, speed_m_s)
        t_cap = (cap - speed_m_s) / accel_m_s2 if accel_m_s2 > 0 else math.inf
    else:
        cap = 0.0
        t_cap = speed_m_s / -accel_m_s2
    before = np.minimum(times, t_cap)
    s = speed_m_s * before + 0.5 * accel_m_s2 * before ** 2 + cap * np.maximum(times - t_cap, 0.0)
    v = np.where(times < t_cap, speed_m_s + accel_m_s2 * times, cap)
    return s, v


def choose_gap(obstacles: Sequence[ObstacleState], *, ego_length_m: float, ego_speed_m_s: float,
               max_speed_m_s: float, target_d_m: float, lane_width_m: float, lane_end_m: float,
               change_duration_s: float, parameters: GapParameters) -> GapChoice | None:
    """The cheapest aligned (gap, acceleration, time) of the target lane (module docstring), or None when no
    gap can be reached within the horizon. ``lane_end_m`` [m]: distance from the ego's front bumper to the
    end of its lane (inf: it continues)."""
    p = parameters
    times = np.arange(0.0, p.horizon_s + 0.5 * p.time_step_s, p.time_step_s)
    accelerations = np.linspace(-p.max_align_decel_m_s2, p.max_align_accel_m_s2, 9)
    vehicles = lane_vehicles(obstacles, target_d_m, lane_width_m)
    motions = {id(o): predict(o, times) for o in vehicles}
    best: GapChoice | None = None
    for a in accelerations:
        ego_s, ego_v = _ego_motion(ego_speed_m_s, float(a), times, max_speed_m_s)
        reachable = ego_s + ego_v * 0.5 * change_duration_s <= lane_end_m
        for gap in enumerate_gaps(vehicles):
            ok = reachable.copy()
            braking = np.zeros_like(times)
            if gap.leader is not None:
                motion = motions[id(gap.leader)]
                room = np.asarray(motion.s) - ego_s - 0.5 * (ego_length_m + gap.leader.length)
                ok &= room >= p.standstill_gap_m + p.headway_s * ego_v
            if gap.follower is not None:
                motion = motions[id(gap.follower)]
                follower_v = np.asarray(motion.vs, dtype=float)
                room = ego_s - np.asarray(motion.s) - 0.5 * (ego_length_m + gap.follower.length)
                ok &= room >= p.standstill_gap_m + p.headway_s * follower_v
                braking = np.array([follower_braking(fv, r, ev, p.follower)
                                    for fv, r, ev in zip(follower_v, room, ego_v)])
                ok &= braking <= p.safe_braking_m_s2
            if not ok.any():
                continue
            index = int(np.argmax(ok))
            cost = float(times[index] + p.accel_weight_s3_m * abs(a) + p.braking_weight_s3_m * braking[index])
            if best is None or cost < best.cost - 1e-12:
                best = GapChoice(gap, float(times[index]), float(a), float(braking[index]), cost)
    return best


def alignment_acceleration(choice: GapChoice | None, ego_speed_m_s: float,
                           parameters: GapParameters) -> float:
    """Acceleration [m/s2] that aligns the ego with the chosen gap: the choice's own while it is ahead in
    time; once aligned (time 0), matching the speed of the gap's follower (else its leader) with time
    constant ``speed_match_time_s``; +inf (no constraint) without a choice, with an open gap or with
    ``speed_alignment`` off."""
    if choice is None or not parameters.speed_alignment:
        return math.inf
    if choice.time_s > 0.0:
        return choice.acceleration_m_s2
    reference = choice.gap.follower or choice.gap.leader
    if reference is None:
        return math.inf
    p = parameters
    wanted = (reference.speed - ego_speed_m_s) / p.speed_match_time_s
    return max(-p.max_align_decel_m_s2, min(p.max_align_accel_m_s2, wanted))


__all__ = ["FollowerModel", "Gap", "GapChoice", "GapParameters", "alignment_acceleration", "choose_gap",
           "enumerate_gaps", "follower_braking", "lane_vehicles"]
