"""Experiment files and the sweep: a grid of scenario x density x planner x configuration x seed.

Experiment file (TOML, validated, unknown keys rejected)::

    name = "quick"
    scenarios = ["ramp"]                    # bundled names or scenario files (relative to this file)
    densities_veh_h_lane = [600.0, 1200.0]
    planners = ["quintic", "ttc-double-quintic", "sumo"]
    seeds = 3                               # a count (seeds 1..N) or a list of seeds
    duration_s = 120.0                      # optional: overrides every scenario's duration
    [configs.conservative]                  # optional ablation configurations: PlannerParameters overrides
    t_safe_s = 4.5
    [configs.adaptive]                      # ... or (key "style") a driving style (cosim.control.styles)
    style = "adaptive"
    [network]                               # optional network geometry variants (cosim.sumo.variants)
    acceleration_lane_m = [130.0, 150.0, 170.0]

Every planner runs on the same seeds (common random numbers): the seed fixes the HDV demand and SUMO's
random numbers, so runs that differ only in the planner are paired. Without ``[configs]`` there is one
configuration, ``default``. The ``sumo`` planner ignores configurations (it runs once, as ``default``).

``[network]`` makes network geometry a dimension of the grid (docs/experiments.md): every combination of
its parameters' values (:data:`cosim.sumo.variants.PARAMETERS`) is a variant of each scenario's network,
built by netconvert from the network's plain sources into ``networks/<scenario>-<digest>/`` of the results
folder before the first run (reused when already built from the same inputs). A variant's runs are labelled
with the scenario ``<name>[<parameter>=<value>]`` (so the report groups by it) and carry each parameter as
a column of the summary table; their key hashes the variant's inputs (sources, values, netconvert options)
instead of the bundled network file.

Results folder: ``runs/<key>/`` per run (``cosim.experiment.runner.run``'s files), ``summary.parquet`` and
``summary.csv`` (one row per run: ``key``, ``config`` and ``cosim.schema.RUN_SUMMARY_COLUMNS``) and
``manifest.json`` (experiment file hash, network/scenario hashes, versions, start/end times). A run's
key is a hash of everything that determines it; a rerun skips keys whose summary says ``ok`` and redoes
failed ones (every file is written atomically, and ``summary.json`` last, so a sweep killed at any moment
resumes without reading a partial result). Each run also leaves its SUMO messages in ``run.log``.

Where runs execute (local processes, or a Dask cluster with ``scheduler``; the same experiment file for
both), retries and wall-time limits: :mod:`cosim.experiment.executors`. For a cluster, ``out_dir`` must be
on a file system every worker sees under the same path.

Bad input stops the sweep before any run (InputError): a bad experiment or scenario file, a route over
edges the network lacks, ``duration_s`` not above a scenario's warm-up. A network (or ``.sumocfg``) file
that cannot be read (e.g. corrupt XML) only fails that scenario's runs, each a row with the error.

Interrupting (SIGINT, i.e. Ctrl-C, or SIGTERM): the **first** signal starts no new run and lets the running
ones finish, for up to ``grace_s`` (default :data:`GRACE_S`); runs still going then are killed. A **second**
signal kills them at once. Killed runs leave no ``summary.json`` (the next sweep redoes them), finished
ones keep theirs. Either way the sweep writes the summary table of the runs finished so far and the
manifest (with ``interrupted``: the signal, finished and unfinished counts), then raises
:class:`SweepInterrupted` (the CLI prints its one line and exits with 128 + the signal number: 130 for
SIGINT, 143 for SIGTERM). Rerunning the same command resumes. (Handlers are installed only when the sweep
runs in the main thread; run processes ignore both signals, see :mod:`cosim.experiment.executors`.)
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import pickle
import signal
import sys
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

import pandas as pd

from cosim.config import load_dataclass, read_toml
from cosim.errors import CosimError, InputError
from cosim.experiment.executors import STOP_SIGNALS, Executor, Outcome, RunTask, make_executor
from cosim.experiment.progress import EtaModel
from cosim.experiment.run_summary import (SUMMARY_CODE_FILE, code_digest, mark_summary_code, recompute,
                                         summary_fingerprint)
from cosim.data import bundled_experiment
from cosim.experiment.runner import SUMO_PLANNER, RunSpec, planner_names
from cosim.experiment.scenario import (load_scenario, named_network_file, read_scenario_file, scenario_path,
                                      write_derived_scenario)
from cosim.experiment.store import SUMMARY_FILE, read_json, write_json, write_parquet
from cosim.planning import PlannerParameters
from cosim.schema import RUN_SUMMARY_COLUMNS
from cosim.sumo.demand import VTYPES_FILE
from cosim.sumo.netbuild import net_file
from cosim.sumo.variants import applicable, build_variant, check_values, source_folder, variant_digest, variant_label

RUNS_FOLDER = "runs"
NETWORKS_FOLDER = "networks"  # network variants built for the sweep, one folder per variant
MANIFEST_FILE = "manifest.json"
DEFAULT_CONFIG = "default"
STYLE_KEY = "style"      # a configuration's key that sets the driving style instead of a planner parameter
GRACE_S = 30.0           # [s] after a first SIGINT/SIGTERM, running runs may take this long to finish
SIGNAL_POLL_S = 0.05     # [s] how often the sweep's signal watcher looks for signals


@dataclass(frozen=True)
class ExperimentFile:
    scenarios: tuple[str, ...]
    densities_veh_h_lane: tuple[float, ...]
    planners: tuple[str, ...]
    seeds: int | tuple[int, ...] = 3
    name: str = ""
    description: str = ""
    duration_s: float | None = None
    estimated_runtime: str = ""             # free text: how long the full grid takes where
    configs: dict[str, dict[str, Any]] = field(default_factory=dict)
    network: dict[str, tuple[float, ...]] = field(default_factory=dict)  # network parameter -> values

    def __post_init__(self) -> None:
        for name in ("scenarios", "densities_veh_h_lane", "planners"):
            if not getattr(self, name):
                raise InputError("expected a non-empty list", field=name)
        if any(not density >= 0 for density in self.densities_veh_h_lane):
            raise InputError("expected densities >= 0 veh/h/lane", field="densities_veh_h_lane")
        unknown = [p for p in self.planners if p not in planner_names()]
        if unknown:
            raise InputError(f"unknown planner {unknown[0]!r} (expected one of {', '.join(planner_names())})",
                             field="planners")
        seeds = self.seed_list
        if not seeds or any(seed < 0 for seed in seeds) or len(set(seeds)) != len(seeds):
            raise InputError("expected a positive count or a list of distinct seeds >= 0", field="seeds")
        if self.duration_s is not None and not self.duration_s > 0:
            raise InputError("expected a duration > 0 s", field="duration_s")
        check_values(self.network)

    @property
    def seed_list(self) -> tuple[int, ...]:
        return tuple(range(1, self.seeds + 1)) if isinstance(self.seeds, int) else tuple(self.seeds)


@dataclass(frozen=True)
class NetworkVariant:
    """A scenario on a variant of its network: the base scenario reference, the parameter values, the
    variant's name (``ramp[acceleration_lane_m=130]``) and its input digest
    (:func:`cosim.sumo.variants.variant_digest`)."""

    base: str
    network: str
    values: dict[str, float]
    name: str
    digest: str

    @property
    def folder_name(self) -> str:
        return f"{self.name.split('[')[0]}-{self.digest[:16]}"


@dataclass(frozen=True)
class PlannedRun:
    """One cell x seed of the grid: its spec, its key and the labels of its summary row; ``variant``: the
    network variant it runs on (None: the scenario's own network)."""

    spec: RunSpec
    key: str
    labels: dict[str, Any]
    variant: NetworkVariant | None = None

    @property
    def columns(self) -> dict[str, float]:
        """Columns the summary row gets beside the run's own summary (the network parameters)."""
        return dict(self.variant.values) if self.variant is not None else {}


@dataclass(frozen=True)
class ScenarioInputs:
    """What a scenario contributes to run keys and the manifest. ``network_sha256`` covers the network file
    (with a ``.sumocfg``: the configuration and every file it names). ``network_error``: why a file the
    scenario names could not be read when the experiment was loaded (its runs fail with that error)."""

    name: str
    scenario_sha256: str
    network_sha256: str
    network_error: str = ""


@dataclass(frozen=True)
class Experiment:
    name: str
    source: Path
    settings: ExperimentFile
    runs: tuple[PlannedRun, ...]
    scenarios: dict[str, ScenarioInputs]

    @property
    def specs(self) -> tuple[RunSpec, ...]:
        return tuple(planned.spec for planned in self.runs)

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(planned.key for planned in self.runs)


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


# Code that only reads stored logs (measures, summaries, reports, the sweep's own bookkeeping): a change to
# it does not change what SUMO and the controller did, so it is not part of a run's key; finished runs are
# brought up to date by re-summarising their stored logs (``resummarise``; run_summary.summary_fingerprint).
NOT_SIMULATION_CODE = ("measures/", "experiment/run_summary.py", "experiment/sweep.py", "experiment/executors.py",
                       "experiment/progress.py", "experiment/animate.py", "experiment/authoring.py",
                       "experiment/sweep_options.py", "experiment/store.py", "cli.py")
# ... except the outline geometry the controller's TTC check shares with the measures (control/outline_check.py)
SHARED_WITH_CONTROL = ("measures/following.py", "measures/geometry.py")


def is_simulation_code(name: str) -> bool:
    """Whether a file (its path below ``cosim/``) decides what a run simulates (module comment above)."""
    return name in SHARED_WITH_CONTROL or not name.startswith(NOT_SIMULATION_CODE)


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """A hash of the code and data that determine what a run simulates: the ``cosim`` package's Python
    files except :data:`NOT_SIMULATION_CODE`, and the vehicle types. The package version alone does not
    change while the code is developed, and a resumed sweep must never mix runs of two controllers."""
    return code_digest(is_simulation_code, extra=(VTYPES_FILE,))


def run_key(spec: RunSpec, inputs: ScenarioInputs) -> str:
    """A hash of everything that determines a run: its spec (with the scenario by name, not by path, so
    that a results folder resumes from any working directory or machine), the scenario's and network's
    file contents, the cosim version and code (:func:`code_fingerprint`) and the SUMO version."""
    fields = {k: v for k, v in asdict(spec).items() if k not in ("gui", "backend")}
    payload = {"spec": {**fields, "scenario": inputs.name},
               "inputs": {"scenario": inputs.scenario_sha256, "network": inputs.network_sha256},
               "cosim": _version("cosim"), "code": code_fingerprint(), "sumo": _version("eclipse-sumo")}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _scenario_reference(name: str, experiment_file: Path) -> str:
    """A bundled scenario name as is; a scenario file relative to the experiment file's folder, as an
    absolute path (run processes, possibly on Dask workers, may have another working directory)."""
    return str((experiment_file.parent / name).resolve()) if name.endswith(".toml") else name


def _files_hash(paths: list[Path]) -> str:
    return hashlib.sha256("".join(_file_hash(path) for path in paths).encode()).hexdigest()


def _scenario_inputs(reference: str) -> tuple[ScenarioInputs, float]:
    """Hashes of a scenario's file and of the files it names, and its warm-up [s].

    An error in the scenario file itself (syntax, unknown keys, a missing network file, routes over edges
    the network lacks) raises InputError: bad input stops the sweep before any run. A file the scenario
    names that cannot be read (a network that does not parse, a broken ``.sumocfg``) is recorded in
    ``network_error`` instead: that scenario's runs fail with that error, each a row, and the others go on.
    """
    path = scenario_path(reference)
    try:
        scenario = load_scenario(reference)
    except InputError as exc:
        if exc.source in (None, str(path)):
            raise
        error = str(exc)
    except Exception as exc:  # a reader (sumolib) failed on a file the scenario names
        error = f"{type(exc).__name__}: {exc}"
    else:
        files = [net_file(scenario.network)]
        if scenario.sumo_config is not None:
            config = scenario.sumo_config
            files += [config.path, *config.route_files, *config.additional_files]
        inputs = ScenarioInputs(scenario.name, _file_hash(path), _files_hash(files))
        return inputs, scenario.settings.run.warmup_s
    settings = read_scenario_file(path)
    named = named_network_file(settings, path)
    inputs = ScenarioInputs(settings.name or path.stem, _file_hash(path), _files_hash([named]), error)
    return inputs, settings.run.warmup_s


def load_experiment(path: str | Path, *, seeds: tuple[int, ...] | None = None) -> Experiment:
    """Load and validate an experiment file and expand its grid (InputError names the file and field);
    ``seeds`` replaces the file's seeds (``cosim sweep --seeds``). A bare name without a file of that name
    is a bundled experiment (``quick``: ``experiments/quick.toml`` of the package)."""
    source = Path(path)
    if not source.exists():
        source = bundled_experiment(str(path)) or source
    settings = load_dataclass(ExperimentFile, read_toml(source), source=str(source))
    if seeds is not None:
        try:
            settings = replace(settings, seeds=tuple(seeds))
        except InputError as exc:
            raise InputError(exc.message, field="--seeds") from None
    if len(set(settings.scenarios)) != len(settings.scenarios):
        raise InputError(f"a scenario is listed twice in {list(settings.scenarios)}", source=str(source),
                         field="scenarios")
    configs = settings.configs or {DEFAULT_CONFIG: {}}
    for config_name, overrides in configs.items():
        style = overrides.get(STYLE_KEY, "")
        if not isinstance(style, str):
            raise InputError(f"expected a style name, got {style!r}", source=str(source),
                             field=f"configs.{config_name}.{STYLE_KEY}")
        overrides = {k: v for k, v in overrides.items() if k != STYLE_KEY}
        try:
            PlannerParameters().replace(**overrides)
        except (TypeError, ValueError) as exc:
            raise InputError(f"not valid planner parameters ({exc})", source=str(source),
                             field=f"configs.{config_name}") from None
    runs, scenarios = [], {}
    for scenario_name in settings.scenarios:
        reference = _scenario_reference(scenario_name, source)
        inputs, warmup_s = _scenario_inputs(reference)
        _check_styles(configs, reference, source)
        if inputs.name in {other.name for other in scenarios.values()}:
            raise InputError(f"two scenarios are named {inputs.name!r} (their rows could not be told apart)",
                             source=str(source), field="scenarios")
        if settings.duration_s is not None and settings.duration_s <= warmup_s:
            raise InputError(f"expected a duration above the warm-up of scenario {inputs.name!r} ({warmup_s:g} s),"
                             f" got {settings.duration_s:g}", source=str(source), field="duration_s")
        for variant, variant_inputs in _variants(settings, reference, inputs, source):
            scenarios[variant.name if variant is not None else scenario_name] = variant_inputs
            runs += _grid(settings, configs, reference, variant_inputs, variant)
    return Experiment(settings.name or source.stem, source, settings, tuple(runs), scenarios)


def _check_styles(configs: dict[str, dict[str, Any]], reference: str, source: Path) -> None:
    """Every configuration's ``style`` names a style of the scenario (bundled or its own) or "adaptive"."""
    controller = read_scenario_file(scenario_path(reference)).controller
    for config_name, overrides in configs.items():
        if overrides.get(STYLE_KEY):
            try:
                replace(controller, style=overrides[STYLE_KEY])
            except InputError as exc:
                raise InputError(f"{exc.message} (scenario {reference})", source=str(source),
                                 field=f"configs.{config_name}.{STYLE_KEY}") from None


def _variants(settings: ExperimentFile, reference: str, inputs: ScenarioInputs, source: Path
              ) -> list[tuple[NetworkVariant | None, ScenarioInputs]]:
    """The network variants of one scenario (every combination of the ``[network]`` values, parameters in
    name order) with their inputs; ``[(None, inputs)]`` without a ``[network]`` table."""
    if not settings.network:
        return [(None, inputs)]
    scenario = load_scenario(reference)
    for name in settings.network:
        why = ("its network is a .sumocfg" if scenario.sumo_config is not None
               else applicable(scenario.network, name))
        if why is not None:
            raise InputError(f"scenario {inputs.name!r} cannot vary {name}: {why}", source=str(source),
                             field=f"network.{name}")
    folder = source_folder(scenario.network)
    names = sorted(settings.network)
    combinations: list[dict[str, float]] = [{}]
    for name in names:
        combinations = [{**values, name: float(value)} for values in combinations for value in settings.network[name]]
    found = []
    for values in combinations:
        digest = variant_digest(folder, values)
        name = f"{inputs.name}[{variant_label(values)}]"
        variant = NetworkVariant(reference, str(scenario.network), values, name, digest)
        found.append((variant, replace(inputs, name=name, network_sha256=digest)))
    return found


def _grid(settings: ExperimentFile, configs: dict[str, dict[str, Any]], reference: str, inputs: ScenarioInputs,
          variant: NetworkVariant | None) -> list[PlannedRun]:
    """The runs of one scenario (or network variant): density x planner x configuration x seed."""
    runs = []
    for density in settings.densities_veh_h_lane:
        for planner in settings.planners:
            for config_name, overrides in configs.items():
                if planner == SUMO_PLANNER and config_name != next(iter(configs)):
                    continue
                config = DEFAULT_CONFIG if planner == SUMO_PLANNER else config_name
                for seed in settings.seed_list:
                    sumo = planner == SUMO_PLANNER
                    spec = RunSpec(reference, planner=planner, density_veh_h_lane=density, seed=seed,
                                   duration_s=settings.duration_s, config=config,
                                   planner_overrides={} if sumo else {k: v for k, v in overrides.items()
                                                                      if k != STYLE_KEY},
                                   style="" if sumo else str(overrides.get(STYLE_KEY, "")))
                    labels = {"scenario": inputs.name, "planner": planner, "config": config,
                              "density_veh_h_lane": float(density), "seed": seed,
                              **(variant.values if variant is not None else {})}
                    runs.append(PlannedRun(spec, run_key(spec, inputs), labels, variant))
    return runs


def materialise_variants(experiment: Experiment, out_dir: str | Path,
                         runs: list[PlannedRun] | None = None) -> dict[str, RunSpec]:
    """Build the network variants of ``runs`` (default: every run) into ``out_dir/networks/`` and write
    each one's derived scenario file there; returns run key -> the spec to execute (its scenario the
    derived file). Runs on their scenario's own network keep their spec."""
    out = Path(out_dir).resolve()
    built: dict[str, Path] = {}
    specs = {}
    for planned in experiment.runs if runs is None else runs:
        variant = planned.variant
        if variant is None:
            specs[planned.key] = planned.spec
            continue
        if variant.name not in built:
            folder = out / NETWORKS_FOLDER / variant.folder_name
            network = build_variant(variant.network, variant.values, folder)
            built[variant.name] = write_derived_scenario(variant.base, folder / "scenario.toml", network=network,
                                                         name=variant.name)
        specs[planned.key] = replace(planned.spec, scenario=str(built[variant.name]))
    return specs


def _finished(folder: Path) -> dict[str, Any] | None:
    """The summary of a run that finished ok in ``folder``, else None. ``summary.json`` is the run's last
    file and is written atomically, so its presence means the run's other files are complete."""
    path = folder / SUMMARY_FILE
    if not path.is_file():
        return None
    try:
        summary = read_json(path)
    except (OSError, ValueError):  # not ours (our writes are atomic): redo the run
        return None
    return summary if isinstance(summary, dict) and summary.get("status") == "ok" else None


def refresh_summary(folder: Path, summary: dict[str, Any], *, force: bool = False) -> dict[str, Any]:
    """A finished run's summary, recomputed from its stored logs (no SUMO) when it was made by other summary
    code than this one (:func:`summary_fingerprint`), or always with ``force``; the new ``summary.json``
    is written atomically. A folder whose logs cannot be read keeps its summary."""
    marker, code = folder / SUMMARY_CODE_FILE, summary_fingerprint()
    current = marker.is_file() and marker.read_text(encoding="utf-8").strip() == code
    if current and not force:
        return summary
    try:
        fresh, _ = recompute(folder)
    except (InputError, OSError, ValueError):
        return summary
    if not _same_summary(fresh, summary):  # a summary that did not change is left as it was
        write_json(folder / SUMMARY_FILE, fresh)
    mark_summary_code(folder, code)
    return fresh


def _same_summary(a: dict[str, Any], b: dict[str, Any]) -> bool:
    def same(x: Any, y: Any) -> bool:
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
    return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)


