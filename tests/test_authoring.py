"""Scenario authoring on a network cosim has never seen, and the walk-through in docs/authoring.md.

The network is generated here with netconvert: a road that curves left (radius 400 m over 60 degrees) on
3 lanes, then right (radius 300 m over 45 degrees) on 2 lanes; lane 0 of the first edge has no successor
(a lane drop that must be left). Oracles: the construction (which lane ends, the lane width, the arc
lengths R x angle, the demand formula density x lanes), the planners' comfort bounds, and closed-loop
SUMO runs for the ego's mission, collisions and lane-frame tracking on the curves.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from cosim.errors import InputError
from cosim.experiment.authoring import check_scenario, new_scenario_text
from cosim.experiment.sweep import load_experiment, sweep
from cosim.planning import PlannerParameters
from cosim.sumo.netbuild import find_sumo_binary

REPO = Path(__file__).resolve().parents[1]
LANE_WIDTH_M = 3.2          # [m] netconvert's default lane width
SPEED_M_S = 25.0            # [m/s] speed limit of both edges
# id, lanes, radius [m], angle [deg], turn (+1 left, -1 right)
ARCS = (("bend_in", 3, 400.0, 60.0, +1), ("bend_out", 2, 300.0, 45.0, -1))
ARC_POINTS = 12             # polyline segments per arc


def arc_points(start: tuple[float, float], heading_rad: float, radius_m: float, angle_rad: float,
               turn: int) -> list[tuple[float, float]]:
    """Points of a circular arc starting at ``start`` with ``heading_rad`` (0 = east), turning left
    (``turn`` = +1) or right (-1) by ``angle_rad``."""
    centre = (start[0] - turn * radius_m * math.sin(heading_rad), start[1] + turn * radius_m * math.cos(heading_rad))
    points = []
    for k in range(ARC_POINTS + 1):
        heading = heading_rad + turn * angle_rad * k / ARC_POINTS
        points.append((centre[0] + turn * radius_m * math.sin(heading),
                       centre[1] - turn * radius_m * math.cos(heading)))
    return points


def write_bend_network(folder: Path, *options: str) -> Path:
    """Plain XML sources of the curved lane-drop road and the ``bend.net.xml`` netconvert builds (with the
    extra netconvert ``options``)."""
    folder.mkdir(parents=True, exist_ok=True)
    nodes, edges, position, heading = ['<node id="n0" x="0.00" y="0.00"/>'], [], (0.0, 0.0), 0.0
    for index, (edge_id, lanes, radius, angle_deg, turn) in enumerate(ARCS):
        points = arc_points(position, heading, radius, math.radians(angle_deg), turn)
        position, heading = points[-1], heading + turn * math.radians(angle_deg)
        nodes.append(f'<node id="n{index + 1}" x="{position[0]:.2f}" y="{position[1]:.2f}"/>')
        shape = " ".join(f"{x:.2f},{y:.2f}" for x, y in points)
        edges.append(f'<edge id="{edge_id}" from="n{index}" to="n{index + 1}" numLanes="{lanes}" '
                     f'speed="{SPEED_M_S}" shape="{shape}"/>')
    (folder / "bend.nod.xml").write_text("<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n")
    (folder / "bend.edg.xml").write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    # lane 0 of bend_in gets no connection: it ends at n1 (lanes 1 and 2 continue as lanes 0 and 1)
    (folder / "bend.con.xml").write_text(
        '<connections>\n  <connection from="bend_in" to="bend_out" fromLane="1" toLane="0"/>\n'
        '  <connection from="bend_in" to="bend_out" fromLane="2" toLane="1"/>\n</connections>\n')
    net = folder / "bend.net.xml"
    subprocess.run([str(find_sumo_binary("netconvert")), "-n", str(folder / "bend.nod.xml"),
                    "-e", str(folder / "bend.edg.xml"), "-x", str(folder / "bend.con.xml"),
                    "--no-turnarounds", "true", *options, "-o", str(net)], check=True, capture_output=True)
    return net


@pytest.fixture(scope="module")
def bend_net(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bend_network(tmp_path_factory.mktemp("bend") / "net")


@pytest.fixture()
def bend_scenario(bend_net: Path, tmp_path: Path) -> Path:
    """The generated scenario, written to a folder other than the network's."""
    folder = tmp_path / "scenarios"
    folder.mkdir()
    path = folder / "bend.toml"
    path.write_text(new_scenario_text(bend_net, output_dir=folder))
    return path


