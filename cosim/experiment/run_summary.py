"""A run's summary as a pure function of what the run stored: its two per-step tables and ``run.json``.

``run.json`` holds what the per-step tables cannot: the run's identity and timing, SUMO's event
reports (collisions, ego teleports), counts (inserted, demanded, arrived, running), the induction-loop
counts at the end of the warm-up and at the end, the network mean speed, and the mission outcome (judged
online, from lane-continuation data SUMO gives only during the run). The runner computes the summary it
writes with :func:`summarise_run` on the same data, so ``cosim measures RUN_DIR`` (:func:`recompute`)
reproduces ``summary.json`` exactly from stored files, and measures can be redefined and recomputed
without rerunning SUMO.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import pandas as pd

import functools
import hashlib

from cosim.errors import InputError
from cosim.experiment.store import EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE, SUMMARY_FILE, read_json
from cosim.measures import outcome
from cosim.measures.summary import summarise
from cosim.schema import EGO_RUNNER_COLUMNS, RUN_SUMMARY_COLUMNS

RUN_FILE = "run.json"
SUMMARY_CODE = ("measures/", "experiment/run_summary.py", "schema.py")  # what a run's summary depends on
REPORT_CODE = "analysis/"  # below cosim/: the report code, in no digest
SUMMARY_CODE_FILE = "summary_code.txt"  # per run: the summary-code fingerprint its summary.json was made with


@functools.lru_cache(maxsize=1)
def summary_fingerprint() -> str:
    """A hash of the code a run's summary is computed with (:data:`SUMMARY_CODE`, below ``cosim/``)."""
    return code_digest(lambda name: name.startswith(SUMMARY_CODE))


