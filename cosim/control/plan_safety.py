"""The safety check of a lateral plan: its predicted minimum car-following TTC [s] against the obstacles.

Frame: the planning lane frame of :mod:`cosim.control.perception` (ego centre at ``s = 0`` at plan time
``start_s``, ``d`` [m] from the reference lane centre, left positive); times are plan time [s]. The TTC is
that of the turned outlines (:mod:`cosim.control.outline_check`), the measures' own definition, so a plan is
accepted on the definitions its run is measured by.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from cosim.control.longitudinal import LongitudinalParameters, follow_rollout
from cosim.control.outline_check import outline_following
from cosim.planning import EgoState, ObstacleState
from cosim.planning.obstacles import predict, predict_many
from cosim.planning.trajectory import Trajectory

RUNNING_GAP_SHARE = 0.5  # [-] a running change keeps to this share of min_gap_m (acceptance: all of it)
QUEUE_SPEED_M_S = 5.0  # [m/s] a vehicle behind the ego slower than this is predicted at constant speed


def check_times(start_s: float, end_s: float, step_s: float) -> np.ndarray:
    """The TTC check's sample times [s] (plan time) from ``start_s`` to ``end_s`` in steps of ``step_s``."""
    return np.arange(start_s, end_s + 0.5 * step_s, step_s)


def ego_follow_motion(trajectory: Trajectory, obstacles: tuple[ObstacleState, ...], ego: EgoState, *,
                      start_s: float, end_s: float, step_s: float, d_shift_m: float,
                      parameters: LongitudinalParameters, max_speed_m_s: float,
                      max_braking_m_s2: float) -> tuple[np.ndarray, np.ndarray]:
    """The ego's (s [m], speed [m/s]) on :func:`check_times` as its speed controller drives it along the
    plan's d(t) + ``d_shift_m`` behind the predicted obstacles (:func:`follow_rollout`): it slows behind a
    queue ahead instead of driving into it at its present acceleration (measured: a change out of an
    acceleration lane with a stopped car 48 m ahead, the ego at 6-8 m/s and +1.8 m/s2, aborted because the
    constant-acceleration prediction ran into that car)."""
    times = check_times(start_s, end_s, step_s)
    motions = [predict(o, times - start_s) for o in obstacles]

    def stack(field: str) -> np.ndarray:
        return np.array([np.asarray(getattr(m, field), dtype=float) for m in motions]).reshape(len(motions), len(times))

    ego_d = np.asarray(trajectory.d(times), dtype=float) + d_shift_m
    return follow_rollout(ego.speed, times - start_s, ego_d, ego.length, ego.width, stack("s"), stack("d"),
                          stack("vs"), np.array([o.length for o in obstacles]),
                          np.array([o.width for o in obstacles]), parameters,
                          max_speed_m_s=max_speed_m_s, max_braking_m_s2=max_braking_m_s2)


def predicted_min_ttc(trajectory: Trajectory, obstacles: tuple[ObstacleState, ...], ego: EgoState,
                      *, start_s: float, end_s: float, step_s: float, d_shift_m: float = 0.0,
                      min_gap_m: float = 0.0, ego_accel_m_s2: float = 0.0,
                      ego_max_speed_m_s: float = 70.0,
                      ego_motion: tuple[np.ndarray, np.ndarray] | None = None,
                      followed: frozenset[str] = frozenset()) -> float:
    """Minimum car-following TTC [s] between turned outlines (:mod:`cosim.control.outline_check`, the
    measures' definition) of the plan from plan time ``start_s`` to
    ``end_s`` [s] against every obstacle; the ego moves from ``s = 0`` at ``start_s`` with its speed and
    constant acceleration ``ego_accel_m_s2`` [m/s2] (clipped at standstill and at ``ego_max_speed_m_s``
    [m/s], the fastest the speed controller will drive it) along the
    plan's d(t) + ``d_shift_m``; obstacles from time ``start_s`` on are predicted from their state at
    ``start_s``. For a vehicle the ego does not overlap laterally at ``start_s`` (one in another lane), a
    later overlapping bumper gap below ``min_gap_m`` [m] counts as TTC 0: a vehicle just ahead that pulls
    away has an infinite TTC, but the ego must not cut in 1 m behind it.
    ``ego_motion``: the ego's (s [m], speed [m/s]) on the grid :func:`check_times` instead (the speed
    controller's rollout, :func:`ego_follow_motion`); obstacles named in ``followed`` (leaders the speed
    controller follows) count only where the bodies would touch (TTC 0).
    +inf when there are no obstacles or no conflict."""
    if not obstacles or end_s <= start_s:
        return math.inf
    times = check_times(start_s, end_s, step_s)
    if ego_motion is None:
        constant = predict(ObstacleState(s=0.0, d=0.0, speed=ego.speed, acceleration=ego_accel_m_s2,
                                         length=ego.length, width=ego.width,
                                         max_speed=max(ego_max_speed_m_s, ego.speed)), times - start_s)
        ego_motion = (np.asarray(constant.s, dtype=float), np.asarray(constant.vs, dtype=float))
    ego_s, ego_vs = ego_motion
    ego_d = np.asarray(trajectory.d(times), dtype=float) + d_shift_m
    ego_vd = np.asarray(trajectory.d(times, 1), dtype=float)
    obstacle_s, obstacle_d, obstacle_vs, obstacle_vd = predict_many(obstacles, times - start_s)   # (m, n)
    lengths = np.array([[o.length] for o in obstacles])
    widths = np.array([[o.width] for o in obstacles])
    following = outline_following(ego_s[None], ego_d[None], ego_vs[None], ego_vd[None], ego.length, ego.width,
                                  obstacle_s, obstacle_d, obstacle_vs, obstacle_vd, lengths, widths)
    ttc = following.ttc_s
    if min_gap_m > 0.0:   # a vehicle not overlapping at the start: a later overlap closer than min_gap_m
        tight = ~following.overlap[:, :1] & following.overlap & (following.gap_m < min_gap_m)
        ttc = np.where(tight, 0.0, ttc)
    # a leader the speed controller follows: a conflict only where the bodies would touch although the ego
    # brakes as the prediction allows (its TTC is the car following's, not the manoeuvre's)
    is_followed = np.array([o.name in followed for o in obstacles])[:, None]
    touching = following.overlap & (following.gap_m <= 0.0)
    ttc = np.where(is_followed, np.where(touching, 0.0, np.inf), ttc)
    return float(np.min(ttc))


