"""The paper's unsignalised-intersection avoidance study (section 6.4, Figs. 17-23) as a planner-only case.

``cosim plan intersection-avoidance`` plans four avoidance levels (Normal, Light, Moderate, Emergency)
for two exits (right, upper) and measures each path against the crossing obstacle beside the paper's
values (:data:`PAPER`). What the paper's text fixes, and what is assumed here, is listed in
:func:`intersection_avoidance` and in docs/intersection.md.

World frame: x east, y north [m], the conflict point at the origin. The ego's lateral plan d(t) over
s(t) comes from a planner of :mod:`cosim.planning` at fixed timing (no search, no obstacle given to it:
the levels are the paper's prescribed peak deviations, the planner supplies the transition shape); the
path is placed on the exit's reference path (a straight line, or straight - quarter circle - straight for
the upper exit) and every measure is computed in the world frame from exact positions and velocities.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.errors import InputError
from cosim.planning import safety
from cosim.planning.base import EgoState, PlanRequest
from cosim.planning.manoeuvres import Manoeuvre, Phase
from cosim.planning.parameters import PlannerParameters
from cosim.planning.registry import make_planner

CASE_NAME = "intersection-avoidance"
DEFAULT_PLANNER = "ttc-double-quintic"

# --- fixed by the paper's text (section 6.4, the descriptions of Figs. 17 and 21) ---------------------------
EGO_START = (-60.0, 0.0)         # [m] "green dot at (-60,0)", approaching horizontally from the left
EGO_END_X = 100.0                # [m] the Normal path runs "from x=-60 m to x=100 m"
OBSTACLE_START = (0.0, -40.0)    # [m] the obstacle's "straight upward path from y=-40 m through the origin"
OBSTACLE_END_Y = 60.0            # [m] "... continuing to y=60 m"
WINDOW_X = (-20.0, 20.0)         # [m] every avoidance path leaves y=0 at x=-20, peaks at x=0, is back by x=20
LEVELS: tuple[tuple[str, float], ...] = (  # (level, peak lateral deviation [m]): "near 5 m", "15 m", "25 m"
    ("Normal", 0.0), ("Light", 5.0), ("Moderate", 15.0), ("Emergency", 25.0))
EXITS = ("right", "upper")       # right exit: the paths deviate upward (Fig. 17); upper exit: downward (Fig. 21)
TTC_THRESHOLDS_S = (3.0, 2.0, 1.0)  # [s] the shares of time steps of Figs. 20 and 23
PAPER_STEPS = 84                 # the paper's "total steps (e.g., 84)" (Fig. 23); every share it gives is k/84

# --- assumed (the paper gives no speed, time step or upper-exit path) ---------------------------------------
SAMPLE_DT_S = 0.1                # [s] 84 samples at 0.1 s: a horizon of 8.3 s
HORIZON_S = SAMPLE_DT_S * (PAPER_STEPS - 1)
EGO_SPEED_M_S = (EGO_END_X - EGO_START[0]) / HORIZON_S              # 19.28 m/s: -60 -> 100 m over the horizon
OBSTACLE_SPEED_M_S = (OBSTACLE_END_Y - OBSTACLE_START[1]) / HORIZON_S  # 12.05 m/s: -40 -> 60 m likewise
TURN_RADIUS_M = 20.0             # [m] upper exit: a left turn inside the yellow box (x, y within +-20 m)
VEHICLE_LENGTH_M, VEHICLE_WIDTH_M = 4.5, 1.8  # [m] both vehicles (the planners' default car)
CURVATURE_DT_S = 0.005           # [s] fine step of the world-frame curvature (central differences)
# Comfort bounds lifted: a 25 m deviation within 20 m of travel is far outside any comfort limit, and the
# paper prescribes the geometry; the planner's shape is then its closed form at the nominal timing.
FIXED_TIMING = dict(duration_scales=(1.0,), start_delays_s=(0.0,), speed_changes_m_s=(0.0,),
                    max_lat_acc_m_s2=1e4, max_lat_jerk_m_s3=1e6, max_curvature_1_m=1e3,
                    sample_dt_s=SAMPLE_DT_S)

# The paper's values per exit and measure, in the order of LEVELS (None: not given for that exit).
PAPER: dict[str, dict[str, tuple[float | None, ...]]] = {
    "right": {  # Figs. 18, 19, 20 and their text
        "min_distance_m": (8.75, 19.53, 17.28, 14.71),
        "mean_distance_m": (42.30, 38.17, 38.31, 40.06),
        "ttc_below_3s_pct": (42.9, 39.3, 42.9, 45.2),
        "ttc_below_2s_pct": (41.7, 35.7, 38.1, 41.7),
        "ttc_below_1s_pct": (0.0, 0.0, 0.0, 0.0),
        "critical_ttc_s": (1.01, None, None, None),
        "mean_curvature_1_m": (None, None, None, 0.1050),
    },
    "upper": {  # Figs. 22, 23 and their text (no minimum distance is given for the upper exit)
        "min_distance_m": (None, None, None, None),
        "mean_distance_m": (19.30, 29.16, 28.90, 28.60),
        "ttc_below_3s_pct": (64.3, 41.7, 41.7, 40.5),
        "ttc_below_2s_pct": (59.5, 27.4, 27.4, 27.4),
        "ttc_below_1s_pct": (0.0, 0.0, 0.0, 0.0),
        "critical_ttc_s": (1.01, 1.12, None, None),
        "mean_curvature_1_m": (None, None, None, None),
    },
}
MEASURES = tuple(PAPER["right"])

NOTES = (
    "The paper gives neither speeds nor a time step: here the ego covers its figure's -60..100 m and the "
    "obstacle its -40..60 m over the paper's 84 steps at 0.1 s (8.3 s), at constant speeds.",
    "The paper's Fig. 21 text describes the upper-exit Normal path as the same straight line as Fig. 17, "
    "yet reports other Normal values for it (mean distance 19.30 vs 42.30 m), which one straight path and "
    "one obstacle cannot give; here the upper exit is a left turn (radius 20 m) into the obstacle's "
    "northbound road, an assumption.",
    "The levels' peaks (5, 15, 25 m) within 20 m of travel are the paper's geometry: at the ego's speed "
    "they need lateral speeds and accelerations far above any comfort bound (bounds lifted here).",
    "TTC is the paper's eq. (21), centre distance over its closing rate (infinite when opening), between "
    "the two centres in the world frame; the shares count the 84 samples whose TTC is below 3, 2, 1 s; "
    "kappa is the mean |curvature| of the ego's world path over the whole horizon.",
)


def normal_fit(steps: int = PAPER_STEPS, tolerance_m: float = 0.05) -> tuple[float, float, float]:
    """Can constant speeds give the paper's Normal row? Over ``steps`` samples of the straight Normal path
    (the ego covering -60..100 m), among the obstacle steps (speed x time step, 0.05..5 m) whose minimum
    centre distance is within ``tolerance_m`` of the paper's 8.75 m: (the step, its minimum, its mean [m])
    whose mean is closest to the paper's 42.30 m."""
    k = np.arange(steps)
    ego_x = EGO_START[0] + (EGO_END_X - EGO_START[0]) / (steps - 1) * k
    best = (math.inf, math.nan, math.nan, math.nan)
    for step in np.linspace(0.05, 5.0, 4951):
        distance = np.hypot(ego_x, OBSTACLE_START[1] + step * k)
        if abs(distance.min() - PAPER["right"]["min_distance_m"][0]) > tolerance_m:
            continue
        error = abs(distance.mean() - PAPER["right"]["mean_distance_m"][0])
        if error < best[0]:
            best = (error, float(step), float(distance.min()), float(distance.mean()))
    return best[1:]


