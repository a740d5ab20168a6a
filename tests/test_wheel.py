"""The package as a user installs it: a wheel, installed outside the repository, runs a bundled scenario,
finds the bundled experiments from an empty folder, writes, checks, runs and replays a scenario for a
network in a user's folder, writes a report, declares its command, licence and dependency floors, and
installs nothing but ``cosim`` (issue 16: its report code is ``cosim.analysis``, not a top-level
``analysis``)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.sumo, pytest.mark.slow]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel built from a copy of this checkout (setuptools' build/ folder of an earlier build in the
    checkout could leak stale modules into the wheel), installed (without dependencies: the test's own
    environment has them) into a fresh folder."""
    root = tmp_path_factory.mktemp("wheel")
    source = root / "source"
    shutil.copytree(REPO, source, symlinks=True, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis", "results",
        "out", "runs", "report"))
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(root / "dist"),
                            str(source)], capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stderr[-2000:]
    (wheel,) = (root / "dist").glob("cosim-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        (root / "top_level.txt").write_text("\n".join(sorted({name.split("/")[0] for name in archive.namelist()})))
    site = root / "site"
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site),
                           str(wheel)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return site


def cosim(site: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    code = "import sys, cosim, cosim.cli; print('COSIM_FILE', cosim.__file__, file=sys.stderr); " \
           "sys.exit(cosim.cli.main(sys.argv[1:]))"
    env = dict(os.environ, PYTHONPATH=str(site))
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


def test_an_installed_wheel_runs_a_bundled_scenario_from_an_empty_folder(installed: Path, tmp_path: Path) -> None:
    done = cosim(installed, tmp_path, "run", "ramp", "--duration", "75", "--seed", "1", "--json", "-o", "out")
    assert done.returncode == 0, done.stderr[-3000:]
    loaded_from = next(line.split(" ", 1)[1] for line in done.stderr.splitlines() if line.startswith("COSIM_FILE"))
    assert Path(loaded_from).resolve().is_relative_to(installed.resolve())  # not the checkout's cosim
    summary = json.loads(done.stdout)
    assert summary["status"] == "ok" and summary["inserted"] > 0
    assert (tmp_path / "out" / "summary.json").is_file()


def test_an_installed_wheel_knows_the_bundled_experiments_and_their_scenarios(installed: Path,
                                                                               tmp_path: Path) -> None:
    code = ("from cosim.experiment.sweep import load_experiment; e = load_experiment('quick'); "
            "print(len(e.runs), sorted(e.scenarios))")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(installed)),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split()[0] == "60"


def test_an_installed_wheel_resolves_a_bundled_experiment_by_name_on_the_command_line(installed: Path,
                                                                                       tmp_path: Path) -> None:
    """``cosim sweep quick`` from an empty folder finds the wheel's experiment and its 60 runs (re-summarising
    an empty results folder resolves the whole grid without starting SUMO); an unknown name is one line."""
    done = cosim(installed, tmp_path, "sweep", "quick", "--resummarise", "-o", "results")
    assert done.returncode == 0, done.stderr[-3000:]
    assert "quick: re-summarised 0 finished run(s) of 60 from their stored logs" in done.stderr, done.stderr
    unknown = cosim(installed, tmp_path, "sweep", "no-such-experiment")
    errors = [line for line in unknown.stderr.splitlines() if not line.startswith("COSIM_FILE")]
    assert unknown.returncode == 2 and len(errors) == 1 and "no-such-experiment" in errors[0], unknown.stderr