def follower_acceleration(obstacle: ObstacleState) -> float:
    """[m/s2] the acceleration a vehicle behind the ego is predicted with (see :func:`plan_ttc`)."""
    return 0.0 if obstacle.speed < QUEUE_SPEED_M_S else max(obstacle.acceleration, 0.0)


def own_follower(obstacle: ObstacleState, ego: EgoState) -> bool:
    """Whether ``obstacle`` is behind the ego and overlaps it laterally now (a follower in its lane)."""
    return obstacle.s < 0.0 and abs(obstacle.d - ego.d) < 0.5 * (obstacle.width + ego.width)


def plan_ttc(trajectory: Trajectory, obstacles: tuple[ObstacleState, ...], ego: EgoState, start_s: float,
             d_shift_m: float = 0.0, *, running: bool, min_gap_m: float, check_after_s: float, check_step_s: float,
             longitudinal: LongitudinalParameters, max_speed_m_s: float) -> float:
    """Predicted minimum TTC [s] of a plan from plan time ``start_s`` [s] (:func:`predicted_min_ttc`), sampled
    every ``check_step_s`` [s] to ``check_after_s`` [s] past the plan's end.
    The ego's motion over the plan is its speed controller's (:func:`ego_follow_motion` with this step's
    ``longitudinal`` parameters and ``max_speed_m_s`` [m/s], the fastest it will drive over the plan: the
    IDM behind the predicted vehicles ahead that overlap it along the plan, braking at most
    ``stop_decel_m_s2``);
    the leaders it follows now (ahead, overlapping it laterally) count only where the bodies would
    touch, their car-following TTC is the speed controller's business, not the manoeuvre's. The same rule
    accepts a change and judges it while it runs, so only a change of the traffic flips the decision.
    A change that runs (``running``) keeps to ``RUNNING_GAP_SHARE`` x ``min_gap_m`` [m] (hysteresis, as
    T_safe + ``accept_margin_s`` vs T_safe: a queue creeping up behind a zipper merger must not make it
    abort at once); behind the ego, a vehicle slower than ``QUEUE_SPEED_M_S`` needs only the share
    speed / ``QUEUE_SPEED_M_S`` of it. Vehicles behind the ego are predicted with their acceleration clipped at 0 (no
    further braking),
    and at constant speed when slower than ``QUEUE_SPEED_M_S`` (a queue creeping behind the ego reacts to
    it; extrapolating its creep over a long plan made every zipper attempt look unsafe);
    a follower already in the ego's lane (behind it and overlapping it laterally now) is left out: a
    manoeuvre that moves the ego away from it creates no conflict with it (it must keep its distance
    whatever the ego does, and does, as SUMO sees the ego in that lane until its centre leaves)."""
    # a vehicle behind the ego is not predicted to brake on (it may be queueing and go again: a braking
    # follower that then accelerates drove into a creeping merger); one ahead keeps its acceleration
    obstacles = tuple(o if o.s >= 0.0 else replace(o, acceleration=follower_acceleration(o))
                      for o in obstacles if not own_follower(o, ego))
    min_gap = min_gap_m * (RUNNING_GAP_SHARE if running else 1.0)
    # a slow vehicle behind (a queue) needs a gap in proportion to its speed: it car-follows the ego
    # and can stop within it (at QUEUE_SPEED_M_S and above, all of min_gap_m)
    groups: dict[float, list[ObstacleState]] = {}
    for o in obstacles:
        share = min(1.0, o.speed / QUEUE_SPEED_M_S) if o.s < 0.0 else 1.0
        groups.setdefault(min_gap * share, []).append(o)
    if not groups:
        return math.inf
    end_s = trajectory.end_time + check_after_s
    motion = ego_follow_motion(trajectory, obstacles, ego, start_s=start_s, end_s=end_s, step_s=check_step_s,
                               d_shift_m=d_shift_m, parameters=longitudinal,
                               max_speed_m_s=max_speed_m_s, max_braking_m_s2=longitudinal.stop_decel_m_s2)
    ego_d = float(trajectory.d(start_s)) + d_shift_m
    followed = frozenset(o.name for o in obstacles
                         if o.s > 0.0 and abs(o.d - ego_d) < 0.5 * (o.width + ego.width))
    return min(predicted_min_ttc(trajectory, tuple(group), ego, start_s=start_s, min_gap_m=gap, end_s=end_s,
                                 step_s=check_step_s, d_shift_m=d_shift_m, ego_motion=motion,
                                 followed=followed)
               for gap, group in groups.items())


__all__ = ["QUEUE_SPEED_M_S", "RUNNING_GAP_SHARE", "check_times", "ego_follow_motion", "follower_acceleration",
           "own_follower", "plan_ttc", "predicted_min_ttc"]