def with_table(text: str, table: str, replacement: str) -> str:
    """``text`` with the TOML table ``[table]`` (up to the next table header) replaced by ``replacement``."""
    pattern = re.compile(rf"^\[{re.escape(table)}\]\n(?:(?!\[).*\n)*", re.M)
    assert pattern.search(text), f"no [{table}] table"
    return pattern.sub(lambda _: replacement.rstrip("\n") + "\n\n", text, count=1)


# --- the generated file -----------------------------------------------------------------------------------

def test_new_scenario_merges_out_of_the_dropped_lane(bend_net: Path, bend_scenario: Path) -> None:
    text = bend_scenario.read_text()
    settings = tomllib.loads(text)
    network = Path(settings["network"])
    assert not network.is_absolute() and (bend_scenario.parent / network).resolve() == bend_net.resolve()
    assert settings["ego"]["route"] == ["bend_in", "bend_out"]
    assert settings["ego"]["depart_lane"] == 0  # the lane the network drops
    assert settings["mission"] == {"kind": "merge", "edge": "bend_in"}
    route_length_m = sum(radius * math.radians(angle) for _, _, radius, angle, _ in ARCS)
    trip_s = route_length_m / SPEED_M_S
    assert trip_s <= settings["run"]["warmup_s"] < trip_s + 10.0 + 1.0  # rounded up to 10 s (1 s for geometry)
    for key, value in settings["run"].items():  # every key commented with its unit
        line = next(line for line in text.splitlines() if line.startswith(f"{key} ="))
        assert "# [" in line, (key, value, line)
    assert "bend_in_0" in text and "lane ends" in text  # the edge list marks the dropped lane


def test_check_describes_route_mission_demand_and_detectors(bend_scenario: Path) -> None:
    lines = check_scenario(bend_scenario)
    text = "\n".join(lines)
    route = next(line for line in lines if line.startswith("ego route: "))
    lengths = [float(m) for m in re.findall(r"\(([\d.]+) m\)", route)]
    arc_lengths = [radius * math.radians(angle) for _, _, radius, angle, _ in ARCS]
    assert re.match(r"ego route: bend_in \([\d.]+ m\) -> bend_out \([\d.]+ m\)", route)
    # lengths along the curves (the chords are 4.5 % and 2.6 % shorter); netconvert trims the junction
    assert sum(lengths) == pytest.approx(sum(arc_lengths), rel=0.02)
    assert sum(lengths) > sum(2 * r * math.sin(math.radians(a) / 2) for _, _, r, a, _ in ARCS)
    density = tomllib.loads(bend_scenario.read_text())["run"]["density_veh_h_lane"]
    assert f"bend_in (3 lanes) {round(density * 3)} veh/h" in text  # density x lanes per hour
    assert "mission: merge on bend_in: leave the ending lane(s) bend_in_0" in text
    assert "bend_out_0, bend_out_1" in text  # a detector on every exit lane
    assert lines[-1] == "ok: bend is ready to run"


def test_given_from_and_to_edges_and_cross_mission(bend_net: Path, tmp_path: Path) -> None:
    settings = tomllib.loads(new_scenario_text(bend_net, from_edge="bend_out", output_dir=tmp_path))
    assert settings["ego"]["route"] == ["bend_out"]
    assert settings["mission"] == {"kind": "cross", "exit_edge": "bend_out"}  # nothing ends on this route
    assert Path(settings["network"]).is_absolute() is False