def test_an_installed_wheel_writes_checks_runs_and_replays_a_scenario_for_a_users_network(
        installed: Path, tmp_path: Path) -> None:
    """A network in a user's own folder: ``scenario new``, ``scenario check``, ``run`` into a relative folder
    (the wheel's vehicle types and detectors are found), and its ``sumo/run.sumocfg`` replays in plain SUMO."""
    from cosim.sumo.netbuild import find_sumo_binary, net_file

    (tmp_path / "mine").mkdir()
    shutil.copyfile(net_file("ramp"), tmp_path / "mine" / "merge.net.xml")
    for args in (("scenario", "new", "--net", "mine/merge.net.xml", "-o", "mine/merge.toml"),
                 ("scenario", "check", "mine/merge.toml")):
        done = cosim(installed, tmp_path, *args)
        assert done.returncode == 0, (args, done.stderr[-3000:])
    assert "ready to run" in done.stdout, done.stdout
    done = cosim(installed, tmp_path, "run", "mine/merge.toml", "--duration", "90", "--json", "-o", "out")
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout)
    assert summary["status"] == "ok" and summary["inserted"] > 0, summary
    assert (tmp_path / "out" / "sumo" / "vtypes.add.xml").is_file()
    replay = subprocess.run([str(find_sumo_binary("sumo")), "-c", "out/sumo/run.sumocfg", "--no-step-log", "true",
                             "--duration-log.statistics", "true"], cwd=tmp_path, capture_output=True, text=True,
                            timeout=300)
    assert replay.returncode == 0, replay.stderr[-2000:]
    assert f"Inserted: {summary['inserted']}" in replay.stdout, replay.stdout[-2000:]


def test_an_installed_wheel_declares_its_command_licence_and_dependency_floors(installed: Path) -> None:
    (info,) = installed.glob("cosim-*.dist-info")
    assert "cosim = cosim.cli:main" in (info / "entry_points.txt").read_text()
    metadata = (info / "METADATA").read_text(encoding="utf-8")
    assert "License-Expression: EPL-2.0" in metadata.splitlines()  # an SPDX string, not a TOML table
    requires = [line.split(": ", 1)[1] for line in metadata.splitlines() if line.startswith("Requires-Dist: ")]
    core = [line for line in requires if "extra ==" not in line]
    assert "scipy>=1.15" in core and any(line.startswith("pillow") for line in core)  # bootstrap(rng=); PIL
    assert not any(line.startswith("dask") for line in core)  # only --scheduler needs it: the [cluster] extra
    assert 'dask[distributed]>=2024.8; extra == "cluster"' in requires


def test_an_installed_wheel_has_no_top_level_package_but_cosim(installed: Path) -> None:
    top_level = set((installed.parent / "top_level.txt").read_text().split())
    assert {name for name in top_level if not name.endswith(".dist-info")} == {"cosim"}, top_level
    assert not (installed / "analysis").exists()
    assert (installed / "cosim" / "analysis" / "report.py").is_file()
    assert not (installed / "cosim" / "analysis").is_symlink()  # the checkout's link became a copy


def test_an_installed_wheel_writes_a_report_with_its_own_analysis_code(installed: Path, tmp_path: Path) -> None:
    """``cosim report`` from the wheel, on a synthetic results folder with per-step traces; the process
    imports the wheel's ``cosim.analysis`` and never a top-level ``analysis`` (in this test environment an
    editable install of the checkout could provide one, so its absence from ``sys.modules`` is checked)."""
    from analysis.synthetic import SyntheticSpec, synthetic_runs, write_results

    results = write_results(tmp_path / "results", synthetic_runs(SyntheticSpec(
        planners=("quintic", "ttc-double-quintic"), densities=(800.0,), seeds=(0, 1, 2))))
    code = ("import sys, cosim.cli; code = cosim.cli.main(sys.argv[1:]); import cosim.analysis.report as r; "
            "print('REPORT_FILE', r.__file__, file=sys.stderr); "
            "print('TOP_LEVEL_ANALYSIS', 'analysis' in sys.modules, file=sys.stderr); sys.exit(code)")
    done = subprocess.run([sys.executable, "-c", code, "report", str(results), "-o", str(tmp_path / "r.html")],
                          cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(installed)), capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    lines = dict(line.split(" ", 1) for line in done.stderr.splitlines() if line.startswith(("REPORT_FILE", "TOP_")))
    assert Path(lines["REPORT_FILE"]).resolve().is_relative_to(installed.resolve())
    assert lines["TOP_LEVEL_ANALYSIS"] == "False"
    page = (tmp_path / "r.html").read_text(encoding="utf-8")
    assert "ttc-double-quintic" in page and "id='figures'" in page
