"""Per-run HDV demand from a density and a seed, speed schedules of special drivers, and a no-ego run.

Demand model (exact counts, random times). For an entry edge with ``lanes`` lanes the number of vehicles is
``round(density_veh_h_lane * lanes * duration_s / 3600)``, exactly, not a Poisson draw; their departure
times are independent uniform draws on ``[begin_s, begin_s + duration_s)`` (the arrival times of a Poisson
process conditioned on its count). On a network with an on-ramp (an entry edge with the parameter
``cosim.role = "ramp"``, or inferred as one, ``cosim.sumo.netbuild.entry_role``) the total ``round(density * mainline entry lanes * duration / 3600)`` is kept and a
share ``ramp_share`` of it enters from the ramp(s), so the section downstream of the merge carries
``density`` per lane. With a per-entry table ``entry_veh_h`` (entry edge -> veh/h, every entry listed) the
count of an entry is ``round(entry_veh_h[entry] * duration_s / 3600)`` and the density is not used. Each vehicle's route is drawn among the routes of its entry (uniformly unless
``exit_weights`` are given); its driver class is allocated exactly from ``class_mix`` (largest remainder)
and shuffled. Times, routes and classes come from three independent random streams of ``seed``, so changing
the class mix does not move any departure time. Same spec -> byte-identical route file.

Insertion: ``departLane="best"``, ``departSpeed="max"`` (the highest safe speed at insertion),
``departPos="base"``; SUMO delays a vehicle that cannot be inserted and keeps it pending, so
"inserted vs demanded" is a measure of its own (DESIGN 7).
"""

from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET
from xml.sax.saxutils import quoteattr
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.data import ROUTES_DIR
from cosim.errors import InputError, SimulationError
from cosim.sumo.constants import LATERAL_RESOLUTION_M, STEP_LENGTH_S, controlled_run_options
from cosim.sumo.netbuild import (DETECTOR_OUTPUT, Entry, NetworkInfo, read_detector_counts,
                                 read_network, write_detectors)

VTYPES_FILE = ROUTES_DIR / "vtypes.add.xml"
HDV_CLASSES: tuple[str, ...] = ("normal", "aggressive", "cautious", "braking", "wide_speed")
DEFAULT_CLASS_MIX: dict[str, float] = {"normal": 0.70, "aggressive": 0.15, "cautious": 0.15}
DEFAULT_RAMP_SHARE = 0.2  # [-] share of the demand entering from the on-ramp(s)
ROUTE_FILE_NAME = "demand.rou.xml"
VTYPES_FILE_NAME = "vtypes.add.xml"
_STREAM_TIMES, _STREAM_ROUTES, _STREAM_CLASSES = 0, 1, 2


@dataclass(frozen=True)
class DemandSpec:
    """Parameters of one run's HDV demand.

    ``network``: bundled name, network folder or ``.net.xml``. ``density_veh_h_lane`` [veh/h/lane],
    ``duration_s`` [s] of the demand period starting at ``begin_s`` [s]. ``ramp_share`` [-]: share of the
    total entering from on-ramps (default 0.2 where the network has one; an error where it has none).
    ``class_mix``: vType id -> share (normalised). ``exit_weights``: exit edge -> weight of routes ending
    there (default: all routes of an entry equally likely). ``entry_veh_h``: entry edge -> flow [veh/h]
    replacing the density (every entry of the network listed, checked by :func:`entry_counts`).
    """

    network: str
    density_veh_h_lane: float
    duration_s: float
    seed: int
    ramp_share: float | None = None
    class_mix: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_CLASS_MIX))
    exit_weights: dict[str, float] = field(default_factory=dict)
    begin_s: float = 0.0
    entry_veh_h: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (self.density_veh_h_lane >= 0.0 and math.isfinite(self.density_veh_h_lane)):
            raise InputError(f"expected a finite density >= 0 veh/h/lane, got {self.density_veh_h_lane}",
                             field="density_veh_h_lane")
        if not (self.duration_s > 0.0 and math.isfinite(self.duration_s)):
            raise InputError(f"expected a duration > 0 s, got {self.duration_s}", field="duration_s")
        if self.begin_s < 0.0:
            raise InputError(f"expected begin_s >= 0 s, got {self.begin_s}", field="begin_s")
        if self.seed < 0:
            raise InputError(f"expected a seed >= 0, got {self.seed}", field="seed")
        if self.ramp_share is not None and not 0.0 <= self.ramp_share < 1.0:
            raise InputError(f"expected 0 <= ramp_share < 1, got {self.ramp_share}", field="ramp_share")
        unknown = sorted(set(self.class_mix) - set(HDV_CLASSES))
        if unknown:
            raise InputError(f"unknown driver class {unknown[0]!r} (expected one of {', '.join(HDV_CLASSES)})",
                             field="class_mix")
        if any(share < 0.0 for share in self.class_mix.values()) or sum(self.class_mix.values()) <= 0.0:
            raise InputError("expected shares >= 0 with a positive sum", field="class_mix")
        if any(weight < 0.0 for weight in self.exit_weights.values()):
            raise InputError("expected weights >= 0", field="exit_weights")
        for edge_id, flow in self.entry_veh_h.items():
            if not (math.isfinite(flow) and flow >= 0.0):
                raise InputError(f"expected a flow >= 0 veh/h, got {flow!r}", field=f"entry_veh_h.{edge_id}")
        if self.entry_veh_h and self.ramp_share is not None:
            raise InputError("give either ramp_share or a per-entry table entry_veh_h, not both", field="ramp_share")