def test_sidewalks_are_not_lanes_for_the_ego(tmp_path: Path) -> None:
    """With netconvert's guessed sidewalks, lane 0 of every edge is a sidewalk without connections: it is
    neither the lane that ends nor a lane the ego may depart in."""
    net = write_bend_network(tmp_path / "net", "--sidewalks.guess", "true", "--sidewalks.guess.max-speed", "30")
    scenario = tmp_path / "walk.toml"
    scenario.write_text(new_scenario_text(net, output_dir=tmp_path))
    settings = tomllib.loads(scenario.read_text())
    assert settings["ego"]["depart_lane"] == 1 and settings["mission"] == {"kind": "merge", "edge": "bend_in"}
    assert "leave the ending lane(s) bend_in_1 " in "\n".join(check_scenario(scenario))
    ego = '[ego]\nroute = ["bend_in", "bend_out"]\ndepart_lane = 0'
    scenario.write_text(with_table(scenario.read_text(), "ego", ego))
    with pytest.raises(InputError, match=r"walk\.toml: ego\.depart_lane: lane bend_in_0 does not allow passenger cars"):
        check_scenario(scenario)


# --- bad input --------------------------------------------------------------------------------------------

def test_edges_not_in_the_network_or_without_route(bend_net: Path) -> None:
    with pytest.raises(InputError, match=r"bend\.net\.xml: --from: edge 'nowhere' is not in the network"):
        new_scenario_text(bend_net, from_edge="nowhere")
    with pytest.raises(InputError, match=r"bend\.net\.xml: --to: edge 'nowhere' is not in the network"):
        new_scenario_text(bend_net, to_edge="nowhere")
    with pytest.raises(InputError, match=r"bend\.net\.xml: --to: no route .* from bend_out to bend_in"):
        new_scenario_text(bend_net, from_edge="bend_out", to_edge="bend_in")
    with pytest.raises(InputError, match=r"missing\.net\.xml: network file not found"):
        new_scenario_text(bend_net.parent / "missing.net.xml")


def test_xml_that_does_not_parse_names_file_and_line(bend_net: Path, tmp_path: Path) -> None:
    lines = bend_net.read_text().splitlines()
    after = next(i for i, line in enumerate(lines) if line.strip().startswith("<location")) + 1
    broken = tmp_path / "broken.net.xml"
    broken.write_text("\n".join([*lines[:after], "    <edge id=unquoted/>", *lines[after:]]) + "\n")
    bad_line = after + 1  # 1-based number of the inserted line
    with pytest.raises(InputError, match=rf"broken\.net\.xml: XML does not parse at line {bad_line}, column 13 "
                                         r"\(not well-formed \(invalid token\)\)$"):
        new_scenario_text(broken)
    not_a_net = tmp_path / "routes.net.xml"
    not_a_net.write_text("<routes/>\n")
    with pytest.raises(InputError, match=r"routes\.net\.xml: expected a SUMO network \(root element <net>\)"):
        new_scenario_text(not_a_net)
    scenario = tmp_path / "s.toml"
    scenario.write_text(new_scenario_text(bend_net, output_dir=tmp_path).replace(
        _reference(bend_net, tmp_path), "broken.net.xml"))
    with pytest.raises(InputError, match=rf"s\.toml: network: .*broken\.net\.xml: XML does not parse at line "
                                         rf"{bad_line}"):
        check_scenario(scenario)


def _reference(net: Path, folder: Path) -> str:
    return Path(os.path.relpath(net, folder)).as_posix()


ROUTE = 'route = ["bend_in", "bend_out"]'


