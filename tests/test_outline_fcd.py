"""The run's per-step gap and TTC against an independent reading of SUMO's own trajectories.

Each run writes SUMO's FCD output of *every* vehicle at full precision (``--sumo-arg precision=6``,
attributes x, y, angle, speed, posLat, lane, type) next to the SSM device (``--ssm``: the two options
must compose). This file reads it with its own small parser and its own geometry, importing nothing from
``cosim.measures``:

* body: FCD's x/y is the front-bumper centre and ``angle`` SUMO's navigation angle (0 = north,
  clockwise) of the body's axis, which SUMO turns while a vehicle moves sideways; length and width come
  from the run's vType definitions by FCD's ``type`` (``ego@ego`` is a per-vehicle copy of ``ego``).
* gap (docs/measures.md): for two vehicles whose headings differ by less than 30 degrees, the follower
  is the one behind along the bisector of the two headings; moving the follower by s along its heading,
  every touching configuration of two convex outlines has a vertex of one on an edge of the other, so
  casting rays along the heading from each follower corner onto the leader's edges, and back from each
  leader corner onto the follower's edges, gives all touching distances; their minimum is the gap and
  the outlines overlap along the path between the minimum and the maximum (no or one distance: the
  follower's path misses the leader).
* TTC = gap / (v_follower - v_leader) when closing (0 when gap <= 0), per step the minimum over the
  neighbours the run logged at that step (the run's neighbour set, checked against FCD: every vehicle
  whose centre is within 149 m of the ego's is logged, and none beyond 151 m).

Agreement required at every logged step: 0.05 m in the minimum gap and 0.05 s in the minimum TTC (TTCs
compared up to :data:`TTC_COMPARED_UP_TO_S`: above it the 1e-6 m/s print precision of the speeds makes
gap / closing speed uncertain by more than the tolerance as the closing speed goes to 0). FCD stamps the
state after the step t -> t + dt with t, which the run logs at t + dt (``tests/test_fcd.py``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cosim.experiment.runner import RunSpec, run
from cosim.experiment.store import EGO_STEPS_FILE, NEIGHBOUR_STEPS_FILE

pytestmark = pytest.mark.sumo

STEP_S = 0.1                       # [s] step of the bundled scenarios
GAP_TOLERANCE_M = 0.05             # [m]
TTC_TOLERANCE_S = 0.05             # [s]
TTC_COMPARED_UP_TO_S = 100.0       # [s] both sides' TTC are compared as min(TTC, this)
SAME_WAY_DEG = 30.0                # [deg] headings closer than this car-follow
RADIUS_INSIDE_M, RADIUS_OUTSIDE_M = 149.0, 151.0  # [m] the run's neighbour radius is 150 m
TURNED_DEG = 1.0                   # [deg] a pair whose headings differ more is "turned"
MIN_TURNED_STEPS = 20              # steps whose minimum-gap pair is turned, per run
FCD_FILE = "fcd_all.xml"
FCD_ATTRIBUTES = "x,y,angle,speed,posLat,lane,type"

# (scenario, planner, seed, duration [s]); each ego changes lane (the ramp merge, the highway lane
# change of issue 15's example at t = 73.4 s, the intersection's change to the turning lane and its turn)
RUNS = (("ramp", "ttc-double-quintic", 1, 110.0),
        ("highway", "ttc-double-quintic", 3, 100.0),
        ("intersection", "ttc-double-quintic", 1, 140.0))
RUN_IDS = [f"{s}-{p}-seed{n}" for s, p, n, _ in RUNS]


# --- the independent reader ---------------------------------------------------------------------------------

def vtype_sizes(sumo_dir: Path) -> dict[str, tuple[float, float]]:
    """vType id -> (length, width) [m] from every XML file of the run's SUMO folder."""
    sizes = {}
    for path in sumo_dir.glob("*.xml"):
        if path.name.startswith(("fcd", "ssm", "e1")):
            continue
        for vtype in ET.parse(path).getroot().iter("vType"):
            sizes[vtype.get("id")] = (float(vtype.get("length")), float(vtype.get("width")))
    return sizes


def read_fcd(path: Path, sizes: dict[str, tuple[float, float]]) -> dict[int, dict[str, tuple[float, ...]]]:
    """FCD step index -> vehicle id -> (centre x, centre y, heading [rad], speed, length, width)."""
    steps: dict[int, dict[str, tuple[float, ...]]] = {}
    for _event, element in ET.iterparse(path, events=("end",)):
        if element.tag != "timestep":
            continue
        vehicles = {}
        for vehicle in element.iter("vehicle"):
            length, width = sizes[vehicle.get("type").split("@")[0]]
            heading = math.radians(90.0 - float(vehicle.get("angle")))
            front_x, front_y = float(vehicle.get("x")), float(vehicle.get("y"))
            vehicles[vehicle.get("id")] = (front_x - 0.5 * length * math.cos(heading),
                                           front_y - 0.5 * length * math.sin(heading), heading,
                                           float(vehicle.get("speed")), length, width)
        steps[round(float(element.get("time")) / STEP_S)] = vehicles
        element.clear()
    return steps


