"""Run planners on study cases and measure them: the table behind ``cosim plan``, and its figures."""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.planning import safety
from cosim.planning.base import PlanRequest, PlanResult
from cosim.planning.cases import StudyCase
from cosim.planning.comfort import comfort
from cosim.planning.obstacles import predict
from cosim.planning.registry import make_planner
from cosim.planning.trajectory import TrajectorySamples

TIMING_REPEATS = 5  # warm plans timed per row (the first, which compiles cvxpy problems, is not timed)


@dataclass(frozen=True)
class ObstacleTraces:
    """Per obstacle and sample: car-following TTC, Euclidean TTC, centre distance, bumper gap."""

    names: list[str]
    ttc: np.ndarray
    ttc_euclidean: np.ndarray
    distance: np.ndarray
    gap: np.ndarray


def obstacle_traces(request: PlanRequest, samples: TrajectorySamples) -> ObstacleTraces:
    ego = request.ego
    rows: dict[str, list[np.ndarray]] = {"ttc": [], "euc": [], "dist": [], "gap": []}
    names = []
    for i, obstacle in enumerate(request.obstacles):
        m = predict(obstacle, samples.t)
        names.append(obstacle.name or f"obstacle {i + 1}")
        rows["ttc"].append(safety.car_following_ttc(samples.s, samples.d, samples.s_dot, m.s, m.d, m.vs,
                                                    ego_length=ego.length, ego_width=ego.width,
                                                    obs_length=obstacle.length, obs_width=obstacle.width))
        rows["euc"].append(safety.euclidean_ttc(samples.s, samples.d, samples.s_dot, samples.d_dot,
                                                m.s, m.d, m.vs, m.vd))
        rows["dist"].append(safety.centre_distance(samples.s, samples.d, m.s, m.d))
        rows["gap"].append(np.where(safety.lateral_overlap(samples.d, m.d, ego.width, obstacle.width),
                                    safety.bumper_gap(samples.s, m.s, ego.length, obstacle.length), np.nan))
    shape = (0, samples.t.size)
    as_array = lambda key: np.array(rows[key]) if rows[key] else np.zeros(shape)  # noqa: E731
    return ObstacleTraces(names, as_array("ttc"), as_array("euc"), as_array("dist"), as_array("gap"))


def measure(case: StudyCase, planner_name: str) -> tuple[dict[str, object], PlanResult]:
    """One table row for ``planner_name`` on ``case`` (keys of ``cosim.schema.PLAN_STUDY_COLUMNS`` and more)."""
    planner = make_planner(planner_name, case.parameters)
    result = planner.plan(case.request)
    timings = []
    for _ in range(TIMING_REPEATS):
        started = time.perf_counter()
        planner.plan(case.request)
        timings.append(1e3 * (time.perf_counter() - started))
    samples = result.trajectory.sample(case.parameters.sample_dt_s)
    traces = obstacle_traces(case.request, samples)
    c = comfort(samples)
    finite_min = lambda a: float(np.min(a)) if a.size else float("inf")  # noqa: E731
    report = result.report
    row: dict[str, object] = {
        "case": case.case,
        "config": case.config,
        "planner": planner_name,
        "max_lat_jerk_m_s3": c.max_lat_jerk_m_s3,
        "rms_lat_jerk_m_s3": c.rms_lat_jerk_m_s3,
        "max_lat_acc_m_s2": c.max_lat_acc_m_s2,
        "max_curvature_1_m": c.max_curvature_1_m,
        "mean_curvature_1_m": c.mean_curvature_1_m,
        "min_ttc_s": finite_min(traces.ttc),
        "min_ttc_euclidean_s": finite_min(traces.ttc_euclidean),
        "ttc_violations": safety.ttc_violations(traces.ttc, case.parameters.t_safe_s),
        "ttc_violations_euclidean": safety.ttc_violations(traces.ttc_euclidean, case.parameters.t_safe_s),
        "min_distance_m": finite_min(traces.distance),
        "min_gap_m": float(np.nanmin(traces.gap)) if np.any(np.isfinite(traces.gap)) else float("inf"),
        "duration_s": float(sum(report.durations_s)),
        "start_delay_s": report.start_delay_s,
        "solve_ms": statistics.median(timings),
        "iterations": report.iterations,
        "qp_solves": report.qp_solves,
        "status": report.status,
        "durations_s": list(report.durations_s),
        "junction_ratios": [None if np.isnan(r) else r for r in report.junction_ratios],
        "junction_states": [[None if np.isnan(v) else v for v in s] for s in report.junction_states],
        "cost": None if np.isnan(report.cost) else report.cost,
        "cost_terms": dict(report.cost_terms),
        "feasible": report.feasible,
        "delays_s": list(report.delays_s),
        "target_speeds_m_s": list(report.target_speeds_m_s),
        "candidates_evaluated": report.candidates_evaluated,
        "t_safe_s": case.parameters.t_safe_s,
    }
    return row, result


def write_figures(case: StudyCase, results: dict[str, PlanResult], out_dir: Path) -> list[Path]:
    """Trajectory, gap, TTC and lateral jerk over time for all planners (paper Figs. 7-10, 30) as PNG."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    out_dir.mkdir(parents=True, exist_ok=True)
    dt = case.parameters.sample_dt_s
    sampled = {name: r.trajectory.sample(dt) for name, r in results.items()}
    traces = {name: obstacle_traces(case.request, s) for name, s in sampled.items()}
    stem = f"{case.case}-{case.config}"
    written = []

    def save(fig: Figure, name: str) -> None:
        path = out_dir / f"{stem}-{name}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        written.append(path)

    fig = Figure(figsize=(9, 3.6))
    ax = fig.add_subplot()
    for name, s in sampled.items():
        ax.plot(s.s, s.d, label=name)
    times = next(iter(sampled.values())).t
    for i, obstacle in enumerate(case.request.obstacles):
        m = predict(obstacle, times)
        ax.plot(m.s, m.d, "k:", lw=1, label=(obstacle.name or f"obstacle {i + 1}") if i == 0 else None)
    ax.set(xlabel="longitudinal position s [m]", ylabel="lateral offset d [m]", title=f"{stem}: ego paths")
    ax.legend(fontsize=8)
    save(fig, "trajectory")

    for key, label, unit in (("gap", "bumper gap (laterally overlapping)", "m"),
                             ("distance", "centre distance", "m"), ("ttc", "car-following TTC", "s")):
        fig = Figure(figsize=(9, 3.6))
        ax = fig.add_subplot()
        for name, s in sampled.items():
            values = getattr(traces[name], key)
            for i in range(values.shape[0]):
                shown = np.where(np.isfinite(values[i]), values[i], np.nan)
                ax.plot(s.t, shown, label=f"{name} / {traces[name].names[i]}", lw=1.2)
        if key == "ttc":
            ax.axhline(case.parameters.t_safe_s, color="r", ls="--", lw=1, label="T_safe")
        ax.set(xlabel="time [s]", ylabel=f"{label} [{unit}]", title=f"{stem}: {label}")
        ax.legend(fontsize=6, ncol=2)
        save(fig, key)

    fig = Figure(figsize=(9, 3.6))
    ax = fig.add_subplot()
    for name, s in sampled.items():
        ax.plot(s.t, s.d_dddot, label=name)
    ax.set(xlabel="time [s]", ylabel="lateral jerk [m/s3]", title=f"{stem}: lateral jerk")
    ax.legend(fontsize=8)
    save(fig, "jerk")
    return written
