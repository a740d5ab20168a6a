"""Example traces: one run per planner of one scenario, from the per-step ego tables of a results folder.

**Which run.** Per scenario, the (density, seed) at which the most planners (x configs) of the scenario
have an ok run; among those the highest density, then the lowest seed. When every planner ran ok at some
seed, this is the highest density with such a seed and its lowest such seed, so the example shows the
heaviest traffic studied and every planner with the same seed, i.e. the same inserted traffic, which then
differs between the runs only through the ego's own behaviour. The
caption names the density, the seed, the key of every run shown and the planners without an ok run there.
Only the per-step tables of those runs are read (``runs/<key>/ego_steps.parquet``, or ``.csv``, as
``cosim sweep`` writes them); a folder without them gets a one-line note instead of the figure.

**Panels** (time axis: simulation time [s], the same clock for every run):

* Lateral displacement of the ego from the lane it started in [m], left positive, 0 at its first logged
  step. The logged ``route_d_m`` is measured from the lane the *current* manoeuvre started in, so it
  resets at each manoeuvre's end and is undefined on a junction's internal edges; summing its
  step-to-step changes undoes the resets (a lane change to the left then ends at +1 lane width). A step
  where ``route_d_m`` jumps or is undefined uses the change of SUMO's lateral lane position
  (``lateral_offset_m``) instead, which is continuous along connected lanes, so a lane change finished
  inside a junction still counts. A change faster than ``MAX_LATERAL_SPEED_M_S`` (at most
  ``MAX_STEP_CHANGE_M`` per step) is a switch of reference lane, not motion; a step where both columns
  switch adds nothing. Both columns refer to the front-bumper centre.
* Per-step minimum car-following TTC and TTC_2D over the neighbours [s], values above the report's cap
  (10 s, ``inf`` = no conflict) drawn at the cap, with the TTC-penalised planner's T_safe and the
  exposure threshold of TET@3s / TIT@3s (3 s) marked. T_safe is each drawn run's own, read from its
  ``runs/<key>/resolved.json`` (``settings.controller.planner.t_safe_s``, after the config's overrides), so
  an ablation with another T_safe shows its own line (one line per distinct value, labelled with the runs
  that have it when they differ); runs without a readable ``resolved.json`` get no T_safe line and the
  caption says so.
* Per-step minimum gap to a laterally overlapping neighbour, between the outlines (docs/measures.md) [m];
  breaks in the line are steps without such a neighbour.

Lines of several planners that coincide (e.g. before the ego's first manoeuvre) are drawn thick under thin
so that all stay visible.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from cosim.jsonio import from_json

from .figures import line_style, planner_series
from .errors import ReportError
from .load import STATUS_OK, read_table
from .measures import TTC_CAP_S, axis_label

RUNS_FOLDER = "runs"
EGO_STEPS_FILE_NAMES: tuple[str, ...] = ("ego_steps.parquet", "ego_steps.csv")
RESOLVED_FILE = "resolved.json"  # a run's every effective setting (cosim.experiment.runner)
T_SAFE_FIELD: tuple[str, ...] = ("settings", "controller", "planner", "t_safe_s")  # [s] its path in resolved.json
EXPOSURE_TAU_S = 3.0  # [s] TTC threshold of the exposure measures TET@3s and TIT@3s
MAX_LATERAL_SPEED_M_S = 10.0  # [m/s] faster lateral change = reference-lane switch (the ego vType's maxSpeedLat)
MAX_STEP_CHANGE_M = 1.5  # [m] largest one-step lateral change taken as motion, well below one lane width
TIME_LABEL = "simulation time [s]"
LATERAL_LABEL = "lateral offset from\nstart lane [m], left +"
_TTC_COLUMNS: tuple[str, ...] = ("min_ttc_s", "min_ttc2d_s")
_LATERAL_COLUMNS: tuple[str, ...] = ("time_s", "route_d_m", "lateral_offset_m")
_PANEL_HEIGHT_IN = 2.3  # [in]
_FIGURE_WIDTH_IN = 12.0  # [in]


@dataclass(frozen=True)
class ExampleChoice:
    """The runs shown for one scenario: ``runs`` holds their summary rows (one per planner x config)."""

    scenario: str
    density_veh_h_lane: float
    seed: int
    runs: pd.DataFrame
    labels: dict[tuple[str, str], str]
    """(planner, config) -> legend label, for every planner x config of the scenario."""
    missing: tuple[str, ...]
    """Labels of the planners (x configs) of the scenario without an ok run at this density and seed."""


@dataclass(frozen=True)
class ExampleTraces:
    """One scenario's example: the figure (None when no per-step table was found) and its caption."""

    choice: ExampleChoice | None
    figure: Figure | None
    caption: str


