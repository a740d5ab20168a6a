"""A top-down animation of a stored run (``cosim animate RUN_DIR -o run.gif``), drawn from its logs alone.

What a frame shows (global SUMO coordinates [m], world axes: x east, y north, equal scale):

* the network: every lane (internal lanes included) as a grey strip of its width around its centre line, and
  every junction's shape (``cosim.sumo.netbuild.network_shapes``; the ``.net.xml`` found through the run's scenario, so a moved or edited
  scenario file changes the drawing); on normal edges the outer borders solid and the borders between
  lanes dashed;
* vehicles as oriented rectangles from the logged body centre, heading, length and width: the ego in
  :data:`EGO_COLOUR` (a colour nothing else uses), the neighbours of ``neighbour_steps.parquet`` in blue
  (only the vehicles the run logged, i.e. within the controller's neighbour radius of the ego);
* the executed path: the ego centre's logged positions from its first logged step up to the frame;
* "path ahead (from log)": while ``planner_state`` is ``lane_change`` or ``abort``, the positions the ego
  *actually occupied* over the next :data:`PATH_AHEAD_S`, up to and including the step the manoeuvre ended.
  The log holds only the plan's lateral offset at each step (``plan_d_m``), not the plan's future, so this
  is what was executed, not what the controller planned at that moment: a later replan or abort shows as
  executed, not as the plan it replaced. Runs of the ``sumo`` planner log no manoeuvre state (their
  ``planner_state`` is ``sumo``), so they show no path ahead;
* a strip below: the per-step minimum TTC [s] (left axis, infinite values not drawn) and minimum
  bumper gap [m] over laterally overlapping neighbours (right axis) from
  :func:`cosim.measures.summary.ego_step_measures`, over the rendered time window, with a cursor at the frame.

Frames: one per ``every`` logged ego steps within ``[start_s, end_s]`` (default: the ego's whole presence).
If that gives more than :data:`MAX_FRAMES` frames, ``every`` is raised to the smallest value that gives at
most :data:`MAX_FRAMES`. The camera shows ``window_m`` [m] across. It follows the ego exactly along its
heading; across it, it follows the road rather than the ego, so that a lane change shows as the ego moving
across the lanes: the camera centre is the ego centre shifted along the ego's left normal by (centred moving
average minus current value) of the ego's *lateral displacement* (:func:`lateral_displacement`: the
``route_d_m`` changes summed over steps, without the resets at a manoeuvre's end), averaged over
:data:`CAMERA_SMOOTHING_S` (the window shrinks symmetrically near the ends of the ego's presence), the shift
kept within :data:`CAMERA_MAX_OFFSET_SHARE` of the view's height.

Encoders: ``.gif`` with Pillow (ships with matplotlib; GIF frame delays are whole centiseconds, so an ``fps``
that does not divide 100 plays slightly off); ``.mp4`` with ffmpeg, only where matplotlib finds it.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon

from cosim.errors import InputError
from cosim.experiment.progress import ProgressLine
from cosim.experiment.run_summary import RunEvents, read_run
from cosim.experiment.scenario import load_scenario
from cosim.measures.summary import ego_step_measures
from cosim.measures.tables import sorted_ego_steps
from cosim.sumo.netbuild import net_file, network_shapes

MAX_FRAMES = 300                # frames at most; ``every`` is raised to stay below
PATH_AHEAD_S = 3.0              # [s] how far ahead the logged path is drawn during a manoeuvre
MANOEUVRE_STATES = ("lane_change", "abort")
CAMERA_SMOOTHING_S = 20.0       # [s] width of the centred moving average of the ego's lateral displacement
CAMERA_MAX_OFFSET_SHARE = 0.3   # [-] camera centre within this share of the view height of the ego
RESET_STEP_M = 1.0              # [m] a one-step change of route_d_m above this is a reference-lane reset
TTC_AXIS_MAX_S = 10.0           # [s] top of the TTC axis
FIGURE_SIZE_IN = (8.0, 6.0)     # [in]
DPI = 100                       # [pixel/in]: frames are 800 x 600 pixels
MAP_RECT = (0.02, 0.36, 0.96, 0.55)    # map axes (left, bottom, width, height) [figure fraction]
STRIP_RECT = (0.08, 0.07, 0.84, 0.22)  # TTC/gap axes [figure fraction]
SCALE_BAR_M = 20.0              # [m]
EGO_COLOUR = "#e6007e"
NEIGHBOUR_COLOUR = "#4c72b0"
EXECUTED_COLOUR = "#ff9f1c"
AHEAD_COLOUR = "#2ca02c"
ROAD_COLOUR = "#d4d4d4"
MARKING_COLOUR = "#6b6b6b"
TTC_COLOUR = "#c44e52"
GAP_COLOUR = "#55a868"
SUFFIXES = {".gif": "pillow", ".mp4": "ffmpeg"}  # output suffix -> matplotlib movie writer it needs


class GifWriter(animation.AbstractMovieWriter):
    """GIF frames quantised one by one (fast octree, 256 colours, no dithering) and written by Pillow at the
    end; several times faster than matplotlib's ``PillowWriter``, which leaves the (median-cut) quantisation
    of every frame to Pillow's GIF encoder."""

    def setup(self, fig: Figure, outfile: str | Path, dpi: float | None = None) -> None:
        super().setup(fig, outfile, dpi=dpi)
        self._images: list = []

    def grab_frame(self, **savefig_kwargs) -> None:
        from PIL import Image

        canvas = self.fig.canvas
        canvas.draw()
        rgb = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3])
        self._images.append(rgb.quantize(colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE))

    def finish(self) -> None:
        self._images[0].save(self.outfile, save_all=True, append_images=self._images[1:],
                             duration=int(round(1000 / self.fps)), loop=0)