def corners(body: tuple[float, ...]) -> np.ndarray:
    """The outline's four corners (4, 2), in order around it."""
    x, y, heading, _speed, length, width = body
    u = np.array([math.cos(heading), math.sin(heading)])
    n = np.array([-u[1], u[0]])
    return np.array([[x, y] + sx * 0.5 * length * u + sy * 0.5 * width * n
                     for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))])


def ray_hits(origins: np.ndarray, direction: np.ndarray, polygon: np.ndarray) -> list[float]:
    """Distances s at which origin + s * direction lies on an edge of the polygon."""
    hits = []
    for k in range(4):
        a, b = polygon[k], polygon[(k + 1) % 4]
        edge = b - a
        denominator = direction[0] * (-edge[1]) - direction[1] * (-edge[0])
        if abs(denominator) < 1e-12:
            continue  # ray parallel to the edge: its contacts are the edge's end vertices, cast separately
        for p in origins:
            rhs = a - p
            s = (rhs[0] * (-edge[1]) - rhs[1] * (-edge[0])) / denominator
            r = (direction[0] * rhs[1] - direction[1] * rhs[0]) / denominator
            if -1e-12 <= r <= 1 + 1e-12:
                hits.append(s)
    return hits


def follower_gap(follower: tuple[float, ...], leader: tuple[float, ...]) -> float:
    """Distance the follower moves along its heading before touching the leader; NaN if it never does."""
    u = np.array([math.cos(follower[2]), math.sin(follower[2])])
    poly_f, poly_l = corners(follower), corners(leader)
    touching = ray_hits(poly_f, u, poly_l) + ray_hits(poly_l, -u, poly_f)
    if len(touching) < 2 or max(touching) - min(touching) < 1e-9 or max(touching) <= 0.0:
        return math.nan
    return min(touching)


def pair_gap_ttc(ego: tuple[float, ...], other: tuple[float, ...]) -> tuple[float, float, float]:
    """(gap [m] or NaN, TTC [s] or inf, heading difference [deg]) of a pair."""
    turn = abs(math.degrees(math.atan2(math.sin(other[2] - ego[2]), math.cos(other[2] - ego[2]))))
    if turn >= SAME_WAY_DEG:
        return math.nan, math.inf, turn
    bisector = (math.cos(ego[2]) + math.cos(other[2]), math.sin(ego[2]) + math.sin(other[2]))
    ego_behind = (other[0] - ego[0]) * bisector[0] + (other[1] - ego[1]) * bisector[1] >= 0.0
    follower, leader = (ego, other) if ego_behind else (other, ego)
    gap = follower_gap(follower, leader)
    if math.isnan(gap):
        return gap, math.inf, turn
    closing = follower[3] - leader[3]
    if gap <= 0.0:
        return gap, 0.0, turn
    return gap, (gap / closing if closing > 0.0 else math.inf), turn


# --- the runs and the comparison ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def run_dirs(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple, Path]:
    root = tmp_path_factory.mktemp("outline_fcd")
    folders = {}
    for scenario, planner, seed, duration in RUNS:
        out = root / f"{scenario}-{seed}"
        spec = RunSpec(scenario, planner=planner, seed=seed, duration_s=duration, ssm=True,
                       sumo_args=(f"fcd-output={FCD_FILE}", "precision=6", f"fcd-output.attributes={FCD_ATTRIBUTES}"))
        summary = run(spec, out).summary
        assert summary["status"] == "ok", summary["error"]  # --ssm and precision=6 together start SUMO
        assert (out / "sumo" / "ssm.xml").is_file() and (out / "sumo" / FCD_FILE).is_file()
        folders[(scenario, planner, seed, duration)] = out
    return folders


