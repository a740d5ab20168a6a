"""Geometry variants (issue 7): a left-hand traffic network with a curve, and a route through several junctions.

Networks are generated here with netconvert:

* ``curve``: ``approach`` (3 lanes, 120 m straight) -> ``bend`` (3 lanes, a left curve of radius 300 m over
  60 degrees, 12 polyline segments) -> ``exit`` (2 lanes); lane 0 of ``bend`` has no successor (a lane drop).
  Built once with ``--lefthand true`` and once for right-hand traffic. SUMO numbers lanes from the curb in
  both: lane 0 is the rightmost lane in right-hand nets and the **leftmost** in left-hand nets, and its
  lateral positions and ``changeSublane`` moves are positive towards higher lane indices (measured: in a
  left-hand net ``changeSublane(+0.5)`` moves the car 0.5 m to the right, lateral position +0.5). The
  dropped lane is the curb lane in both, so the ego merges right in the left-hand net, left otherwise.
* ``junctions`` (right-hand): ``m1`` .. ``m5`` (2 lanes, 20 m/s) through four priority junctions with bends
  of about 10 degrees; the one-lane side road ``side_in`` joins at ``j2`` as an added lane 0 of ``m3``
  (3 lanes), which leaves at ``j3`` as the one-lane ``off`` (a weaving section: side-road cars to ``m5``
  change left, ``m1`` cars to ``off`` change right). HDV demand enters from ``m1`` and ``side_in``.

Oracles: the construction (lane side, lane widths, demand = density x entry lanes x duration), the
controller's frame (``route_d_m`` is the offset from the reference lane, towards higher lane indices; a
neighbour's ``rel_d_m`` must be in the same frame since perception adds the two), the planners' comfort
bounds, and closed-loop SUMO runs for missions, collisions and tracking. Three kernel defects found here
are fixed and guarded by these tests: neighbours mirrored in left-hand nets (their rel_d_m was geometric
left-positive while the ego's offsets grow towards higher lane indices), lateral-speed spikes at curve
vertices (lane heading taken at the front bumper, the frame tangent at the centre), and lane drops on the
next edge missed by lane_ends (allowsContinuation only says a lane reaches the next edge).
"""

from __future__ import annotations

import math
import re
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import sumolib

from cosim.experiment.authoring import check_scenario, new_scenario_text
from cosim.experiment.runner import SUMO_PLANNER, RunResult, RunSpec, run
from cosim.planning import PlannerParameters
from cosim.sumo.geometry import PolylineFrame
from cosim.sumo.kernel import RunOptions
from cosim.sumo.libsumo_kernel import LibsumoKernel
from cosim.sumo.netbuild import find_sumo_binary

pytestmark = pytest.mark.sumo

LANE_WIDTH_M = 3.2          # [m] netconvert's default lane width
CAR_WIDTH_M = 1.8           # [m] width of every vType in routes/vtypes.add.xml
CURVE_SPEED_M_S = 25.0      # [m/s] speed limit on the curve network
CURVE_RADIUS_M = 300.0      # [m]
CURVE_ANGLE_DEG = 60.0      # [deg] left turn
CURVE_SEGMENTS = 12         # polyline segments of the arc (5 degrees each)
JUNCTION_SPEED_M_S = 20.0   # [m/s] speed limit of m1 .. m5
SEED = 1
PLANNERS = ("quintic", "ttc-double-quintic", SUMO_PLANNER)
CONTROLLED = PLANNERS[:2]
TRACKING_TOLERANCE_M = 1e-3  # [m] as in tests/test_runner.py (SUMO's ~1e-4 m dead band, x10)
COMFORT_FACTOR = 1.05       # [-] executed peaks within the planner's bounds x this (finite differences)
FRAME_TOLERANCE_M = 0.05    # [m] projection onto SUMO's lane polyline vs SUMO's lateral position
CURVE_DENSITY = 700.0       # [veh/h/lane]
JUNCTION_DENSITY = 600.0    # [veh/h/lane]
JUNCTION_DURATION_S = 100.0  # [s]
JUNCTION_WARMUP_S = 40.0    # [s] m1 -> m3 at the speed limit takes ~33 s