def resummarise(experiment: Experiment, out_dir: str | Path,
                progress: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Recompute every finished run's summary of ``experiment`` in ``out_dir`` from its stored logs (after a
    measure changed or was added; no SUMO starts) and write the summary tables; unfinished runs are left
    for the next sweep. Returns the table."""
    out = Path(out_dir).resolve()
    report = progress or (lambda line: print(line, file=sys.stderr, flush=True))
    rows, changed = [], 0
    for planned in experiment.runs:
        folder = out / RUNS_FOLDER / planned.key
        done = _finished(folder)
        if done is None:
            continue
        fresh = refresh_summary(folder, done, force=True)
        changed += not _same_summary(fresh, done)
        rows.append({"key": planned.key, **fresh, **planned.columns})
    table = summary_table(rows)
    write_parquet(out / "summary.parquet", table)
    _write_csv(out / "summary.csv", table)
    report(f"{experiment.name}: re-summarised {len(rows)} finished run(s) of {len(experiment.runs)} from their "
           f"stored logs ({changed} changed); {len(experiment.runs) - len(rows)} not finished")
    return table


def summary_table(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Rows in grid order with ``key``, ``config`` and every summary column (missing ones NaN)."""
    table = pd.DataFrame(rows)
    columns = ["key", "config", *RUN_SUMMARY_COLUMNS]
    for column in columns:
        if column not in table.columns:
            table[column] = float("nan")
    extra = [c for c in table.columns if c not in columns]
    table = table[columns + extra]
    for column in table.columns:  # summary.json stores inf as "inf": keep numeric columns numeric
        if table[column].dtype == object and column not in ("key", "config", "scenario", "planner", "status", "error"):
            converted = pd.to_numeric(table[column], errors="coerce")
            if converted.notna().sum() == table[column].notna().sum():
                table[column] = converted
    return table


