"""Headway relaxation after a closer leader appears (cosim.control.longitudinal.HeadwayRelaxation).

Oracles: the relaxation's linear return in closed form, and the ACC formula (IIDM blended with the
constant-acceleration heuristic) at the relaxed headway."""

from __future__ import annotations

import math

import pytest

from cosim.control.longitudinal import HeadwayRelaxation, LongitudinalParameters, idm_acceleration

DT_S = 0.1  # [s]


def test_a_cut_in_starts_at_the_egos_headway_and_returns_linearly_to_t() -> None:
    """A leader 12 m ahead at the ego's 20 m/s appears (no leader before): T drops to 12 / 20 = 0.6 s and
    rises at (1.5 - 0.5) / 10 = 0.1 s per second: 1.0 s after 4 s, back to 1.5 s after 9 s (then off)."""
    parameters = LongitudinalParameters(desired_speed_m_s=20.0)
    relaxation = HeadwayRelaxation()
    first = relaxation.update(parameters, 20.0, [(12.0, 20.0)], DT_S)
    assert first.time_headway_s == pytest.approx(0.6, abs=1e-12)
    headways = [relaxation.update(parameters, 20.0, [(12.0, 20.0)], DT_S).time_headway_s for _ in range(95)]
    assert headways[39] == pytest.approx(1.0, abs=1e-9)
    assert headways[88] == pytest.approx(1.5 - 0.1 * DT_S * (90 - 89), abs=1e-9)
    assert headways[-1] == 1.5 and relaxation.headway_s is None


def test_a_leader_closing_in_as_it_drives_is_not_new() -> None:
    """The gap shrinks by the closing speed times the step (5 m/s: 0.5 m per step): the same leader, T
    stays 1.5 s; a gap 1 m shorter than that allows is a new leader; the least headway is 0.5 s."""
    parameters = LongitudinalParameters(desired_speed_m_s=25.0)
    relaxation = HeadwayRelaxation()
    relaxation.update(parameters, 25.0, [(60.0, 20.0)], DT_S)   # 2.4 s: not below T, nothing to relax
    for step in range(1, 20):
        assert relaxation.update(parameters, 25.0, [(60.0 - 0.5 * step, 20.0)], DT_S).time_headway_s == 1.5
    cut_in = relaxation.update(parameters, 25.0, [(8.0, 24.0)], DT_S)
    assert cut_in.time_headway_s == pytest.approx(0.5)   # 8 / 25 = 0.32 s, at least 0.5 s
    off = LongitudinalParameters(desired_speed_m_s=25.0, relaxation_time_s=0.0)
    assert HeadwayRelaxation().update(off, 25.0, [(8.0, 24.0)], DT_S).time_headway_s == 1.5


def test_after_a_cut_in_the_acc_brakes_about_half_as_hard() -> None:
    """20 m/s behind a car that cut in 12 m ahead at the same speed. With T = 1.5 s: s* = 2 + 30 = 32 m,
    z = s*/s = 2.67, IIDM 3 (1 - z^2) = -18.3 m/s2, the heuristic 0 (same speeds), so the ACC gives
    0.01 (-18.3) + 0.99 x 2 tanh(-18.3 / 2) = -2.16 m/s2; relaxed to T = 0.6 s: s* = 14 m, z = 1.167,
    IIDM -1.08, ACC -0.98 m/s2."""
    parameters = LongitudinalParameters(desired_speed_m_s=20.0)

    def acc(z: float) -> float:
        iidm = 3.0 * (1.0 - z * z)
        return 0.01 * iidm + 0.99 * 2.0 * math.tanh(iidm / 2.0)

    assert idm_acceleration(20.0, [(12.0, 20.0)], parameters) == pytest.approx(acc(32.0 / 12.0), abs=1e-9)
    relaxed = HeadwayRelaxation().update(parameters, 20.0, [(12.0, 20.0)], DT_S)
    assert idm_acceleration(20.0, [(12.0, 20.0)], relaxed) == pytest.approx(acc(14.0 / 12.0), abs=1e-9)
    assert acc(14.0 / 12.0) == pytest.approx(-0.98, abs=0.01) and acc(32.0 / 12.0) == pytest.approx(-2.16, abs=0.01)