# --- network generation -----------------------------------------------------------------------------------

def netconvert(folder: Path, stem: str, *options: str) -> Path:
    """``<stem>.net.xml`` from the plain ``<stem>.nod/edg/con.xml`` in ``folder``."""
    net = folder / f"{stem}.net.xml"
    subprocess.run([str(find_sumo_binary("netconvert")), "-n", str(folder / f"{stem}.nod.xml"),
                    "-e", str(folder / f"{stem}.edg.xml"), "-x", str(folder / f"{stem}.con.xml"),
                    "--no-turnarounds", "true", *options, "-o", str(net)], check=True, capture_output=True)
    return net


def arc_points(start: tuple[float, float], radius_m: float, angle_rad: float) -> list[tuple[float, float]]:
    """Vertices of a left-turning arc leaving ``start`` heading east (0 rad)."""
    centre = (start[0], start[1] + radius_m)
    return [(centre[0] + radius_m * math.sin(angle_rad * k / CURVE_SEGMENTS),
             centre[1] - radius_m * math.cos(angle_rad * k / CURVE_SEGMENTS)) for k in range(CURVE_SEGMENTS + 1)]


def write_curve_network(folder: Path, *, lefthand: bool) -> Path:
    """The ``curve`` network of the module docstring, for left- or right-hand traffic."""
    folder.mkdir(parents=True, exist_ok=True)
    bend = arc_points((120.0, 0.0), CURVE_RADIUS_M, math.radians(CURVE_ANGLE_DEG))
    heading = math.radians(CURVE_ANGLE_DEG)
    end = (bend[-1][0] + 150.0 * math.cos(heading), bend[-1][1] + 150.0 * math.sin(heading))
    nodes = {"a": (0.0, 0.0), "b": bend[0], "c": bend[-1], "d": end}
    (folder / "curve.nod.xml").write_text("<nodes>\n" + "".join(
        f'  <node id="{name}" x="{x:.2f}" y="{y:.2f}"/>\n' for name, (x, y) in nodes.items()) + "</nodes>\n")
    shape = " ".join(f"{x:.2f},{y:.2f}" for x, y in bend)
    (folder / "curve.edg.xml").write_text(
        f'<edges>\n  <edge id="approach" from="a" to="b" numLanes="3" speed="{CURVE_SPEED_M_S}"/>\n'
        f'  <edge id="bend" from="b" to="c" numLanes="3" speed="{CURVE_SPEED_M_S}" shape="{shape}"/>\n'
        f'  <edge id="exit" from="c" to="d" numLanes="2" speed="{CURVE_SPEED_M_S}"/>\n</edges>\n')
    # lane 0 of bend (the curb lane) gets no connection: lanes 1 and 2 continue as lanes 0 and 1 of exit
    (folder / "curve.con.xml").write_text(
        '<connections>\n  <connection from="bend" to="exit" fromLane="1" toLane="0"/>\n'
        '  <connection from="bend" to="exit" fromLane="2" toLane="1"/>\n</connections>\n')
    return netconvert(folder, "curve", "--lefthand", "true" if lefthand else "false")


JUNCTION_NODES = {"j0": (0, 0), "j1": (200, 0), "j2": (400, 35), "j3": (650, 35), "j4": (850, 0),
                  "j5": (1050, 0), "s0": (420, -165), "o1": (670, -135)}
MAIN_EDGES = (("m1", "j0", "j1"), ("m2", "j1", "j2"), ("m3", "j2", "j3"), ("m4", "j3", "j4"), ("m5", "j4", "j5"))
JUNCTION_CONNECTIONS = ("m1 m2 0 0", "m1 m2 1 1", "side_in m3 0 0", "m2 m3 0 1", "m2 m3 1 2", "m3 off 0 0",
                        "m3 m4 1 0", "m3 m4 2 1", "m4 m5 0 0", "m4 m5 1 1")
JUNCTION_LANES = {"m1": 2, "m2": 2, "m3": 3, "m4": 2, "m5": 2}