@dataclass(frozen=True)
class Demand:
    """A written demand: the route file and the demanded vehicles per entry edge and per driver class."""

    route_file: Path
    network: NetworkInfo
    demanded_per_entry: dict[str, int]
    demanded_per_class: dict[str, int]

    @property
    def demanded(self) -> int:
        return sum(self.demanded_per_entry.values())


def entry_counts(info: NetworkInfo, spec: DemandSpec) -> dict[str, int]:
    """Demanded vehicles per entry edge (exact, see the module docstring). InputError (field
    ``entry_veh_h.<edge>``) for a table that names an edge that is not an entry, or leaves one out."""
    hours = spec.duration_s / 3600.0
    if spec.entry_veh_h:
        known = [entry.edge_id for entry in info.entries]
        for edge_id in spec.entry_veh_h:
            if edge_id not in known:
                raise InputError(f"{edge_id!r} is not an entry edge of {info.name} (entries: {', '.join(known)})",
                                 field=f"entry_veh_h.{edge_id}")
        missing = [edge_id for edge_id in known if edge_id not in spec.entry_veh_h]
        if missing:
            raise InputError(f"expected a flow [veh/h] for every entry edge; missing {', '.join(missing)}",
                             field=f"entry_veh_h.{missing[0]}")
        return {edge_id: round(spec.entry_veh_h[edge_id] * hours) for edge_id in known}
    ramps = [entry for entry in info.entries if entry.is_ramp]
    mainline = [entry for entry in info.entries if not entry.is_ramp]
    if spec.ramp_share is not None and not ramps:
        raise InputError(f"network {info.name} has no on-ramp entry (edge param cosim.role=ramp, or inferred)",
                         field="ramp_share")
    if not ramps:
        return {entry.edge_id: round(spec.density_veh_h_lane * entry.lanes * hours) for entry in info.entries}
    share = DEFAULT_RAMP_SHARE if spec.ramp_share is None else spec.ramp_share
    total = round(spec.density_veh_h_lane * sum(entry.lanes for entry in mainline) * hours)
    ramp_total = round(share * total)
    counts = _split_by_lanes(ramp_total, ramps)
    counts.update(_split_by_lanes(total - ramp_total, mainline))
    return counts


def _split_by_lanes(total: int, entries: list[Entry]) -> dict[str, int]:
    """Split ``total`` over entries in proportion to their lane counts (largest remainder, exact sum)."""
    return dict(zip((entry.edge_id for entry in entries),
                    _largest_remainder(total, [float(entry.lanes) for entry in entries])))


def _largest_remainder(total: int, weights: list[float]) -> list[int]:
    """Integers proportional to ``weights`` summing exactly to ``total`` (ties broken by position)."""
    if not weights:
        return []
    quotas = [total * weight / sum(weights) for weight in weights]
    counts = [math.floor(quota) for quota in quotas]
    order = sorted(range(len(quotas)), key=lambda i: (-(quotas[i] - counts[i]), i))
    for i in order[: total - sum(counts)]:
        counts[i] += 1
    return counts


def _stream(seed: int, stream: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, stream])))