@pytest.mark.parametrize(("table", "replacement", "expected"), [
    ("ego", 'route = ["bend_in", "elsewhere"]', r"ego\.route: edge 'elsewhere' is not in the network"),
    ("ego", 'route = ["bend_out", "bend_in"]', r"ego\.route: edge 'bend_in' does not follow 'bend_out'"),
    ("ego", f"{ROUTE}\ndepart_lane = 3", r"ego\.depart_lane: edge 'bend_in' has lanes 0\.\.2, got 3"),
    ("ego", f"{ROUTE}\ndepart_pos_m = 500.0", r"ego\.depart_pos_m: expected a depart position within lane bend_in_0"),
    ("ego", f"{ROUTE}\ndepart_speed_m_s = 40.0", r"ego\.depart_speed_m_s: expected a depart speed <= 1\.5 x"),
    ("mission", 'kind = "merge"\nedge = "elsewhere"', r"mission\.edge: edge 'elsewhere' is not on the ego's route"),
    ("mission", 'kind = "lane"\nedge = "bend_out"\nlane = 2',
     r"mission\.lane: expected a car lane index \(0 1\) on bend_out, got 2"),
    ("mission", 'kind = "cross"\nexit_edge = "bend_x"', r"mission\.exit_edge: edge 'bend_x' is not on the ego's route"),
    ("run", "duration_s = 60.0\nwarmup_s = 30.0\ndensity_veh_h_lane = -5.0",
     r"run\.density_veh_h_lane: expected a density >= 0"),
])
def test_check_rejects_bad_scenarios(bend_scenario: Path, table: str, replacement: str, expected: str) -> None:
    bend_scenario.write_text(with_table(bend_scenario.read_text(), table, f"[{table}]\n{replacement}"))
    with pytest.raises(InputError, match=rf"bend\.toml: {expected}"):
        check_scenario(bend_scenario)


# --- closed loop on the curves ----------------------------------------------------------------------------

@pytest.mark.sumo
def test_sweep_on_the_curved_lane_drop(bend_scenario: Path, tmp_path: Path) -> None:
    """Both planners merge out of the dropped lane on the curve without collision; the lateral motion
    is tracked in the lane frame (it follows the curving lane, not a global y) within the comfort bounds."""
    experiment = tmp_path / "bend-study.toml"
    warmup_s = tomllib.loads(bend_scenario.read_text())["run"]["warmup_s"]
    experiment.write_text(f'name = "bend"\nscenarios = ["scenarios/{bend_scenario.name}"]\n'
                          'densities_veh_h_lane = [600.0]\nplanners = ["quintic", "ttc-double-quintic"]\n'
                          f"seeds = [1]\nduration_s = {warmup_s + 25.0}\n")
    table = sweep(load_experiment(experiment), tmp_path / "out", workers=1, progress=lambda _line: None)
    assert sorted(table["planner"]) == ["quintic", "ttc-double-quintic"]
    bounds = PlannerParameters()
    for row in table.to_dict("records"):
        assert row["status"] == "ok", row["error"]
        assert bool(row["mission_success"]) and row["collisions"] == 0, row
        assert row["max_lat_acc_m_s2"] <= bounds.max_lat_acc_m_s2  # lane frame: the curve's own
        assert row["max_lat_jerk_m_s3"] <= bounds.max_lat_jerk_m_s3  # acceleration is not in it
        ego = pd.read_parquet(tmp_path / "out" / "runs" / row["key"] / "ego_steps.parquet")
        on_edges = ego[~ego["edge_id"].str.startswith(":")]
        assert (on_edges["route_d_m"] - on_edges["plan_d_m"]).abs().max() < 0.01  # [m] tracking in the lane frame
        assert on_edges["route_d_m"].max() == pytest.approx(LANE_WIDTH_M, abs=0.05)  # one lane to the left
        assert set(on_edges.loc[on_edges["planner_state"] == "keep", "lane_index"]) <= {0, 1}
        turned = ego["heading_rad"].max() - ego["heading_rad"].min()
        assert turned > math.radians(45.0)  # the ego really drove through the curves


# --- docs/authoring.md, run as written -------------------------------------------------------------------

BLOCK = re.compile(r"(?:<!-- test: (?P<marker>[^>]*?) -->\n)?```(?P<lang>\w+)\n(?P<body>.*?)```", re.S)