def write_junction_network(folder: Path) -> Path:
    """The ``junctions`` network of the module docstring (right-hand traffic)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "junctions.nod.xml").write_text("<nodes>\n" + "".join(
        f'  <node id="{name}" x="{x}" y="{y}" type="priority"/>\n' for name, (x, y) in JUNCTION_NODES.items())
        + "</nodes>\n")
    edges = [f'  <edge id="{edge}" from="{a}" to="{b}" numLanes="{JUNCTION_LANES[edge]}" speed="{JUNCTION_SPEED_M_S}" '
             'priority="3"/>\n' for edge, a, b in MAIN_EDGES]
    edges += ['  <edge id="side_in" from="s0" to="j2" numLanes="1" speed="14" priority="1"/>\n',
              '  <edge id="off" from="j3" to="o1" numLanes="1" speed="14" priority="1"/>\n']
    (folder / "junctions.edg.xml").write_text("<edges>\n" + "".join(edges) + "</edges>\n")
    (folder / "junctions.con.xml").write_text("<connections>\n" + "".join(
        f'  <connection from="{a}" to="{b}" fromLane="{i}" toLane="{j}"/>\n'
        for a, b, i, j in (c.split() for c in JUNCTION_CONNECTIONS)) + "</connections>\n")
    return netconvert(folder, "junctions")


# --- scenarios --------------------------------------------------------------------------------------------

def with_table(text: str, table: str, replacement: str) -> str:
    """``text`` with the TOML table ``[table]`` (up to the next table header) replaced by ``replacement``."""
    pattern = re.compile(rf"^\[{re.escape(table)}\]\n(?:(?!\[).*\n)*", re.M)
    assert pattern.search(text), f"no [{table}] table"
    return pattern.sub(lambda _: replacement.rstrip("\n") + "\n\n", text, count=1)


def scenario(net: Path, name: str, *, run_table: str, ego: str | None = None, mission: str | None = None,
             controller: str | None = None, extra: str = "") -> Path:
    """A scenario next to ``net``: ``new_scenario_text``'s file with the given tables replaced."""
    text = with_table(new_scenario_text(net, output_dir=net.parent), "run", run_table)
    for table, body in (("ego", ego), ("mission", mission), ("controller", controller)):
        if body is not None:
            text = with_table(text, table, body)
    path = net.parent / f"{name}.toml"
    path.write_text(text + extra)
    return path