@dataclass(frozen=True)
class Frame:
    """What one frame draws of the ego: its row of the time-sorted ego table, the rectangle's corners
    (4 x 2, global [m]: rear right, front right, front left, rear left) and the view (xmin, xmax, ymin, ymax) [m]."""

    time_s: float
    ego_row: int
    ego_corners_m: np.ndarray
    view_m: tuple[float, float, float, float]


def rectangle_corners(x_m: np.ndarray, y_m: np.ndarray, heading_rad: np.ndarray, length_m: np.ndarray,
                      width_m: np.ndarray) -> np.ndarray:
    """Corners (n x 4 x 2) [m] of bodies centred at (x, y) heading ``heading_rad`` (math angle)."""
    forward = np.stack([np.cos(heading_rad), np.sin(heading_rad)], axis=-1)
    left = np.stack([-forward[..., 1], forward[..., 0]], axis=-1)
    half_length = (np.asarray(length_m, dtype=float) / 2.0)[..., None]
    half_width = (np.asarray(width_m, dtype=float) / 2.0)[..., None]
    centre = np.stack([x_m, y_m], axis=-1)
    return np.stack([centre - half_length * forward - half_width * left,
                     centre + half_length * forward - half_width * left,
                     centre + half_length * forward + half_width * left,
                     centre - half_length * forward + half_width * left], axis=-2)


def offset_polyline(points: np.ndarray, offset_m: float) -> np.ndarray:
    """``points`` (n x 2) shifted ``offset_m`` [m] to the left of the direction of travel (mitred corners)."""
    direction = np.diff(points, axis=0)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    normals = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
    vertex = np.vstack([normals[:1], normals[:-1] + normals[1:], normals[-1:]])
    vertex /= np.linalg.norm(vertex, axis=1, keepdims=True)
    cosine = np.einsum("ij,ij->i", vertex, np.vstack([normals, normals[-1:]]))
    return points + offset_m * vertex / np.clip(cosine, 0.25, None)[:, None]


def network_geometry(net_path: Path) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """(road polygons, solid border lines, dashed border lines) [m] of a ``.net.xml``: every lane (internal
    ones included) and every junction shape with at least three points."""
    polygons, solid, dashed = [], [], []
    junctions, lanes = network_shapes(net_path)
    polygons += [np.asarray(shape, dtype=float) for shape in junctions]
    for lane in lanes:
        shape = np.asarray(lane.points, dtype=float)
        keep = np.r_[True, np.linalg.norm(np.diff(shape, axis=0), axis=1) > 1e-6]
        shape = shape[keep]
        if len(shape) < 2:
            continue
        half = lane.width_m / 2.0
        right, left = offset_polyline(shape, -half), offset_polyline(shape, half)
        polygons.append(np.vstack([right, left[::-1]]))
        if not lane.internal:
            (solid if lane.index == 0 else dashed).append(right)
            if lane.index == lane.lanes_on_edge - 1:
                solid.append(left)
    return polygons, solid, dashed