def choose_example(scenario_runs: pd.DataFrame) -> ExampleChoice | None:
    """The example runs of one scenario's summary rows by the module's rule; None without ok runs."""
    ok = scenario_runs[scenario_runs["status"] == STATUS_OK]
    if ok.empty:
        return None
    labels = {(planner, config): label for planner, config, label, _ in planner_series(scenario_runs)}
    counts = ok.groupby(["density_veh_h_lane", "seed"]).size().reset_index(name="n_ok")
    counts["negative_seed"] = -counts["seed"]
    best = counts.sort_values(["n_ok", "density_veh_h_lane", "negative_seed"], ascending=False).iloc[0]
    density, seed = float(best["density_veh_h_lane"]), int(best["seed"])
    chosen = ok[(ok["density_veh_h_lane"] == density) & (ok["seed"] == seed)].sort_values(["planner", "config"])
    present = set(zip(chosen["planner"], chosen["config"]))
    missing = tuple(label for pair, label in labels.items() if pair not in present)
    return ExampleChoice(str(scenario_runs["scenario"].iloc[0]), density, seed, chosen.reset_index(drop=True),
                         labels, missing)


def ego_steps_path(results_dir: Path, key: str) -> Path | None:
    """Path of the per-step ego table of run ``key`` in ``results_dir``, None if there is none."""
    for name in EGO_STEPS_FILE_NAMES:
        candidate = results_dir / RUNS_FOLDER / key / name
        if candidate.is_file():
            return candidate
    return None


def run_t_safe(results_dir: Path, key: str) -> float | str:
    """The TTC threshold T_safe [s] of run ``key``, from ``runs/<key>/resolved.json``; a short reason (str)
    when the file is absent, unreadable or lacks a positive finite ``settings.controller.planner.t_safe_s``."""
    path = results_dir / RUNS_FOLDER / key / RESOLVED_FILE
    if not path.is_file():
        return f"no {RESOLVED_FILE}"
    try:
        value: object = from_json(json.loads(path.read_text(encoding="utf-8")), null=None)
    except (OSError, ValueError):
        return f"{RESOLVED_FILE} unreadable"
    for name in T_SAFE_FIELD:
        value = value.get(name) if isinstance(value, dict) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        return f"{RESOLVED_FILE} has no positive {'.'.join(T_SAFE_FIELD)}"
    return float(value)


def lateral_displacement(steps: pd.DataFrame) -> np.ndarray:
    """The ego's lateral displacement from its start lane [m] at every row of a per-step ego table (see
    the module docstring): 0 at the first row, left positive."""
    time_s = steps["time_s"].to_numpy(float)
    limit = np.minimum(MAX_LATERAL_SPEED_M_S * np.abs(np.diff(time_s)), MAX_STEP_CHANGE_M)
    route_change = np.diff(steps["route_d_m"].to_numpy(float))
    lane_change = np.diff(steps["lateral_offset_m"].to_numpy(float))
    use_route = np.isfinite(route_change) & (np.abs(route_change) <= limit)
    use_lane = ~use_route & np.isfinite(lane_change) & (np.abs(lane_change) <= limit)
    change = np.where(use_route, route_change, np.where(use_lane, lane_change, 0.0))
    return np.r_[0.0, np.cumsum(change)]


