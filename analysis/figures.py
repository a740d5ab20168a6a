"""Report figures drawn with matplotlib's object API on the Agg canvas (no pyplot, no global backend).

Every figure shows one scenario and survives any grid: densities are categories on the x axis (one
density or many sit evenly spaced, never at the edges), planners are drawn side by side within a density,
panels per density wrap into rows of at most ``MAX_COLUMNS``, figures are ``MIN_WIDTH_IN`` to
``MAX_WIDTH_IN`` wide and titles are short (the explanations are the report's captions);
:func:`analysis.figure_text.text_problems` checks that no text leaves its figure or runs into a title or label. Each planner
has one colour and one marker everywhere (:func:`planner_colours`, :func:`planner_markers`) and, when a
scenario has several ablation configs, one line style per config. Intervals are 95 % and clipped to the
measure's physical range: Wilson for shares of runs, t for means. Figures are PNGs at ``DPI`` shown at
``CSS_PX_PER_IN`` CSS pixels per inch (sharp on high-density screens).
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from scipy import stats

from .load import STATUS_OK
from .measures import TTC_CAP_S, axis_label, prepare_values

DENSITY_LABEL = "demand [veh/h/lane]"
# Fixed colours for the planners the tool ships (from matplotlib's tab10 palette); others take the spare ones
# in name order. The reference planner quintic is grey-black so the others stand out against it.
_FIXED_COLOURS: dict[str, str] = {
    "ttc-double-quintic": "#1f77b4",  # blue
    "double-quintic": "#ff7f0e",  # orange
    "quintic": "#444444",  # dark grey
    "sumo": "#2ca02c",  # green
    "bezier": "#9467bd",  # purple
    "bspline": "#8c564b",  # brown
}
_SPARE_COLOURS: tuple[str, ...] = ("#d62728", "#e377c2", "#bcbd22", "#17becf", "#7f7f7f")
_FIXED_MARKERS: dict[str, str] = {
    "ttc-double-quintic": "o", "double-quintic": "s", "quintic": "D", "sumo": "^", "bezier": "v", "bspline": "P",
}
_SPARE_MARKERS: tuple[str, ...] = ("X", "*", "h", "<", ">")
_LINE_STYLES: tuple[str, ...] = ("-", "--", ":", "-.")
_HATCHES: tuple[str, ...] = ("", "///", "...", "xx")  # box fill per config (first config plain)
_LEGEND_ROW_IN = 0.22  # [in] added to a figure's height per legend row below the panels
_DODGE_WIDTH = 0.7  # share of the space between two density categories that the planners of one density use
DPI = 200  # [px/in] of the embedded PNGs
CSS_PX_PER_IN = 100  # [CSS px/in] size at which they are shown
MIN_WIDTH_IN = 7.0  # [in] narrowest figure (700 CSS px)
MAX_WIDTH_IN = 13.0  # [in] widest figure (1300 CSS px: fits a 1400 px window with the page margins)
MAX_COLUMNS = 3  # panels per row
PANEL_HEIGHT_IN = 3.4  # [in]
FIGURE_MEASURES: tuple[str, ...] = (
"throughput_veh_h", "mission_success")
"""Measures the figures need in the cell summary table."""


def _assign(planners: Iterable[str], fixed: dict[str, str], spare: Sequence[str], fallback: str) -> dict[str, str]:
    names = sorted(set(planners))
    others = iter(spare)
    extra = {name: next(others, fallback) for name in names if name not in fixed}
    return {name: fixed.get(name) or extra[name] for name in names}


def planner_colours(planners: Iterable[str]) -> dict[str, str]:
    """Colour of every planner: shipped planners have fixed colours, others take the spare ones in name order."""
    return _assign(planners, _FIXED_COLOURS, _SPARE_COLOURS, "#000000")


def planner_markers(planners: Iterable[str]) -> dict[str, str]:
    """Marker of every planner, assigned like :func:`planner_colours`."""
    return _assign(planners, _FIXED_MARKERS, _SPARE_MARKERS, "o")


def figure_png(figure: Figure, dpi: int = DPI) -> bytes:
    """The figure rendered to PNG bytes on an Agg canvas."""
    FigureCanvasAgg(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)  # constrained layout already fits the margins
    return buffer.getvalue()


def css_size(figure: Figure) -> tuple[int, int]:
    """(width, height) [CSS px] at which the report shows ``figure``."""
    width, height = figure.get_size_inches()
    return round(width * CSS_PX_PER_IN), round(height * CSS_PX_PER_IN)


def planner_series(frame: pd.DataFrame) -> list[tuple[str, str, str, pd.DataFrame]]:
    """(planner, config, label, rows) for every planner x config of one scenario, sorted; the label names
    the config only when the scenario has several."""
    configs = sorted(frame["config"].unique())
    series = []
    for (planner, config), rows in frame.groupby(["planner", "config"], sort=True):
        label = planner if len(configs) == 1 else f"{planner} ({config})"
        series.append((planner, config, label, rows))
    return series


def line_style(config: str, configs: Sequence[str]) -> str:
    """Line style of ``config`` among the sorted ``configs`` of a scenario (solid for the first)."""
    return _LINE_STYLES[list(configs).index(config) % len(_LINE_STYLES)]


def _grid(panels: int, title: str, panel_width_in: float = 4.3) -> tuple[Figure, list[Axes]]:
    """A figure of ``panels`` panels in rows of at most ``MAX_COLUMNS``; unused cells are hidden."""
    columns = min(max(panels, 1), MAX_COLUMNS)
    rows = math.ceil(max(panels, 1) / columns)
    width = min(MAX_WIDTH_IN, max(MIN_WIDTH_IN, panel_width_in * columns))
    figure = Figure(figsize=(width, PANEL_HEIGHT_IN * rows + 0.4), layout="constrained")
    axes = list(np.atleast_1d(figure.subplots(rows, columns, squeeze=False)).ravel())
    for spare in axes[panels:]:
        spare.set_visible(False)
    figure.suptitle(title)
    return figure, axes[:max(panels, 1)]


def _legend(figure: Figure, axis: Axes, proxies: Sequence[Patch] = ()) -> None:
    """One legend for the figure, below the panels (outside every plot, so it hides no data); the entries
    of ``axis``, or ``proxies`` when given. The figure grows by one ``_LEGEND_ROW_IN`` per legend row."""
    handles, labels = ((list(proxies), [str(p.get_label()) for p in proxies]) if proxies
                       else axis.get_legend_handles_labels())
    if handles:
        # columns that fit the width: a label takes about 0.6 em per character plus its handle (4 em)
        em_pt = 0.83 * 10.0  # "small" of the default 10 pt font
        column_pt = em_pt * (0.6 * max(len(label) for label in labels) + 4.0)
        fitting = int(figure.get_size_inches()[0] * 72.0 * 0.95 // column_pt)
        columns = max(1, min(len(labels), 4, fitting))
        width, height = figure.get_size_inches()
        figure.set_size_inches(width, height + _LEGEND_ROW_IN * math.ceil(len(labels) / columns))
        figure.legend(handles, labels, loc="outside lower center", ncols=columns, fontsize="small", frameon=False)


def _positions(densities: Sequence[float], index: int, count: int) -> dict[float, float]:
    """x position of series ``index`` of ``count`` at every density category."""
    step = _DODGE_WIDTH / max(count, 1)
    offset = (index - (count - 1) / 2) * step
    return {float(density): position + offset for position, density in enumerate(densities)}


def _density_axis(axis: Axes, densities: Sequence[float]) -> None:
    axis.set_xticks(range(len(densities)), [f"{d:g}" for d in densities])
    axis.set_xlim(-0.6, len(densities) - 0.4)
    axis.set_xlabel(DENSITY_LABEL)
    axis.grid(alpha=0.3)


def _errorbars(axis: Axes, x: np.ndarray, mean: np.ndarray, low: np.ndarray, high: np.ndarray, bounds: tuple[float, float],
               **style: object) -> None:
    """Points with error bars, the interval clipped to ``bounds`` (physical range of the measure)."""
    low = np.clip(np.where(np.isnan(low), mean, low), *bounds)
    high = np.clip(np.where(np.isnan(high), mean, high), *bounds)
    errors = np.nan_to_num(np.vstack([np.maximum(mean - low, 0.0), np.maximum(high - mean, 0.0)]))
    axis.errorbar(x, mean, yerr=errors, markersize=5, capsize=3, linewidth=1.4, **style)


def _density_lines(axis: Axes, cells: pd.DataFrame, measure: str, colours: dict[str, str], interval: str = "t",
                   bounds: tuple[float, float] = (-math.inf, math.inf), scale: float = 1.0) -> None:
    """Mean of ``measure`` per planner vs density with ``interval`` ("t" or "wilson") error bars."""
    rows = cells[cells["measure"] == measure]
    configs = sorted(rows["config"].unique())
    series_list = planner_series(rows)
    markers = planner_markers(rows["planner"])
    densities = sorted(float(d) for d in rows["density_veh_h_lane"].unique())
    for index, (planner, config, label, series) in enumerate(series_list):
        series = series.sort_values("density_veh_h_lane")
        where = _positions(densities, index, len(series_list))
        x = np.array([where[float(d)] for d in series["density_veh_h_lane"]])
        mean = series["mean"].to_numpy(float)
        low, high = series[f"ci_{interval}_low"].to_numpy(float), series[f"ci_{interval}_high"].to_numpy(float)
        _errorbars(axis, x, mean * scale, low * scale, high * scale, bounds, marker=markers[planner],
                   color=colours[planner], linestyle=line_style(config, configs), label=label)
    _density_axis(axis, densities)
    axis.set_ylabel(axis_label(measure))


def throughput_figure(cells: pd.DataFrame, runs: pd.DataFrame, colours: dict[str, str], lanes: int | None = None) -> Figure:
    """Downstream throughput vs demand: total of all lanes (left axis) and per lane (right axis, total /
    ``lanes`` when the number of detector lanes is known), mean with 95 % t CI clipped at 0, and the
    demanded flow of the runs (``demanded * 3600 / sim_s`` [veh/h] averaged over the ok runs at each density).
    """
    figure, (axis,) = _grid(1, "Downstream throughput vs demand")
    ok = runs[runs["status"] == STATUS_OK]
    demand = (ok["demanded"] * 3600.0 / ok["sim_s"]).groupby(ok["density_veh_h_lane"]).mean().sort_index()
    axis.plot(range(len(demand)), demand.to_numpy(), color="black", linestyle="--", linewidth=1, marker="_",
              markersize=14, label="demanded (inserted) flow")
    _density_lines(axis, cells, "throughput_veh_h", colours, bounds=(0.0, math.inf))
    axis.set_ylabel("throughput, all lanes [veh/h]")
    axis.set_ylim(bottom=0)
    if lanes:
        secondary = axis.secondary_yaxis("right", functions=(lambda v: v / lanes, lambda v: v * lanes))
        secondary.set_ylabel(f"per lane (÷ {lanes} lanes) [veh/h/lane]")
    _legend(figure, axis)
    return figure


def exposure_figure(runs: pd.DataFrame, colours: dict[str, str]) -> Figure:
    """TTC exposure below 3 s vs demand, zero-inflated: the share of ok runs with any TET@3s (95 % Wilson CI)
    and the mean TET@3s over the exposed runs, with every exposed run as a point."""
    figure, axes = _grid(2, "Time with TTC below 3 s vs demand")
    ok = runs[runs["status"] == STATUS_OK]
    densities = sorted(float(d) for d in ok["density_veh_h_lane"].unique())
    series_list = planner_series(ok)
    markers = planner_markers(ok["planner"])
    configs = sorted(ok["config"].unique())
    any_exposure = False
    for index, (planner, config, label, rows) in enumerate(series_list):
        where = _positions(densities, index, len(series_list))
        style = dict(marker=markers[planner], color=colours[planner], linestyle=line_style(config, configs))
        x, share, low, high, exposed_x, exposed_mean = [], [], [], [], [], []
        for density, cell in rows.groupby("density_veh_h_lane", sort=True):
            values = cell["tet_3s_s"].to_numpy(float)
            values = values[np.isfinite(values)]
            if values.size == 0:
                continue
            exposed = values[values > 0]
            interval = stats.binomtest(int(exposed.size), int(values.size)).proportion_ci(method="wilson")
            x.append(where[float(density)])
            share.append(exposed.size / values.size)
            low.append(float(interval.low))
            high.append(float(interval.high))
            if exposed.size:
                any_exposure = True
                exposed_x.append(where[float(density)])
                exposed_mean.append(float(exposed.mean()))
                axes[1].plot(np.full(exposed.size, where[float(density)]), exposed, linestyle="none",
                             marker=markers[planner], markersize=3, alpha=0.35, color=colours[planner])
        if x:
            _errorbars(axes[0], np.array(x), np.array(share), np.array(low), np.array(high), (0.0, 1.0), label=label,
                       **style)
        if exposed_mean:
            axes[1].plot(exposed_x, exposed_mean, markersize=6, linewidth=1.4, label=label, **style)
    for axis in axes:
        _density_axis(axis, densities)
    axes[0].set_ylabel("share of runs with TET@3s > 0")
    axes[0].set_ylim(-0.03, 1.03)
    axes[1].set_ylabel("TET@3s of exposed runs [s]")
    axes[1].set_ylim(bottom=0)
    if not any_exposure:
        axes[1].set_ylim(0, 1)
        axes[1].text(0.5, 0.5, "no run had TTC below 3 s", transform=axes[1].transAxes, ha="center", va="center")
    _legend(figure, axes[0])
    return figure


def mission_success_figure(cells: pd.DataFrame, colours: dict[str, str]) -> Figure:
    """Share of runs whose mission succeeded vs demand (with 95 % Wilson score intervals)."""
    figure, (axis,) = _grid(1, "Mission success vs demand")
    _density_lines(axis, cells, "mission_success", colours, interval="wilson", bounds=(0.0, 1.0))
    axis.set_ylabel("mission success [share of runs]")
    axis.set_ylim(-0.03, 1.03)
    _legend(figure, axis)
    return figure


def ttc_ecdf_figure(runs: pd.DataFrame, colours: dict[str, str]) -> Figure:
    """Empirical CDF of the per-run minimum TTC, one panel per density.

    Values at or above the cap (``inf`` = no conflict included) are drawn at the cap. Curves start at
    share 0 at 0 s; identical curves of several planners are drawn thick-under-thin so all stay visible.
    """
    ok = runs[runs["status"] == STATUS_OK]
    densities = sorted(ok["density_veh_h_lane"].unique())
    figure, axes = _grid(len(densities), "Per-run minimum TTC: cumulative share of runs")
    for axis, density in zip(axes, densities):
        at_density = ok[ok["density_veh_h_lane"] == density]
        configs = sorted(at_density["config"].unique())
        series = planner_series(at_density)
        all_capped = True
        for index, (planner, config, label, rows) in enumerate(series):
            prepared = prepare_values("min_ttc_s", rows["min_ttc_s"].to_numpy(float))
            values = np.sort(prepared.values[prepared.usable])
            if values.size == 0:
                continue
            all_capped &= bool(np.all(values >= TTC_CAP_S))
            x = np.concatenate([[0.0], values, [TTC_CAP_S]])
            share = np.concatenate([[0.0], np.arange(1, values.size + 1) / values.size, [1.0]])
            width = 1.2 + 3.3 * (len(series) - 1 - index) / max(1, len(series) - 1)  # [pt]
            axis.step(x, share, where="post", color=colours[planner], linestyle=line_style(config, configs),
                      linewidth=width, label=label)
        if all_capped:
            axis.text(TTC_CAP_S / 2, 0.5, f"every run: min TTC ≥ {TTC_CAP_S:g} s", ha="center", va="center")
        axis.set_title(f"{density:g} veh/h/lane")
        axis.set_xlabel(f"{axis_label('min_ttc_s')} (≥ {TTC_CAP_S:g} s drawn at {TTC_CAP_S:g})")
        axis.set_xlim(0, TTC_CAP_S * 1.02)
        axis.set_ylim(-0.02, 1.02)
        axis.set_ylabel("share of runs with min TTC ≤ x")
        axis.grid(alpha=0.3)
    _legend(figure, axes[0])
    return figure


_LOG_SCALE_RATIO = 30.0  # comfort panels switch to a log axis when max / min of the values exceeds this


def _boxes_by_density(
    axis: Axes, frame: pd.DataFrame, measure: str, colours: dict[str, str]
) -> tuple[np.ndarray, list[Patch]]:
    """Box plots of ``measure`` per density (categories) and planner (side by side); every run a point.

    Returns all plotted values and, when there are several configs (hatched boxes), the legend patches."""
    densities = sorted(float(d) for d in frame["density_veh_h_lane"].unique())
    series = planner_series(frame)
    configs = sorted(frame["config"].unique())
    width = _DODGE_WIDTH / max(len(series), 1) * 0.85
    values_all = []
    proxies: list[Patch] = []
    for index, (planner, config, label, rows) in enumerate(series):
        hatch = _HATCHES[configs.index(config) % len(_HATCHES)]
        where = _positions(densities, index, len(series))
        data, positions = [], []
        for density in densities:
            prepared = prepare_values(measure, rows[rows["density_veh_h_lane"] == density][measure].to_numpy(float))
            values = prepared.values[prepared.usable]
            if values.size:
                data.append(values)
                positions.append(where[density])
        if not data:
            continue
        boxes = axis.boxplot(data, positions=positions, widths=width, patch_artist=True, manage_ticks=False,
                             showfliers=False, medianprops=dict(color="black"))
        for patch in boxes["boxes"]:
            patch.set_facecolor(colours[planner])
            patch.set_alpha(0.45)
            patch.set_hatch(hatch)
        for position, values in zip(positions, data):
            axis.plot(np.full(values.size, position), values, linestyle="none", marker="o", markersize=2.5,
                      color=colours[planner], alpha=0.8)
        if len(configs) > 1:  # the config is the hatch, which only a patch shows in the legend
            proxies.append(Patch(facecolor=colours[planner], alpha=0.45, hatch=hatch, label=label))
        else:
            axis.plot([], [], linestyle="none", marker=planner_markers(frame["planner"])[planner], markersize=7,
                      color=colours[planner], alpha=0.6, label=label)
        values_all.extend(data)
    _density_axis(axis, densities)
    axis.set_ylabel(axis_label(measure))
    axis.grid(alpha=0.3, axis="y")
    return (np.concatenate(values_all) if values_all else np.array([])), proxies


def gap_figure(runs: pd.DataFrame, colours: dict[str, str]) -> Figure:
    """Distribution of the per-run minimum gap per planner and density (< 0: the outlines overlap)."""
    ok = runs[runs["status"] == STATUS_OK]
    figure, (axis,) = _grid(1, "Per-run minimum gap to a laterally overlapping vehicle")
    values, proxies = _boxes_by_density(axis, ok, "min_gap_m", colours)
    if values.size and values.min() < 0:
        axis.axhline(0.0, color="#d62728", linewidth=1, linestyle=":")
    _legend(figure, axis, proxies)
    return figure


def comfort_figure(runs: pd.DataFrame, colours: dict[str, str]) -> Figure:
    """Comfort of the executed ego path per planner and density, every run a point.

    A panel whose values are all positive and span more than ``_LOG_SCALE_RATIO`` (max / min) has a log
    axis, so that planners an order of magnitude apart both stay readable; its label says so.
    """
    ok = runs[runs["status"] == STATUS_OK]
    measures = ("max_lat_jerk_m_s3", "rms_lat_jerk_m_s3", "max_lat_acc_m_s2")
    figure, axes = _grid(len(measures), "Comfort of the executed ego path")
    proxies: list[Patch] = []
    for axis, measure in zip(axes, measures):
        values, proxies = _boxes_by_density(axis, ok, measure, colours)
        if values.size and values.min() > 0 and values.max() / values.min() > _LOG_SCALE_RATIO:
            axis.set_yscale("log")
            axis.set_ylabel(f"{axis_label(measure)}, log")
    _legend(figure, axes[0], proxies)
    return figure


def detector_lanes(results_dir: Path, runs: pd.DataFrame) -> int | None:
    """Number of downstream detector lanes, from the ``loop_counts_end`` of the first ok run's ``run.json``
    (None when no run folder has one)."""
    for key in runs.loc[runs["status"] == STATUS_OK, "key"]:
        path = Path(results_dir) / "runs" / str(key) / "run.json"
        if path.is_file():
            try:
                counts = json.loads(path.read_text(encoding="utf-8")).get("loop_counts_end") or {}
            except (OSError, ValueError):
                return None
            return len(counts) or None
    return None


def scenario_figures(cells: pd.DataFrame, runs: pd.DataFrame, colours: dict[str, str],
                     lanes: int | None = None) -> dict[str, Figure]:
    """All report figures of one scenario's cells and runs, by title."""
    return {
        "Mission success vs demand": mission_success_figure(cells, colours),
        "TTC exposure vs demand": exposure_figure(runs, colours),
        "ECDF of minimum TTC": ttc_ecdf_figure(runs, colours),
        "Minimum gap": gap_figure(runs, colours),
        "Throughput vs demand": throughput_figure(cells, runs, colours, lanes),
        "Comfort per planner": comfort_figure(runs, colours),
    }