def _output_writer(output: Path, fps: int) -> animation.AbstractMovieWriter:
    name = SUFFIXES.get(output.suffix.lower())
    if name is None:
        raise InputError(f"expected a file ending in {' or '.join(SUFFIXES)}, got {output.name!r}",
                         source=str(output), field="output")
    if not animation.writers.is_available(name):
        raise InputError(f"writing {output.suffix} needs {name}, which is not installed here; "
                         f"write a .gif instead (Pillow, always available)", source=str(output), field="output")
    return GifWriter(fps=fps) if name == "pillow" else animation.writers[name](fps=fps)


def _check_options(fps: int, every: int, window_m: float) -> None:
    if not (isinstance(fps, numbers.Integral) and fps >= 1):
        raise InputError(f"expected an integer >= 1 frames per second, got {fps!r}", field="fps")
    if not (isinstance(every, numbers.Integral) and every >= 1):
        raise InputError(f"expected an integer >= 1 steps per frame, got {every!r}", field="every")
    if not (isinstance(window_m, numbers.Real) and window_m > 0 and math.isfinite(window_m)):
        raise InputError(f"expected a view width > 0 m, got {window_m!r}", field="window_m")


def _view_height_m(window_m: float) -> float:
    width_px = MAP_RECT[2] * FIGURE_SIZE_IN[0]
    height_px = MAP_RECT[3] * FIGURE_SIZE_IN[1]
    return window_m * height_px / width_px


def lateral_displacement(route_d_m: np.ndarray) -> np.ndarray:
    """The ego's continuous lateral displacement [m] (left positive, 0 at the first step) from the logged
    ``route_d_m`` series: its step-to-step changes summed, leaving out steps where it is NaN (internal
    edges, uncontrolled steps) and one-step jumps above :data:`RESET_STEP_M` (the reference lane switching
    at a manoeuvre's end or a lane change of SUMO's own; no vehicle moves 1 m sideways in one step)."""
    change = np.diff(pd.Series(np.asarray(route_d_m, dtype=float)).ffill().fillna(0.0).to_numpy())
    change[np.abs(change) > RESET_STEP_M] = 0.0
    return np.r_[0.0, np.cumsum(change)]


def camera_centres(time_s: np.ndarray, xy_m: np.ndarray, heading_rad: np.ndarray, lateral_m: np.ndarray,
                   rows: np.ndarray, view_height_m: float) -> np.ndarray:
    """Camera centre [m] at each of ``rows`` (see the module docstring) for ego centres ``xy_m`` (n x 2),
    headings [rad] and lateral displacements [m] at sorted times ``time_s`` [s]."""
    cumulative = np.r_[0.0, np.cumsum(lateral_m)]
    t = time_s[rows]
    half = np.minimum.reduce([np.full(len(rows), CAMERA_SMOOTHING_S / 2.0), t - time_s[0], time_s[-1] - t])
    tolerance = 1e-6  # [s] so the window's end steps count despite float times
    lower = np.searchsorted(time_s, t - half - tolerance, side="left")
    upper = np.searchsorted(time_s, t + half + tolerance, side="right")
    mean = (cumulative[upper] - cumulative[lower]) / (upper - lower)
    limit = CAMERA_MAX_OFFSET_SHARE * view_height_m
    shift = np.clip(mean - lateral_m[rows], -limit, limit)
    left = np.stack([-np.sin(heading_rad[rows]), np.cos(heading_rad[rows])], axis=1)
    return xy_m[rows] + shift[:, None] * left


def _frame_rows(time_s: np.ndarray, every: int, start_s: float | None, end_s: float | None) -> np.ndarray:
    start = time_s[0] if start_s is None else start_s
    end = time_s[-1] if end_s is None else end_s
    if end <= start:
        raise InputError(f"expected start_s < end_s, got {start} and {end}", field="end_s")
    inside = np.flatnonzero((time_s >= start - 1e-9) & (time_s <= end + 1e-9))
    if len(inside) == 0:
        raise InputError(f"no ego step in [{start}, {end}] s; the ego is logged from {time_s[0]:g} s "
                         f"to {time_s[-1]:g} s", field="start_s")
    every = max(every, math.ceil(len(inside) / MAX_FRAMES))
    return inside[::every]


