"""The left-turn capacity model of the bundled intersection (cosim.sumo.capacity): the HCM closed form, its
limits, and the table the density axis is chosen by."""

from __future__ import annotations

import math

import pytest

from cosim.errors import InputError
from cosim.sumo.capacity import (AXIS_VEH_H_LANE, CRITICAL_HEADWAY_MAJOR_LEFT_S, FOLLOW_UP_HEADWAY_MAJOR_LEFT_S,
                                 control_delay_s, left_turn_table, potential_capacity, route_shares)


def test_hcm_base_headways_of_a_major_street_left_turn() -> None:
    assert (CRITICAL_HEADWAY_MAJOR_LEFT_S, FOLLOW_UP_HEADWAY_MAJOR_LEFT_S) == (4.1, 2.2)


@pytest.mark.parametrize("v_c, expected", [
    # v_c = 900 veh/h = 0.25 veh/s: c = 900 e^{-1.025} / (1 - e^{-0.55})
    (900.0, 900.0 * math.exp(-1.025) / (1.0 - math.exp(-0.55))),
    # v_c = 1800 veh/h = 0.5 veh/s: c = 1800 e^{-2.05} / (1 - e^{-1.1})
    (1800.0, 1800.0 * math.exp(-2.05) / (1.0 - math.exp(-1.1))),
])
def test_potential_capacity_closed_form(v_c: float, expected: float) -> None:
    assert potential_capacity(v_c) == pytest.approx(expected, rel=1e-12)


def test_potential_capacity_numbers_by_hand() -> None:
    # 900 veh/h: 900 x 0.358796 / 0.423050 = 763.3 veh/h; 1800 veh/h: 1800 x 0.128735 / 0.667129 = 347.3 veh/h
    assert potential_capacity(900.0) == pytest.approx(763.3, abs=0.1)
    assert potential_capacity(1800.0) == pytest.approx(347.3, abs=0.1)


def test_potential_capacity_limits_and_monotonicity() -> None:
    assert potential_capacity(0.0) == pytest.approx(3600.0 / 2.2)
    assert potential_capacity(1e-6) == pytest.approx(3600.0 / 2.2, rel=1e-6)  # continuous at v_c = 0
    flows = [0.0, 100.0, 400.0, 800.0, 1600.0, 3200.0]
    capacities = [potential_capacity(v) for v in flows]
    assert all(a > b for a, b in zip(capacities, capacities[1:]))
    # longer headways, less capacity
    assert potential_capacity(800.0, 6.0, 3.0) < potential_capacity(800.0)
    with pytest.raises(InputError):
        potential_capacity(-1.0)


def test_control_delay_closed_form() -> None:
    # x = 1 exactly: d = 3600/c + 900 T sqrt((3600/c) / (450 T)) + 5; c = 600, T = 0.25: 6 + 225 sqrt(6/112.5) + 5
    assert control_delay_s(600.0, 600.0) == pytest.approx(6.0 + 225.0 * math.sqrt(6.0 / 112.5) + 5.0)
    assert control_delay_s(0.0, 600.0) == pytest.approx(6.0 + 5.0)  # no queue: service time + 5 s


def test_demand_draws_exits_uniformly_so_the_opposing_conflict_is_two_thirds() -> None:
    shares = route_shares("intersection", "east_in")
    assert shares == pytest.approx({"west_out": 1 / 3, "north_out": 1 / 3, "south_out": 1 / 3})


def test_the_density_axis_spans_free_to_saturated_left_turn_flow() -> None:
    rows = left_turn_table()
    assert [row.density_veh_h_lane for row in rows] == list(AXIS_VEH_H_LANE)
    for row in rows:
        assert row.opposing_veh_h == pytest.approx(row.density_veh_h_lane)  # one main-road lane per direction
        assert row.conflicting_veh_h == pytest.approx(2.0 * row.density_veh_h_lane / 3.0)
        assert row.demand_veh_h == pytest.approx(row.density_veh_h_lane / 3.0)
        assert row.capacity_veh_h == pytest.approx(potential_capacity(row.conflicting_veh_h))
    saturation = [row.degree_of_saturation for row in rows]
    assert all(a < b for a, b in zip(saturation, saturation[1:]))
    assert saturation[0] < 0.2    # well below capacity at the lowest density
    assert 0.7 < saturation[-2] < 1.0 < saturation[-1] < 1.5  # near capacity at 1600, just over at 2000
