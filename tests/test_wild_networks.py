"""Networks from the wild: `scenario new` and `check` on networks built here with netconvert (no bundled
file, no `cosim.role` parameter): an on-ramp (with an acceleration lane, and a zipper without one), a
weave, and a signalised four-arm crossing with an isolated edge.

Oracles: the construction (which lane ends, which lanes connect where, the signal program netconvert
writes: its phases sum to the cycle, the left turn's green phases), the demand formula (density x
mainline lanes, a share of 0.2 from the ramp), and closed-loop SUMO runs (status, mission success).
"""

from __future__ import annotations

import re
import subprocess
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from cosim.errors import InputError
from cosim.experiment.animate import render, run_network_file
from cosim.experiment.authoring import check_scenario, lane_plan, new_scenario_text, read_net
from cosim.experiment.run_summary import read_run
from cosim.experiment.runner import RunSpec, run
from cosim.experiment.scenario import load_scenario
from cosim.sumo.demand import DemandSpec, entry_counts, generate_demand
from cosim.sumo.netbuild import find_sumo_binary, read_network, signals_on_route

RAMP_NODES = {"J0": (0, 0), "J1": (300, 0), "J2": (550, 0), "J3": (950, 0), "J4": (-50, -150)}
RAMP_EDGES = [("E0", "J0", "J1", 2, 27.78), ("E1", "J1", "J2", 3, 27.78), ("E2", "J2", "J3", 2, 27.78),
              ("E3", "J4", "J1", 1, 22.22, "-50,-150 200,-25 300,-6.4")]
RAMP_CONNECTIONS = [("E3", "E1", 0, 0), ("E0", "E1", 0, 1), ("E0", "E1", 1, 2), ("E1", "E2", 1, 0), ("E1", "E2", 2, 1)]

ZIPPER_EDGES = [("E0", "J0", "J1", 2, 27.78), ("E1", "J1", "J3", 2, 27.78),
                ("E3", "J4", "J1", 1, 22.22, "-50,-150 200,-25 300,-6.4")]
ZIPPER_CONNECTIONS = [("E3", "E1", 0, 0), ("E0", "E1", 0, 0), ("E0", "E1", 1, 1)]

WEAVE_NODES = {"A": (0, 0), "B": (300, 0), "C": (600, 0), "D": (1000, 0), "R": (-50, -150), "X": (900, -150)}
WEAVE_EDGES = [("main_in", "A", "B", 2, 27.78), ("weave", "B", "C", 3, 27.78), ("main_out", "C", "D", 2, 27.78),
               ("ramp_in", "R", "B", 1, 22.22, "-50,-150 200,-20 300,-6.4"),
               ("ramp_out", "C", "X", 1, 22.22, "600,-6.4 700,-20 900,-150")]
# the ramp's lane leads into weave lane 0, which only continues onto the off-ramp: ramp -> mainline weaves
WEAVE_CONNECTIONS = [("ramp_in", "weave", 0, 0), ("main_in", "weave", 0, 1), ("main_in", "weave", 1, 2),
                     ("weave", "ramp_out", 0, 0), ("weave", "main_out", 1, 0), ("weave", "main_out", 2, 1)]

CROSS_NODES = {"C": (0, 0), "W": (-200, 0), "E": (200, 0), "N": (0, 200), "S": (0, -200),
               "lone_a": (500, 500), "lone_b": (600, 500)}
CROSS_EDGES = [(f"{arm}_{way}", *(("C", end) if way == "out" else (end, "C")), 2, 13.89)
               for arm, end in (("west", "W"), ("east", "E"), ("north", "N"), ("south", "S"))
               for way in ("in", "out")] + [("lonely", "lone_a", "lone_b", 1, 13.89)]
CROSS_DENSITY_VEH_H_LANE = 300.0   # [veh/h/lane] below the crossing's capacity (8 approach lanes, 1 signal)
WEAVE_DENSITY_VEH_H_LANE = 800.0   # [veh/h/lane]
SEEDS = (1, 2, 3)