class Runs:
    """Closed-loop runs made on first request and kept for the module."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.nets: dict[str, Path] = {}
        self.scenarios: dict[str, Path] = {}
        self._results: dict[tuple[str, str], RunResult] = {}

    def net(self, name: str) -> Path:
        if name not in self.nets:
            folder = self.root / name
            self.nets[name] = (write_junction_network(folder) if name == "junctions"
                               else write_curve_network(folder, lefthand=name == "curve-left"))
        return self.nets[name]

    def scenario(self, name: str) -> Path:
        """``curve-left`` / ``curve-right`` (merge out of the dropped curb lane on the bend), ``blocker-left``
        / ``blocker-right`` (no traffic; a car alongside in the target lane), ``junctions``."""
        if name not in self.scenarios:
            if name == "junctions":
                self.scenarios[name] = scenario(
                    self.net(name), name,
                    run_table=f"[run]\nduration_s = {JUNCTION_DURATION_S}\nwarmup_s = {JUNCTION_WARMUP_S}\n"
                              f"density_veh_h_lane = {JUNCTION_DENSITY}\n",
                    ego='[ego]\nroute = ["m1", "m2", "m3", "m4", "m5"]\ndepart_lane = 0\ndepart_pos_m = 5.0\n'
                        'depart_speed_m_s = 16.0\n',
                    mission='[mission]\nkind = "lane"\nedge = "m3"\nlane = 2\n')
            elif name.startswith("curve"):
                self.scenarios[name] = scenario(
                    self.net(name), name,
                    run_table=f"[run]\nduration_s = 60.0\nwarmup_s = 30.0\ndensity_veh_h_lane = {CURVE_DENSITY}\n",
                    ego='[ego]\nroute = ["bend", "exit"]\ndepart_lane = 0\ndepart_pos_m = 5.0\n'
                        'depart_speed_m_s = 20.0\n')
            else:
                route = '["approach", "bend", "exit"]'
                self.scenarios[name] = scenario(
                    self.net(name.replace("blocker", "curve")), name,
                    run_table="[run]\nduration_s = 16.0\nwarmup_s = 1.0\ndensity_veh_h_lane = 0.0\n",
                    ego=f"[ego]\nroute = {route}\ndepart_lane = 0\ndepart_pos_m = 20.0\ndepart_speed_m_s = 20.0\n",
                    # speed alignment off: the ego would drop back behind the car alongside (gap selection),
                    # and the case is a car that stays alongside
                    controller="[controller]\n[controller.longitudinal]\ndesired_speed_m_s = 20.0\n"
                               "[controller.gaps]\nspeed_alignment = false\n",
                    extra=f'[[vehicles]]\nid = "blocker"\ntype = "slow_leader"\nroute = {route}\ndepart_lane = 1\n'
                          "depart_pos_m = 20.0\ndepart_speed_m_s = 20.0\nmax_speed_m_s = 20.0\nkeep_lane = true\n")
        return self.scenarios[name]

    def get(self, name: str, planner: str) -> RunResult:
        key = (name, planner)
        if key not in self._results:
            self._results[key] = run(RunSpec(str(self.scenario(name)), planner=planner, seed=SEED),
                                     self.root / "runs" / f"{name}-{planner}")
        return self._results[key]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Runs:
    return Runs(tmp_path_factory.mktemp("geometry"))


def tracking_rows(ego: pd.DataFrame) -> pd.Series:
    """Rows where executed and planned offsets must agree (alignment explained in tests/test_runner.py:
    same row, same normal edge as the previous row, not replanned)."""
    same_edge = ego["edge_id"].eq(ego["edge_id"].shift())
    return (same_edge & ~ego["edge_id"].str.startswith(":") & (ego["replanned"] == 0)
            & np.isfinite(ego["route_d_m"]) & np.isfinite(ego["plan_d_m"]))


def manoeuvre_edges(ego: pd.DataFrame) -> set[str]:
    return set(ego.loc[ego["planner_state"].isin(["lane_change", "abort"]), "edge_id"])


def same_edge_other_lane(result: RunResult) -> pd.DataFrame:
    """Neighbour rows on the ego's (normal) edge in another lane, with the ego's lane index."""
    ego = result.ego_steps[["time_s", "edge_id", "lane_index"]]
    rows = result.neighbour_steps.merge(ego, on="time_s", suffixes=("", "_ego"))
    return rows[(rows["edge_id"] == rows["edge_id_ego"]) & ~rows["edge_id"].str.startswith(":")
                & (rows["lane_index"] != rows["lane_index_ego"])]


# --- left-hand networks: what SUMO's lane index means -------------------------------------------------------

@pytest.mark.parametrize("lefthand", [True, False], ids=["left-hand", "right-hand"])
def test_lane_zero_is_the_curb_lane_and_the_dropped_lane(runs: Runs, lefthand: bool) -> None:
    """Lane 0 is on the left of the direction of travel in a left-hand net (right otherwise), lane centres
    3.2 m apart; the authoring tool finds the dropped curb lane and departs the ego in it."""
    name = "curve-left" if lefthand else "curve-right"
    net_path = runs.net(name)
    net = sumolib.net.readNet(str(net_path))
    approach = net.getEdge("approach")
    frame = PolylineFrame(approach.getLane(1).getShape())  # heading east
    offsets = [frame.project(*approach.getLane(i).getShape()[0]).d_m for i in range(3)]
    side = 1.0 if lefthand else -1.0  # geometric (left positive) offset of lane 0 from lane 1
    assert offsets == pytest.approx([side * LANE_WIDTH_M, 0.0, -side * LANE_WIDTH_M], abs=0.01)
    settings = tomllib.loads(new_scenario_text(net_path, output_dir=net_path.parent))
    assert settings["ego"]["depart_lane"] == 0 and settings["mission"] == {"kind": "merge", "edge": "bend"}
    lines = check_scenario(runs.scenario(name))
    assert "mission: merge on bend: leave the ending lane(s) bend_0" in "\n".join(lines)
    assert lines[-1].startswith("ok: ")


def test_lane_ends_see_a_drop_on_the_next_edge(runs: Runs) -> None:
    """On ``approach`` lane 0 can be driven to the end of ``bend`` (where it drops), lanes 1 and 2 to the
    route's end: lane_ends = (approach + bend - position, inf, inf)."""
    net_path = runs.net("curve-right")
    net = sumolib.net.readNet(str(net_path))
    depart_pos_m = 20.0
    kernel = LibsumoKernel()
    kernel.start(RunOptions(net_file=net_path, seed=SEED))
    try:
        kernel.add_vehicle("probe", ["approach", "bend", "exit"], depart_lane_index=0, depart_pos_m=depart_pos_m,
                           depart_speed_m_s=10.0)
        kernel.step()
        assert kernel.ego_state("probe").lane_id == "approach_0"
        ends = kernel.lane_ends("probe")
    finally:
        kernel.close()
    drivable = net.getEdge("approach").getLength() + net.getEdge("bend").getLength() - depart_pos_m
    assert ends[1:] == (math.inf, math.inf)
    assert ends[0] == pytest.approx(drivable, abs=1.0), ends