def comparison(run_dir: Path) -> pd.DataFrame:
    """Per logged ego step: the run's min gap / min TTC beside the FCD reader's, and the turn of the
    reader's minimum-gap pair."""
    ego = pd.read_parquet(run_dir / EGO_STEPS_FILE)
    neighbours = pd.read_parquet(run_dir / NEIGHBOUR_STEPS_FILE)
    logged_ids = neighbours.groupby(np.rint(neighbours["time_s"] / STEP_S).astype(int))["vehicle_id"].agg(set)
    fcd = read_fcd(run_dir / "sumo" / FCD_FILE, vtype_sizes(run_dir / "sumo"))
    rows = []
    for row in ego.itertuples():
        step = round(row.time_s / STEP_S)
        vehicles = fcd[step - 1]
        me = vehicles["ego"]
        ids = logged_ids.get(step, set())
        for vid, body in vehicles.items():
            if vid == "ego":
                continue
            distance = math.hypot(body[0] - me[0], body[1] - me[1])
            assert (vid in ids) or distance > RADIUS_INSIDE_M, f"t={row.time_s}: {vid} at {distance:.1f} m not logged"
            assert (vid not in ids) or distance < RADIUS_OUTSIDE_M, f"t={row.time_s}: {vid} at {distance:.1f} m logged"
        best_gap, best_ttc, turn = math.nan, math.inf, 0.0
        for vid in ids:
            gap, ttc, pair_turn = pair_gap_ttc(me, vehicles[vid])
            if not math.isnan(gap) and not gap >= best_gap:
                best_gap, turn = gap, pair_turn
            best_ttc = min(best_ttc, ttc)
        rows.append({"time_s": row.time_s, "run_gap_m": row.min_gap_m, "fcd_gap_m": best_gap,
                     "run_ttc_s": row.min_ttc_s, "fcd_ttc_s": best_ttc, "turn_deg": turn,
                     "lane_index": row.lane_index, "edge_id": row.edge_id})
    return pd.DataFrame(rows)


@pytest.mark.parametrize("key", RUNS, ids=RUN_IDS)
def test_gap_and_ttc_agree_with_the_fcd_outlines_at_every_step(run_dirs, key) -> None:
    table = comparison(run_dirs[key])
    assert len(table) > 300
    gap_missing = table["run_gap_m"].isna() != table["fcd_gap_m"].isna()
    assert not gap_missing.any(), table[gap_missing].head(10).to_string()
    gap_diff = (table["run_gap_m"] - table["fcd_gap_m"]).abs().fillna(0.0)
    ttc_run = table["run_ttc_s"].clip(upper=TTC_COMPARED_UP_TO_S)
    ttc_fcd = table["fcd_ttc_s"].clip(upper=TTC_COMPARED_UP_TO_S)
    ttc_diff = (ttc_run - ttc_fcd).abs()
    turned = table["turn_deg"] > TURNED_DEG
    report = (f"{key}: {len(table)} steps, {int(table['fcd_gap_m'].notna().sum())} with a car-following gap, "
              f"{int(turned.sum())} whose min-gap pair is turned > {TURNED_DEG:g} deg; max |gap diff| "
              f"{gap_diff.max():.2e} m, max |TTC diff| {ttc_diff.max():.2e} s; min gap {table['fcd_gap_m'].min():.3f} m, "
              f"min TTC {table['fcd_ttc_s'].min():.3f} s")
    print(report)
    assert (gap_diff <= GAP_TOLERANCE_M).all(), report + "\n" + table[gap_diff > GAP_TOLERANCE_M].head(10).to_string()
    assert (ttc_diff <= TTC_TOLERANCE_S).all(), report + "\n" + table[ttc_diff > TTC_TOLERANCE_S].head(10).to_string()
    assert int(turned.sum()) >= MIN_TURNED_STEPS, report
    lane_changes = ((table["lane_index"].diff() != 0) & (table["edge_id"] == table["edge_id"].shift())).sum()
    assert lane_changes >= 1, f"{key}: the ego never changed lane"
    assert table["run_ttc_s"].lt(math.inf).sum() > 10, report


def test_the_reader_on_a_hand_computed_pair() -> None:
    # issue 15's example geometry (see tests/test_outline_following.py): ego turned 4.71 deg, a car 10 m
    # ahead, 1.955 m to the left: gap 7.5 cos a + 1.055 sin a - 2.5
    a = math.radians(4.71)
    gap, ttc, turn = pair_gap_ttc((0.0, 0.0, a, 20.0, 5.0, 1.8), (10.0, 1.955, 0.0, 15.0, 5.0, 1.8))
    assert gap == pytest.approx(7.5 * math.cos(a) + 1.055 * math.sin(a) - 2.5, abs=1e-9)
    assert ttc == pytest.approx(gap / 5.0) and turn == pytest.approx(4.71)
    assert math.isnan(pair_gap_ttc((0.0, 0.0, 0.0, 20.0, 5.0, 1.8), (10.0, 1.955, 0.0, 15.0, 5.0, 1.8))[0])
    # overlapping outlines: negative gap, TTC 0
    gap, ttc, _ = pair_gap_ttc((0.0, 0.0, 0.0, 20.0, 5.0, 1.8), (4.0, 0.3, 0.0, 15.0, 5.0, 1.8))
    assert gap == pytest.approx(-1.0) and ttc == 0.0