def build(folder: Path, name: str, nodes: dict[str, tuple[float, float]], edges: list[tuple],
          connections: list[tuple[str, str, int, int]] = (), signal: str | None = None,
          node_types: dict[str, str] | None = None) -> Path:
    """``folder/<name>.net.xml`` built by netconvert from the plain description (``signal``: a node id that
    gets a traffic light with netconvert's default program; ``node_types``: node id -> junction type, e.g.
    netedit's "zipper")."""
    folder.mkdir(parents=True, exist_ok=True)
    types = dict(node_types or {})
    if signal is not None:
        types[signal] = "traffic_light"
    node_rows = "".join(f'<node id="{n}" x="{x}" y="{y}"' + (f' type="{types[n]}"' if n in types else "") + "/>"
                        for n, (x, y) in nodes.items())
    edge_rows = "".join(f'<edge id="{e[0]}" from="{e[1]}" to="{e[2]}" numLanes="{e[3]}" speed="{e[4]}"'
                        + (f' shape="{e[5]}"' if len(e) > 5 else "") + "/>" for e in edges)
    connection_rows = "".join(f'<connection from="{a}" to="{b}" fromLane="{i}" toLane="{j}"/>'
                              for a, b, i, j in connections)
    (folder / f"{name}.nod.xml").write_text(f"<nodes>{node_rows}</nodes>", encoding="utf-8")
    (folder / f"{name}.edg.xml").write_text(f"<edges>{edge_rows}</edges>", encoding="utf-8")
    command = [str(find_sumo_binary("netconvert")), "-n", f"{name}.nod.xml", "-e", f"{name}.edg.xml",
               "--no-turnarounds", "true", "-o", f"{name}.net.xml"]
    if connections:
        (folder / f"{name}.con.xml").write_text(f"<connections>{connection_rows}</connections>", encoding="utf-8")
        command[5:5] = ["-x", f"{name}.con.xml"]
    subprocess.run(command, cwd=folder, check=True, capture_output=True)
    return folder / f"{name}.net.xml"


def write_new(net: Path, out: Path, **route: str) -> Path:
    out.write_text(new_scenario_text(net, output_dir=out.parent, **route), encoding="utf-8")
    return out


# --- entry roles and the per-entry demand table ------------------------------------------------------------

def test_a_single_lane_ramp_without_roles_gets_ramp_demand(tmp_path: Path) -> None:
    net = build(tmp_path, "ramp", RAMP_NODES, RAMP_EDGES, RAMP_CONNECTIONS)
    assert read_net(net).getEdge("E3").getParam("cosim.role") is None  # nothing says it is a ramp
    entries = {e.edge_id: e for e in read_network(net).entries}
    assert not entries["E0"].is_ramp and entries["E3"].is_ramp and "E1_0" in entries["E3"].reason
    counts = entry_counts(read_network(net), DemandSpec(str(net), 1000.0, 3600.0, 1))
    assert counts == {"E0": 1600, "E3": 400}  # 1000 x 2 mainline lanes, 0.2 of it from the ramp
    text = write_new(net, tmp_path / "ramp.toml").read_text()
    assert tomllib.loads(text)["demand"]["ramp_share"] == 0.2
    assert re.search(r"#   E3 +1 lane +400 veh/h  on-ramp \(inferred\)", text), text
    assert re.search(r"#   E0 +2 lanes +1600 veh/h  mainline", text), text
    lines = check_scenario(tmp_path / "ramp.toml")
    assert "E0 (2 lanes) 1600 veh/h, E3 (1 lane, on-ramp) 400 veh/h" in lines[1], lines


def test_a_zipper_ramp_is_a_ramp_and_an_explicit_mainline_role_wins(tmp_path: Path) -> None:
    net = build(tmp_path, "zip", RAMP_NODES, ZIPPER_EDGES, ZIPPER_CONNECTIONS)
    assert [(e.edge_id, e.is_ramp) for e in read_network(net).entries] == [("E0", False), ("E3", True)]
    marked = tmp_path / "marked.net.xml"
    tree = ET.parse(net)
    for element in tree.getroot().iter("edge"):
        if element.get("id") == "E3":
            ET.SubElement(element, "param", key="cosim.role", value="mainline")
    tree.write(marked)
    assert [(e.edge_id, e.is_ramp) for e in read_network(marked).entries] == [("E0", False), ("E3", False)]