@dataclass(frozen=True)
class _RunData:
    ego: pd.DataFrame          # sorted by time
    neighbours: pd.DataFrame   # sorted by step
    neighbour_steps: np.ndarray
    ego_steps: np.ndarray
    events: RunEvents
    frames: list[Frame]


def _load(run_dir: str | Path, *, every: int, window_m: float, start_s: float | None,
          end_s: float | None) -> _RunData:
    ego_raw, neighbours, events = read_run(run_dir)
    source = str(Path(run_dir))
    if len(ego_raw) == 0:
        raise InputError("the run logged no ego step (did it fail before the ego entered?)", source=source)
    ego, ego_steps = sorted_ego_steps(ego_raw, events.step_length_s)
    neighbour_steps = np.rint(neighbours["time_s"].to_numpy(dtype=float) / events.step_length_s).astype(int)
    order = np.argsort(neighbour_steps, kind="stable")
    neighbours = neighbours.iloc[order].reset_index(drop=True)
    time_s = ego["time_s"].to_numpy(dtype=float)
    rows = _frame_rows(time_s, every, start_s, end_s)
    xy = ego[["x_m", "y_m"]].to_numpy(dtype=float)
    height = _view_height_m(window_m)
    heading = ego["heading_rad"].to_numpy(dtype=float)
    centres = camera_centres(time_s, xy, heading, lateral_displacement(ego["route_d_m"].to_numpy()), rows, height)
    corners = rectangle_corners(xy[rows, 0], xy[rows, 1], heading[rows],
                                ego["length_m"].to_numpy(dtype=float)[rows],
                                ego["width_m"].to_numpy(dtype=float)[rows])
    frames = [Frame(float(time_s[row]), int(row), corners[i],
                    (centres[i, 0] - window_m / 2, centres[i, 0] + window_m / 2,
                     centres[i, 1] - height / 2, centres[i, 1] + height / 2)) for i, row in enumerate(rows)]
    return _RunData(ego, neighbours, neighbour_steps[order], ego_steps, events, frames)


def plan_frames(run_dir: str | Path, *, every: int = 2, window_m: float = 120.0, start_s: float | None = None,
                end_s: float | None = None) -> list[Frame]:
    """The frames :func:`render` draws with the same arguments (ego rectangle and view of each)."""
    _check_options(1, every, window_m)
    return _load(run_dir, every=every, window_m=window_m, start_s=start_s, end_s=end_s).frames


def world_to_pixel(frame: Frame, xy_m: np.ndarray) -> np.ndarray:
    """Pixel (column, row) in a rendered image (origin top left) of global points ``xy_m`` (n x 2) [m]."""
    width_px, height_px = FIGURE_SIZE_IN[0] * DPI, FIGURE_SIZE_IN[1] * DPI
    xmin, xmax, ymin, ymax = frame.view_m
    points = np.atleast_2d(xy_m)
    column = (MAP_RECT[0] + MAP_RECT[2] * (points[:, 0] - xmin) / (xmax - xmin)) * width_px
    up = (MAP_RECT[1] + MAP_RECT[3] * (points[:, 1] - ymin) / (ymax - ymin)) * height_px
    return np.stack([column, height_px - up], axis=1)


def path_ahead(ego: pd.DataFrame, row: int, step_length_s: float) -> np.ndarray:
    """Logged ego centres (k x 2) [m] from ``row`` of the time-sorted ego table over the next
    :data:`PATH_AHEAD_S`, stopping at the first step out of :data:`MANOEUVRE_STATES` (included); empty
    when ``row`` itself is not in a manoeuvre state."""
    states = ego["planner_state"].to_numpy()
    if states[row] not in MANOEUVRE_STATES:
        return np.empty((0, 2))
    last = min(len(ego) - 1, row + int(round(PATH_AHEAD_S / step_length_s)))
    end = row
    while end < last and states[end] in MANOEUVRE_STATES:
        end += 1
    return ego[["x_m", "y_m"]].to_numpy(dtype=float)[row:end + 1]