def capped_ttc(values: np.ndarray) -> np.ndarray:
    """TTC values [s] with everything above ``TTC_CAP_S`` (``inf`` included) at the cap; NaN stays NaN."""
    return np.minimum(np.asarray(values, dtype=float), TTC_CAP_S)


def _line_width(index: int, count: int) -> float:
    """[pt] thick under thin: the first series is drawn widest."""
    return 1.0 + 2.6 * (count - 1 - index) / max(1, count - 1)


def _draw(axis: Axes, traces: list[tuple[str, str, str, np.ndarray, np.ndarray]], colours: dict[str, str],
          configs: list[str]) -> None:
    for index, (planner, config, label, time_s, values) in enumerate(traces):
        axis.plot(time_s, values, color=colours[planner], linestyle=line_style(config, configs),
                  linewidth=_line_width(index, len(traces)), label=label)


def _note(axis: Axes, text: str) -> None:
    axis.text(0.5, 0.5, text, transform=axis.transAxes, ha="center", va="center")


def _t_safe_lines(t_safe: dict[tuple[str, str], float], labels: dict[tuple[str, str], str]) -> list[tuple[float, str]]:
    """(T_safe [s], legend label) per distinct value of the runs' T_safe; the label names the runs when the
    values differ."""
    values = sorted(set(t_safe.values()))
    if len(values) == 1:
        return [(values[0], f"T_safe {values[0]:g} s")]
    return [(value, f"T_safe {value:g} s ({', '.join(labels[pair] for pair in sorted(t_safe) if t_safe[pair] == value)})")
            for value in values]


def example_figure(choice: ExampleChoice, steps: dict[tuple[str, str], pd.DataFrame],
                   colours: dict[str, str], t_safe: dict[tuple[str, str], float] | None = None) -> Figure:
    """The four panels of the module docstring for the per-step tables ``steps`` of ``choice``'s runs,
    keyed by (planner, config); ``t_safe`` holds the T_safe [s] of the runs whose ``resolved.json`` gives it
    (none: no T_safe line)."""
    figure = Figure(figsize=(_FIGURE_WIDTH_IN, 4 * _PANEL_HEIGHT_IN), layout="constrained")
    lateral, ttc, ttc_2d, gap = figure.subplots(4, 1, sharex=True)
    figure.suptitle(f"Example run of scenario {choice.scenario}: {choice.density_veh_h_lane:g} veh/h/lane, "
                    f"seed {choice.seed} (one run per planner, same seed)")
    configs = sorted({config for _, config in choice.labels})
    ordered = sorted(steps.items())

    def traces(column: str) -> list[tuple[str, str, str, np.ndarray, np.ndarray]]:
        rows = []
        for (planner, config), frame in ordered:
            if column not in frame.columns:
                continue
            values = lateral_displacement(frame) if column == "route_d_m" else frame[column].to_numpy(float)
            if column in _TTC_COLUMNS:
                values = capped_ttc(values)
            rows.append((planner, config, choice.labels[planner, config], frame["time_s"].to_numpy(float), values))
        return rows

    lateral_traces = [row for row in traces("route_d_m")
                      if all(column in steps[row[0], row[1]].columns for column in _LATERAL_COLUMNS)]
    _draw(lateral, lateral_traces, colours, configs)
    lateral.set_ylabel(LATERAL_LABEL, fontsize="small")
    if lateral_traces:
        lateral.legend(fontsize="small", loc="best")
    for axis, column in ((ttc, "min_ttc_s"), (ttc_2d, "min_ttc2d_s")):
        column_traces = traces(column)
        _draw(axis, column_traces, colours, configs)
        for value, label in _t_safe_lines(t_safe or {}, choice.labels):
            axis.axhline(value, color="#d62728", linestyle="--", linewidth=1, label=label)
        axis.axhline(EXPOSURE_TAU_S, color="#d62728", linestyle=":", linewidth=1,
                     label=f"TET/TIT threshold {EXPOSURE_TAU_S:g} s")
        axis.set_ylim(0.0, TTC_CAP_S * 1.05)
        axis.set_ylabel(f"per-step {axis_label(column)}\n(≥ {TTC_CAP_S:g} s at {TTC_CAP_S:g})", fontsize="small")
        if not column_traces:
            _note(axis, f"{column} not logged in these runs' per-step tables")
        elif all(np.all(np.isnan(values) | (values >= TTC_CAP_S)) for *_, values in column_traces):
            _note(axis, f"every step: ≥ {TTC_CAP_S:g} s or no conflict")
        handles = [line for line in axis.get_lines() if str(line.get_label()).startswith(("T_safe", "TET"))]
        axis.legend(handles=handles, fontsize="small", loc="lower right")
    gap_traces = traces("min_gap_m")
    _draw(gap, gap_traces, colours, configs)
    if not gap_traces:
        _note(gap, "min_gap_m not logged in these runs' per-step tables")
    elif any(np.nanmin(values, initial=np.inf) < 0 for *_, values in gap_traces):
        gap.axhline(0.0, color="#d62728", linestyle=":", linewidth=1)
    gap.set_ylabel(f"per-step {axis_label('min_gap_m')}", fontsize="small")
    gap.set_xlabel(TIME_LABEL)
    for axis in (lateral, ttc, ttc_2d, gap):
        axis.grid(alpha=0.3)
    return figure