def test_a_per_entry_demand_table_is_used_scaled_and_validated(tmp_path: Path) -> None:
    net = build(tmp_path, "ramp", RAMP_NODES, RAMP_EDGES, RAMP_CONNECTIONS)
    text = write_new(net, tmp_path / "ramp.toml").read_text()
    table = '\n[demand.entry_veh_h]\n"E0" = 1200.0\n"E3" = 300.0\n'
    counted = tmp_path / "counted.toml"
    counted.write_text(text.replace("ramp_share = 0.2 ", "# ramp_share = 0.2 ").replace("\n[ego]", table + "\n[ego]"))
    assert "E0 (2 lanes) 1200 veh/h, E3 (1 lane, on-ramp) 300 veh/h" in check_scenario(counted)[1]
    scenario = load_scenario(counted)
    demand = generate_demand(scenario.demand_spec(500.0, 3600.0, 1), tmp_path / "half")  # half the density
    assert demand.demanded_per_entry == {"E0": 600, "E3": 150}
    for bad, field, expected in (('"E9" = 10.0', "demand.entry_veh_h.E9", "'E9' is not an entry edge"),
                                 ("", "demand.entry_veh_h.E3", "missing E3"),
                                 ('"E3" = -1.0', "demand.entry_veh_h.E3", "expected a flow >= 0")):
        wrong = tmp_path / "wrong.toml"
        rows = '"E0" = 1200.0\n' + (bad if bad else "")
        wrong.write_text(text.replace("\n[ego]", f"\n[demand.entry_veh_h]\n{rows}\n\n[ego]")
                         .replace("ramp_share = 0.2 ", "# ramp_share = 0.2 "))
        with pytest.raises(InputError) as error:
            check_scenario(wrong)
        assert str(error.value).startswith(f"{wrong}: {field}: ") and expected in str(error.value), str(error.value)
        assert "\n" not in str(error.value)


# --- missions from lane connections ------------------------------------------------------------------------

def test_a_weave_route_gets_a_lane_sequence_mission_and_a_depart_lane_that_needs_one_change(tmp_path: Path) -> None:
    net = build(tmp_path, "weave", WEAVE_NODES, WEAVE_EDGES, WEAVE_CONNECTIONS)
    scenario = tomllib.loads(write_new(net, tmp_path / "weave.toml", from_edge="ramp_in", to_edge="main_out")
                             .read_text())
    assert scenario["mission"] == {"kind": "lanes", "lanes": {"weave": [1, 2], "main_out": [0, 1]}}
    assert scenario["ego"]["depart_lane"] == 0
    through = tomllib.loads(write_new(net, tmp_path / "through.toml", from_edge="main_in", to_edge="main_out")
                            .read_text())
    assert through["mission"]["kind"] == "cross"  # main_in lane 0 -> weave 1 -> main_out 0: no change needed
    exiting = tomllib.loads(write_new(net, tmp_path / "exit.toml", from_edge="main_in", to_edge="ramp_out")
                            .read_text())
    assert exiting["mission"] == {"kind": "lanes", "lanes": {"weave": [0], "ramp_out": [0]}}
    assert exiting["ego"]["depart_lane"] == 0  # one change (weave 1 -> 0) rather than two from lane 1
    assert "mission: drive the route in the lanes weave 1 2; main_out 0 1" in "\n".join(
        check_scenario(tmp_path / "weave.toml"))
    wrong = tmp_path / "wrong.toml"
    wrong.write_text((tmp_path / "weave.toml").read_text().replace('"weave" = [1, 2]', '"weave" = [0]'))
    with pytest.raises(InputError, match=rf"^{re.escape(str(wrong))}: mission.lanes.weave: expected at least one "
                                         r"lane of weave that continues on the route \(1 2\), got \[0\]$"):
        check_scenario(wrong)


def test_a_left_turn_departs_in_the_lane_that_turns_left(tmp_path: Path) -> None:
    net = build(tmp_path, "cross", CROSS_NODES, CROSS_EDGES, signal="C")
    sumo_net = read_net(net)
    route = tuple(sumo_net.getEdge(e) for e in ("west_in", "north_out"))
    left = [c.getFromLane().getIndex() for c in route[0].getConnections(route[1])]
    assert lane_plan(route).depart_lane in left and lane_plan(route).changes == 0
    scenario = tomllib.loads(write_new(net, tmp_path / "left.toml", from_edge="west_in", to_edge="north_out")
                             .read_text())
    assert scenario["ego"]["depart_lane"] in left


@pytest.mark.sumo
@pytest.mark.parametrize("planner", ["sumo", "ttc-double-quintic"])
def test_the_weave_mission_succeeds_on_three_seeds(tmp_path: Path, planner: str) -> None:
    net = build(tmp_path, "weave", WEAVE_NODES, WEAVE_EDGES, WEAVE_CONNECTIONS)
    path = write_new(net, tmp_path / "weave.toml", from_edge="ramp_in", to_edge="main_out")
    for seed in SEEDS:
        summary = run(RunSpec(str(path), planner=planner, density_veh_h_lane=WEAVE_DENSITY_VEH_H_LANE, seed=seed),
                      tmp_path / f"{planner}-{seed}").summary
        assert summary["status"] == "ok", summary["error"]
        assert summary["mission_success"] and summary["collisions"] == 0, (seed, summary)