def _draw_strip(figure: Figure, ego: pd.DataFrame, neighbours: pd.DataFrame, events: RunEvents,
                window: tuple[float, float]) -> Line2D:
    measures = ego_step_measures(ego, neighbours, step_length_s=events.step_length_s)
    measures = measures[(measures["time_s"] >= window[0] - 1e-9) & (measures["time_s"] <= window[1] + 1e-9)]
    ttc_axes = figure.add_axes(STRIP_RECT)
    ttc = measures["min_ttc_s"].to_numpy(dtype=float)
    ttc_axes.plot(measures["time_s"], np.where(np.isfinite(ttc), ttc, np.nan), color=TTC_COLOUR, lw=1.2)
    ttc_axes.set_ylim(0.0, TTC_AXIS_MAX_S)
    ttc_axes.set_xlim(window[0], max(window[1], window[0] + events.step_length_s))
    ttc_axes.set_xlabel("time [s]")
    ttc_axes.set_ylabel("min TTC [s]", color=TTC_COLOUR)
    if not np.isfinite(ttc).any():
        ttc_axes.text(0.01, 0.9, "TTC infinite throughout (no closing, laterally overlapping neighbour)",
                      transform=ttc_axes.transAxes, fontsize=8, color=TTC_COLOUR, va="top")
    gap_axes = ttc_axes.twinx()
    gap = measures["min_gap_m"].to_numpy(dtype=float)
    gap_axes.plot(measures["time_s"], gap, color=GAP_COLOUR, lw=1.2)
    finite = gap[np.isfinite(gap)]
    gap_axes.set_ylim(0.0, 1.1 * finite.max() if len(finite) and finite.max() > 0 else 1.0)
    gap_axes.set_ylabel("min gap [m]", color=GAP_COLOUR)
    return ttc_axes.axvline(window[0], color="black", lw=1.0)


def run_network_file(run_dir: str | Path, events: RunEvents) -> Path:
    """The ``.net.xml`` of a run: through the scenario file recorded in the run's ``resolved.json`` (so an
    edited scenario changes the drawing), else the network recorded there, else the scenario name (runs
    written before ``resolved.json`` existed). InputError names the run folder when none of them loads."""
    resolved = Path(run_dir) / "resolved.json"
    record: dict = {}
    if resolved.is_file():
        try:
            record = json.loads(resolved.read_text(encoding="utf-8"))
        except ValueError:
            record = {}
    for candidate in (record.get("scenario_file"), record.get("scenario"), events.scenario):
        if not candidate:
            continue
        try:
            return net_file(load_scenario(candidate).network)
        except InputError:
            continue
    if record.get("network"):
        return net_file(record["network"])
    raise InputError(f"cannot find the network of scenario {events.scenario!r} (no loadable scenario file in "
                     "resolved.json)", source=str(run_dir))


def _draw_network(axes, net_path: Path) -> None:
    polygons, solid, dashed = network_geometry(net_path)
    axes.add_collection(PolyCollection(polygons, facecolors=ROAD_COLOUR, edgecolors="none", zorder=1))
    axes.add_collection(LineCollection(solid, colors=MARKING_COLOUR, linewidths=1.0, zorder=2))
    axes.add_collection(LineCollection(dashed, colors=MARKING_COLOUR, linewidths=0.8, linestyles=(0, (6, 6)),
                                       zorder=2))


PROGRESS_LINES = 10  # progress lines per animation (render(progress=True)), on stderr