class SweepInterrupted(CosimError):
    """The sweep was stopped by SIGINT or SIGTERM after writing the summary table of the finished runs
    (``table``) and the manifest. ``exit_code`` is 128 + the signal number, as a shell reports it."""

    def __init__(self, message: str, *, signal_number: int, table: pd.DataFrame) -> None:
        super().__init__(message)
        self.exit_code = 128 + signal_number
        self.signal_number = signal_number
        self.table = table


class _SignalWatcher:
    """SIGINT/SIGTERM handling of one sweep (see the module docstring).

    The handler only records the signal (a list append: no lock a signal could find held); a watcher
    thread acts on it: ``executor.stop(grace_s)`` on the first, ``executor.abandon()`` on the second or when
    ``grace_s`` [s] have passed since the first. Installed only in the main thread (Python delivers
    signals there); the previous handlers are restored on exit."""

    def __init__(self, executor: Executor, grace_s: float, report: Callable[[str], None]) -> None:
        self.executor, self.grace_s, self.report = executor, grace_s, report
        self.received: list[int] = []
        self._previous: dict[int, Any] = {}
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="cosim-sweep-signals", daemon=True)

    def _record(self, number: int, _frame: object) -> None:
        self.received.append(number)

    def __enter__(self) -> "_SignalWatcher":
        if threading.current_thread() is threading.main_thread():
            for number in STOP_SIGNALS:
                self._previous[number] = signal.signal(number, self._record)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        if self._thread.is_alive():
            self._thread.join()
        for number, handler in self._previous.items():
            signal.signal(number, handler)

    def _watch(self) -> None:
        seen, deadline = 0, math.inf
        while not self._done.wait(SIGNAL_POLL_S):
            count = len(self.received)
            if count == seen and time.monotonic() < deadline:
                continue
            name = signal.Signals(self.received[-1]).name if count else ""
            if seen == 0 and count == 1:
                deadline = time.monotonic() + self.grace_s
                self.report(f"cosim: {name}: {self.executor.stop(self.grace_s)}; send {name} again to abandon "
                            "them now")
            elif count > seen:
                self.report(f"cosim: {name} again: abandoning the running runs")
                self.executor.abandon()
                return
            else:
                self.report(f"cosim: running runs did not finish within {self.grace_s:g} s: abandoning them")
                self.executor.abandon()
                return
            seen = count

    @property
    def signal_number(self) -> int | None:
        """The first signal received, if any."""
        return self.received[0] if self.received else None