def read_example_steps(
    results_dir: Path, choice: ExampleChoice
) -> tuple[dict[tuple[str, str], pd.DataFrame], list[str]]:
    """Per-step ego tables of the chosen runs, by (planner, config), and a note for every run whose table
    is absent or unreadable."""
    steps: dict[tuple[str, str], pd.DataFrame] = {}
    problems: list[str] = []
    for row in choice.runs.itertuples(index=False):
        label = choice.labels[row.planner, row.config]
        path = ego_steps_path(results_dir, str(row.key))
        if path is None:
            problems.append(f"{label}: no per-step table")
            continue
        try:
            frame = read_table(path)
        except ReportError:
            problems.append(f"{label}: {path.name} unreadable")
            continue
        if "time_s" not in frame.columns or frame.empty:
            problems.append(f"{label}: {path.name} has no time_s rows")
            continue
        steps[row.planner, row.config] = frame.sort_values("time_s").reset_index(drop=True)
    return steps, problems


def scenario_example(results_dir: Path, scenario_runs: pd.DataFrame, colours: dict[str, str]) -> ExampleTraces:
    """The example figure and its caption for one scenario's summary rows (see the module docstring)."""
    choice = choose_example(scenario_runs)
    if choice is None:
        return ExampleTraces(None, None, "No example run: the scenario has no ok run.")
    steps, problems = read_example_steps(results_dir, choice)
    if not steps:
        return ExampleTraces(choice, None, f"No example traces: the results folder has no per-step tables of these "
                                           f"runs ({RUNS_FOLDER}/<key>/{EGO_STEPS_FILE_NAMES[0]}).")
    rule = ("the highest demand with a seed at which every planner ran ok, and its lowest such seed"
            if not choice.missing else
            f"no seed has an ok run of every planner; the demand and seed with the most ({len(choice.runs)}), "
            f"without {', '.join(choice.missing)}")
    keys = "; ".join(f"{choice.labels[row.planner, row.config]} {row.key}" for row in choice.runs.itertuples())
    caption = f"Run chosen: {rule}. Run keys: {keys}."
    if problems:
        caption += f" Not drawn: {'; '.join(problems)}."
    t_safe: dict[tuple[str, str], float] = {}
    unknown = []
    for row in choice.runs.itertuples(index=False):
        if (row.planner, row.config) not in steps:
            continue
        value = run_t_safe(results_dir, str(row.key))
        if isinstance(value, str):
            unknown.append(f"{choice.labels[row.planner, row.config]}: {value}")
        else:
            t_safe[row.planner, row.config] = value
    if unknown:
        caption += f" T_safe not marked for {'; '.join(unknown)}."
    return ExampleTraces(choice, example_figure(choice, steps, colours, t_safe), caption)