# a curved ramp onto an acceleration lane of only 110 m (J1 -> J2), and a zipper junction (netedit's type
# "zipper": the ramp's lane and the mainline's right lane merge into one at J1, taking turns)
SHORT_NODES = {"J0": (0, 0), "J1": (300, 0), "J2": (410, 0), "J3": (900, 0), "J4": (-50, -150)}
ZIPPER_NODES = {"J0": (0, 0), "J1": (300, 0), "J3": (900, 0), "J4": (-50, -150)}
COMPETENCE_DENSITY_VEH_H_LANE = 1000.0  # [veh/h/lane]
COMPETENCE_SEEDS = (1, 2, 3, 4, 5)


@pytest.mark.sumo
@pytest.mark.parametrize("case", ["short-acceleration-lane", "zipper"])
def test_the_controlled_ego_merges_on_unseen_networks_on_five_seeds(tmp_path: Path, case: str) -> None:
    """Issue 14's unseen networks: `scenario new` on a network built here, then `run` at 1000 veh/h/lane
    with ttc-double-quintic: every seed of a fixed five merges, with no collision (SUMO's or ours). Measured
    before the fixes of this suite: the controlled ego reached the goal in 68 of 138 such runs. (A plain
    priority merge of the ramp into the mainline's right lane, without the zipper type, jams at this
    density for SUMO's own driver too: 4 of 5 seeds fail for both.) Seed 4 of the short acceleration lane
    pins the abort at a lane end: it aborted at 0.6 m, its lateral speed carried its centre 1.4 m beyond
    the line, and, stopped for the acceleration lane's end straddling the line, it must try the change
    again although its centre is already in the target lane (it stood there to the end of the run)."""
    if case == "zipper":
        net = build(tmp_path, "zipper", ZIPPER_NODES, ZIPPER_EDGES, ZIPPER_CONNECTIONS, node_types={"J1": "zipper"})
        assert 'type="zipper"' in net.read_text()
        route = {"from_edge": "E3", "to_edge": "E1"}
    else:
        net = build(tmp_path, "short", SHORT_NODES, RAMP_EDGES, RAMP_CONNECTIONS)
        lanes = {lane.get("id"): float(lane.get("length")) for lane in ET.parse(net).getroot().iter("lane")}
        assert 100.0 < lanes["E1_0"] < 110.0  # the acceleration lane (the junctions take a few metres)
        route = {"from_edge": "E3", "to_edge": "E2"}
    path = write_new(net, tmp_path / f"{case}.toml", **route)
    for seed in COMPETENCE_SEEDS:
        summary = run(RunSpec(str(path), planner="ttc-double-quintic", density_veh_h_lane=COMPETENCE_DENSITY_VEH_H_LANE,
                              seed=seed), tmp_path / f"run-{seed}").summary
        assert summary["status"] == "ok", summary["error"]
        assert summary["mission_success"] and summary["collisions"] == 0, (seed, summary)


# --- signals, isolated edges, check of .sumocfg scenarios, animate -----------------------------------------

def test_a_signalised_crossing_names_its_signal_and_cycle_and_the_duration_covers_the_wait(tmp_path: Path) -> None:
    net = build(tmp_path, "cross", CROSS_NODES, CROSS_EDGES, signal="C")
    logic = ET.parse(net).getroot().find("tlLogic")
    cycle_s = sum(float(phase.get("duration")) for phase in logic.iter("phase"))
    (signal,) = signals_on_route(net, ("west_in", "north_out"))
    assert (signal.tls_id, signal.program_id, signal.cycle_s) == ("C", logic.get("programID"), cycle_s)
    assert 0 < signal.green_s < cycle_s and signal.worst_wait_s == pytest.approx(cycle_s - signal.green_s)
    path = write_new(net, tmp_path / "cross.toml", from_edge="west_in", to_edge="north_out")
    scenario = tomllib.loads(path.read_text())
    assert scenario["run"]["duration_s"] - scenario["run"]["warmup_s"] >= signal.worst_wait_s + 27.3
    lines = check_scenario(path)
    assert f"  signal C (program {logic.get('programID')}, static, cycle {cycle_s:g} s) at west_in -> north_out: " \
           f"green {signal.green_s:g} s per cycle, worst wait {signal.worst_wait_s:g} s" in lines, lines
    info = read_network(net)
    assert "lonely" not in [e.edge_id for e in info.entries] and "lonely" not in info.exits  # isolated
    assert "lonely" not in entry_counts(info, DemandSpec(str(net), 1000.0, 3600.0, 1))


