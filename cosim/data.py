"""Where the bundled data lives: networks, scenarios, vehicle types and experiment files.

In the repository they are the top-level folders ``networks/``, ``scenarios/``, ``routes/`` and
``experiments/``; ``cosim/_data/`` holds symbolic links to them, and a wheel carries copies of their files
there (package data), so an installed ``cosim`` finds them through :mod:`importlib.resources` in any
working directory, without the repository.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

DATA_DIR = Path(str(resources.files("cosim"))) / "_data"
NETWORKS_DIR = DATA_DIR / "networks"
SCENARIOS_DIR = DATA_DIR / "scenarios"
ROUTES_DIR = DATA_DIR / "routes"
EXPERIMENTS_DIR = DATA_DIR / "experiments"


def bundled_experiment(name: str) -> Path | None:
    """The bundled experiment file ``NAME.toml`` (``cosim sweep quick``), or None if there is none."""
    path = EXPERIMENTS_DIR / f"{name}.toml"
    return path if "/" not in name and not name.endswith(".toml") and path.is_file() else None


__all__ = ["DATA_DIR", "EXPERIMENTS_DIR", "NETWORKS_DIR", "ROUTES_DIR", "SCENARIOS_DIR", "bundled_experiment"]
