"""Every run that did not deliver: failed runs (``status`` failed, with the logged ``error``) and ok runs whose
mission was not accomplished (``mission_success`` 0), each with a reason and where to look.

The reason of a failed mission is read from the run's per-step ego table (``runs/<key>/ego_steps``), the
controller's own log: its ``planner_state`` per step (``keep``, ``yield``: gap acceptance refused the
change, ``lane_change``, ``abort``: a change given up for a return to the start lane, ``hold``: lateral plan
paused at creep speed, ``recentre``), the speed, edge, lane and lane position. The reason names

* how the run ended: *stopped* (at rest, below ``STOPPED_SPEED_M_S``, from some time to the end of the
  simulation: waiting at the end of its lane), *still driving* at the end of the simulation (timed out), or
  *left the logged road* before the end without accomplishing the mission;
* the controller's last state and where (edge, lane, position on the lane);
* how often gap acceptance refused (steps in ``yield``) and how many changes were aborted (``abort`` episodes).

Without a per-step table the reason says so. Every row names the run folder and the ``cosim animate`` command
that replays it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .load import CELL_COLUMNS, STATUS_FAILED, STATUS_OK, read_table
from .traces import RUNS_FOLDER, ego_steps_path

STOPPED_SPEED_M_S = 0.5  # [m/s] below this the ego counts as at rest
_STEP_TOLERANCE_S = 0.25  # [s] a last step this close to the end of the simulation reached the end


@dataclass(frozen=True)
class MissionEnd:
    """How a run's ego ended, from its per-step table (times [s], position [m])."""

    ending: str  # "stopped", "still driving" or "left the road"
    last_state: str
    edge: str
    lane: int
    lane_pos_m: float
    stopped_from_s: float  # first step of the final stop (NaN unless stopped)
    yield_steps: int
    aborts: int
    step_s: float

    def sentence(self, sim_end_s: float) -> str:
        """The reason as one sentence."""
        where = f"on {self.edge} lane {self.lane} at {self.lane_pos_m:.0f} m"
        if self.ending == "stopped":
            head = f"stopped {where} from t = {self.stopped_from_s:.1f} s to the end ({sim_end_s:g} s)"
        elif self.ending == "still driving":
            head = f"still driving {where} when the simulation ended ({sim_end_s:g} s)"
        else:
            head = f"left the logged road {where} without accomplishing the mission"
        refused = f"gap acceptance refused the change in {self.yield_steps} steps ({self.yield_steps * self.step_s:.1f} s)"
        return f"{head}; controller state '{self.last_state}'; {refused}; {self.aborts} lane change(s) aborted."


def mission_end(steps: pd.DataFrame, sim_end_s: float) -> MissionEnd:
    """Classify the end of one run from its per-step ego table (see module docstring)."""
    if steps.empty:
        raise ValueError("empty per-step table")
    time = steps["time_s"].to_numpy(float)
    speed = steps["speed_m_s"].to_numpy(float)
    state = steps["planner_state"].astype(str).to_numpy()
    last = steps.iloc[-1]
    step_s = float(np.median(np.diff(time))) if time.size > 1 else 0.1
    stopped_from = np.nan
    if time[-1] >= sim_end_s - _STEP_TOLERANCE_S - step_s:
        moving = np.flatnonzero(speed >= STOPPED_SPEED_M_S)
        if speed[-1] < STOPPED_SPEED_M_S:
            ending = "stopped"
            stopped_from = float(time[moving[-1] + 1]) if moving.size else float(time[0])
        else:
            ending = "still driving"
    else:
        ending = "left the road"
    aborting = state == "abort"
    aborts = int(np.sum(aborting[1:] & ~aborting[:-1]) + (1 if aborting.size and aborting[0] else 0))
    return MissionEnd(ending, str(last["planner_state"]), str(last["edge_id"]), int(last["lane_index"]),
                      float(last["lane_pos_m"]), stopped_from, int(np.sum(state == "yield")), aborts, step_s)


def run_folder(results_dir: Path, key: str) -> Path:
    """The folder ``cosim sweep`` wrote run ``key`` to."""
    return results_dir / RUNS_FOLDER / key


def animate_command(results_dir: Path, key: str) -> str:
    """The command that replays run ``key``."""
    return f"cosim animate {run_folder(results_dir, key)} -o {key}.gif"


