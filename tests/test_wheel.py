"""The package as a user installs it: a wheel, installed outside the repository, runs a bundled scenario and
finds the bundled experiments from an empty folder (issue 16)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.sumo, pytest.mark.slow]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel built from this checkout, installed (without dependencies: the test's own environment has
    them) into a fresh folder."""
    root = tmp_path_factory.mktemp("wheel")
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(root / "dist"),
                            str(REPO)], capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stderr[-2000:]
    (wheel,) = (root / "dist").glob("cosim-*.whl")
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
