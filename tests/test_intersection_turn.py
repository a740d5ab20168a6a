"""The bundled intersection's left turn in real SUMO runs: at the lowest density of the axis SUMO's own
driver changes into the left-turn pocket and completes the turn, and the junction carries its demand
(networks/README.md, "intersection"; the capacity model: tests/test_capacity.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.experiment.runner import SUMO_PLANNER, RunSpec, run
from cosim.experiment.scenario import load_scenario
from cosim.sumo.capacity import AXIS_VEH_H_LANE
from cosim.sumo.demand import run_without_ego, write_run_inputs

LOWEST = AXIS_VEH_H_LANE[0]  # [veh/h/lane]


@pytest.mark.sumo
def test_sumo_driver_turns_left_from_the_pocket_at_the_lowest_density(tmp_path: Path) -> None:
    result = run(RunSpec("intersection", planner=SUMO_PLANNER, density_veh_h_lane=LOWEST, seed=1), tmp_path)
    summary, steps = result.summary, result.ego_steps
    assert summary["mission_success"] is True
    assert summary["collisions"] == 0
    assert summary["ego_time_loss_s"] < 30.0  # an almost free turn: HCM delay ~8 s at v/c 0.10
    edges = list(dict.fromkeys(edge for edge in steps["edge_id"] if not edge.startswith(":")))
    assert edges == ["west_in", "west_near", "north_out"]
    # it reaches the junction from the pocket (lane 1 of west_near) and leaves into lane 1 of the side road
    near = steps[steps["edge_id"] == "west_near"]
    assert near["lane_index"].iloc[0] == 0 and near["lane_index"].iloc[-1] == 1
    assert steps[steps["edge_id"] == "north_out"]["lane_index"].iloc[0] == 1


@pytest.mark.sumo
def test_no_ego_junction_serves_the_main_road_at_the_top_density(tmp_path: Path) -> None:
    """At 2000 veh/h/lane (left turn at HCM v/c 1.27, SUMO's drivers' 1.85) the main road still inserts its
    demand, nothing is teleported and both approaches keep delivering: the queues are the left turn's and the
    side road's, not a jammed junction (the old crossing delivered almost nothing from 800 veh/h/lane on).
    Measured (seed 1): 37 and 62 of 100 vehicles of west_in and east_in arrive within the 180 s; the
    west_in figure is low because left-turners that reach the queued pocket late stop in the through lane
    until they can change (in free flow about 2/3 arrive: a route is about 790 m, 57 s, long; at 400
    veh/h/lane 13 and 15 of 20)."""
    scenario = load_scenario("intersection")
    inputs = write_run_inputs(scenario.demand_spec(AXIS_VEH_H_LANE[-1], 180.0, 1), tmp_path)
    result = run_without_ego(inputs, 180.0, seed=1)
    demanded = inputs.demand.demanded_per_entry
    assert result.teleports == 0 and result.collisions == 0
    assert result.inserted >= 0.9 * result.demanded
    for entry in ("west_in", "east_in"):
        assert result.arrived_per_entry[entry] >= 0.3 * demanded[entry]
