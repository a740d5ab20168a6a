"""Left-turn capacity of the bundled intersection from the opposing flow (HCM gap acceptance), and SUMO's.

The ego's movement on ``intersection`` is the main-road left turn from the pocket (lane 1 of ``west_near``)
onto the side road, yielding to the oncoming main-road traffic (``east_in``). Its potential capacity is the
Highway Capacity Manual's two-way-stop-controlled (TWSC) gap-acceptance model (Harders / Siegloch form,
HCM 2010 chapter 19, HCM 6th and 7th editions chapter 20, "potential capacity"):

    c = v_c exp(-v_c t_c / 3600) / (1 - exp(-v_c t_f / 3600))      [veh/h],   c -> 3600 / t_f as v_c -> 0

with ``v_c`` the conflicting flow [veh/h], ``t_c`` the critical headway [s] and ``t_f`` the follow-up
headway [s]. For a left turn from the major street the HCM base values are t_c = 4.1 s and t_f = 2.2 s on a
two-lane or four-lane major street (HCM 2010 Exhibit 19-10; HCM 6th ed. Exhibits 20-11 and 20-12), with no
heavy vehicles and no grade (our vehicle types are all passenger cars, the network is flat). The
conflicting flow of a major-street left turn is the opposing through plus the opposing right-turn flow
(HCM: v_c = v_o,through + v_o,right); the opposing left turns are no foes. The left turn has its own lane
(the pocket), so its movement capacity is its potential capacity (a rank-2 movement, no impedance).

On the bundled network (``scenarios/intersection.toml``): each main-road approach (one lane) carries the
density ``D`` [veh/h/lane]; the demand generator draws every vehicle's exit uniformly among the 3 exits of
its entry (:mod:`cosim.sumo.demand`), so the opposing approach sends 1/3 straight, 1/3 right and 1/3 left:
``v_c = 2 D / 3`` and the left-turn demand of the ego's approach is ``D / 3``. :func:`left_turn_table`
derives these shares from the scenario and the network instead of assuming them.

SUMO's own drivers accept gaps by their junction model, not by the HCM: :func:`measure_left_turn_capacity`
measures the discharge of a saturated left-turn pocket against a given opposing flow (``python -m
cosim.sumo.capacity --measure``); networks/README.md lists both.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from dataclasses import dataclass
from typing import Sequence

from cosim.errors import InputError

CRITICAL_HEADWAY_MAJOR_LEFT_S = 4.1   # [s] HCM base critical headway t_c, left turn from the major street
FOLLOW_UP_HEADWAY_MAJOR_LEFT_S = 2.2  # [s] HCM base follow-up headway t_f, left turn from the major street
AXIS_VEH_H_LANE: tuple[float, ...] = (400.0, 800.0, 1200.0, 1600.0, 2000.0)  # the study's density axis

# The bundled intersection's movements (networks/intersection): the ego's left turn and its opposing approach.
EGO_ENTRY = "west_in"
EGO_EXIT = "north_out"
OPPOSING_ENTRY = "east_in"
OPPOSING_CONFLICTING_EXITS = ("west_out", "north_out")  # opposing through and opposing right turn (HCM v_c)


def potential_capacity(conflicting_veh_h: float, critical_headway_s: float = CRITICAL_HEADWAY_MAJOR_LEFT_S,
                       follow_up_headway_s: float = FOLLOW_UP_HEADWAY_MAJOR_LEFT_S) -> float:
    """HCM TWSC potential capacity [veh/h] of a movement facing ``conflicting_veh_h`` [veh/h] (module
    docstring); ``3600 / follow_up_headway_s`` without conflicting flow."""
    if not (math.isfinite(conflicting_veh_h) and conflicting_veh_h >= 0.0):
        raise InputError(f"expected a conflicting flow >= 0 veh/h, got {conflicting_veh_h!r}", field="conflicting_veh_h")
    if not (critical_headway_s > 0.0 and follow_up_headway_s > 0.0):
        raise InputError("expected headways > 0 s", field="critical_headway_s")
    if conflicting_veh_h == 0.0:
        return 3600.0 / follow_up_headway_s
    rate = conflicting_veh_h / 3600.0  # [veh/s]
    return conflicting_veh_h * math.exp(-rate * critical_headway_s) / -math.expm1(-rate * follow_up_headway_s)


def control_delay_s(demand_veh_h: float, capacity_veh_h: float, period_h: float = 0.25) -> float:
    """HCM TWSC control delay [s/veh] of a movement (the HCM's TWSC control-delay equation):
    ``3600/c + 900 T [(x - 1) + sqrt((x - 1)^2 + (3600/c) x / (450 T))] + 5`` with ``x = v/c`` and the
    analysis period ``T`` [h] (0.25 h: the HCM's 15 minutes)."""
    if not (capacity_veh_h > 0.0 and demand_veh_h >= 0.0 and period_h > 0.0):
        raise InputError("expected capacity > 0, demand >= 0 and a period > 0", field="capacity_veh_h")
    x = demand_veh_h / capacity_veh_h
    service = 3600.0 / capacity_veh_h
    return service + 900.0 * period_h * ((x - 1.0) + math.sqrt((x - 1.0) ** 2 + service * x / (450.0 * period_h))) + 5.0


@dataclass(frozen=True)
class LeftTurnRow:
    """The ego's left turn at one density: ``opposing_veh_h`` (the opposing approach's flow), ``conflicting_veh_h``
    (HCM v_c), ``demand_veh_h`` (the left-turn flow of the ego's approach), ``capacity_veh_h`` (HCM potential
    capacity), ``degree_of_saturation`` (demand / capacity) and ``delay_s`` (HCM control delay, 15 min)."""

    density_veh_h_lane: float
    opposing_veh_h: float
    conflicting_veh_h: float
    demand_veh_h: float
    capacity_veh_h: float

    @property
    def degree_of_saturation(self) -> float:
        return self.demand_veh_h / self.capacity_veh_h

    @property
    def delay_s(self) -> float:
        return control_delay_s(self.demand_veh_h, self.capacity_veh_h)


def route_shares(network: str, entry: str) -> dict[str, float]:
    """Exit edge -> share of an entry's vehicles, as :func:`cosim.sumo.demand.generate_demand` draws them
    without exit weights (uniformly among the entry's routes)."""
    from cosim.sumo.netbuild import read_network

    routes = read_network(network).routes_from(entry)
    if not routes:
        raise InputError(f"no route starts on {entry!r}", field="entry")
    return {route.exit: 1.0 / len(routes) for route in routes}


def left_turn_table(densities: Sequence[float] = AXIS_VEH_H_LANE, scenario: str = "intersection") -> list[LeftTurnRow]:
    """The ego's left turn at each density of ``scenario`` (default the bundled one): flows from its
    ``[demand.entry_veh_h]`` scaled to the density, turning shares from the demand generator's rule."""
    from cosim.experiment.scenario import load_scenario

    loaded = load_scenario(scenario)
    network = str(loaded.network)
    ego_shares, opposing_shares = route_shares(network, EGO_ENTRY), route_shares(network, OPPOSING_ENTRY)
    rows = []
    for density in densities:
        flows = loaded.demand_spec(density, 3600.0, 0).entry_veh_h
        if not flows:
            raise InputError("expected a [demand.entry_veh_h] table", source=str(loaded.source), field="demand")
        opposing = flows[OPPOSING_ENTRY]
        conflicting = opposing * sum(opposing_shares.get(edge, 0.0) for edge in OPPOSING_CONFLICTING_EXITS)
        rows.append(LeftTurnRow(density, opposing, conflicting, flows[EGO_ENTRY] * ego_shares[EGO_EXIT],
                                potential_capacity(conflicting)))
    return rows


def measure_left_turn_capacity(conflicting_veh_h: float, seed: int, *, duration_s: float = 300.0,
                               measure_from_s: float = 80.0, left_demand_veh_h: float = 1400.0) -> float:
    """SUMO's left-turn capacity [veh/h] on the bundled intersection against ``conflicting_veh_h`` [veh/h]:
    every ``west_in`` vehicle turns left (demand ``left_demand_veh_h``, far above capacity, so the pocket
    stays queued), the opposing ``east_in`` flow goes half straight, half right (the composition of the
    scenario's v_c, 1/3 + 1/3 of the approach), the side road is empty. Returns the left turners entering
    ``north_out`` per hour after ``measure_from_s`` [s]. Same options as a controlled run (sublane model)."""
    import libsumo

    from cosim.sumo.constants import controlled_run_options
    from cosim.sumo.demand import DemandSpec, write_run_inputs

    spec = DemandSpec("intersection", 0.0, duration_s, seed,
                      entry_veh_h={EGO_ENTRY: left_demand_veh_h, OPPOSING_ENTRY: conflicting_veh_h,
                                   "north_in": 0.0, "south_in": 0.0},
                      exit_weights={EGO_EXIT: 1.0, "west_out": 1.0})
    with tempfile.TemporaryDirectory() as folder:
        inputs = write_run_inputs(spec, folder)
        libsumo.start(["sumo", *inputs.sumo_arguments(), *controlled_run_options(seed=seed),
                       "--end", repr(float(duration_s))])
        try:
            seen: set[str] = set()
            turned = 0
            while libsumo.simulation.getTime() < duration_s - 1e-6:
                libsumo.simulationStep()
                on_exit = set(libsumo.edge.getLastStepVehicleIDs(EGO_EXIT))
                if libsumo.simulation.getTime() > measure_from_s:
                    turned += sum(1 for vehicle in on_exit - seen if vehicle.startswith(EGO_ENTRY + "."))
                seen |= on_exit
        finally:
            libsumo.close()
    return turned * 3600.0 / (duration_s - measure_from_s)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cosim.sumo.capacity", description=__doc__.split("\n")[0])
    parser.add_argument("--densities", default=",".join(f"{d:g}" for d in AXIS_VEH_H_LANE),
                        help="densities [veh/h/lane], comma-separated")
    parser.add_argument("--measure", type=int, default=0, metavar="SEEDS",
                        help="also measure SUMO's left-turn capacity at each v_c over this many seeds (slow)")
    args = parser.parse_args(argv)
    rows = left_turn_table([float(d) for d in args.densities.split(",")])
    header = "| density [veh/h/lane] | opposing [veh/h] | v_c [veh/h] | left-turn demand [veh/h] | HCM capacity [veh/h] | v/c | HCM delay [s] |"
    if args.measure:
        header += " SUMO capacity [veh/h] (seeds) | v/c SUMO |"
    print(header)
    print("|" + "---|" * header.count(" |"))
    for row in rows:
        line = (f"| {row.density_veh_h_lane:g} | {row.opposing_veh_h:.0f} | {row.conflicting_veh_h:.0f} | "
                f"{row.demand_veh_h:.0f} | {row.capacity_veh_h:.0f} | {row.degree_of_saturation:.2f} | {row.delay_s:.0f} |")
        if args.measure:
            measured = [measure_left_turn_capacity(row.conflicting_veh_h, seed) for seed in range(1, args.measure + 1)]
            mean = sum(measured) / len(measured)
            line += f" {mean:.0f} ({', '.join(f'{m:.0f}' for m in measured)}) | {row.demand_veh_h / mean:.2f} |"
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
