"""One closed-loop run: SUMO traffic, the ego driven by a planner (or by SUMO), per-step logs and a summary.

Timeline of a run of ``duration_s`` [s]: HDV demand over the whole run; at ``warmup_s`` the scenario's
scripted vehicles are inserted, and the ego as soon as they are all in (SUMO may delay an insertion); once the ego is in the network, every step (before SUMO
advances) the controller perceives, decides, plans and commands it (``cosim.control.EgoController``), or,
for planner ``sumo``, SUMO's own models drive it (vType ``ego_sumo``) and the runner only observes. Each
step while the ego is in the network logs one ego row and one row per neighbour within the controller's
``neighbour_radius_m`` (``cosim.schema``). The run ends at ``duration_s``.

Files: ``resolved.json`` (every effective setting: spec, scenario tables, controller and planner parameters
after overrides, the SUMO command line), ``sumo/run.sumocfg`` (replays the run's HDV traffic:
``sumo-gui -c sumo/run.sumocfg``), ``ego_steps.parquet`` (plus ``cosim.schema.EGO_RUNNER_COLUMNS``),
``neighbour_steps.parquet`` (both ending in ``cosim.schema.RUN_ID_COLUMNS``: key, scenario, planner, config,
density, seed), ``run.json``
(:class:`cosim.experiment.run_summary.RunEvents`) and ``summary.json``, computed from those three by
:func:`cosim.experiment.run_summary.summarise_run`: safety and comfort by ``cosim.measures.summarise``
(collisions are those involving the ego); throughput = vehicles counted by the exit E1 loops between
``warmup_s`` and the end, per hour; ``inserted`` = HDVs SUMO inserted, ``demanded`` = HDVs in the route file,
``arrived``/``running`` at the end (conservation: inserted = arrived + running); ``mean_speed_m_s`` = mean
over 1-s samples after the warm-up of the vehicle-weighted mean speed on normal edges; ``wall_s`` the
run's wall time, ``sim_s`` the simulated time.
"""

from __future__ import annotations

import math
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd

from cosim.control import EgoController
from cosim.errors import InputError, SimulationError
from cosim.experiment.gui_view import GuiView
from cosim.experiment.observer import SumoDrivenEgo, neighbour_rows
from cosim.experiment.progress import ProgressLine
from cosim.experiment.run_summary import FREE_SPEED_COLUMN, RUN_FILE, RunEvents, mark_summary_code, summarise_run
from cosim.experiment.scenario import EGO_ID, Scenario, load_scenario
from cosim.experiment.sumo_options import fcd_options, parse_sumo_args, ssm_options, sumo_arg_options
from cosim.experiment.store import (EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE, SUMMARY_FILE, read_json, write_json,
                                   write_parquet)
from cosim.measures import ego_step_measures, outcome
from cosim.names import SUMO_PLANNER
from cosim.planning import PLANNERS
from cosim.schema import EGO_STEP_COLUMNS, EGO_STYLE_COLUMNS, NEIGHBOUR_STEP_COLUMNS, RUN_ID_COLUMNS
from cosim.sumo.demand import (VTYPES_FILE, VTYPES_FILE_NAME, RunInputs, SpeedScheduler,
                               run_without_ego, write_run_inputs)
from cosim.sumo.kernel import RunKernel, RunOptions
from cosim.sumo.libsumo_kernel import LibsumoKernel
from cosim.sumo.netbuild import read_detector_counts, write_detectors
from cosim.sumo.sumocfg import REPLAY_FILE, count_demand, redirect_outputs, write_replay_config

TRAFFIC_SAMPLE_S = 1.0  # [s] sampling interval of the network mean speed
PROGRESS_LINES = 10  # about this many progress lines per run (cosim run), at least PROGRESS_MIN_S apart
PROGRESS_MIN_S = 5.0  # [s] simulated


def planner_names() -> tuple[str, ...]:
    """Every planner a run accepts: the ``cosim.planning`` planners and ``sumo``."""
    return (*PLANNERS, SUMO_PLANNER)


