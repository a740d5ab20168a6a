"""Synthetic results tables with planted effects, for tests and for trying the report without SUMO.

Every measure of a run is ``base(density) + seed effect + planner shift + noise``; the seed effect is
shared by all planners of the same (density, seed), as common random numbers make it in real sweeps.
The values are plausible in magnitude, not physics: they exist to give the statistics known answers.

:func:`synthetic_ego_steps` writes the per-step ego table of one run with a known lane change, TTC dip and
gap, in the layout ``cosim sweep`` writes (``runs/<key>/ego_steps.parquet``, see :func:`write_ego_steps`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.jsonio import json_text
from cosim.schema import EGO_RUNNER_COLUMNS, EGO_STEP_COLUMNS

from .load import REQUIRED_COLUMNS
from .measures import MEASURE_COLUMNS

LANES = 2  # lanes the synthetic demand is spread over
SYNTHETIC_T_SAFE_S = 2.5  # [s] the T_safe that write_results records for every run
SIM_S = 600.0  # [s] simulated time of every synthetic run


@dataclass(frozen=True)
class SyntheticSpec:
    """What to generate. ``shifts[planner][measure]`` is added to that planner's values."""

    planners: Sequence[str] = ("quintic", "ttc-double-quintic", "sumo")
    densities: Sequence[float] = (600.0, 1200.0, 1800.0)  # [veh/h/lane]
    seeds: Sequence[int] = tuple(range(10))
    scenario: str = "onramp"
    config: str = "default"
    shifts: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    seed_sd: float = 1.0  # SD of the shared per-seed effect, in units of each measure's scale
    noise_sd: float = 0.2  # SD of the per-run noise, in units of each measure's scale
    failed: frozenset[tuple[str, float, int]] = frozenset()  # (planner, density, seed) runs that fail
    no_conflict_share: float = 0.1  # share of runs whose min TTC is inf (no conflict)
    random_seed: int = 7


def _scale(measure: str, density: float) -> tuple[float, float]:
    """(base value, scale) of a measure at a density [veh/h/lane]."""
    load = density / 1000.0
    if measure in ("min_ttc_s", "min_ttc2d_s"):
        return 6.0 / (1 + load), 0.5
    if measure.startswith("tet_") or measure.startswith("tit_"):
        return 2.0 * load, 0.4
    if measure.startswith("share_"):
        return 0.05 * load, 0.01
    if measure in ("min_gap_m",):
        return 20.0 / (1 + load), 2.0
    if measure in ("collisions", "hdv_emergency_brakes", "hdv_brakes_caused", "ego_teleports", "planner_fallbacks"):
        return 0.0, 0.0
    return 5.0 + load, 0.5


def synthetic_runs(spec: SyntheticSpec = SyntheticSpec()) -> pd.DataFrame:
    """A results table with every column ``analysis.load`` requires, one row per planned run."""
    rng = np.random.default_rng(spec.random_seed)
    seed_effects = {
        (density, seed): rng.normal(0.0, 1.0, len(MEASURE_COLUMNS)) for density in spec.densities for seed in spec.seeds
    }
    rows: list[dict[str, object]] = []
    for planner in spec.planners:
        shifts = spec.shifts.get(planner, {})
        for density in spec.densities:
            for seed in spec.seeds:
                row: dict[str, object] = {column: np.nan for column in REQUIRED_COLUMNS}
                key_text = f"{spec.scenario}|{density}|{planner}|{spec.config}|{seed}"
                row.update(
                    key=hashlib.sha256(key_text.encode()).hexdigest()[:16],
                    scenario=spec.scenario,
                    planner=planner,
                    config=spec.config,
                    density_veh_h_lane=float(density),
                    seed=int(seed),
                    wall_s=1.0,
                    sim_s=SIM_S,
                )
                if (planner, density, seed) in spec.failed:
                    row.update(status="failed", error="SimulationError: synthetic failure")
                    rows.append(row)
                    continue
                row.update(status="ok", error="")
                noise = rng.normal(0.0, 1.0, len(MEASURE_COLUMNS))
                for index, measure in enumerate(MEASURE_COLUMNS):
                    base, scale = _scale(measure, density)
                    value = base + scale * (spec.seed_sd * seed_effects[density, seed][index] + spec.noise_sd * noise[index])
                    row[measure] = value + shifts.get(measure, 0.0)
                for measure in ("tet_1_5s_s", "tet_3s_s", "tit_1_5s_s2", "tit_3s_s2", "min_gap_m"):
                    row[measure] = max(0.0, float(row[measure]))
                demanded = round(density * LANES * SIM_S / 3600.0)
                inserted = min(demanded, round(1900.0 * LANES * SIM_S / 3600.0))
                row.update(
                    collisions=float(shifts.get("collisions", 0.0)),
                    hdv_emergency_brakes=0.0,
                    hdv_brakes_caused=0.0,
                    ego_teleports=0.0,
                    planner_fallbacks=0.0,
                    demanded=float(demanded),
                    inserted=float(inserted),
                    throughput_veh_h=inserted * 3600.0 / SIM_S + 20.0 * noise[0] + shifts.get("throughput_veh_h", 0.0),
                    mission_success=float(rng.random() < min(1.0, 0.95 - 0.1 * density / 1000.0 + shifts.get("mission_success", 0.0))),
                )
                if rng.random() < spec.no_conflict_share:
                    row["min_ttc_s"] = np.inf
                    row["min_ttc2d_s"] = np.inf
                rows.append(row)
    return pd.DataFrame(rows, columns=list(REQUIRED_COLUMNS))


