"""Scenario files: a network, its HDV demand, the ego's route and mission, and the controller settings.

A scenario is a TOML file (``scenarios/<name>.toml`` for the bundled ones) loaded into the frozen
dataclasses below; unknown keys and wrong types are errors naming the file and the field
(:func:`cosim.config.load_dataclass`). Paths in the file are relative to the file's folder; ``network``
is a ``.net.xml``, a ``.sumocfg`` (its routes become the HDV demand, see ``[demand]``) or a bundled network
(``ramp``, ``highway``, ``intersection``). Tables:

* ``[run]``: ``duration_s`` [s] (simulated time; demand covers all of it), ``warmup_s`` [s] (traffic
  fills the network; throughput counts from here), ``density_veh_h_lane`` (default density), step and
  sublane settings;
* ``[demand]``: ``source`` = ``generated`` (by density: ramp share and driver-class mix,
  ``cosim.sumo.demand.DemandSpec``) or ``sumocfg`` (the configuration's own routes, times ``scale``);
  ``[demand.entry_veh_h]``: entry edge -> flow [veh/h] at the scenario's ``run.density_veh_h_lane``
  (every entry listed); a run at another density scales every flow by density / that density;
* ``[ego]``: route (edge ids), departure time/lane/position/speed, SUMO vType;
* ``[mission]``: ``kind`` = ``merge`` (``edge``), ``lane`` (``edge``, ``lane``), ``overtake`` (``leader``,
  ``trigger_gap_m``, ``return_gap_m``), ``cross`` (``exit_edge``), see :mod:`cosim.control.mission`, or
  ``lanes`` (``[mission.lanes]``: route edge -> lane indices to drive it in, in route order), see
  :mod:`cosim.control.lane_sequence`;
* ``[[vehicles]]``: scripted vehicles inserted with the ego (e.g. the slow leader to overtake);
* ``[controller]``: :class:`cosim.control.ControllerParameters` overrides, including ``[controller.planner]``
  (:class:`cosim.planning.PlannerParameters`) and ``[controller.longitudinal]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from cosim.config import load_dataclass, read_toml
from cosim.control import ControllerParameters, CrossMission, LaneMission, MergeMission, Mission, OvertakeMission
from cosim.control.lane_sequence import LaneSequenceMission
from cosim.data import SCENARIOS_DIR
from cosim.errors import InputError
from cosim.sumo.constants import LATERAL_RESOLUTION_M, STEP_LENGTH_S
from cosim.sumo.demand import DEFAULT_CLASS_MIX, DemandSpec
from cosim.sumo.netbuild import BUNDLED_NETWORKS, load_net, net_file
from cosim.sumo.sumocfg import SumoConfig, parse_xml, read_sumocfg

SCENARIO_DIR = SCENARIOS_DIR
BUNDLED_SCENARIOS: tuple[str, ...] = ("ramp", "highway", "intersection")
EGO_ID = "ego"


def _require_positive(owner: object, *names: str) -> None:
    for name in names:
        value = getattr(owner, name)
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"expected a positive number, got {value!r}", field=name)


@dataclass(frozen=True)
class RunSettings:
    duration_s: float = 150.0              # [s] simulated time
    warmup_s: float = 60.0                 # [s] before this, traffic fills the network (not measured)
    density_veh_h_lane: float = 1000.0     # [veh/h/lane] default HDV density
    step_length_s: float = STEP_LENGTH_S   # [s]
    lateral_resolution_m: float = LATERAL_RESOLUTION_M  # [m] sublane width (DESIGN 4)
    ego_insert_timeout_s: float = 30.0     # [s] how long a blocked ego entry may wait
    fcd: bool = False                      # write SUMO's FCD output for the ego and its neighbourhood

    def __post_init__(self) -> None:
        _require_positive(self, "duration_s", "step_length_s", "lateral_resolution_m", "ego_insert_timeout_s")
        if not 0.0 <= self.warmup_s < self.duration_s:
            raise InputError(f"expected 0 <= warmup_s < duration_s ({self.duration_s}), got {self.warmup_s}",
                             field="warmup_s")
        if not (math.isfinite(self.density_veh_h_lane) and self.density_veh_h_lane >= 0):
            raise InputError(f"expected a density >= 0 veh/h/lane, got {self.density_veh_h_lane}",
                             field="density_veh_h_lane")


@dataclass(frozen=True)
class DemandSettings:
    source: Literal["generated", "sumocfg"] | None = None  # None: "sumocfg" when the network is a .sumocfg
    ramp_share: float | None = None        # [-] share of the demand entering from on-ramps (None: default)
    class_mix: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_CLASS_MIX))
    scale: float = 1.0                     # [-] "sumocfg" demand: SUMO's --scale of the configuration's routes
    entry_veh_h: dict[str, float] = field(default_factory=dict)  # [veh/h] per entry edge at run.density

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise InputError(f"expected a positive scale, got {self.scale}", field="demand.scale")
        for edge_id, flow in self.entry_veh_h.items():
            if not flow >= 0.0:
                raise InputError(f"expected a flow >= 0 veh/h, got {flow!r}", field=f"demand.entry_veh_h.{edge_id}")
        if self.entry_veh_h and self.ramp_share is not None:
            raise InputError("give either ramp_share or a per-entry table entry_veh_h, not both",
                             field="demand.ramp_share")


@dataclass(frozen=True)
class VehicleSettings:
    """A vehicle inserted by the scenario at the ego's departure (the ego itself, or a scripted one)."""

    route: tuple[str, ...]
    id: str = EGO_ID
    type: str = "ego"
    depart_lane: int = 0
    depart_pos_m: float = 0.0              # [m] front bumper on the first edge
    depart_speed_m_s: float = 20.0         # [m/s]
    max_speed_m_s: float | None = None     # [m/s] scripted vehicles: cap on their speed
    keep_lane: bool = False                # scripted vehicles: never change lanes

    def __post_init__(self) -> None:
        if not self.route:
            raise InputError("expected at least one edge", field="route")
        if self.depart_lane < 0 or self.depart_pos_m < 0 or self.depart_speed_m_s < 0:
            raise InputError("expected depart_lane, depart_pos_m and depart_speed_m_s >= 0", field="depart")