# `cosim scenario new/check` through the real CLI once it has the command; until then the same flags
# call cosim.experiment.authoring directly, printing errors as the CLI does.
SHIM = """#!{python}
import argparse, sys
from pathlib import Path
from cosim.cli import build_parser, main
from cosim.errors import CosimError

def wired():
    return any(isinstance(a, argparse._SubParsersAction) and "scenario" in a.choices
               for a in build_parser()._actions)

def scenario(argv):
    from cosim.experiment.authoring import check_scenario, new_scenario_text
    parser = argparse.ArgumentParser(prog="cosim scenario")
    sub = parser.add_subparsers(dest="action", required=True)
    new = sub.add_parser("new")
    new.add_argument("--net", required=True)
    new.add_argument("--from", dest="from_edge")
    new.add_argument("--to", dest="to_edge")
    new.add_argument("-o", "--output", required=True)
    sub.add_parser("check").add_argument("scenario")
    args = parser.parse_args(argv)
    try:
        if args.action == "new":
            out = Path(args.output)
            out.write_text(new_scenario_text(Path(args.net), from_edge=args.from_edge, to_edge=args.to_edge,
                                             output_dir=out.parent))
        else:
            print("\\n".join(check_scenario(Path(args.scenario))))
    except CosimError as exc:
        print(f"cosim: error: {{exc}}", file=sys.stderr)
        return exc.exit_code
    return 0

if sys.argv[1:2] == ["scenario"] and not wired():
    sys.exit(scenario(sys.argv[2:]))
sys.exit(main(sys.argv[1:]))
"""


def _shell(command: str, folder: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["bash", "-e", "-o", "pipefail", "-c", command], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=600, check=False)


@pytest.mark.sumo
def test_authoring_walkthrough_runs_as_written(tmp_path: Path) -> None:
    """Every ```sh block of docs/authoring.md runs in order in an empty folder (its files written from the
    blocks marked ``write``, its edit applied from the block marked ``replace``); shown output and error
    messages match what the commands print."""
    shim_dir = tmp_path / "bin"
    shim_dir.mkdir()
    (shim_dir / "cosim").write_text(SHIM.format(python=sys.executable))
    (shim_dir / "cosim").chmod(0o755)
    work = tmp_path / "work"
    work.mkdir()
    env = {**os.environ, "PATH": os.pathsep.join([str(shim_dir), str(Path(sys.executable).parent),
                                                  os.environ.get("PATH", "")]), "MPLBACKEND": "Agg"}
    last: subprocess.CompletedProcess[str] | None = None
    expect_error = False
    commands = []
    for match in BLOCK.finditer((REPO / "docs" / "authoring.md").read_text()):
        marker, lang, body = match["marker"] or "", match["lang"], match["body"]
        if marker.startswith("write "):
            (work / marker.split()[1]).write_text(body)
        elif marker.startswith("replace "):
            table, target = re.fullmatch(r"replace \[(\w+)\] in (\S+)", marker).groups()
            (work / target).write_text(with_table((work / target).read_text(), table, body))
        elif marker == "output of the previous command":
            printed = last.stdout.splitlines()
            assert [line for line in body.splitlines() if line not in printed] == [], last.stdout
        elif lang == "sh":
            last, expect_error = _shell(body, work, env), marker.startswith("expect exit 2")
            commands.append(body.strip())
            assert last.returncode == (2 if expect_error else 0), (body, last.stdout, last.stderr)
        elif lang == "text" and expect_error:
            assert last.stderr.strip() == body.strip()
            expect_error = False
        else:
            assert lang == "text", f"a ```{lang} block without a test marker: {body[:80]}"
    assert any(c.startswith("cosim scenario new --net my.net.xml -o my.toml") for c in commands)
    assert any(c.startswith("cosim scenario check") for c in commands)
    summary = pd.read_csv(work / "results" / "my-study" / "summary.csv")
    assert len(summary) == 4 and set(summary["status"]) == {"ok"} and summary["collisions"].sum() == 0
    assert (work / "results" / "my-study" / "report" / "report.html").is_file()