# --- closed loop on the left-hand (and right-hand) curve ----------------------------------------------------

@pytest.mark.parametrize("planner", PLANNERS)
def test_left_hand_curve_merge(runs: Runs, planner: str) -> None:
    """Every planner merges out of the dropped curb lane on the left-hand curve without collision and ends
    centred in lane 1 (the lane right of the curb lane)."""
    result = runs.get("curve-left", planner)
    summary, ego = result.summary, result.ego_steps
    assert summary["status"] == "ok", summary["error"]
    assert summary["mission_success"] and summary["collisions"] == 0 and summary["ego_teleports"] == 0, summary
    turned = ego["heading_rad"].max() - ego["heading_rad"].min()
    assert turned > math.radians(45.0)  # the ego really drove the curve
    after = ego[ego["time_s"] >= ego["time_s"].iloc[0] + summary["mission_time_s"]]
    on_bend = after[after["edge_id"] == "bend"]
    assert len(on_bend) > 0 and set(on_bend["lane_index"]) == {1}
    assert set(after.loc[after["edge_id"] == "exit", "lane_index"]) == {0}  # bend_1 continues as exit_0
    if planner != SUMO_PLANNER:  # SUMO's own sublane driver does not keep to the lane centre
        normal_keep = after[~after["edge_id"].str.startswith(":") & (after["planner_state"] == "keep")]
        assert normal_keep["lateral_offset_m"].abs().max() < TRACKING_TOLERANCE_M


@pytest.mark.parametrize("planner", CONTROLLED)
def test_left_hand_curve_tracking_and_comfort(runs: Runs, planner: str) -> None:
    result = runs.get("curve-left", planner)
    ego = result.ego_steps
    compared = tracking_rows(ego)
    manoeuvring = compared & ego["planner_state"].isin(["lane_change", "abort"])
    assert manoeuvring.sum() > 10
    error = (ego["route_d_m"] - ego["plan_d_m"])[compared].abs()
    assert error.max() < TRACKING_TOLERANCE_M, f"peak lateral tracking error {error.max():.3g} m"
    assert ego["route_d_m"].max() == pytest.approx(LANE_WIDTH_M, abs=0.05)  # one lane, towards index 1
    if planner == "ttc-double-quintic":
        assert manoeuvre_edges(ego) == {"bend"}  # no junction crossed during the change
        bounds, summary = PlannerParameters(), result.summary
        assert summary["max_lat_acc_m_s2"] <= COMFORT_FACTOR * bounds.max_lat_acc_m_s2
        assert summary["max_lat_jerk_m_s3"] <= COMFORT_FACTOR * bounds.max_lat_jerk_m_s3