@dataclass(frozen=True)
class SyntheticTrace:
    """One ego run: a rest-to-rest quintic lane change of ``lane_width_m`` to the left (``direction`` +1) or
    right (-1) starting at ``lane_change_start_s``; the reference lane of ``route_d_m`` switches to the
    target lane at its end (``route_d_m`` resets to 0, as the controller logs it). During ``junction_s``
    the ego is on an internal edge (``route_d_m`` NaN, lateral lane position continuous) and has no
    laterally overlapping neighbour (gap NaN). Car-following TTC is ``inf`` except during
    ``conflict_s``, where it falls linearly to ``min_ttc_s`` at its midpoint and rises again with slope
    ``ttc_slope``; TTC_2D is ``inf`` throughout; the gap is ``gap_m`` elsewhere."""

    lane_change_start_s: float = 70.0  # [s]
    lane_change_s: float = 4.0  # [s]
    lane_width_m: float = 3.2  # [m]
    direction: int = 1
    start_s: float = 60.0  # [s] first logged step
    duration_s: float = 30.0  # [s]
    step_s: float = 0.1  # [s]
    junction_s: tuple[float, float] | None = (72.5, 73.5)  # [s]
    conflict_s: tuple[float, float] = (80.0, 84.0)  # [s]
    min_ttc_s: float = 1.5  # [s]
    ttc_slope: float = 3.0  # [s/s]
    gap_m: float = 30.0  # [m]
    speed_m_s: float = 20.0  # [m/s]