def failure_table(runs: pd.DataFrame, results_dir: Path, out_dir: Path, sim_end_column: str = "sim_s") -> pd.DataFrame:
    """Failed runs and failed missions, one row each, sorted by cell and seed.

    Columns: ``key``, the cell columns, ``seed``, ``what`` ("run failed" / "mission failed"), ``reason``,
    ``ending``, ``edge``, ``lane`` and ``lane_pos_m`` (where the ego was last; mission failures with a
    per-step table), ``folder`` (relative to ``out_dir``, for a link) and ``animate`` (the replay command).
    """
    failed_runs = runs[runs["status"] == STATUS_FAILED]
    ok = runs[runs["status"] == STATUS_OK]
    failed_missions = ok[ok["mission_success"].fillna(1.0) < 0.5]
    rows: list[dict[str, object]] = []
    for what, frame in (("run failed", failed_runs), ("mission failed", failed_missions)):
        for _, run in frame.iterrows():
            key = str(run["key"])
            ending, edge, lane, position = "", "", math.nan, math.nan
            if what == "run failed":
                reason = str(run["error"]) or "no error logged"
            else:
                path = ego_steps_path(results_dir, key)
                if path is None:
                    reason = "mission not accomplished; no per-step table in the results folder to say why"
                else:
                    end = mission_end(read_table(path), float(run[sim_end_column]))
                    reason, ending = end.sentence(float(run[sim_end_column])), end.ending
                    edge, lane, position = end.edge, float(end.lane), end.lane_pos_m
            rows.append({
                "key": key, **{column: run[column] for column in CELL_COLUMNS}, "seed": int(run["seed"]),
                "what": what, "reason": reason, "ending": ending, "edge": edge, "lane": lane, "lane_pos_m": position,
                "folder": os.path.relpath(run_folder(results_dir, key), out_dir),
                "animate": animate_command(results_dir, key),
            })
    columns = ["key", *CELL_COLUMNS, "seed", "what", "reason", "ending", "edge", "lane", "lane_pos_m", "folder",
               "animate"]
    table = pd.DataFrame(rows, columns=columns)
    return table.sort_values([*CELL_COLUMNS, "seed", "what"]).reset_index(drop=True)


def failure_summary(failures: pd.DataFrame, runs: pd.DataFrame) -> str:
    """One sentence: failed missions per planner (of its ok runs) and density, how they ended and where,
    and the runs that failed in the simulation."""
    missions = failures[failures["what"] == "mission failed"]
    crashed = int((failures["what"] == "run failed").sum())
    tail = f"{crashed} run(s) failed in the simulation." if crashed else "No run failed in the simulation."
    if missions.empty:
        return f"Every ok run accomplished its mission. {tail}"
    ok = runs[runs["status"] == STATUS_OK]
    parts = []
    for planner, rows in missions.groupby("planner", sort=True):
        per_density = ", ".join(f"{count} at {density:g}" for density, count in
                                rows["density_veh_h_lane"].value_counts().sort_index().items())
        parts.append(f"{planner} {len(rows)} of {int((ok['planner'] == planner).sum())} ({per_density} veh/h/lane)")
    endings = []
    for ending, rows in missions.groupby(missions["ending"].replace("", "unknown"), sort=True):
        text = {"stopped": "stopped and stood until the end of the run", "still driving": "were still driving when it ended",
                "left the road": "left the logged road", "unknown": "have no per-step log"}.get(str(ending), str(ending))
        where = ""
        if str(ending) in ("stopped", "still driving") and rows["edge"].astype(str).ne("").all():
            places = sorted({f"{edge} lane {int(lane)}" for edge, lane in zip(rows["edge"], rows["lane"])})
            low, high = rows["lane_pos_m"].min(), rows["lane_pos_m"].max()
            span = f"{low:.0f} m" if round(low) == round(high) else f"{low:.0f}–{high:.0f} m"
            where = f", last on {', '.join(places)} at {span}"
        endings.append(f"{len(rows)} {text}{where}")
    return (f"{len(missions)} of {len(ok)} ok runs did not accomplish the mission: {'; '.join(parts)}. "
            f"{'; '.join(endings)}. {tail}")