@pytest.mark.parametrize("name", ["curve-left", "curve-right"])
def test_route_offset_is_towards_higher_lane_indices(runs: Runs, name: str) -> None:
    """The logged offsets follow the lane polyline, not a global y: the front bumper's signed distance
    from the reference lane's SUMO polyline (left positive) equals ``route_d_m`` in a right-hand net and
    ``-route_d_m`` in a left-hand one, i.e. the controller's ``d`` grows towards higher lane indices."""
    ego = runs.get(name, "ttc-double-quintic").ego_steps
    net = sumolib.net.readNet(str(runs.net(name)))
    side = -1.0 if name == "curve-left" else 1.0
    rows = ego[(ego["edge_id"] == "bend") & np.isfinite(ego["route_d_m"])]
    changing = rows["planner_state"].isin(["lane_change", "abort"])
    reference = np.where(changing, 0, rows["lane_index"])  # the change started in bend_0
    frames = {i: PolylineFrame(net.getLane(f"bend_{i}").getShape()) for i in range(3)}
    half = 0.5 * rows["length_m"]
    front_x = rows["x_m"] + half * np.cos(rows["heading_rad"])
    front_y = rows["y_m"] + half * np.sin(rows["heading_rad"])
    geometric = np.array([frames[int(r)].project(x, y).d_m for r, x, y in zip(reference, front_x, front_y)])
    assert changing.sum() > 10 and rows.loc[changing, "route_d_m"].max() > 0.9 * LANE_WIDTH_M
    mismatch = np.abs(geometric - side * rows["route_d_m"].to_numpy())
    assert mismatch.max() < FRAME_TOLERANCE_M, f"{name}: {mismatch.max():.3f} m"



def frame_consistency(result: RunResult) -> tuple[int, float, float]:
    """(rows, share of rows whose rel_d_m has the sign of the lane index difference, median rel_d_m per lane
    of difference [m]) over neighbours on the ego's edge in another lane."""
    rows = same_edge_other_lane(result)
    lanes_apart = (rows["lane_index"] - rows["lane_index_ego"]).to_numpy()
    rel_d = rows["rel_d_m"].to_numpy()
    return len(rows), float(np.mean(np.sign(rel_d) == np.sign(lanes_apart))), float(np.median(rel_d / lanes_apart))


@pytest.mark.parametrize("name", [
    "curve-left", "curve-right", "junctions"])
def test_neighbour_offsets_are_in_the_controllers_frame(runs: Runs, name: str) -> None:
    """A neighbour one lane up (higher index) on the ego's edge has rel_d_m ~ +3.2 m: the frame in which
    the controller's ``d`` (lane_centre_offset + SUMO's lateral position) grows."""
    count, share, per_lane = frame_consistency(runs.get(name, "ttc-double-quintic"))
    assert count > 100
    assert share == 1.0 and per_lane == pytest.approx(LANE_WIDTH_M, abs=0.1), (count, share, per_lane)


@pytest.mark.parametrize("side", [
    "left", "right"])
def test_ego_does_not_change_into_a_car_alongside(runs: Runs, side: str) -> None:
    """No traffic but a car driving alongside in the target lane at the ego's speed (20 m/s, both keep it):
    the ego must not collide with it, nor leave its own lane (its body stays inside the lane lines)."""
    result = runs.get(f"blocker-{side}", "ttc-double-quintic")
    summary, ego = result.summary, result.ego_steps
    assert summary["status"] == "ok", summary["error"]
    blocker = result.neighbour_steps[result.neighbour_steps["vehicle_id"] == "blocker"]
    assert len(blocker) == len(ego) and blocker["rel_s_m"].abs().max() < 5.0  # alongside all the time
    assert summary["collisions"] == 0, summary
    assert blocker["rel_d_m"].abs().min() > CAR_WIDTH_M  # centres never closer than one car width
    assert set(ego["lane_index"]) == {0} and not summary["mission_success"]
    assert ego["route_d_m"].abs().max() < 0.5 * (LANE_WIDTH_M - CAR_WIDTH_M)