def _progress_line(done: int, total: int, outcome: Outcome, failures: int, rate_per_s: float,
                   eta: float) -> str:
    row = outcome.row
    status = str(row.get("status"))
    if outcome.attempts > 1:
        status += f" after {outcome.attempts} attempts"
    if row.get("status") != "ok":
        status += f" ({str(row.get('error', ''))[:160]})"
    return (f"[{done}/{total}] {row.get('scenario')} {row.get('planner')} {row.get('config')} density "
            f"{row.get('density_veh_h_lane')} seed {row.get('seed')}: {status}  failures {failures}, "
            f"{rate_per_s * 60:.1f} runs/min, ETA {eta:.0f} s")


def _write_csv(target: Path, table: pd.DataFrame) -> None:
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    temporary.write_text(table.to_csv(index=False), encoding="utf-8")
    temporary.replace(target)


def sweep(experiment: Experiment, out_dir: str | Path, *, workers: int = 1, scheduler: str | None = None,
          retries: int = 0, timeout_s: float | None = None, grace_s: float = GRACE_S,
          progress: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Run every run of ``experiment`` not yet finished in ``out_dir``: on ``workers`` local processes, or
    on the Dask cluster at ``scheduler`` (:mod:`cosim.experiment.executors`; ``workers`` is then unused:
    the cluster's worker threads set the parallelism). A failed run is rerun up to
    ``retries`` times; a run over ``timeout_s`` [s] of wall time is ended and becomes a failed row. One
    progress line per finished run goes to ``progress`` (default stderr). Writes the summary table
    (Parquet and CSV, grid order) and the manifest; returns the table. SIGINT/SIGTERM: see the module
    docstring (``grace_s`` [s]); raises :class:`SweepInterrupted` after writing both."""
    if workers < 1:
        raise InputError(f"expected at least 1 worker, got {workers}", field="--workers")
    if retries < 0:
        raise InputError(f"expected retries >= 0, got {retries}", field="--retries")
    if timeout_s is not None and not timeout_s > 0:
        raise InputError(f"expected a time limit > 0 s, got {timeout_s}", field="--timeout-s")
    if not grace_s >= 0:
        raise InputError(f"expected a grace period >= 0 s, got {grace_s}", field="--grace-s")
    out = Path(out_dir).resolve()
    started = datetime.now(timezone.utc).isoformat()
    rows: dict[str, dict[str, Any]] = {}
    to_run = []
    by_key = {planned.key: planned for planned in experiment.runs}
    for planned in experiment.runs:
        folder = out / RUNS_FOLDER / planned.key
        done = _finished(folder)
        if done is not None:
            rows[planned.key] = {"key": planned.key, **refresh_summary(folder, done), **planned.columns}
        else:
            to_run.append(planned)
    specs = materialise_variants(experiment, out, to_run)  # network variants are built before any run
    tasks = [RunTask(planned.key, str(out / RUNS_FOLDER / planned.key), planned.labels,
                     pickle.dumps(specs[planned.key])) for planned in to_run]
    total, failures = len(experiment.runs), 0
    report = progress or (lambda line: print(line, file=sys.stderr, flush=True))
    executor = make_executor(min(workers, max(1, len(tasks))), scheduler)
    header = f"{experiment.name}: {total} runs, {total - len(tasks)} already done, {len(tasks)} to run"
    with _SignalWatcher(executor, grace_s, report) as signals:
        if not tasks:
            report(header)
        else:
            with executor:
                report(f"{header} on {executor.description}")
                clock = time.perf_counter()
                eta_model, pending = EtaModel(), {task.key: task.labels for task in tasks}
                for count, outcome in enumerate(executor.run(tasks, retries=retries, timeout_s=timeout_s),
                                                start=1):
                    rows[outcome.row["key"]] = {**outcome.row, **by_key[outcome.row["key"]].columns}
                    failures += outcome.row.get("status") != "ok"
                    elapsed = time.perf_counter() - clock
                    labels = pending.pop(outcome.row["key"], outcome.row)
                    eta_model.add(labels, float(outcome.row.get("wall_s") or 0.0))
                    report(_progress_line(total - len(tasks) + count, total, outcome, failures, count / elapsed,
                                          eta_model.eta_s(pending.values(), elapsed)))
        for task in tasks:  # a run that wrote its summary just as it was abandoned is finished all the same
            if task.key not in rows and (done := _finished(Path(task.folder))) is not None:
                rows[task.key] = {"key": task.key, **done, **by_key[task.key].columns}
        table = summary_table([rows[key] for key in experiment.keys if key in rows])
        interrupted = None
        if signals.signal_number is not None and len(rows) < total:
            interrupted = {"signal": signal.Signals(signals.signal_number).name, "finished": len(rows),
                           "unfinished": total - len(rows)}
        write_parquet(out / "summary.parquet", table)
        _write_csv(out / "summary.csv", table)
        write_json(out / MANIFEST_FILE, manifest(experiment, started, executor=executor.description,
                                                 retries=retries, timeout_s=timeout_s, interrupted=interrupted))
    if interrupted is not None:
        failed = int((table["status"] != "ok").sum()) if len(table) else 0
        raise SweepInterrupted(
            f"interrupted by {interrupted['signal']}: {len(rows)} of {total} runs finished"
            f"{f' ({failed} failed)' if failed else ''}, their table and the manifest are in {out}; "
            "rerun the same command to resume", signal_number=signals.signal_number, table=table)
    return table


def manifest(experiment: Experiment, started: str, *, interrupted: dict[str, Any] | None = None,
             **sweep_options: Any) -> dict[str, Any]:
    """Provenance of a results folder: the experiment file's and scenarios' hashes, versions, times, how
    the last sweep ran (``sweep_options``) and whether it was ``interrupted`` (None, or the signal's name
    and the numbers of finished and unfinished runs)."""
    return {"interrupted": interrupted,
            "experiment": str(experiment.source), "experiment_sha256": _file_hash(experiment.source),
            "runs": len(experiment.runs),
            "scenarios": {name: asdict(inputs) for name, inputs in experiment.scenarios.items()},
            "network_variants": {planned.variant.name: {"values": planned.variant.values,
                                                        "digest": planned.variant.digest,
                                                        "folder": f"{NETWORKS_FOLDER}/{planned.variant.folder_name}"}
                                 for planned in experiment.runs if planned.variant is not None},
            "versions": {package: _version(package) for package in
                         ("cosim", "eclipse-sumo", "libsumo", "numpy", "scipy", "cvxpy", "pandas", "distributed")},
            "python": sys.version.split()[0], "sweep": sweep_options, "started": started,
            "finished": datetime.now(timezone.utc).isoformat()}


__all__ = ["GRACE_S", "Experiment", "ExperimentFile", "NetworkVariant", "PlannedRun", "materialise_variants", "ScenarioInputs", "SweepInterrupted",
           "load_experiment", "run_key", "summary_table", "sweep"]