def code_digest(select: Callable[[str], bool], *, extra: tuple[Path, ...] = ()) -> str:
    """A hash (16 hex digits) of the ``cosim`` package's Python files whose path below ``cosim/`` passes
    ``select``, names and contents, and of the ``extra`` files. The report code (``cosim/analysis``: a link
    to the top-level ``analysis/`` in a checkout, a folder in a wheel) reads finished runs only and is
    never part of a digest, so a report fix reruns and re-summarises nothing."""
    package = Path(__file__).resolve().parents[1]
    names = ((p, p.relative_to(package).as_posix()) for p in package.rglob("*.py"))
    files = sorted(p for p, name in names if not name.startswith(REPORT_CODE) and select(name)) + list(extra)
    digest = hashlib.sha256()
    for path in files:
        digest.update(str(path.relative_to(package.parent) if path.is_relative_to(package.parent) else path.name)
                      .encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def mark_summary_code(folder: str | Path, fingerprint: str | None = None) -> None:
    """Record in a run folder which summary code its ``summary.json`` was made with (written by the run
    itself, before its summary, so a finished run always carries it)."""
    (Path(folder) / SUMMARY_CODE_FILE).write_text((fingerprint or summary_fingerprint()) + "\n", encoding="utf-8")
FREE_SPEED_COLUMN = EGO_RUNNER_COLUMNS[0]  # the speed the ego wanted [m/s]


@dataclass
class RunEvents:
    """The contents of ``run.json`` (units in the names)."""

    scenario: str
    planner: str
    config: str
    density_veh_h_lane: float
    seed: int
    ego_id: str
    step_length_s: float
    warmup_s: float
    duration_s: float
    status: str = "ok"
    error: str = ""
    wall_s: float = math.nan
    sim_s: float = math.nan
    ego_depart_s: float = math.nan
    mission_success: bool = False
    mission_accomplished_s: float = math.nan
    sumo_collisions: list[tuple[float, str, str]] = field(default_factory=list)
    ego_teleports: int = 0
    inserted: int = 0
    demanded: int = 0
    arrived: int = 0
    running: int = 0
    loop_counts_warmup: dict[str, int] = field(default_factory=dict)
    loop_counts_end: dict[str, int] = field(default_factory=dict)
    mean_speed_m_s: float = math.nan
    sumo_command: list[str] = field(default_factory=list)  # the SUMO command line of the run (as in resolved.json)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, payload: dict[str, Any]) -> "RunEvents":
        events = cls(**payload)
        events.sumo_collisions = [tuple(item) for item in events.sumo_collisions]  # type: ignore[misc]
        return events


def summarise_run(ego: pd.DataFrame, neighbours: pd.DataFrame, events: RunEvents) -> dict[str, Any]:
    """The one-row summary (``cosim.schema.RUN_SUMMARY_COLUMNS`` first, then extra counts)."""
    values: dict[str, Any] = {
        "scenario": events.scenario, "planner": events.planner, "config": events.config,
        "density_veh_h_lane": float(events.density_veh_h_lane), "seed": events.seed, "status": events.status,
        "error": events.error, "wall_s": events.wall_s, "sim_s": events.sim_s,
    }
    if events.status == "ok":
        dt = events.step_length_s
        if len(ego):
            values.update(summarise(ego, neighbours, step_length_s=dt, ego_id=events.ego_id,
                                    sumo_collisions=events.sumo_collisions, ego_teleports=events.ego_teleports))
            values["ego_travel_time_s"] = outcome.ego_travel_time_s(ego, step_length_s=dt)
            values["ego_time_loss_s"] = outcome.ego_time_loss_s(
                ego, step_length_s=dt, free_speed_m_s=ego.sort_values("time_s")[FREE_SPEED_COLUMN].to_numpy())
            values["planner_fallbacks"] = outcome.planner_fallbacks(ego)
        values["mission_success"] = bool(events.mission_success)
        values["mission_time_s"] = events.mission_accomplished_s - events.ego_depart_s \
            if events.mission_success else math.nan
        counted = sum(events.loop_counts_end.values()) - sum(events.loop_counts_warmup.values())
        values["throughput_veh_h"] = outcome.throughput_veh_h(counted, events.duration_s - events.warmup_s)
        values.update(inserted=events.inserted, demanded=events.demanded, arrived=events.arrived,
                      running=events.running, mean_speed_m_s=events.mean_speed_m_s)
        values.update(events.extra)
    ordered = {name: values.get(name, math.nan) for name in RUN_SUMMARY_COLUMNS}
    ordered.update({name: value for name, value in values.items() if name not in ordered})
    return ordered


def read_run(run_dir: str | Path) -> tuple[pd.DataFrame, pd.DataFrame, RunEvents]:
    """The stored tables and events of a run folder (InputError naming the missing file)."""
    folder = Path(run_dir)
    for name in (EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE, RUN_FILE):
        if not (folder / name).is_file():
            raise InputError(f"not a run folder: {name} is missing", source=str(folder))
    try:
        events = RunEvents.from_json(read_json(folder / RUN_FILE))
    except TypeError as exc:
        raise InputError(f"unexpected contents ({exc})", source=str(folder / RUN_FILE)) from None
    return (pd.read_parquet(folder / EGO_STEPS_FILE), pd.read_parquet(folder / NEIGHBOUR_STEPS_FILE), events)


def recompute(run_dir: str | Path) -> tuple[dict[str, Any], dict[str, tuple[Any, Any]]]:
    """(summary recomputed from the stored files, {column: (stored, recomputed)} where they differ)."""
    ego, neighbours, events = read_run(run_dir)
    fresh = summarise_run(ego, neighbours, events)
    stored_path = Path(run_dir) / SUMMARY_FILE
    stored = read_json(stored_path) if stored_path.is_file() else {}
    differences = {}
    for name, value in fresh.items():
        old = stored.get(name)
        same = old == value or (isinstance(old, float) and isinstance(value, float)
                                and math.isnan(old) and math.isnan(value))
        if not same:
            differences[name] = (old, value)
    return fresh, differences


__all__ = ["FREE_SPEED_COLUMN", "RUN_FILE", "RunEvents", "SUMMARY_CODE_FILE", "code_digest", "mark_summary_code",
           "read_run", "recompute", "summarise_run", "summary_fingerprint"]