def test_parallel_car_on_the_curve_has_no_lateral_speed(runs: Runs) -> None:
    """The car alongside keeps the centre of its lane on the curve, so its lateral speed in the ego's lane
    frame is ~0 while both drive on the bend."""
    result = runs.get("blocker-right", "ttc-double-quintic")
    ego = result.ego_steps[["time_s", "edge_id"]]
    blocker = result.neighbour_steps[result.neighbour_steps["vehicle_id"] == "blocker"].merge(
        ego, on="time_s", suffixes=("", "_ego"))
    on_bend = blocker[(blocker["edge_id"] == "bend") & (blocker["edge_id_ego"] == "bend")]
    assert len(on_bend) > 50
    assert on_bend["rel_vd_m_s"].abs().max() < 0.1, on_bend["rel_vd_m_s"].abs().max()


# --- closed loop through several junctions ------------------------------------------------------------------

@pytest.mark.parametrize("planner", PLANNERS)
def test_route_through_junctions_with_a_side_road(runs: Runs, planner: str) -> None:
    """The ego drives m1 .. m5 through four junctions, with HDVs joining from the side road; controlled
    planners change from lane 1 to lane 2 on m3 (m2's lane 0 continues as m3's lane 1) and stay centred
    in that lane (lane 1 of m4 and m5) through the remaining junctions."""
    result = runs.get("junctions", planner)
    summary, ego = result.summary, result.ego_steps
    assert summary["status"] == "ok", summary["error"]
    assert summary["collisions"] == 0 and summary["ego_teleports"] == 0, summary
    hours = JUNCTION_DURATION_S / 3600.0
    # the one-lane side road is inferred as an on-ramp (issue 18): the mainline's 2 lanes set the total and
    # a share of it comes from the side road
    assert summary["demanded"] == round(JUNCTION_DENSITY * 2 * hours)
    edges = list(dict.fromkeys(ego["edge_id"]))
    assert [e for e in edges if not e.startswith(":")] == ["m1", "m2", "m3", "m4", "m5"]  # via j1 .. j4
    joined = result.neighbour_steps[result.neighbour_steps["vehicle_id"].str.startswith("side_in")]
    assert set(joined["edge_id"]) & {"m3", "m4"}, "no vehicle from the side road near the ego on the main road"
    if planner == SUMO_PLANNER:
        return  # SUMO chooses its own lanes: the lane mission is the controllers' task
    assert summary["mission_success"], summary
    after = ego[ego["time_s"] >= ego["time_s"].iloc[0] + summary["mission_time_s"]]
    normal = after[~after["edge_id"].str.startswith(":")]
    lanes = normal.groupby("edge_id")["lane_index"].agg(set).to_dict()
    assert lanes == {"m3": {2}, "m4": {1}, "m5": {1}}, lanes
    assert normal["lateral_offset_m"].abs().max() < TRACKING_TOLERANCE_M  # lane frame across the bends


@pytest.mark.parametrize("planner", CONTROLLED)
def test_junction_route_tracking_and_comfort(runs: Runs, planner: str) -> None:
    result = runs.get("junctions", planner)
    ego = result.ego_steps
    compared = tracking_rows(ego)
    assert (compared & ego["planner_state"].isin(["lane_change", "abort"])).sum() > 10
    error = (ego["route_d_m"] - ego["plan_d_m"])[compared].abs()
    assert error.max() < TRACKING_TOLERANCE_M, f"peak lateral tracking error {error.max():.3g} m"
    assert manoeuvre_edges(ego) == {"m3"}  # the change happens on the mission edge, between junctions
    if planner == "ttc-double-quintic":
        bounds, summary = PlannerParameters(), result.summary
        assert summary["max_lat_acc_m_s2"] <= COMFORT_FACTOR * bounds.max_lat_acc_m_s2
        assert summary["max_lat_jerk_m_s3"] <= COMFORT_FACTOR * bounds.max_lat_jerk_m_s3