def quintic_share(trace: SyntheticTrace, time_s: np.ndarray) -> np.ndarray:
    """Share 0..1 of the lane change done at ``time_s``: 10 u^3 - 15 u^4 + 6 u^5 of the elapsed share u."""
    u = np.clip((np.asarray(time_s, dtype=float) - trace.lane_change_start_s) / trace.lane_change_s, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def synthetic_ego_steps(trace: SyntheticTrace = SyntheticTrace()) -> pd.DataFrame:
    """The per-step ego table (``EGO_STEP_COLUMNS`` + ``EGO_RUNNER_COLUMNS``) of ``trace``."""
    time_s = trace.start_s + trace.step_s * np.arange(1, round(trace.duration_s / trace.step_s) + 1)
    displacement = trace.direction * trace.lane_width_m * quintic_share(trace, time_s)  # [m] from the start lane
    crossed = np.abs(displacement) >= trace.lane_width_m / 2
    lane_offset = displacement - trace.direction * trace.lane_width_m * crossed  # [m] from the current lane
    finished = time_s >= trace.lane_change_start_s + trace.lane_change_s
    route_d = np.where(finished, lane_offset, displacement)
    internal = np.zeros(time_s.size, dtype=bool)
    after_junction = np.zeros(time_s.size, dtype=bool)
    if trace.junction_s is not None:
        internal = (time_s >= trace.junction_s[0]) & (time_s <= trace.junction_s[1])
        after_junction = time_s > trace.junction_s[1]
    route_d = np.where(internal, np.nan, route_d)
    low, high = trace.conflict_s
    in_conflict = (time_s >= low) & (time_s <= high)
    ttc = np.where(in_conflict, trace.min_ttc_s + trace.ttc_slope * np.abs(time_s - (low + high) / 2), np.inf)
    start_lane, target_lane = (0, 1) if trace.direction > 0 else (1, 0)
    lane_index = np.where(internal, 0, np.where(crossed, target_lane, start_lane))
    columns = {
        "time_s": time_s, "x_m": trace.speed_m_s * (time_s - trace.start_s), "y_m": displacement,
        "heading_rad": 0.0, "speed_m_s": trace.speed_m_s, "accel_m_s2": 0.0, "length_m": 5.0, "width_m": 1.8,
        "edge_id": np.where(internal, ":junction_0", np.where(after_junction, "b", "a")),
        "lane_index": lane_index, "lane_pos_m": trace.speed_m_s * (time_s - trace.start_s),
        "lateral_offset_m": lane_offset, "route_d_m": route_d, "plan_d_m": route_d,
        "planner_state": np.where((time_s >= trace.lane_change_start_s) & ~finished, "lane_change", "keep"),
        "replanned": 0, "planner_fallback": 0, "free_speed_m_s": trace.speed_m_s,
        "min_ttc_s": ttc, "min_ttc2d_s": np.inf, "min_gap_m": np.where(internal, np.nan, trace.gap_m),
    }
    frame = pd.DataFrame({name: np.broadcast_to(columns[name], time_s.shape) for name in columns})
    return frame[list(EGO_STEP_COLUMNS + EGO_RUNNER_COLUMNS)]


def write_ego_steps(results_dir: Path, key: str, steps: pd.DataFrame) -> Path:
    """Write ``steps`` as the per-step ego table of run ``key`` (``runs/<key>/ego_steps.parquet``)."""
    folder = Path(results_dir) / "runs" / key
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "ego_steps.parquet"
    steps.to_parquet(path, index=False)
    return path


def write_resolved(results_dir: Path, key: str, t_safe_s: float = SYNTHETIC_T_SAFE_S) -> Path:
    """Write the part of run ``key``'s ``runs/<key>/resolved.json`` the report reads (the planner's T_safe [s]),
    where ``cosim run`` puts it (``settings.controller.planner.t_safe_s``)."""
    folder = Path(results_dir) / "runs" / key
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "resolved.json"
    path.write_text(json_text({"settings": {"controller": {"planner": {"t_safe_s": t_safe_s}}}}), encoding="utf-8")
    return path


def write_results(results_dir: Path, runs: pd.DataFrame, traces: bool = True) -> Path:
    """Write ``runs`` as ``summary.parquet`` of ``results_dir`` and, with ``traces``, a per-step ego table and
    a ``resolved.json`` (:func:`write_resolved`) for every ok run (a lane change starting 1 s later per run, so
    that the example lines differ)."""
    folder = Path(results_dir)
    folder.mkdir(parents=True, exist_ok=True)
    runs.to_parquet(folder / "summary.parquet", index=False)
    if traces:
        for index, key in enumerate(runs.loc[runs["status"] == "ok", "key"]):
            write_ego_steps(folder, str(key), synthetic_ego_steps(SyntheticTrace(lane_change_start_s=66.0 + index % 8)))
            write_resolved(folder, str(key))
    return folder


def ablation_runs(configs: Sequence[str] = ("default", "cautious", "eager"), seeds: int = 3) -> pd.DataFrame:
    """An ablation study: quintic and ttc-double-quintic in every config, sumo (which ignores configs) in
    ``default`` only, at two densities; each config shifts TET@3s and time loss by a known amount."""
    frames = []
    for index, config in enumerate(configs):
        planners = ("quintic", "ttc-double-quintic", "sumo") if config == "default" else ("quintic", "ttc-double-quintic")
        spec = SyntheticSpec(planners=planners, densities=(800.0, 1600.0), seeds=tuple(range(seeds)), config=config,
                             shifts={"ttc-double-quintic": {"tet_3s_s": -0.3 * index, "ego_time_loss_s": 0.5 * index}},
                             random_seed=11 + index)
        frames.append(synthetic_runs(spec))
    return pd.concat(frames, ignore_index=True)


def report_result_sets() -> dict[str, pd.DataFrame]:
    """The three grids every report must survive: the main job's (4 planners x 3 densities x 5 seeds, one
    failed run, with the newer ``min_pet_s`` column: every other run without an encounter), a single density
    with 2 seeds, and an ablation study with configs (:func:`ablation_runs`)."""
    main = synthetic_runs(SyntheticSpec(
        planners=("quintic", "double-quintic", "ttc-double-quintic", "sumo"), densities=(500.0, 1000.0, 1500.0),
        seeds=tuple(range(5)), shifts={"ttc-double-quintic": {"tet_3s_s": -0.5}},
        failed=frozenset({("sumo", 1500.0, 3)}),
    ))
    main["min_pet_s"] = np.where(np.arange(len(main)) % 2 == 0, np.inf, 1.0 + (np.arange(len(main)) % 7) * 0.5)
    return {
        "main": main,
        "single-density": synthetic_runs(SyntheticSpec(densities=(1000.0,), seeds=(1, 2))),
        "ablation": ablation_runs(),
    }