def render(run_dir: str | Path, output: str | Path, *, fps: int = 10, every: int = 2, window_m: float = 120.0,
           start_s: float | None = None, end_s: float | None = None, progress: bool = False) -> Path:
    """Write the animation of the run in ``run_dir`` to ``output`` (``.gif`` or ``.mp4``) and return its path.

    ``fps`` frames per second of video; a frame every ``every`` logged steps (raised to keep at most
    :data:`MAX_FRAMES` frames); ``window_m`` [m] the view's width; ``start_s``/``end_s`` [s] the simulated
    time window (default: the ego's whole presence). The output and options are checked before the run
    folder is read; InputError names the problem (an ``.mp4`` without ffmpeg suggests ``.gif``). The file
    appears only once complete. ``progress``: a line on stderr every tenth of the frames.
    """
    target = Path(output)
    _check_options(fps, every, window_m)
    writer = _output_writer(target, fps)
    data = _load(run_dir, every=every, window_m=window_m, start_s=start_s, end_s=end_s)
    ego, events, frames = data.ego, data.events, data.frames
    line = ProgressLine(f"animate {target.name}", len(frames), "frames", max(1, len(frames) // PROGRESS_LINES)) \
        if progress else None

    figure = Figure(figsize=FIGURE_SIZE_IN, dpi=DPI)
    FigureCanvasAgg(figure)
    axes = figure.add_axes(MAP_RECT)
    axes.set_aspect("auto")
    axes.set_xticks([])
    axes.set_yticks([])
    _draw_network(axes, run_network_file(run_dir, events))
    neighbour_patches = axes.add_collection(PolyCollection([], facecolors=NEIGHBOUR_COLOUR, edgecolors="#1f2f4f",
                                                           linewidths=0.5, zorder=5))
    executed, = axes.plot([], [], color=EXECUTED_COLOUR, lw=1.5, zorder=3)
    ahead, = axes.plot([], [], color=AHEAD_COLOUR, lw=1.5, ls="--", zorder=4)
    ego_patch = axes.add_patch(Polygon(frames[0].ego_corners_m, closed=True, facecolor=EGO_COLOUR,
                                       edgecolor="none", zorder=6))
    axes.plot([0.03, 0.03 + SCALE_BAR_M / window_m], [0.06, 0.06], color="black", lw=2, transform=axes.transAxes)
    axes.text(0.03, 0.09, f"{SCALE_BAR_M:g} m", transform=axes.transAxes, fontsize=8)
    figure.legend([Patch(color=EGO_COLOUR), Patch(color=NEIGHBOUR_COLOUR), Line2D([], [], color=EXECUTED_COLOUR),
                   Line2D([], [], color=AHEAD_COLOUR, ls="--")],
                  ["ego", "neighbours (logged)", "executed path", "path ahead (from log)"],
                  loc="upper center", bbox_to_anchor=(0.5, 0.955), ncol=4, fontsize=8, frameon=False)
    title = figure.text(0.5, 0.975, "", ha="center", va="center", fontsize=10)
    cursor = _draw_strip(figure, ego, data.neighbours, events, (frames[0].time_s, frames[-1].time_s))

    xy = ego[["x_m", "y_m"]].to_numpy(dtype=float)
    states, speeds = ego["planner_state"].to_numpy(), ego["speed_m_s"].to_numpy(dtype=float)
    neighbour_corners = rectangle_corners(*(data.neighbours[c].to_numpy(dtype=float) for c in
                                            ("x_m", "y_m", "heading_rad", "length_m", "width_m")))
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(f".{target.stem}.partial{target.suffix}")
    try:
        with writer.saving(figure, str(partial), DPI):
            for number, frame in enumerate(frames, 1):
                row = frame.ego_row
                first, last = np.searchsorted(data.neighbour_steps, data.ego_steps[row], side="left"), \
                    np.searchsorted(data.neighbour_steps, data.ego_steps[row], side="right")
                neighbour_patches.set_verts(list(neighbour_corners[first:last]))
                ego_patch.set_xy(frame.ego_corners_m)
                executed.set_data(xy[:row + 1, 0], xy[:row + 1, 1])
                path = path_ahead(ego, row, events.step_length_s)
                ahead.set_data(path[:, 0], path[:, 1])
                axes.set_xlim(frame.view_m[0], frame.view_m[1])
                axes.set_ylim(frame.view_m[2], frame.view_m[3])
                cursor.set_xdata([frame.time_s, frame.time_s])
                title.set_text(f"{events.scenario} | {events.planner} | seed {events.seed}    "
                               f"t = {frame.time_s:.1f} s   {states[row]}   {speeds[row]:.1f} m/s")
                writer.grab_frame()
                if line is not None:
                    line.update(number)
            if line is not None:
                line.note(f"encoding {len(frames)} frames into {target.suffix[1:]}")
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)
    return target


__all__ = ["EGO_COLOUR", "Frame", "MAX_FRAMES", "PATH_AHEAD_S", "plan_frames", "render", "world_to_pixel"]