def computed_notes(rows: list[dict[str, object]]) -> list[str]:
    """Notes that depend on the measured rows: why the paper's numbers are not reproduced."""
    by = {(row["exit"], row["level"]): row for row in rows}
    ego_at_conflict = -EGO_START[0] / EGO_SPEED_M_S
    obstacle_at_conflict = -OBSTACLE_START[1] / OBSTACLE_SPEED_M_S
    step, fit_min, fit_mean = normal_fit()
    notes = [
        f"At these speeds (ego {EGO_SPEED_M_S:.2f}, obstacle {OBSTACLE_SPEED_M_S:.2f} m/s) the ego reaches "
        f"x = 0 at {ego_at_conflict:.2f} s and the obstacle y = 0 at {obstacle_at_conflict:.2f} s: the "
        f"Normal path nearly collides (minimum centre distance "
        f"{by[('right', 'Normal')]['min_distance_m']:.2f} m), as the paper's text says it would, but the "
        f"paper reports 8.75 m for it.",
        f"No constant obstacle speed gives the paper's Normal pair (min 8.75, mean 42.30 m) on its straight "
        f"path over 84 samples: of the speeds whose minimum is 8.75 +- 0.05 m, "
        f"the closest in mean ({step:.3f} m per step, minimum {fit_min:.2f} m) gives a mean of {fit_mean:.2f} m.",
    ]
    bound = 2.0 * PAPER["right"]["min_distance_m"][0] / EGO_SPEED_M_S
    notes.append(f"On a straight constant-velocity crossing the eq. (21) TTC is smallest where the along-track "
                 f"distance equals the miss distance b: critical TTC = 2 b / (relative speed). The paper's "
                 f"8.75 m and 1.01 s need a relative speed of {2 * 8.75 / 1.01:.1f} m/s, below the ego's own "
                 f"{EGO_SPEED_M_S:.2f} m/s here, which caps the critical TTC at {bound:.2f} s for that miss "
                 f"distance.")
    right = [by[("right", level)]["min_distance_m"] for level, _ in LEVELS[1:]]
    if right == sorted(right):
        notes.append("Here the right exit's minimum distance grows with the deviation (the obstacle is still "
                     "below y = 0 when the ego reaches x = 0, and the paths deviate upward, away from it); "
                     "the paper's falls from Light (19.53) to Emergency (14.71 m), which needs a timing or "
                     "speed law it does not state.")
    return notes