@dataclass(frozen=True)
class RunSpec:
    """What one run is. ``None`` density/duration: the scenario's defaults. ``planner_overrides``:
    ``PlannerParameters`` fields changed for this run (an ablation configuration named ``config``).
    ``ssm``: equip the ego with SUMO's SSM device (output ``sumo/ssm.xml``, per-step trajectories on).
    ``fcd``: SUMO's FCD output for the ego and its neighbourhood (``sumo/fcd.xml``; also switched on by the
    scenario's ``run.fcd``). ``sumo_args``: ``OPTION=VALUE`` passed to SUMO
    (:mod:`cosim.experiment.sumo_options`; outputs land in ``sumo/``).
    ``gui_screenshots_s``: with ``gui``, save the view to ``gui_<time>s.png`` in the run folder at these
    simulation times [s]. ``no_ego_baseline``: also simulate the same demand without the ego (``sumo_no_ego/``) and add its
    ``throughput_no_ego_veh_h`` (same loops, same window) to the summary."""

    scenario: str
    planner: str = "ttc-double-quintic"
    density_veh_h_lane: float | None = None
    seed: int = 1
    duration_s: float | None = None
    config: str = "default"
    planner_overrides: dict[str, Any] = field(default_factory=dict)
    style: str = ""  # a driving style for this run ("" = the scenario's controller.style; cosim.control.styles)
    ssm: bool = False
    fcd: bool = False
    sumo_args: tuple[str, ...] = ()
    no_ego_baseline: bool = False
    gui_screenshots_s: tuple[float, ...] = ()
    backend: str = "libsumo"
    gui: bool = False

    def __post_init__(self) -> None:
        if self.planner not in planner_names():
            raise InputError(f"unknown planner {self.planner!r} (expected one of {', '.join(planner_names())})",
                             field="planner")
        if self.density_veh_h_lane is not None and not (self.density_veh_h_lane >= 0
                                                         and math.isfinite(self.density_veh_h_lane)):
            raise InputError(f"expected a density >= 0 veh/h/lane, got {self.density_veh_h_lane}", field="density")
        if self.seed < 0:
            raise InputError(f"expected a seed >= 0, got {self.seed}", field="seed")
        if self.duration_s is not None and not (self.duration_s > 0 and math.isfinite(self.duration_s)):
            raise InputError(f"expected a duration > 0 s, got {self.duration_s}", field="duration")
        parse_sumo_args(self.sumo_args)


@dataclass
class RunResult:
    summary: dict[str, Any]
    ego_steps: pd.DataFrame
    neighbour_steps: pd.DataFrame
    out_dir: Path