def generate_demand(spec: DemandSpec, run_dir: str | Path) -> Demand:
    """Write ``run_dir/demand.rou.xml`` for ``spec``; every route of the network is defined in it (id
    ``<entry>_to_<exit>``) so that the ego can be added on one of them."""
    info = read_network(spec.network)
    counts = entry_counts(info, spec)
    times_rng, routes_rng, classes_rng = (_stream(spec.seed, s) for s in
                                          (_STREAM_TIMES, _STREAM_ROUTES, _STREAM_CLASSES))
    unknown_exits = sorted(set(spec.exit_weights) - set(info.exits))
    if unknown_exits:
        raise InputError(f"{unknown_exits[0]!r} is not an exit edge of {info.name} (exits: {', '.join(info.exits)})",
                         field="exit_weights")
    vehicles: list[tuple[float, str, str]] = []  # (depart [s], vehicle id, route id)
    for entry in info.entries:
        count = counts[entry.edge_id]
        routes = info.routes_from(entry.edge_id)
        weights = np.array([spec.exit_weights.get(route.exit, 0.0) if spec.exit_weights else 1.0
                            for route in routes])
        if count == 0:
            continue
        if weights.sum() <= 0.0:
            raise InputError(f"no exit weight > 0 for the routes from {entry.edge_id}", field="exit_weights")
        departs = np.sort(spec.begin_s + spec.duration_s * times_rng.random(count))
        chosen = routes_rng.choice(len(routes), size=count, p=weights / weights.sum())
        vehicles += [(round(float(t), 2), f"{entry.edge_id}.{i}", routes[k].route_id)
                     for i, (t, k) in enumerate(zip(departs, chosen))]
    vehicles.sort()
    names = sorted(spec.class_mix)
    class_counts = _largest_remainder(len(vehicles), [spec.class_mix[name] for name in names])
    classes = np.repeat(np.array(names, dtype=object), class_counts)
    classes = classes[classes_rng.permutation(len(classes))] if len(classes) else classes
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f"<!-- cosim demand for {info.name}: {spec.density_veh_h_lane:g} veh/h/lane over {spec.duration_s:g} s"
             f" from {spec.begin_s:g} s, seed {spec.seed}; vehicles per entry {counts}. -->",
             "<routes>"]
    lines += [f'    <route id={quoteattr(route.route_id)} edges={quoteattr(" ".join(route.edges))}/>'
              for route in info.routes]
    lines += [f'    <vehicle id={quoteattr(vehicle_id)} type={quoteattr(vtype)} route={quoteattr(route_id)} '
              f'depart="{depart:.2f}" departLane="best" departSpeed="max" departPos="base"/>'
              for (depart, vehicle_id, route_id), vtype in zip(vehicles, classes)]
    lines.append("</routes>")
    route_file = Path(run_dir) / ROUTE_FILE_NAME
    route_file.parent.mkdir(parents=True, exist_ok=True)
    route_file.write_text("\n".join(lines) + "\n", encoding="utf-8")
    per_class = {name: int(count) for name, count in zip(names, class_counts)}
    return Demand(route_file, info, counts, per_class)


@dataclass(frozen=True)
class RunInputs:
    """The SUMO input files of one run: generated ones inside ``run_dir``, the network (and a user
    configuration's routes and additionals) where they are. ``demand`` is None for a configuration's own
    demand."""

    run_dir: Path
    net_file: Path
    route_files: tuple[Path, ...]
    additional_files: tuple[Path, ...]
    demand: Demand | None

    def sumo_arguments(self) -> list[str]:
        """``-n``/``-r``/``-a`` arguments; the vTypes file comes first among the additional files."""
        return ["-n", str(self.net_file), "-r", ",".join(str(path) for path in self.route_files),
                "-a", ",".join(str(path) for path in self.additional_files)]

    @property
    def detector_output(self) -> Path:
        return self.run_dir / DETECTOR_OUTPUT


def write_run_inputs(spec: DemandSpec, run_dir: str | Path, vtypes_file: str | Path = VTYPES_FILE) -> RunInputs:
    """Write demand, detectors and a copy of the vTypes into ``run_dir``; return the files."""
    folder = Path(run_dir)
    folder.mkdir(parents=True, exist_ok=True)
    if not Path(vtypes_file).is_file():
        raise InputError("vehicle type file not found", source=str(vtypes_file))
    vtypes = folder / VTYPES_FILE_NAME
    shutil.copyfile(vtypes_file, vtypes)
    demand = generate_demand(spec, folder)
    detectors = write_detectors(demand.network, folder)
    return RunInputs(folder, demand.network.net_file, (demand.route_file,), (vtypes, detectors), demand)