@dataclass(frozen=True)
class ReferencePath:
    """The ego's reference path: straight east from ``EGO_START``; for the upper exit a left quarter circle
    of ``radius`` ending on x = 0, then straight north. Frenet (s along, d left of the path)."""

    exit: str
    radius: float = TURN_RADIUS_M

    @property
    def _turn(self) -> tuple[float, float]:
        """(s where the arc starts, s where it ends); (inf, inf) for the right exit."""
        if self.exit == "right":
            return math.inf, math.inf
        start = -self.radius - EGO_START[0]
        return start, start + 0.5 * math.pi * self.radius

    def frame(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(centre-line x, y, heading [rad], curvature [1/m]) at arc lengths ``s``."""
        s = np.asarray(s, dtype=float)
        start, end = self._turn
        x, y = EGO_START[0] + s, np.full_like(s, EGO_START[1])
        heading, kappa = np.zeros_like(s), np.zeros_like(s)
        if math.isfinite(start):
            on_arc = (s > start) & (s < end)
            angle = (np.clip(s, start, end) - start) / self.radius
            cx, cy = -self.radius, self.radius  # centre of the left turn
            ax, ay = cx + self.radius * np.sin(angle), cy - self.radius * np.cos(angle)
            after = s >= end
            x = np.where(on_arc, ax, np.where(after, 0.0, x))
            y = np.where(on_arc, ay, np.where(after, self.radius + (s - end), y))
            heading = np.where(on_arc, angle, np.where(after, 0.5 * math.pi, 0.0))
            kappa = np.where(on_arc, 1.0 / self.radius, 0.0)
        return x, y, heading, kappa

    def world(self, s: np.ndarray, d: np.ndarray, s_dot: np.ndarray, d_dot: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """World (x, y, vx, vy) of Frenet (s, d) and rates: p = c(s) + d n(s), p' = s'(1 - kappa d) t + d' n."""
        cx, cy, heading, kappa = self.frame(s)
        tx, ty = np.cos(heading), np.sin(heading)
        nx, ny = -ty, tx
        along = s_dot * (1.0 - kappa * d)
        return cx + d * nx, cy + d * ny, along * tx + d_dot * nx, along * ty + d_dot * ny


def avoidance_manoeuvre(peak_m: float) -> Manoeuvre:
    """Hold until x = -20 m, move to ``peak_m`` by x = 0, back to 0 by x = 20 m, hold to the horizon (at
    the ego's constant speed along its reference path); Normal (peak 0) is one hold."""
    if peak_m == 0.0:
        return Manoeuvre("normal", (Phase("hold", HORIZON_S),))
    t0 = (WINDOW_X[0] - EGO_START[0]) / EGO_SPEED_M_S
    half = (WINDOW_X[1] - WINDOW_X[0]) / 2.0 / EGO_SPEED_M_S
    rest = HORIZON_S - t0 - 2 * half
    return Manoeuvre("intersection-avoidance", (Phase("hold", t0), Phase("transition", half, peak_m),
                                                Phase("transition", half, 0.0), Phase("hold", rest)))


def intersection_avoidance() -> list[tuple[str, str, float, PlanRequest]]:
    """The case: (exit, level, signed peak deviation [m], request) for both exits and the four levels.

    Fixed by the paper's text (section 6.4): the ego starts at (-60, 0) and the Normal path runs along y = 0
    to x = 100 m; the obstacle drives straight north on x = 0 from y = -40 m through the conflict point
    (0, 0) to y = 60 m; the avoidance paths leave y = 0 at x = -20 m, peak at x = 0 and are back on y = 0
    by x = 20 m, with peaks near 5 m (Light), 15 m (Moderate) and 25 m (Emergency); for the right exit they
    deviate upward (left of the ego, +y), for the upper exit downward (right of the ego); the shares of
    time with low TTC are out of 84 steps.

    Assumed here (the paper does not say): a time step of 0.1 s, so 84 steps span 8.3 s; constant speeds
    covering the figure's extents over that span (ego 19.28 m/s along its reference path, obstacle 12.05
    m/s); both vehicles 4.5 m x 1.8 m (only the centre distances and the centre-point TTC enter the
    measures, as in the paper's eq. 21); the upper exit is a left turn of radius 20 m from y = 0 onto x = 0
    northbound (the arc from (-20, 0) to (0, 20)), the lateral offset applied across that reference path;
    each level's shape is the planner's transition at the nominal timing with the comfort bounds lifted
    (the prescribed geometry is far outside them), with no obstacle given to the planner.
    """
    rows = []
    for exit_name in EXITS:
        sign = 1.0 if exit_name == "right" else -1.0
        for level, peak in LEVELS:
            request = PlanRequest(EgoState(s=0.0, d=0.0, speed=EGO_SPEED_M_S, length=VEHICLE_LENGTH_M,
                                           width=VEHICLE_WIDTH_M), avoidance_manoeuvre(sign * peak))
            rows.append((exit_name, level, sign * peak, request))
    return rows


@dataclass(frozen=True)
class WorldPath:
    """Ego and obstacle sampled in the world frame at the paper's 84 steps, and the ego's curvature."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    obstacle_x: np.ndarray
    obstacle_y: np.ndarray
    d: np.ndarray
    curvature: np.ndarray  # |curvature| of the ego's world path at the fine step CURVATURE_DT_S [1/m]


def obstacle_state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Obstacle centre (x, y) and velocity (vx, vy) at times ``t``: constant speed north on x = 0."""
    t = np.asarray(t, dtype=float)
    return (np.full_like(t, OBSTACLE_START[0]), OBSTACLE_START[1] + OBSTACLE_SPEED_M_S * t,
            np.zeros_like(t), np.full_like(t, OBSTACLE_SPEED_M_S))


def world_path(exit_name: str, trajectory) -> WorldPath:
    """Place a planned trajectory on the exit's reference path (see :class:`ReferencePath`)."""
    reference = ReferencePath(exit_name)
    t = SAMPLE_DT_S * np.arange(PAPER_STEPS)
    x, y, vx, vy = reference.world(trajectory.s(t), trajectory.d(t), trajectory.s(t, 1), trajectory.d(t, 1))
    ox, oy, _, _ = obstacle_state(t)
    fine = np.arange(0.0, HORIZON_S + 0.5 * CURVATURE_DT_S, CURVATURE_DT_S)
    fx, fy, _, _ = reference.world(trajectory.s(fine), trajectory.d(fine), trajectory.s(fine, 1),
                                   trajectory.d(fine, 1))
    dx, dy = np.gradient(fx, CURVATURE_DT_S), np.gradient(fy, CURVATURE_DT_S)
    ddx, ddy = np.gradient(dx, CURVATURE_DT_S), np.gradient(dy, CURVATURE_DT_S)
    curvature = np.abs(dx * ddy - dy * ddx) / np.maximum(dx * dx + dy * dy, 1e-12) ** 1.5
    return WorldPath(t, x, y, vx, vy, ox, oy, trajectory.d(t), curvature[1:-1])


def measures(path: WorldPath) -> dict[str, float]:
    """The paper's measures of one path (keys of :data:`MEASURES`, shares in % of the samples)."""
    ox, oy, ovx, ovy = obstacle_state(path.t)
    distance = safety.centre_distance(path.x, path.y, ox, oy)
    ttc = safety.euclidean_ttc(path.x, path.y, path.vx, path.vy, ox, oy, ovx, ovy)
    row = {"min_distance_m": float(distance.min()), "mean_distance_m": float(distance.mean())}
    for threshold in TTC_THRESHOLDS_S:
        row[f"ttc_below_{threshold:g}s_pct"] = float(100.0 * np.mean(ttc < threshold))
    row["critical_ttc_s"] = float(ttc.min())
    row["mean_curvature_1_m"] = float(path.curvature.mean())
    return row


def study(planner_name: str = DEFAULT_PLANNER) -> tuple[list[dict[str, object]], dict[tuple[str, str], WorldPath]]:
    """One row per exit and level (ours beside the paper's, and the path's peak deviation) and the paths."""
    planner = make_planner(planner_name, PlannerParameters().replace(**FIXED_TIMING))
    rows, paths = [], {}
    for exit_name, level, peak, request in intersection_avoidance():
        result = planner.plan(request)
        path = world_path(exit_name, result.trajectory)
        paths[(exit_name, level)] = path
        ours = measures(path)
        index = [name for name, _ in LEVELS].index(level)
        rows.append({"case": CASE_NAME, "exit": exit_name, "level": level, "planner": planner_name,
                     "peak_lateral_m": float(np.max(np.abs(path.d))), "requested_peak_m": abs(peak),
                     **ours, "paper": {name: PAPER[exit_name][name][index] for name in MEASURES}})
    return rows, paths


def report(planner_names: list[str] | None = None) -> tuple[dict[str, object], dict]:
    """The JSON document of ``cosim plan intersection-avoidance --json`` and the paths by planner."""
    names = planner_names or [DEFAULT_PLANNER]
    levels, paths = [], {}
    for name in names:
        rows, paths[name] = study(name)
        levels += rows
    document = {"case": CASE_NAME, "sample_dt_s": SAMPLE_DT_S, "steps": PAPER_STEPS,
                "ego_speed_m_s": EGO_SPEED_M_S, "obstacle_speed_m_s": OBSTACLE_SPEED_M_S,
                "turn_radius_m": TURN_RADIUS_M, "levels": levels,
                "notes": list(NOTES) + computed_notes(levels[:len(EXITS) * len(LEVELS)])}
    return document, paths


SHOWN = (("min_distance_m", "min d"), ("mean_distance_m", "mean d"), ("ttc_below_3s_pct", "<3s %"),
         ("ttc_below_2s_pct", "<2s %"), ("ttc_below_1s_pct", "<1s %"), ("critical_ttc_s", "TTC*"),
         ("mean_curvature_1_m", "kappa"))


def text_table(document: dict[str, object]) -> str:
    """One line per exit and level: each measure as ``ours (paper)``; ``-`` where the paper gives none."""
    def cell(value: object, paper: object) -> str:
        ours = "inf" if value == math.inf else f"{value:.4g}"
        return f"{ours} ({'-' if paper is None else f'{paper:g}'})"
    header = ["exit", "level", "planner", "peak m"] + [label for _, label in SHOWN]
    lines = [[row["exit"], row["level"], row["planner"], f"{row['peak_lateral_m']:.2f}"]
             + [cell(row[key], row["paper"][key]) for key, _ in SHOWN] for row in document["levels"]]
    widths = [max(len(header[i]), *(len(line[i]) for line in lines)) for i in range(len(header))]
    out = ["  ".join(h.rjust(w) for h, w in zip(header, widths))]
    out += ["  ".join(v.rjust(w) for v, w in zip(line, widths)) for line in lines]
    out.append("ours (paper); min d / mean d: centre distance [m]; <N s %: share of the 84 steps with TTC below "
               "N s; TTC*: critical (minimum) TTC [s]; kappa: mean |curvature| [1/m]")
    out += [f"note: {note}" for note in document["notes"]]
    return "\n".join(out)


def write_figure(paths: dict[str, dict[tuple[str, str], WorldPath]], out_dir: Path) -> list[Path]:
    """The paths of every level and the obstacle's, one PNG per planner and exit (the paper's Figs. 17, 21)."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for planner_name, by_level in paths.items():
        for exit_name in EXITS:
            fig = Figure(figsize=(8, 5))
            ax = fig.add_subplot()
            for level, _ in LEVELS:
                path = by_level[(exit_name, level)]
                ax.plot(path.x, path.y, label=level)
            first = by_level[(exit_name, LEVELS[0][0])]
            ax.plot(first.obstacle_x, first.obstacle_y, "m:", label="obstacle")
            ax.plot(*EGO_START, "go")
            ax.plot(0, 0, "rx")
            for y in (-20, 20):
                ax.axhline(y, color="y", lw=1)
            ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal",
                   title=f"{CASE_NAME}, {exit_name} exit ({planner_name})")
            ax.legend(fontsize=8)
            path_out = out_dir / f"{CASE_NAME}-{exit_name}-{planner_name}.png"
            fig.savefig(path_out, dpi=110, bbox_inches="tight")
            written.append(path_out)
    return written


def check_planners(names: list[str] | None) -> None:
    from cosim.planning.registry import PLANNERS

    for name in names or []:
        if name not in PLANNERS:
            raise InputError(f"unknown planner {name!r} (expected one of: {', '.join(PLANNERS)})", field="--planner")


def command(planner_names: list[str] | None, as_json: bool, out_dir: Path | None) -> int:
    """``cosim plan intersection-avoidance [--planner NAME ...] [--json] [--out DIR]``."""
    from cosim.jsonio import json_text

    check_planners(planner_names)
    document, paths = report(planner_names)
    text = json_text(document).rstrip("\n")
    if out_dir is not None:
        write_figure(paths, out_dir)
        (out_dir / "plan.json").write_text(text + "\n")
    print(text if as_json else text_table(document))
    if out_dir is not None and not as_json:
        print(f"figures and plan.json written to {out_dir}/")
    return 0
