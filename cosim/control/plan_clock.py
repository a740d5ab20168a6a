"""The clock of the running lateral plan: how fast plan time runs against kernel time, step by step.

The plan's clock runs at a rate [-] of real time (1: the plan as made). Below creep speed it slows with the
speed and stops at rest ("hold": SUMO turns a body that moves sideways at rest across the road), at the very
end of an ending lane it runs from rest at a bounded lateral speed, it stops for a vehicle alongside and
slows to rest at the planner's lateral jerk bound for one coming alongside, and otherwise changes only as
far as the third difference of the commanded lateral positions stays within j dt^3 (:meth:`PlanClock.advance`).

Frames and units: kernel time and plan time [s] (:mod:`cosim.control.active_plan`), lateral offsets and
moves [m] from the plan's reference lane centre, left positive; ``jerk_m_s3`` is the planner's lateral jerk
bound [m/s3], ``dt`` the kernel's step [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cosim.control.active_plan import STANDSTILL_LATERAL_SPEED_M_S, ActivePlan
from cosim.control.perception import footprint
from cosim.sumo.kernel import NeighbourState, VehicleState

CREEP_SPEED_M_S = 1.0  # [m/s] below this a running lateral plan is paused ("hold")
AT_END_ROOM_M = 2.0  # [m] closer than this to the exit point of an ending lane a change out runs from rest
STOP_PROFILE_SHARE = 0.7  # [-] of the continuous-time jerk-limited stop's peak deceleration (lateral_stop_rate)
STOP_SIMULATION_STEPS = 200  # the simulated lateral stop (lateral_stop) gives up after this many steps
SIDESWIPE_LOOKAHEAD_S = 0.5  # [s] a vehicle coming alongside this long after a lateral stop would end counts
RATE_EASE_SHARE = 0.5  # [-] of j dt^3: how much the rise of a plan's clock rate may change per step near rate 1
CLOCK_RATE_ACCEL_M_S2 = 0.5  # [m/s2] lateral acceleration a plan's clock may add per step as its rate rises
JUNCTION_STOP_FLOOR_S = 0.5  # [s] a lateral motion at rest stays at rest this long (plus two steps) before a junction
LATERAL_CLEARANCE_M = 0.3  # [m] the lateral motion pauses rather than come closer to a vehicle alongside
JUNCTION_JERK_SHARE = 5.0 / 6.0  # [-] of j dt^3: a replan starts from the plan's state if its first move keeps
#                                  the third difference within this (a plan at its bound j: 5/6 j dt^3)


def lateral_stop(last_m: float, before_m: float, dt: float, jerk_m_s3: float) -> tuple[float, float, float]:
    """(time [s], distance [m], first move [m]) of the lateral stop :meth:`PlanClock.lateral_stop_rate`
    makes after commanded moves ``last_m`` and ``before_m`` [m] (the latest first, positive towards the side
    it moves to), step by step: the acceleration towards rest falls by at most ``jerk_m_s3`` dt per step to
    at most STOP_PROFILE_SHARE x sqrt(2 j v). An ego still accelerating sideways covers more than the
    closed-form estimate of :meth:`PlanClock.sideswipe_risk` (half its speed times 2 sqrt(v / j) /
    STOP_PROFILE_SHARE): at 1.3 m/s and +1.5 m/s2, 0.94 m against 0.86 m."""
    last, before = max(last_m, 0.0), before_m
    time_s = distance_m = 0.0
    first = None
    for _ in range(STOP_SIMULATION_STEPS):
        if last <= 0.0:
            break
        speed = last / dt
        towards = max((last - before) / dt ** 2 - jerk_m_s3 * dt,
                      -STOP_PROFILE_SHARE * math.sqrt(2.0 * jerk_m_s3 * speed))
        last, before = max(0.0, speed + towards * dt) * dt, last
        first = last if first is None else first
        time_s += dt
        distance_m += last
    return time_s, distance_m, 0.0 if first is None else first


def plan_move(plan: ActivePlan, now: float, dt: float, rate: float) -> float:
    """[m] the lateral move of the coming step at clock ``rate`` (before the clock is moved)."""
    t = now - plan.start_time_s
    return float(plan.trajectory.d(t + rate * dt)) - float(plan.trajectory.d(t))


def rate_for_move(plan: ActivePlan, now: float, dt: float, move: float) -> float:
    """The clock rate in [0, 1] whose coming move is ``move`` [m] (bisection: the move grows with the
    rate while the plan moves one way; the nearest end when out of reach)."""
    low, high = 0.0, 1.0
    full = plan_move(plan, now, dt, 1.0)
    direction = math.copysign(1.0, full)
    if direction * move <= 0.0:
        return 0.0
    if direction * move >= direction * full:
        return 1.0
    for _ in range(30):
        middle = 0.5 * (low + high)
        if direction * plan_move(plan, now, dt, middle) < direction * move:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


@dataclass
class PlanClock:
    """The clock's state between steps: its ``rate`` [-] in the last step, that rate's ``rise`` [-] in the
    last step, and the lateral ``moves`` [m] commanded in the last two steps, the latest first."""

    rate: float = 1.0
    rise: float = 0.0
    moves: tuple[float, float] = (0.0, 0.0)

    def record_move(self, move_m: float) -> None:
        """The lateral move [m] commanded for the coming step."""
        self.moves = (move_m, self.moves[0])

    def advance(self, plan: ActivePlan, vehicle: VehicleState, neighbours: tuple[NeighbourState, ...], now: float,
                dt: float, slowest: float, jerk_m_s3: float, *, fresh: bool = False,
                junction_m: float = math.inf) -> bool:
        """Run the plan's clock at a rate [-] of real time for the coming step (moves ``plan.start_time_s``);
        returns whether the ego holds its lateral position ("hold"):
        * a car cannot move sideways at (almost) rest (SUMO would pivot its body about the rear): below
          creep speed the rate is v / v_creep (v: ``slowest`` [m/s], the lower of the present and the
          commanded speed), so lateral motion fades out with the speed instead of stopping in one step;
        * at the very end of an ending lane (within AT_END_ROOM_M of the exit point) a change out of it runs
          at least at the constant rate that keeps its peak lateral speed at STANDSTILL_LATERAL_SPEED_M_S, as
          SUMO's drivers change lanes there from rest (else it could never progress: measured, an ego in
          "hold" 1.1 m before the end of the acceleration lane to the end of the run);
        * a vehicle alongside on the side the ego moves to closer than LATERAL_CLEARANCE_M stops it, in one
          step; from no more than STANDSTILL_LATERAL_SPEED_M_S sideways (a change creeping out of an ending
          lane at rest) at the jerk bound, which moves it at most 2 cm further (from 0.2 m/s; measured: a creep at
          0.14 m/s stopped in one step for a car reaching alongside from behind, 14 m/s3);
        * one that will be alongside (now or within the time a jerk-limited lateral stop takes, plus
          SIDESWIPE_LOOKAHEAD_S) within that clearance plus the stop's distance slows the lateral motion to
          rest at the planner's jerk bound (:meth:`lateral_stop_rate`), instead of stopping it in one step
          when it is beside (measured: a creeping change at 1 m/s sideways stopped in one step, 108 m/s3);
        * SUMO holds the lateral position on a junction's internal lane (:meth:`SimulationKernel.track`): on
          one (``junction_m`` [m], the distance to the junction the ego's lane continues into, 0) the clock
          stops, and before one (:meth:`junction_ahead`) the lateral motion comes to rest at the jerk bound,
          as for a car coming alongside (measured: a change whose body was inside the target lane drove onto
          the junction at the end of the acceleration lane at 0.18 m/s sideways, stopped in one step,
          13 m/s3);
        * the rate rises by at most CLOCK_RATE_ACCEL_M_S2 x dt / (the plan's peak lateral speed) per step, so
          that leaving a hold adds at most that lateral acceleration (a rate jumping from 0.16 to 1 within
          0.3 s as the ego drove off was a 1.3 m/s lateral speed in three steps), and eases into rate 1
          within the jerk budget the plan leaves (:meth:`rate_ease_in`).
        A ``fresh`` plan (made this step from the executed lateral state, which carries the last rate) gets
        only the last three."""
        if junction_m <= 0.0:  # on the junction's internal lane: the kernel holds the lateral position
            return self._set_rate(plan, dt, 0.0, holding=True)
        rate, holding = 1.0, False
        if slowest < CREEP_SPEED_M_S and not fresh:
            rate, holding = max(slowest, 0.0) / CREEP_SPEED_M_S, True
            if not plan.aborting and plan.exit_by_m - vehicle.distance_m < AT_END_ROOM_M:
                rate, holding = max(rate, plan.standstill_rate), False
        rate = min(rate, self.rate + CLOCK_RATE_ACCEL_M_S2 * dt / max(plan.peak_lateral_speed, 1e-6))
        if rate > self.rate:
            rate = min(rate, self.rate + self.rate_ease_in(plan, now, dt, jerk_m_s3))
        risk = self.sideswipe_risk(plan, vehicle, neighbours, now, dt, jerk_m_s3, rate)
        abrupt = risk == "beside" and abs(self.moves[0]) / dt > STANDSTILL_LATERAL_SPEED_M_S + 1e-9
        if abrupt:
            rate, holding = 0.0, True
        elif risk is not None:  # coming, or beside at no more than a change's lateral speed at rest
            rate = min(rate, self.lateral_stop_rate(plan, now, dt, jerk_m_s3))
            holding = holding or rate <= 0.0
        if not abrupt and self.junction_ahead(vehicle.speed_m_s, junction_m, dt, jerk_m_s3):
            stopping = self.lateral_stop_rate(plan, now, dt, jerk_m_s3) if abs(self.moves[0]) >= 1e-9 else 0.0
            rate = min(rate, stopping)
            holding = holding or rate <= 0.0
        if not abrupt and (rate < 1.0 or self.rate < 1.0):
            # a stop for a car beside may be abrupt; every other change of rate is smooth (at rate 1
            # throughout the plan is followed as planned, its own jerk bounded by the planner)
            rate = self.jerk_limited_rate(plan, now, dt, jerk_m_s3, rate)
        return self._set_rate(plan, dt, rate, holding=holding)

    def _set_rate(self, plan: ActivePlan, dt: float, rate: float, *, holding: bool) -> bool:
        """Run ``plan``'s clock at ``rate`` [-] for the coming step; returns ``holding``."""
        plan.start_time_s += dt * (1.0 - rate)
        self.rise = rate - self.rate
        self.rate = rate
        return holding

    def junction_ahead(self, speed_m_s: float, junction_m: float, dt: float, jerk_m_s3: float) -> bool:
        """Whether the ego at ``speed_m_s`` [m/s] reaches the junction ``junction_m`` [m] ahead within the time
        a jerk-limited lateral stop from the commanded lateral motion (:func:`lateral_stop`, and the closed
        form of :meth:`sideswipe_risk`) takes, at least JUNCTION_STOP_FLOOR_S, plus two steps. (Without the
        floor a motion stopped at rest 5-10 m before the junction at 25 m/s started again and stopped
        again: 6.009 m/s3 in highway 1600 veh/h/lane seed 27 at d62830d.)"""
        if not math.isfinite(junction_m):
            return False
        closed_form_s, simulated_s, _ = self.stop_times(math.copysign(1.0, self.moves[0]), dt, jerk_m_s3)
        stop_s = max(closed_form_s, simulated_s, JUNCTION_STOP_FLOOR_S)
        return junction_m <= speed_m_s * (stop_s + 2.0 * dt)

    def stop_times(self, along: float, dt: float, jerk_m_s3: float) -> tuple[float, float, float]:
        """A jerk-limited lateral stop from the commanded motion (the last two moves) towards ``along`` (+-1):
        (its time by the closed form 2 sqrt(|v| / j) / STOP_PROFILE_SHARE [s], its time by
        :func:`lateral_stop` [s], the simulated stop's first move [m])."""
        closed_form_s = 2.0 * math.sqrt(abs(self.moves[0]) / dt / jerk_m_s3) / STOP_PROFILE_SHARE
        simulated_s, _, first = lateral_stop(along * self.moves[0], along * self.moves[1], dt, jerk_m_s3)
        return closed_form_s, simulated_s, first

    def rate_ease_in(self, plan: ActivePlan, now: float, dt: float, jerk_m_s3: float) -> float:
        """Largest rise [-] of the clock's rate this step: the last rise plus at most b, and no more than lets
        the rate reach 1 with its rise falling by at most b per step (n rises b, 2b, .. cover about
        rise^2 / (2b) + rise / 2). b is the change of rise that moves the ego by RATE_EASE_SHARE of the jerk
        budget the plan leaves at the present rate r, (j - r^3 |plan jerk|) dt^3, at the plan's lateral speed
        v (j: the planner's jerk bound). A rising rate adds the lateral acceleration v dr/dt; arriving at
        rate 1, where it cannot rise further, at full rise took that acceleration away in one step, on top
        of the plan's own jerk
        (measured: a clock recovering from a stop for a car coming alongside rose 0.943 -> 0.970 -> 0.996 ->
        1 while the plan ran at -6 m/s3: 9.1 m/s3). Where the plan uses all of j the rate stays as it is (a
        constant rate is as smooth as the plan)."""
        t = now - plan.start_time_s
        speed = abs(float(plan.trajectory.d(t, 1)))
        if speed < 1e-6:
            return 1.0
        budget = max(jerk_m_s3 - self.rate ** 3 * abs(float(plan.trajectory.d(t, 3))), 0.0)
        b = RATE_EASE_SHARE * budget * dt ** 2 / speed
        room = max(1.0 - self.rate, 0.0)
        return min(max(self.rise, 0.0) + b, -0.5 * b + math.sqrt(0.25 * b * b + 2.0 * b * room))

    def jerk_limited_rate(self, plan: ActivePlan, now: float, dt: float, jerk_m_s3: float, rate: float) -> float:
        """``rate`` [-], changed as little as needed for the third difference of the commanded lateral
        positions to stay within j dt^3 (j: the planner's jerk bound): the coming move within j dt^3 of the
        last move plus its change. A rate that rises or falls with the speed or the traffic beside then adds
        no jerk beyond the bound (measured: a clock rate rising from 0.4 to 1 in the last second of a plan
        compressed its braking phase: 9.6 m/s3)."""
        last, before = self.moves
        expected, allowed = 2.0 * last - before, jerk_m_s3 * dt ** 3
        move = plan_move(plan, now, dt, rate)
        if abs(move - expected) <= allowed:
            return rate
        return rate_for_move(plan, now, dt, min(max(move, expected - allowed), expected + allowed))

    def lateral_stop_rate(self, plan: ActivePlan, now: float, dt: float, jerk_m_s3: float) -> float:
        """Clock rate [-] for the next step of a lateral stop at the planner's jerk bound j: the lateral
        acceleration towards rest changes by at most j dt per step and is at most STOP_PROFILE_SHARE x
        sqrt(2 j |v|), so it is back at 0 when the speed v is (at the share 1 of continuous time the steps
        overshoot: 12 m/s3 at the last one; 0.7 keeps j for stops from 0.3-1.5 m/s). A stop from v takes
        about 2 sqrt(|v| / j) / STOP_PROFILE_SHARE and covers about half that times |v|. From the commanded
        moves: v = last move / dt, a = (last - the one before) / dt^2."""
        last, before = self.moves
        along = math.copysign(1.0, plan_move(plan, now, dt, 1.0))
        magnitude = along * last / dt
        if magnitude <= 0.0:
            return 0.0
        towards = along * (last - before) / dt ** 2
        towards = max(towards - jerk_m_s3 * dt, -STOP_PROFILE_SHARE * math.sqrt(2.0 * jerk_m_s3 * magnitude))
        return rate_for_move(plan, now, dt, along * max(0.0, magnitude + towards * dt) * dt)

    def sideswipe_risk(self, plan: ActivePlan, vehicle: VehicleState, neighbours: tuple[NeighbourState, ...],
                       now: float, dt: float, jerk_m_s3: float, rate: float = 1.0) -> str | None:
        """``"beside"`` when even the next move of a jerk-limited lateral stop (:func:`lateral_stop`, at most
        the plan's move at the clock ``rate`` [-] chosen so far) brings the ego within
        ``LATERAL_CLEARANCE_M`` [m] of a vehicle alongside (longitudinal overlap of the bodies) on the side
        it moves to (measured: judged on the plan's own
        move at the full rate, a creeping change whose clock had slowed to 0.6 for that car was stopped in
        one step with 0.345 m to spare, 27.7 m/s3); ``"coming"`` when a vehicle on that side is alongside,
        or will be within the time such a stop takes plus ``SIDESWIPE_LOOKAHEAD_S`` (both at their present
        speeds) while the ego is not yet in its band, closer than that clearance plus the stop's lateral
        distance (the larger of the closed form and :func:`lateral_stop`); else None."""
        move = plan_move(plan, now, dt, rate)  # at the clock's rate so far (at most 1)
        if abs(move) < 1e-9:
            return None
        along, jerk = math.copysign(1.0, move), jerk_m_s3
        # the stop starting now, from the commanded motion (at rest: none, as the closed form): its time and
        # its first move (never more than the plan's); and the stop after the coming move, whose distance
        # the lateral motion needs if it goes on this step (from rest the plan accelerates towards the car)
        closed_form_s, simulated_s, first = self.stop_times(along, dt, jerk)
        stop_m = 0.5 * (abs(self.moves[0]) / dt) * closed_form_s
        stop_s, stopping = max(closed_form_s, simulated_s), min(abs(move), first)
        stop_m = abs(move) + max(stop_m, lateral_stop(abs(move), along * self.moves[0], dt, jerk)[1])
        horizon = stop_s + SIDESWIPE_LOOKAHEAD_S
        risk = None
        for n in neighbours:
            rel_d, length, width = footprint(n)
            if rel_d * move <= 0.0:
                continue
            clearance = abs(rel_d) - 0.5 * (vehicle.width_m + width)
            half = 0.5 * (vehicle.length_m + length)
            if abs(n.rel_s_m) < half:
                if clearance - stopping < LATERAL_CLEARANCE_M:
                    return "beside"
                if clearance - stop_m < LATERAL_CLEARANCE_M:
                    risk = "coming"
                continue
            if clearance <= 0.0:  # the ego already reaches into its band: stopping there would only leave it
                continue          # in its way (going on or back is the TTC check's decision)
            closing = (vehicle.speed_m_s - n.rel_vs_m_s) * math.copysign(1.0, n.rel_s_m)  # [m/s] > 0: nearer
            if closing > 0.0 and (abs(n.rel_s_m) - half) / closing <= horizon \
                    and clearance - stop_m < LATERAL_CLEARANCE_M:
                risk = "coming"
        return risk

    def lateral_state(self, plan: ActivePlan | None, vehicle: VehicleState, now: float, dt: float,
                      jerk_m_s3: float, max_acceleration_m_s2: float) -> tuple[float, float]:
        """(lateral speed [m/s], lateral acceleration [m/s2]) the ego executes now, for a plan made now.

        The plan's state at the rate r its clock ran at in the last step (r v, r^2 a) where the first move a
        plan from it makes continues the commanded moves within JUNCTION_JERK_SHARE of the planner's jerk
        bound j (third difference of the positions, the new plan's own jerk not counted: it adds at most
        j dt^3 / 6); always so while the clock runs at a constant rate (the time-scaled plan is as smooth as
        the plan). Where the rate changed, r^2 a misses the clock's own change, v dr/dt, which is all of the
        deceleration while the clock slows for a car coming alongside (measured: replans from r^2 a started
        at +0.1-0.7 m/s2 where the commanded motion was at -1.5 to -1.9 m/s2, 15.7-22.3 m/s3): then the
        state of the quadratic through the last three commanded positions (a = (last move - the one before)
        / dt^2, speed = last move / dt + a dt / 2), from which the junction's third difference is the new
        plan's own jerk times dt^3 / 6. Its acceleration is kept within the planner's bound
        ``max_acceleration_m_s2`` and its speed never points against the last move (after an abrupt stop
        for a car beside the quadratic would extrapolate backwards). Without a plan: the vehicle's lateral
        speed, at no acceleration."""
        if plan is None:
            return vehicle.lateral_speed_m_s, 0.0
        rate = self.rate
        speed, acceleration = plan.lateral_state_at(now)
        speed, acceleration = rate * speed, rate * rate * acceleration
        last, before = self.moves
        junction = speed * dt + 0.5 * acceleration * dt ** 2 - (2.0 * last - before)
        if abs(junction) <= JUNCTION_JERK_SHARE * jerk_m_s3 * dt ** 3:
            return speed, acceleration
        bound = max_acceleration_m_s2
        acceleration = min(max((last - before) / dt ** 2, -bound), bound)
        speed = last / dt + 0.5 * acceleration * dt
        if speed * last <= 0.0:
            speed = last / dt
        return speed, acceleration

    def planned_shift(self, plan: ActivePlan | None, now: float, horizon_s: float) -> float | None:
        """Lateral displacement [m] of the ego over the next ``horizon_s`` [s] for the speed model's merge
        horizon: its present lateral speed (the plan's, at the clock's rate) extrapolated, but never past the
        plan's end, where it stops (extrapolating beyond it made a car beyond the target lane a leader at a
        negative gap: 9 m/s2 stops). Not the plan's whole displacement over the horizon: that made the
        target-lane leader a leader at the first step of a change, and the ego braked to the IDM's gap behind
        it before moving over (measured: a cooperative merge aborted 0.8 s in, again and again, its follower
        closing in as the ego slowed). ``None`` without a plan (the present lateral speed is extrapolated)."""
        if plan is None:
            return None
        speed = self.rate * plan.lateral_state_at(now)[0]
        remaining = plan.d_at(plan.start_time_s + plan.trajectory.end_time) - plan.d_at(now)
        if speed * remaining <= 0.0:
            return 0.0 if abs(remaining) < 1e-9 or speed == 0.0 else speed * horizon_s
        return math.copysign(min(abs(speed) * horizon_s, abs(remaining)), remaining)


__all__ = ["CREEP_SPEED_M_S", "PlanClock", "STOP_PROFILE_SHARE", "lateral_stop", "plan_move", "rate_for_move"]