@dataclass(frozen=True)
class MissionSettings:
    kind: Literal["merge", "lane", "overtake", "cross", "lanes"]
    edge: str | None = None                # merge, lane
    lane: int = 0                          # lane
    leader: str = ""                       # overtake
    trigger_gap_m: float = 60.0            # [m] overtake
    return_gap_m: float = 15.0             # [m] overtake
    exit_edge: str = ""                    # cross
    lanes: dict[str, tuple[int, ...]] = field(default_factory=dict)  # lanes: edge id -> lane indices

    def build(self, ego_id: str) -> Mission:
        """A fresh mission object (missions keep per-run state)."""
        if self.kind == "merge":
            return MergeMission(ego_id, edge_id=self.edge or "")
        if self.kind == "lane":
            return LaneMission(ego_id, target_lane_index=self.lane, edge_id=self.edge)
        if self.kind == "lanes":
            return LaneSequenceMission(ego_id, lanes=tuple(self.lanes.items()))
        if self.kind == "overtake":
            return OvertakeMission(ego_id, leader_id=self.leader, trigger_gap_m=self.trigger_gap_m,
                                   return_gap_m=self.return_gap_m)
        return CrossMission(ego_id, exit_edge_id=self.exit_edge)

    def __post_init__(self) -> None:
        needed = {"merge": ("edge",), "lane": (), "overtake": ("leader",), "cross": ("exit_edge",),
                  "lanes": ("lanes",)}
        for name in needed[self.kind]:
            if not getattr(self, name):
                raise InputError(f"mission kind {self.kind!r} needs {name!r}", field=f"mission.{name}")


