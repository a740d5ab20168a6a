"""Baseline lateral planners: closed-form quintic, rule-based double quintic, Bezier and B-spline.

Each meets the start state (d, d', d'') and ends at rest at the target offset (d, 0, 0), to machine
precision; they differ in the curve between. Only the quintic is the minimum-jerk motion; the others are
genuinely different curves (a test measures the difference), constructed by the rules stated below.
"""

from __future__ import annotations

import numpy as np

from cosim.planning.base import LateralState, Piece, Planner, check_duration
from cosim.planning.polynomials import bernstein_to_power, quintic_coefficients


class QuinticPlanner(Planner):
    """Closed-form quintic of eqs. (7)-(17): a = M^-1 b, one piece per transition."""

    name = "quintic"

    def transition(self, start: LateralState, target_d: float, duration: float) -> list[Piece]:
        check_duration(duration, self.name)
        return [(duration, quintic_coefficients(start, (target_d, 0.0, 0.0), duration))]


class DoubleQuinticPlanner(Planner):
    """Traditional two-segment scheme: two quintics joined at a junction fixed by a rule.

    Rule: the junction is at half the duration, T_s = T/2, at the midpoint offset (d0 + d1)/2, with the
    mean lateral speed (d1 - d0)/T and zero lateral acceleration (the vehicle crosses the middle of its
    path at its average rate, as in two-phase lane-change schemes). Each segment is the closed-form
    quintic between its boundary states.
    """

    name = "double-quintic"

    def transition(self, start: LateralState, target_d: float, duration: float) -> list[Piece]:
        check_duration(duration, self.name)
        half = 0.5 * duration
        junction = (0.5 * (start[0] + target_d), (target_d - start[0]) / duration, 0.0)
        return [(half, quintic_coefficients(start, junction, half)),
                (half, quintic_coefficients(junction, (target_d, 0.0, 0.0), half))]


class BezierPlanner(Planner):
    """Degree-7 Bezier curve in time, d(u) = sum_i P_i B_i,7(u), u = t/T.

    Control-point rule: P0..P2 are fixed by the start state (P0 = d0, P1 = P0 + d0' T/7,
    P2 = 2 P1 - P0 + d0'' T^2/42), P5..P7 by the end state at rest (all = d1), and the two middle points
    sit halfway between P2 and P5: P3 = P4 = (P2 + P5)/2. (A quintic Bezier with these end rules would be
    the min-jerk quintic itself; the degree-7 curve with mid-placed inner points is a different, still C2
    curve that moves earlier and brakes later laterally.)
    """

    name = "bezier"
    DEGREE = 7

    def transition(self, start: LateralState, target_d: float, duration: float) -> list[Piece]:
        check_duration(duration, self.name)
        n, t = self.DEGREE, duration
        d0, v0, a0 = start
        p0 = d0
        p1 = p0 + v0 * t / n
        p2 = 2.0 * p1 - p0 + a0 * t * t / (n * (n - 1))
        p5 = p6 = p7 = target_d
        middle = 0.5 * (p2 + p5)
        control = np.array([p0, p1, p2, middle, middle, p5, p6, p7])
        return [(duration, bernstein_to_power(control))]


class BSplinePlanner(Planner):
    """Clamped cubic B-spline with six control points on the knot vector [0,0,0,0, T/3, 2T/3, T,T,T,T].

    Control-point rule: the six control points are the unique ones meeting the start state (d, d', d'')
    at t = 0 and rest at the target at t = T (solved as a 6 x 6 linear system). The result is C2 and
    piecewise cubic on three equal intervals, so its jerk is piecewise constant, unlike the quintic.
    """

    name = "bspline"
    DEGREE = 3

    def transition(self, start: LateralState, target_d: float, duration: float) -> list[Piece]:
        from scipy.interpolate import BSpline, PPoly  # imported here: scipy.interpolate costs 0.6 s at start-up

        check_duration(duration, self.name)
        k, t = self.DEGREE, duration
        knots = np.array([0.0] * (k + 1) + [t / 3.0, 2.0 * t / 3.0] + [t] * (k + 1))
        n_ctrl = len(knots) - k - 1
        system = np.zeros((6, n_ctrl))
        for j in range(n_ctrl):
            basis = BSpline(knots, np.eye(n_ctrl)[j], k)
            for m in range(3):
                system[m, j] = basis(0.0, nu=m)
                system[3 + m, j] = basis(t, nu=m)
        rhs = np.array([*start, target_d, 0.0, 0.0])
        control = np.linalg.solve(system, rhs)
        pp = PPoly.from_spline(BSpline(knots, control, k))
        pieces: list[Piece] = []
        for i in range(len(pp.x) - 1):
            h = pp.x[i + 1] - pp.x[i]
            if h <= 1e-12:
                continue
            descending = pp.c[:, i]                      # powers (t - x_i)^(k..0)
            ascending = descending[::-1]
            normalised = ascending * h ** np.arange(k + 1)
            pieces.append((h, normalised))
        return pieces