# --- speed schedules of the "braking" and "wide_speed" driver classes -------------------------------------

@dataclass(frozen=True)
class BrakingSchedule:
    """Brake at ``decel_m_s2`` [m/s2] towards ``target_m_s`` [m/s] from ``first_s`` [s] after departure and
    every ``period_s`` [s] after that, for ``window_s`` [s] each time; outside the windows SUMO drives."""

    first_s: float
    period_s: float
    window_s: float
    decel_m_s2: float
    target_m_s: float

    def command(self, since_depart_s: float, speed_m_s: float, step_s: float) -> float | None:
        """Speed [m/s] to command for the next step, or None to leave the vehicle to SUMO. Never faster
        than the current speed while braking."""
        if since_depart_s < self.first_s or (since_depart_s - self.first_s) % self.period_s >= self.window_s:
            return None
        return min(speed_m_s, max(self.target_m_s, speed_m_s - self.decel_m_s2 * step_s))


@dataclass(frozen=True)
class OscillatingSchedule:
    """Speed ``mid + amp * sin(2 pi t / period_s + phase)`` between ``low_m_s`` and ``high_m_s`` [m/s];
    ``t`` [s] counts from the first command, ``phase`` [rad] is chosen to match the speed at that time."""

    low_m_s: float
    high_m_s: float
    period_s: float

    def phase_for(self, speed_m_s: float) -> float:
        """Phase [rad] on the rising half of the wave whose speed equals ``speed_m_s`` (clipped)."""
        mid, amp = (self.high_m_s + self.low_m_s) / 2.0, (self.high_m_s - self.low_m_s) / 2.0
        return math.asin(max(-1.0, min(1.0, (speed_m_s - mid) / amp)))

    def command(self, since_start_s: float, phase_rad: float) -> float:
        """Speed [m/s] of the wave at ``since_start_s`` [s]."""
        mid, amp = (self.high_m_s + self.low_m_s) / 2.0, (self.high_m_s - self.low_m_s) / 2.0
        return mid + amp * math.sin(2.0 * math.pi * since_start_s / self.period_s + phase_rad)


def read_schedules(vtypes_file: str | Path = VTYPES_FILE) -> dict[str, BrakingSchedule | OscillatingSchedule]:
    """vType id -> schedule, from the ``cosim.*`` params of the vTypes in ``vtypes_file``."""
    schedules: dict[str, BrakingSchedule | OscillatingSchedule] = {}
    for vtype in ET.parse(vtypes_file).getroot().iter("vType"):
        params = {p.get("key", ""): p.get("value", "") for p in vtype.iter("param")}
        kind = params.get("cosim.speed_schedule")
        try:
            if kind == "braking":
                schedules[vtype.get("id", "")] = BrakingSchedule(
                    *(float(params[f"cosim.brake_{k}"]) for k in ("first_s", "period_s", "window_s",
                                                                    "decel_m_s2", "target_m_s")))
            elif kind == "wide_speed":
                schedules[vtype.get("id", "")] = OscillatingSchedule(
                    *(float(params[f"cosim.speed_{k}"]) for k in ("low_m_s", "high_m_s", "period_s")))
            elif kind is not None:
                raise InputError(f"unknown cosim.speed_schedule {kind!r} (expected braking or wide_speed)",
                                 source=str(vtypes_file), field=vtype.get("id"))
        except (KeyError, ValueError) as exc:
            raise InputError(f"missing or non-numeric schedule param ({exc})", source=str(vtypes_file),
                             field=vtype.get("id")) from None
    return schedules