@dataclass(frozen=True)
class ScenarioFile:
    """The file's tables as written (paths unresolved)."""

    network: str
    ego: VehicleSettings
    mission: MissionSettings
    name: str = ""
    description: str = ""
    run: RunSettings = field(default_factory=RunSettings)
    demand: DemandSettings = field(default_factory=DemandSettings)
    vehicles: tuple[VehicleSettings, ...] = ()
    controller: ControllerParameters = field(default_factory=ControllerParameters)


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario: the file's settings with the network resolved."""

    name: str
    source: Path
    network: str | Path                    # a bundled network name or a .net.xml path
    settings: ScenarioFile
    sumo_config: SumoConfig | None = None  # when the file's network is a .sumocfg

    @property
    def demand_source(self) -> str:
        """Where the HDV demand comes from: "generated" (by density) or "sumocfg" (the routes of the config)."""
        return self.settings.demand.source or ("sumocfg" if self.sumo_config is not None else "generated")

    @property
    def vehicles(self) -> tuple[VehicleSettings, ...]:
        return (self.settings.ego, *self.settings.vehicles)

    def demand_spec(self, density_veh_h_lane: float, duration_s: float, seed: int) -> DemandSpec:
        """The generated HDV demand of a run at ``density_veh_h_lane`` [veh/h/lane] over ``duration_s`` [s]:
        the ``[demand]`` table's ramp share and class mix, and its per-entry flows [veh/h] scaled by the
        density over the scenario's ``run.density_veh_h_lane`` (unscaled when that is 0)."""
        demand, reference = self.settings.demand, self.settings.run.density_veh_h_lane
        factor = density_veh_h_lane / reference if reference > 0 else 1.0
        return DemandSpec(str(self.network), density_veh_h_lane, duration_s, seed, ramp_share=demand.ramp_share,
                          class_mix=demand.class_mix,
                          entry_veh_h={edge: flow * factor for edge, flow in demand.entry_veh_h.items()})


def scenario_path(name_or_path: str | Path) -> Path:
    """A bundled scenario name -> ``scenarios/<name>.toml``; anything else is a path to a TOML file."""
    text = str(name_or_path)
    if text in BUNDLED_SCENARIOS:
        return SCENARIO_DIR / f"{text}.toml"
    path = Path(text)
    if path.suffix != ".toml":
        raise InputError(f"unknown scenario (expected one of {', '.join(BUNDLED_SCENARIOS)} or a .toml file)",
                         source=text)
    if not path.is_file():
        raise InputError("scenario file not found", source=text)
    return path


def check_routes(network: str | Path, settings: ScenarioFile, *, source: str) -> None:
    """Every scenario vehicle's route uses edges of the network, consecutive edges connected, and its
    depart lane exists on its first edge (InputError otherwise), before SUMO starts."""
    net = load_net(network)  # a file that does not parse, is not a network or sumolib cannot read: InputError
    for index, vehicle in enumerate((settings.ego, *settings.vehicles)):
        where = "ego.route" if index == 0 else f"vehicles[{index - 1}].route"
        edges = []
        for edge_id in vehicle.route:
            if not net.hasEdge(edge_id):
                raise InputError(f"edge {edge_id!r} is not in the network {net_file(network).name}",
                                 source=source, field=where)
            edges.append(net.getEdge(edge_id))
        for before, after in zip(edges, edges[1:]):
            if after not in before.getOutgoing():
                raise InputError(f"edge {after.getID()!r} does not follow {before.getID()!r} in the network",
                                 source=source, field=where)
        if vehicle.depart_lane >= edges[0].getLaneNumber():
            raise InputError(f"edge {edges[0].getID()!r} has lanes 0..{edges[0].getLaneNumber() - 1}, got "
                             f"{vehicle.depart_lane}", source=source, field=where.replace("route", "depart_lane"))


def read_scenario_file(path: Path) -> ScenarioFile:
    """The file's tables, type-checked, with no check against the network (InputError names the field)."""
    return load_dataclass(ScenarioFile, read_toml(path), source=str(path))


def named_network_file(settings: ScenarioFile, path: Path) -> Path:
    """The file the scenario's ``network`` names: a bundled network's ``.net.xml``, else the path relative to
    the scenario file's folder (a ``.net.xml`` or ``.sumocfg``; not checked here)."""
    if settings.network in BUNDLED_NETWORKS:
        return net_file(settings.network)
    return (path.parent / settings.network).resolve()


_TOP_LEVEL_KEY = r"^(?P<key>name|network)\s*=.*$"


