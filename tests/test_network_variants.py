"""Network geometry as a sweep dimension: variants built by netconvert, keyed, validated and carried as columns."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pandas as pd
import pytest

from cosim.cli import main
from cosim.errors import InputError
from cosim.experiment.store import read_json
from cosim.experiment.sweep import MANIFEST_FILE, NETWORKS_FOLDER, RUNS_FOLDER, load_experiment, resummarise, sweep
from cosim.experiment.sweep_options import with_sumo_options
from cosim.sumo.netbuild import net_file
from cosim.sumo.variants import build_variant

GEOMETRY = """name = "geometry"
scenarios = ["ramp"]
densities_veh_h_lane = [1200.0]
planners = ["ttc-double-quintic"]
seeds = 1
duration_s = 80.0

[network]
acceleration_lane_m = [130.0, 170.0]
"""


def lane_lengths(net_xml: Path) -> dict[str, float]:
    """Lane id -> length [m] read straight from the .net.xml (no sumolib)."""
    return {lane.get("id"): float(lane.get("length")) for lane in ET.parse(net_xml).getroot().iter("lane")}


def test_built_acceleration_lane_has_the_requested_length(tmp_path: Path) -> None:
    base = lane_lengths(net_file("ramp"))
    for length in (130.0, 150.0, 170.0):
        built = build_variant("ramp", {"acceleration_lane_m": length}, tmp_path / f"v{length:g}")
        lanes = lane_lengths(built)
        assert abs(lanes["merge_0"] - length) <= 0.5
        # the rest of the network keeps its geometry: ramp, mainline upstream and downstream
        for lane in ("ramp_in_0", "hw_in_0", "hw_in_1", "hw_out_0", "hw_out_1"):
            assert lanes[lane] == pytest.approx(base[lane], abs=0.01)
        assert lanes["merge_1"] == pytest.approx(lanes["merge_0"], abs=0.01)
    again = build_variant("ramp", {"acceleration_lane_m": 130.0}, tmp_path / "v130")  # reused, not rebuilt
    assert again.stat().st_mtime_ns == (tmp_path / "v130" / "ramp" / "ramp.net.xml").stat().st_mtime_ns


def test_variant_keys_differ_with_the_value_and_are_stable(tmp_path: Path) -> None:
    path = tmp_path / "geometry.toml"
    path.write_text(GEOMETRY)
    experiment = load_experiment(path)
    assert [run.labels["acceleration_lane_m"] for run in experiment.runs] == [130.0, 170.0]
    assert [run.labels["scenario"] for run in experiment.runs] == ["ramp[acceleration_lane_m=130]",
                                                                  "ramp[acceleration_lane_m=170]"]
    assert len(set(experiment.keys)) == 2
    assert load_experiment(path).keys == experiment.keys
    (tmp_path / "plain.toml").write_text(GEOMETRY.split("[network]")[0])
    assert not set(load_experiment(tmp_path / "plain.toml").keys) & set(experiment.keys)
    (tmp_path / "other.toml").write_text(GEOMETRY.replace("170.0", "171.0"))
    other = load_experiment(tmp_path / "other.toml").keys
    assert other[0] == experiment.keys[0] and other[1] != experiment.keys[1]
    with_options = with_sumo_options(experiment, sumo_args=["--time-to-teleport=300"])
    assert with_options.runs[0].variant == experiment.runs[0].variant
    assert not set(with_options.keys) & set(experiment.keys)


@pytest.mark.parametrize("table, field, expected", [
    ("lane_width_m = [3.0]", "network.lane_width_m", "unknown network parameter (expected one of: acceleration_lane_m)"),
    ("acceleration_lane_m = [20.0]", "network.acceleration_lane_m", "expected values from 50 to 1000 m"),
    ("acceleration_lane_m = []", "network.acceleration_lane_m", "expected a non-empty list"),
    ("acceleration_lane_m = [130.0, 130.0]", "network.acceleration_lane_m", "listed twice"),
    ('acceleration_lane_m = ["long"]', "network.acceleration_lane_m[0]", "expected a number"),
])
def test_bad_network_table_is_a_one_line_error_naming_file_and_field(tmp_path: Path, table: str, field: str,
                                                                     expected: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(GEOMETRY.split("[network]")[0] + "[network]\n" + table + "\n")
    with pytest.raises(InputError) as caught:
        load_experiment(path)
    message = str(caught.value)
    assert "\n" not in message and message.startswith(f"{path}: {field}: ") and expected in message


def test_a_network_without_an_acceleration_lane_cannot_vary_it(tmp_path: Path) -> None:
    path = tmp_path / "highway.toml"
    path.write_text(GEOMETRY.replace('["ramp"]', '["highway"]'))
    with pytest.raises(InputError, match=r"highway\.toml: network\.acceleration_lane_m: scenario 'highway' "
                                         r"cannot vary acceleration_lane_m: the network has no acceleration lane"):
        load_experiment(path)


@pytest.mark.sumo
def test_tiny_geometry_sweep_runs_three_variants_carries_the_column_and_reports_each(tmp_path: Path) -> None:
    path = tmp_path / "geometry.toml"
    path.write_text(GEOMETRY.replace("[130.0, 170.0]", "[130.0, 150.0, 170.0]"))
    out = tmp_path / "out"
    lengths = [130.0, 150.0, 170.0]
    table = sweep(load_experiment(path), out, workers=1, progress=lambda _: None)
    assert (table["status"] == "ok").all(), table["error"].tolist()
    assert table["acceleration_lane_m"].tolist() == lengths
    assert table["scenario"].tolist() == [f"ramp[acceleration_lane_m={length:g}]" for length in lengths]
    stored = pd.read_parquet(out / "summary.parquet")
    assert stored["acceleration_lane_m"].tolist() == lengths
    for _, row in table.iterrows():  # each run drove the network built for its value
        resolved = read_json(out / RUNS_FOLDER / row["key"] / "resolved.json")
        network = Path(resolved["network"])
        assert network.is_relative_to((out / NETWORKS_FOLDER).resolve())
        assert abs(lane_lengths(network)["merge_0"] - row["acceleration_lane_m"]) <= 0.5
    manifest = read_json(out / MANIFEST_FILE)
    assert sorted(manifest["network_variants"]) == table["scenario"].tolist()
    again = sweep(load_experiment(path), out, workers=1, progress=lambda _: None)  # resumed: nothing reruns
    assert again["acceleration_lane_m"].tolist() == lengths and again["key"].tolist() == table["key"].tolist()
    assert resummarise(load_experiment(path), out, progress=lambda _: None)["acceleration_lane_m"].tolist() == lengths
    # the report groups by the variant like by a scenario: a mission-success figure per length
    assert main(["report", str(out), "-o", str(tmp_path / "report.html")]) == 0
    html = (tmp_path / "report.html").read_text()
    figures = html[html.index("id='figures'"):]
    for length in lengths:
        section = figures.split(f"Scenario ramp[acceleration_lane_m={length:g}]</h3>")[1].split("<h3>")[0]
        assert "Mission success vs demand" in section