class SpeedScheduler:
    """Applies the vType speed schedules each step. Call :meth:`step` once after every ``simulationStep()``
    with the libsumo (or traci) module; it commands ``vehicle.setSpeed`` (speed mode stays SUMO's default,
    so safe speed and accel/decel limits hold) and releases a vehicle with ``setSpeed(id, -1)``."""

    def __init__(self, vtypes_file: str | Path = VTYPES_FILE, step_s: float = STEP_LENGTH_S) -> None:
        self.schedules = read_schedules(vtypes_file)
        self.step_s = step_s
        self._tracked: dict[str, list[Any]] = {}  # id -> [schedule, start time [s], phase [rad], commanded]

    def step(self, sumo: Any) -> int:
        """Command scheduled vehicles for the next step; returns how many were commanded."""
        now = sumo.simulation.getTime()
        for vehicle_id in sumo.simulation.getArrivedIDList():
            self._tracked.pop(vehicle_id, None)
        for vehicle_id in sumo.simulation.getDepartedIDList():
            schedule = self.schedules.get(sumo.vehicle.getTypeID(vehicle_id))
            if schedule is not None:
                phase = schedule.phase_for(sumo.vehicle.getSpeed(vehicle_id)) \
                    if isinstance(schedule, OscillatingSchedule) else 0.0
                self._tracked[vehicle_id] = [schedule, now, phase, False]
        if not self._tracked:
            return 0
        running = set(sumo.vehicle.getIDList())
        commanded = 0
        for vehicle_id, state in self._tracked.items():
            if vehicle_id not in running:
                continue
            schedule, start, phase, was_commanded = state
            if isinstance(schedule, OscillatingSchedule):
                speed = schedule.command(now - start + self.step_s, phase)
            else:
                speed = schedule.command(now - start, sumo.vehicle.getSpeed(vehicle_id), self.step_s)
            if speed is not None:
                sumo.vehicle.setSpeed(vehicle_id, speed)
                commanded += 1
            elif was_commanded:
                sumo.vehicle.setSpeed(vehicle_id, -1.0)
            state[3] = speed is not None
        return commanded


# --- a run without ego ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class NoEgoResult:
    """Counts of a SUMO run with HDVs only. ``running``: in the network at the end; ``pending``: demanded
    but not yet inserted; ``detector_counts``: vehicles per E1 loop id over the run; ``arrived_per_entry``:
    arrived vehicles by the entry edge they came from (from the vehicle id ``<entry>.<index>``)."""

    demanded: int
    inserted: int
    arrived: int
    running: int
    pending: int
    teleports: int
    collisions: int
    detector_counts: dict[str, int]
    arrived_per_entry: dict[str, int]

    @property
    def detector_total(self) -> int:
        return sum(self.detector_counts.values())


def run_without_ego(inputs: RunInputs, duration_s: float, *, seed: int = 0, step_length_s: float = STEP_LENGTH_S,
                    lateral_resolution_m: float | None = LATERAL_RESOLUTION_M) -> NoEgoResult:
    """Simulate ``duration_s`` [s] of the run's HDV demand with libsumo (same options as controlled runs)."""
    import libsumo

    options = controlled_run_options(step_length_s=step_length_s, lateral_resolution_m=lateral_resolution_m,
                                     seed=seed)
    scheduler = SpeedScheduler(inputs.additional_files[0], step_length_s)
    inserted = teleports = 0
    arrived_per_entry = {entry: 0 for entry in (inputs.demand.demanded_per_entry if inputs.demand else {})}
    collision_pairs: set[tuple[str, str]] = set()
    try:
        libsumo.start(["sumo", *inputs.sumo_arguments(), *options, "--end", repr(float(duration_s))])
    except Exception as exc:  # libsumo raises its own TraCIException or a RuntimeError
        raise SimulationError(f"SUMO did not start for {inputs.run_dir}: {exc}") from None
    try:
        for _ in range(round(duration_s / step_length_s)):
            libsumo.simulationStep()
            inserted += libsumo.simulation.getDepartedNumber()
            for vehicle_id in libsumo.simulation.getArrivedIDList():
                entry = vehicle_id.rsplit(".", 1)[0]
                arrived_per_entry[entry] = arrived_per_entry.get(entry, 0) + 1
            teleports += libsumo.simulation.getStartingTeleportNumber()
            collision_pairs.update((c.collider, c.victim) for c in libsumo.simulation.getCollisions())
            scheduler.step(libsumo)
        running = libsumo.vehicle.getIDCount()
    except Exception as exc:
        raise SimulationError(f"SUMO failed in {inputs.run_dir}: {exc}") from None
    finally:
        libsumo.close()
    demanded = inputs.demand.demanded if inputs.demand is not None else inserted
    return NoEgoResult(demanded, inserted, sum(arrived_per_entry.values()), running,
                       demanded - inserted, teleports, len(collision_pairs),
                       read_detector_counts(inputs.detector_output), arrived_per_entry)