def write_derived_scenario(name_or_path: str | Path, target: str | Path, *, network: Path, name: str) -> Path:
    """Write a copy of a scenario file to ``target`` with its ``network`` replaced by the absolute path of
    ``network`` (a ``.net.xml``) and its ``name`` by ``name`` (a network variant of a sweep); every other line
    is kept as written. The copy is read back: its settings equal the original's but for those two keys."""
    import json
    import re
    from dataclasses import replace as replaced

    source = scenario_path(name_or_path)
    original = read_scenario_file(source)
    text = source.read_text(encoding="utf-8")
    first_table = re.search(r"(?m)^\s*\[", text)
    head, rest = (text[:first_table.start()], text[first_table.start():]) if first_table else (text, "")
    values = {"name": json.dumps(name), "network": json.dumps(str(Path(network).resolve()))}
    seen = set()

    def substitute(match: re.Match) -> str:
        seen.add(match.group("key"))
        return f"{match.group('key')} = {values[match.group('key')]}"

    head = re.sub(_TOP_LEVEL_KEY, substitute, head, flags=re.MULTILINE)
    missing = "".join(f"{key} = {values[key]}\n" for key in ("name", "network") if key not in seen)
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(f"# Derived by cosim from {source} (network variant of a sweep)\n{missing}{head}{rest}",
                      encoding="utf-8")
    derived = read_scenario_file(target)
    if replaced(derived, name=original.name, network=original.network) != original:
        raise InputError("could not derive a network variant of the scenario (its top-level keys are not one per "
                         "line)", source=str(source))
    return target


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario (see the module docstring); InputError names the file and field."""
    path = scenario_path(name_or_path)
    settings = read_scenario_file(path)
    sumo_config = None
    if settings.network in BUNDLED_NETWORKS:
        network: str | Path = settings.network
    else:
        network = named_network_file(settings, path)
        if not network.is_file():
            raise InputError(f"network file {network} not found", source=str(path), field="network")
        if network.suffix == ".sumocfg":
            sumo_config = read_sumocfg(network)
            for routes in sumo_config.route_files:  # a route file that does not parse: bad input, now
                parse_xml(routes)
            network = sumo_config.net_file
        elif not network.name.endswith(".net.xml"):
            raise InputError(f"expected a .net.xml or .sumocfg file, got {network.name}", source=str(path),
                             field="network")
    if settings.demand.source == "sumocfg" and sumo_config is None:
        raise InputError("demand source 'sumocfg' needs network = a .sumocfg file", source=str(path),
                         field="demand.source")
    ids = [vehicle.id for vehicle in (settings.ego, *settings.vehicles)]
    if len(set(ids)) != len(ids):
        raise InputError(f"vehicle ids must be unique, got {ids}", source=str(path), field="vehicles")
    if settings.mission.kind == "overtake" and settings.mission.leader not in ids:
        raise InputError(f"leader {settings.mission.leader!r} is not a scripted vehicle of the scenario",
                         source=str(path), field="mission.leader")
    check_routes(network, settings, source=str(path))
    if settings.mission.kind == "lanes":
        route = list(settings.ego.route)
        positions = []
        for edge_id in settings.mission.lanes:
            if edge_id not in route:
                raise InputError(f"edge {edge_id!r} is not on the ego's route {route}", source=str(path),
                                 field=f"mission.lanes.{edge_id}")
            positions.append(route.index(edge_id))
        if positions != sorted(positions):
            raise InputError(f"expected the edges in route order {route}, got {list(settings.mission.lanes)}",
                             source=str(path), field="mission.lanes")
    scenario = Scenario(settings.name or path.stem, path, network, settings, sumo_config)
    if settings.demand.entry_veh_h:
        check_entry_table(scenario)
    return scenario


def check_entry_table(scenario: Scenario) -> dict[str, int]:
    """Vehicles per hour and entry of the scenario's ``[demand.entry_veh_h]`` at its own density; InputError
    naming the file and ``demand.entry_veh_h.<edge>`` for an edge that is not an entry or a missing entry."""
    from cosim.sumo.demand import entry_counts
    from cosim.sumo.netbuild import read_network

    try:
        return entry_counts(read_network(scenario.network),
                            scenario.demand_spec(scenario.settings.run.density_veh_h_lane, 3600.0, 0))
    except InputError as exc:
        raise InputError(exc.message, source=str(scenario.source), field=f"demand.{exc.field}") from None


__all__ = ["BUNDLED_SCENARIOS", "EGO_ID", "Scenario", "ScenarioFile", "check_routes", "load_scenario",
           "check_entry_table", "named_network_file", "read_scenario_file", "scenario_path",
           "write_derived_scenario"]
