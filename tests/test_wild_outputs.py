"""A `.sumocfg` with its own outputs (detectors and edge data in an additional file, a summary output
in the configuration), run by a 2-worker sweep: every run's outputs in its own folder, nothing written
next to the configuration (oracle: the configuration folder's file list before and after, and SUMO's
own output files found, non-empty and parseable, in each run folder)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from cosim.experiment.sweep import RUNS_FOLDER, load_experiment, sweep
from cosim.sumo.netbuild import net_file
from cosim.sumo.sumocfg import read_sumocfg, redirect_outputs

DURATION_S = 60.0  # [s]
ROUTES = f"""<routes>
    <flow id="userflow" from="hw_in" to="hw_out" begin="0" end="{DURATION_S:g}" vehsPerHour="1800"
          departLane="best" departSpeed="max"/>
</routes>
"""
ADDITIONAL = """<additional>
    <inductionLoop id="user_loop" lane="hw_mid_1" pos="50" period="30" file="user_loop.xml"/>
    <edgeData id="user_edges" period="30" file="out/user_edges.xml"/>
</additional>
"""


def write_configuration(folder: Path) -> Path:
    """A configuration over the bundled highway with an additional file that writes two outputs and a
    summary output of its own, all relative to its folder."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "user.rou.xml").write_text(ROUTES, encoding="utf-8")
    (folder / "user.add.xml").write_text(ADDITIONAL, encoding="utf-8")
    config = folder / "user.sumocfg"
    config.write_text(f"""<configuration>
    <input>
        <net-file value="{net_file('highway')}"/>
        <route-files value="user.rou.xml"/>
        <additional-files value="user.add.xml"/>
    </input>
    <output>
        <summary-output value="user_summary.xml"/>
    </output>
</configuration>
""", encoding="utf-8")
    return config


def test_redirected_copies_point_every_output_into_the_run_folder(tmp_path: Path) -> None:
    config = read_sumocfg(write_configuration(tmp_path / "cfg"))
    copies, options = redirect_outputs(config, tmp_path / "run")
    run = (tmp_path / "run").resolve()
    files = {element.get("id"): element.get("file") for element in ET.parse(copies[0]).getroot()}
    assert files == {"user_loop": str(run / "user_loop.xml"), "user_edges": str(run / "user_edges.xml")}
    assert options == ["--summary-output", str(run / "user_summary.xml")]
    assert copies[0].parent == tmp_path / "run" and (tmp_path / "cfg" / "user.add.xml").read_text() == ADDITIONAL


@pytest.mark.sumo
def test_a_two_worker_sweep_keeps_each_runs_outputs_in_its_own_folder(tmp_path: Path) -> None:
    config_folder = tmp_path / "cfg"
    write_configuration(config_folder)
    (config_folder / "user.toml").write_text(f"""network = "user.sumocfg"
[run]
duration_s = {DURATION_S}
warmup_s = 20.0
[ego]
route = ["hw_in", "hw_mid", "hw_out"]
depart_lane = 0
depart_speed_m_s = 20.0
[mission]
kind = "cross"
exit_edge = "hw_out"
""", encoding="utf-8")
    experiment = tmp_path / "exp.toml"
    experiment.write_text(f'name = "outputs"\nscenarios = ["{config_folder / "user.toml"}"]\n'
                          'densities_veh_h_lane = [1000.0]\nplanners = ["sumo"]\nseeds = 2\n', encoding="utf-8")
    before = sorted(p.relative_to(config_folder) for p in config_folder.rglob("*"))
    table = sweep(load_experiment(experiment), tmp_path / "results", workers=2, progress=lambda _: None)
    assert list(table["status"]) == ["ok", "ok"], list(table["error"])
    assert sorted(p.relative_to(config_folder) for p in config_folder.rglob("*")) == before
    runs = sorted((tmp_path / "results" / RUNS_FOLDER).iterdir())
    assert len(runs) == 2
    for run_dir in runs:
        for name in ("user_loop.xml", "user_edges.xml", "user_summary.xml"):
            output = run_dir / "sumo" / name
            assert output.is_file() and output.stat().st_size > 0, output
            assert len(ET.parse(output).getroot()) > 0, output  # intervals / steps written by this run