class _Run:
    """State of one run while it steps (see the module docstring)."""

    def __init__(self, spec: RunSpec, scenario: Scenario, out_dir: Path, key: str, *, progress: bool = False) -> None:
        self.spec, self.scenario, self.out_dir, self.key = spec, scenario, out_dir, key
        settings = scenario.settings
        duration = spec.duration_s if spec.duration_s is not None else settings.run.duration_s
        if duration <= settings.run.warmup_s:
            raise InputError(f"expected a duration above the scenario's warm-up of {settings.run.warmup_s} s, "
                             f"got {duration}", field="duration")
        density = spec.density_veh_h_lane if spec.density_veh_h_lane is not None else settings.run.density_veh_h_lane
        controller = settings.controller
        if spec.planner_overrides:
            controller = replace(controller, planner=controller.planner.replace(**spec.planner_overrides))
        if spec.style:
            controller = replace(controller, style=spec.style)
        self.controller_parameters = controller
        self.mission = settings.mission.build(EGO_ID)
        self.scripted = {vehicle.id: vehicle for vehicle in settings.vehicles}
        self.events = RunEvents(scenario=scenario.name, planner=spec.planner, config=spec.config,
                                density_veh_h_lane=float(density), seed=spec.seed, ego_id=EGO_ID,
                                step_length_s=settings.run.step_length_s, warmup_s=settings.run.warmup_s,
                                duration_s=float(duration))
        self.ego_rows: list[dict[str, object]] = []
        self.neighbour_columns: dict[str, list[Any]] = {name: [] for name in NEIGHBOUR_STEP_COLUMNS}
        self.free_speeds: list[float] = []
        self.ego_present = self.ego_gone = self.ego_requested = False
        self.scripted_departed = 0
        self.teleported_before_mission = False  # a teleport may put the ego where its mission ends
        self.speed_samples: list[float] = []
        self.sumo_command: list[str] = []  # known once the SUMO inputs are written
        self.progress = ProgressLine(f"{scenario.name} {spec.planner} seed {spec.seed}", duration, "s simulated",
                                     max(PROGRESS_MIN_S, duration / PROGRESS_LINES)) if progress else None

    def resolved(self) -> dict[str, Any]:
        """Every effective setting of the run (``resolved.json``): the spec, the scenario file's tables with
        the run's density, duration and seed, and the controller and planner parameters after overrides."""
        settings = self.scenario.settings
        scenario = asdict(replace(settings, controller=self.controller_parameters))
        scenario["run"].update(duration_s=self.events.duration_s, density_veh_h_lane=self.events.density_veh_h_lane)
        return {"key": self.key, "scenario": self.scenario.name, "scenario_file": str(self.scenario.source),
                "network": str(self.scenario.network), "planner": self.spec.planner, "config": self.spec.config,
                "seed": self.spec.seed, "density_veh_h_lane": self.events.density_veh_h_lane,
                "duration_s": self.events.duration_s, "planner_overrides": dict(self.spec.planner_overrides),
                "sumo_args": list(self.spec.sumo_args), "ssm": self.spec.ssm, "fcd": self.spec.fcd,
                "sumo_command": self.sumo_command, "settings": scenario}

    # --- the loop ------------------------------------------------------------------------------------------
    def execute(self, kernel: RunKernel) -> None:
        run, events = self.scenario.settings.run, self.events
        if self.scenario.demand_source == "sumocfg":
            inputs, extra = self._sumocfg_inputs()
        else:
            inputs, extra = self._generated_inputs(self.out_dir / "sumo"), []
        extra += sumo_arg_options(self.spec.sumo_args, inputs.run_dir)
        if self.spec.ssm:
            extra += ssm_options(inputs.run_dir, EGO_ID)
        if self.spec.fcd or self.scenario.settings.run.fcd:
            extra += fcd_options(inputs.run_dir, EGO_ID)
        options = RunOptions(net_file=inputs.net_file, route_files=inputs.route_files,
                             additional_files=inputs.additional_files, step_length_s=run.step_length_s,
                             lateral_resolution_m=run.lateral_resolution_m, seed=self.spec.seed,
                             end_time_s=events.duration_s + run.step_length_s, extra_options=tuple(extra))
        self.sumo_command = kernel.command_line(options)
        self.events.sumo_command = list(self.sumo_command)
        write_json(self.out_dir / RESOLVED_FILE, self.resolved())
        write_replay_config(self.sumo_command, inputs.run_dir / REPLAY_FILE)
        kernel.start(options)
        scheduler = SpeedScheduler(inputs.additional_files[0], run.step_length_s)
        controlled = self.spec.planner != SUMO_PLANNER
        controller = EgoController(kernel, self.spec.planner, self.controller_parameters, self.mission) \
            if controlled else None
        observer = None if controlled else SumoDrivenEgo(kernel, EGO_ID, self.controller_parameters, self.mission)
        view = GuiView(kernel, EGO_ID) if self.spec.gui else None
        requested_at = None
        next_sample = events.warmup_s
        for _ in range(round(events.duration_s / kernel.step_length_s)):
            now = kernel.time_s
            if requested_at is None and now + 1e-9 >= events.warmup_s:
                requested_at = now
                events.loop_counts_warmup = dict(kernel.loop_counts())
                self._insert(kernel, [v for v in self.scenario.vehicles if v.id != EGO_ID], controlled)
            if requested_at is not None and not self.ego_requested and self.scripted_departed >= len(self.scripted):
                # the ego enters once the scripted vehicles are in: a leader whose insertion SUMO delayed
                # must not appear behind the ego it is meant to lead
                self._insert(kernel, [self.scenario.settings.ego], controlled)
                self.ego_requested = True
            if self.ego_present:
                if controller is not None:
                    row, neighbours = controller.command(), controller.last_neighbours
                    if view is not None:
                        view.update(controller, neighbours)
                else:
                    row, neighbours = observer.observe()
                    if view is not None:
                        view.update(None, neighbours)
                self.ego_rows.append(row)
                self.free_speeds.append(self.controller_parameters.speed_limit_factor * kernel.speed_limit_m_s(EGO_ID))
                neighbour_rows(self.neighbour_columns, now, neighbours)
            if view is not None:
                for shot in self.spec.gui_screenshots_s:
                    if abs(now - shot) < 0.5 * kernel.step_length_s:
                        view.screenshot(str((self.out_dir / f"gui_{shot:g}s.png").resolve()))
            kernel.step()
            kernel.apply_speed_schedules(scheduler)
            self._book(kernel)
            if self.progress is not None:
                self.progress.update(kernel.time_s)
            if self.ego_present and EGO_ID not in kernel.vehicle_ids():
                raise SimulationError(f"the ego left the network at t = {kernel.time_s:.1f} s without arriving "
                                      "(removed by SUMO or TraCI)")
            if requested_at is not None and not (self.ego_present or self.ego_gone) \
                    and kernel.time_s - requested_at > run.ego_insert_timeout_s:
                waiting = "the ego" if self.ego_requested else "the scenario's scripted vehicles"
                raise SimulationError(f"{waiting} could not be inserted within {run.ego_insert_timeout_s:g} s "
                                      f"(entry {self.scenario.settings.ego.route[0]!r} blocked)")
            if kernel.time_s + 1e-9 >= next_sample and kernel.time_s > events.warmup_s:
                _count, speed = kernel.traffic_state()
                if not math.isnan(speed):
                    self.speed_samples.append(speed)
                next_sample += TRAFFIC_SAMPLE_S
        events.loop_counts_end = dict(kernel.loop_counts())
        events.running = sum(1 for v in kernel.vehicle_ids() if v != EGO_ID and v not in self.scripted)
        events.mean_speed_m_s = sum(self.speed_samples) / len(self.speed_samples) if self.speed_samples else math.nan
        if controller is not None:
            events.extra["neighbours_dropped"] = controller.neighbours_dropped
        # a mission that SUMO's teleport finished is not the controller's success
        events.mission_success = self.mission.accomplished and not self.teleported_before_mission
        events.mission_accomplished_s = self.mission.accomplished_at_s if events.mission_success else math.nan

    def _generated_inputs(self, folder: Path) -> RunInputs:
        events = self.events
        inputs = write_run_inputs(self.scenario.demand_spec(events.density_veh_h_lane, events.duration_s,
                                                            self.spec.seed), folder)
        events.demanded = inputs.demand.demanded
        return inputs

    def _sumocfg_inputs(self) -> tuple[RunInputs, list[str]]:
        """The configuration's own routes and additionals (copied with their outputs redirected into the run
        folder, ``cosim.sumo.sumocfg.redirect_outputs``), plus our vTypes (ego) and exit detectors."""
        config = self.scenario.sumo_config
        assert config is not None
        folder = self.out_dir / "sumo"
        folder.mkdir(parents=True, exist_ok=True)
        vtypes = folder / VTYPES_FILE_NAME
        shutil.copyfile(VTYPES_FILE, vtypes)
        detectors = write_detectors(self.scenario.network, folder)
        counted = count_demand(config.route_files, self.events.duration_s)
        scale = self.scenario.settings.demand.scale
        self.events.demanded = -1 if counted is None else round(counted * scale)
        additional, outputs = redirect_outputs(config, folder)  # the configuration's outputs land in folder
        inputs = RunInputs(folder, config.net_file, config.route_files, (vtypes, *additional, detectors), None)
        return inputs, outputs + (["--scale", repr(scale)] if scale != 1.0 else [])

    def no_ego_throughput(self) -> float:
        """Throughput [veh/h] of the same demand and seed without the ego, from the E1 output of a no-ego
        run over the same window (the loops' 60 s intervals from ``warmup_s``)."""
        events, run = self.events, self.scenario.settings.run
        if self.scenario.demand_source == "sumocfg":
            raise InputError("the no-ego baseline needs generated demand", field="no_ego_baseline")
        inputs = self._generated_inputs(self.out_dir / "sumo_no_ego")
        run_without_ego(inputs, events.duration_s, seed=self.spec.seed, step_length_s=run.step_length_s,
                        lateral_resolution_m=run.lateral_resolution_m)
        counts = read_detector_counts(inputs.detector_output, begin_s=events.warmup_s, count="nVehEntered")
        return outcome.throughput_veh_h(sum(counts.values()), events.duration_s - events.warmup_s)

    def _insert(self, kernel: RunKernel, vehicles, controlled: bool) -> None:
        for vehicle in vehicles:
            type_id = "ego_sumo" if vehicle.id == EGO_ID and not controlled else vehicle.type
            kernel.add_vehicle(vehicle.id, vehicle.route, type_id=type_id, depart_lane_index=vehicle.depart_lane,
                               depart_pos_m=vehicle.depart_pos_m, depart_speed_m_s=vehicle.depart_speed_m_s)

    def _book(self, kernel: RunKernel) -> None:
        events = self.events
        for vehicle_id in kernel.departed_ids():
            if vehicle_id == EGO_ID:
                self.ego_present, events.ego_depart_s = True, kernel.time_s
            elif vehicle_id in self.scripted:
                self.scripted_departed += 1
                script = self.scripted[vehicle_id]
                kernel.configure_vehicle(vehicle_id, max_speed_m_s=script.max_speed_m_s, keep_lane=script.keep_lane)
            else:
                events.inserted += 1
        for vehicle_id in kernel.arrived_ids():
            if vehicle_id == EGO_ID:
                self.ego_present, self.ego_gone = False, True
            elif vehicle_id not in self.scripted:
                events.arrived += 1
        if EGO_ID in kernel.teleported_ids():
            events.ego_teleports += 1
            if not self.mission.accomplished:
                self.teleported_before_mission = True
        events.sumo_collisions += [(kernel.time_s, c.collider_id, c.victim_id) for c in kernel.collisions()
                                   if EGO_ID in (c.collider_id, c.victim_id)]

    def ego_table(self, neighbours: pd.DataFrame) -> pd.DataFrame:
        """The ego rows plus ``cosim.schema.EGO_RUNNER_COLUMNS``: the free speed and, for plots of one run,
        the per-step minimum TTC, TTC_2D and gap (``cosim.measures.ego_step_measures``)."""
        ego = pd.DataFrame(self.ego_rows, columns=list(EGO_STEP_COLUMNS + EGO_STYLE_COLUMNS))
        ego[FREE_SPEED_COLUMN] = pd.Series(self.free_speeds[:len(ego)], dtype=float)
        for name in ("min_ttc_s", "min_ttc2d_s", "min_gap_m"):
            ego[name] = float("nan")
        if len(ego):
            per_step = ego_step_measures(ego, neighbours, step_length_s=self.events.step_length_s)
            order = ego["time_s"].argsort(kind="stable").to_numpy()
            for name in ("min_ttc_s", "min_ttc2d_s", "min_gap_m"):
                ego.loc[ego.index[order], name] = per_step[name].to_numpy()
        return self._with_run_id(ego)

    def neighbour_table(self) -> pd.DataFrame:
        return self._with_run_id(pd.DataFrame(self.neighbour_columns, columns=list(NEIGHBOUR_STEP_COLUMNS)))

    def _with_run_id(self, table: pd.DataFrame) -> pd.DataFrame:
        """``table`` with ``cosim.schema.RUN_ID_COLUMNS`` (the same on every row) after its own columns."""
        events = self.events
        values = (self.key, events.scenario, events.planner, events.config, float(events.density_veh_h_lane),
                  int(events.seed))
        dtypes = ("str", "str", "str", "str", "float64", "int64")  # "str": pandas' text dtype, as the other text columns
        for name, value, dtype in zip(RUN_ID_COLUMNS, values, dtypes):
            table[name] = pd.Series([value] * len(table), index=table.index, dtype=dtype)
        return table