def test_check_accepts_a_sumocfg_scenario_and_refuses_a_signal_that_never_turns_green(tmp_path: Path) -> None:
    net = build(tmp_path, "cross", CROSS_NODES, CROSS_EDGES, signal="C")
    logic = ET.parse(net).getroot().find("tlLogic")
    (signal,) = signals_on_route(net, ("west_in", "north_out"))
    for phase in logic.iter("phase"):  # a program that keeps the left turn red
        state = list(phase.get("state"))
        for index in signal.links:
            state[index] = "r"
        phase.set("state", "".join(state))
    logic.set("programID", "meter")
    (tmp_path / "red.add.xml").write_text(f"<additional>{ET.tostring(logic, encoding='unicode')}</additional>")
    (tmp_path / "cars.rou.xml").write_text('<routes><flow id="f" from="east_in" to="west_out" begin="0" end="60" '
                                           'vehsPerHour="300"/></routes>')
    config = tmp_path / "cross.sumocfg"
    config.write_text('<configuration><input><net-file value="cross.net.xml"/><route-files value="cars.rou.xml"/>'
                      "</input></configuration>")
    path = tmp_path / "cfg.toml"
    path.write_text(write_new(net, tmp_path / "tmp.toml", from_edge="west_in", to_edge="north_out").read_text()
                    .replace('network = "cross.net.xml"', 'network = "cross.sumocfg"'))
    lines = check_scenario(path)
    assert lines[1] == "HDV demand: the routes of cross.sumocfg (5 vehicles over 140 s, scale 1)"  # 300 veh/h x 60 s
    assert lines[-1] == "ok: cfg is ready to run"
    config.write_text(config.read_text().replace("</input>", '<additional-files value="red.add.xml"/></input>'))
    with pytest.raises(InputError, match=rf"^{re.escape(str(path))}: ego.route: signal C \(program meter\) never "
                                         r"turns green for west_in -> north_out: the ego cannot pass it$"):
        check_scenario(path)


def test_a_signal_red_for_longer_than_a_run_is_flagged_not_waited_for(tmp_path: Path) -> None:
    net = build(tmp_path, "cross", CROSS_NODES, CROSS_EDGES, signal="C")
    links = len(ET.parse(net).getroot().find("tlLogic").find("phase").get("state"))
    (tmp_path / "meter.add.xml").write_text(
        f'<additional><tlLogic id="C" type="static" programID="meter" offset="0"><phase duration="10000" '
        f'state="{"r" * links}"/><phase duration="5" state="{"G" * links}"/></tlLogic></additional>')
    (tmp_path / "cars.rou.xml").write_text("<routes/>")
    (tmp_path / "cross.sumocfg").write_text(
        '<configuration><input><net-file value="cross.net.xml"/><route-files value="cars.rou.xml"/>'
        '<additional-files value="meter.add.xml"/></input></configuration>')
    (signal,) = signals_on_route(net, ("west_in", "north_out"), (tmp_path / "meter.add.xml",))
    assert (signal.program_id, signal.cycle_s, signal.green_s, signal.worst_wait_s) == ("meter", 10005, 5, 10000)
    path = write_new(tmp_path / "cross.sumocfg", tmp_path / "meter.toml", from_edge="west_in", to_edge="north_out")
    text = path.read_text()
    assert "# WARNING: C can stay red for 10000 s for west_in -> north_out" in text
    assert tomllib.loads(text)["run"]["duration_s"] < 300  # the 10000 s are not waited for
    assert any(line.startswith("warning: ") and "10000 s of worst-case signal waits" in line
               for line in check_scenario(path))


@pytest.mark.sumo
def test_the_signalised_crossing_runs_on_three_seeds_and_animate_finds_the_network(tmp_path: Path) -> None:
    net = build(tmp_path, "cross", CROSS_NODES, CROSS_EDGES, signal="C")
    path = write_new(net, tmp_path / "cross.toml", from_edge="west_in", to_edge="north_out")
    assert "name" not in tomllib.loads(path.read_text())  # runs of it are named after the file
    for seed in SEEDS:
        result = run(RunSpec(str(path), planner="sumo", density_veh_h_lane=CROSS_DENSITY_VEH_H_LANE, seed=seed),
                     tmp_path / f"run-{seed}")
        assert result.summary["status"] == "ok", result.summary["error"]
        assert result.summary["mission_success"] and result.summary["collisions"] == 0, (seed, result.summary)
    events = read_run(tmp_path / "run-1")[2]
    assert run_network_file(tmp_path / "run-1", events) == net.resolve()
    start = events.ego_depart_s
    assert render(tmp_path / "run-1", tmp_path / "run-1.gif", every=10, start_s=start, end_s=start + 2.0).is_file()