RESOLVED_FILE = "resolved.json"  # every effective setting of a run, written before SUMO starts


def read_resolved(run_dir: str | Path) -> dict[str, Any]:
    """A run folder's ``resolved.json`` (InputError naming the file when it is missing or unreadable)."""
    path = Path(run_dir) / RESOLVED_FILE
    try:
        return read_json(path, null=None)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read the run's resolved settings ({exc})", source=str(path)) from None


def spec_key(spec: RunSpec) -> str:
    """The key a sweep gives ``spec`` (:func:`cosim.experiment.sweep.run_key`: spec, input files, code, SUMO)."""
    from cosim.experiment.sweep import _scenario_inputs, run_key

    return run_key(spec, _scenario_inputs(spec.scenario)[0])


def run(spec: RunSpec, out_dir: str | Path, *, key: str | None = None, progress: bool = False) -> RunResult:
    """Run ``spec`` and write ``ego_steps.parquet``, ``neighbour_steps.parquet``, ``run.json`` and
    ``summary.json`` into ``out_dir`` (SUMO's inputs and outputs in ``out_dir/sumo``). ``key`` (the sweep's,
    or by default :func:`spec_key`) is written into ``resolved.json`` and, with the scenario, planner,
    config, density and seed, into every row of the per-step tables (``cosim.schema.RUN_ID_COLUMNS``).
    ``progress``: on stderr, what runs where once the input is checked, then a line every tenth of the
    simulated time (at least every 5 simulated seconds).

    Bad input (unknown scenario, missing files, routes over edges that do not exist, a negative density)
    raises InputError before SUMO starts. A failure during the run (SUMO error, ego not inserted, planner
    crash) does not raise: the summary has ``status = "failed"`` and the ``error``, and the steps logged so
    far are written.
    """
    folder = Path(out_dir)
    scenario = load_scenario(spec.scenario)
    # absolute, so that the SUMO command line and sumo/run.sumocfg name files that exist from any folder (SUMO
    # reads a configuration's relative paths from the configuration's own folder)
    state = _Run(spec, scenario, folder.absolute(), spec_key(spec) if key is None else key, progress=progress)
    if progress:  # after every check of the input: bad input stays a one-line error
        print(f"running {spec.scenario} with {spec.planner} (seed {spec.seed}) into {folder}/ ...", file=sys.stderr,
              flush=True)
    folder.mkdir(parents=True, exist_ok=True)
    write_json(folder / RESOLVED_FILE, state.resolved())
    kernel = LibsumoKernel(backend="traci" if spec.gui else spec.backend, gui=spec.gui)  # type: ignore[arg-type]
    started = time.perf_counter()
    events = state.events
    try:
        state.execute(kernel)
    except Exception as exc:  # any failure inside a run becomes its status and reason; the logs are kept
        events.status, events.error = "failed", f"{type(exc).__name__}: {' '.join(str(exc).split())}"
    finally:
        events.sim_s = kernel.time_s
        kernel.close()
    if spec.no_ego_baseline and events.status == "ok":
        try:
            events.extra["throughput_no_ego_veh_h"] = state.no_ego_throughput()
        except Exception as exc:
            events.status, events.error = "failed", f"no-ego baseline: {type(exc).__name__}: {exc}"
    events.wall_s = time.perf_counter() - started
    neighbours = state.neighbour_table()
    ego = state.ego_table(neighbours)
    summary = summarise_run(ego, neighbours, events)
    write_parquet(folder / EGO_STEPS_FILE, ego)
    write_parquet(folder / NEIGHBOUR_STEPS_FILE, neighbours)
    write_json(folder / RUN_FILE, events.to_json())
    mark_summary_code(folder)
    write_json(folder / SUMMARY_FILE, summary)
    return RunResult(summary, ego, neighbours, folder)


__all__ = ["RESOLVED_FILE", "RunResult", "RunSpec", "SUMO_PLANNER", "planner_names", "read_resolved", "run",
           "spec_key"]
