"""The sweep's time-to-go estimate, learnt from the runs that finished.

A run's wall time depends mostly on its scenario and density (more vehicles, more SUMO work), so the
estimate keeps the mean wall time per (scenario, density) cell. A remaining run is predicted by its cell's
mean once one of its runs finished; otherwise by a straight line through the finished cells' means over
density (per scenario, once two densities finished), or the scenario's mean (one density finished);
otherwise by the mean of every finished run. The
sum of the predictions is divided by the parallelism the sweep has shown so far (wall time done per
elapsed second), so an idle or shared machine is accounted for.
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Any, Iterable, Mapping

import numpy as np


class EtaModel:
    """Learns run wall times per (scenario, density) and predicts the time to go [s]."""

    def __init__(self) -> None:
        self._walls: dict[tuple[str, float], list[float]] = defaultdict(list)
        self._done_wall_s = 0.0

    def add(self, labels: Mapping[str, Any], wall_s: float) -> None:
        """Record a finished run (its ``scenario`` and ``density_veh_h_lane`` labels, its wall time [s])."""
        if math.isfinite(wall_s) and wall_s >= 0.0:
            self._walls[_cell(labels)].append(float(wall_s))
            self._done_wall_s += float(wall_s)

    def predict(self, labels: Mapping[str, Any]) -> float:
        """Predicted wall time [s] of one run; NaN before any run finished."""
        cell = _cell(labels)
        if self._walls.get(cell):
            return float(np.mean(self._walls[cell]))
        same = [(density, float(np.mean(walls))) for (scenario, density), walls in self._walls.items()
                if scenario == cell[0] and walls]
        if len({density for density, _ in same}) >= 2:
            slope, intercept = np.polyfit([d for d, _ in same], [w for _, w in same], 1)
            fitted = slope * cell[1] + intercept
            return float(max(fitted, min(w for _, w in same)))
        if same:
            return float(np.mean([w for _, w in same]))
        everything = [wall for walls in self._walls.values() for wall in walls]
        return float(np.mean(everything)) if everything else math.nan

    def eta_s(self, remaining: Iterable[Mapping[str, Any]], elapsed_s: float) -> float:
        """Time to go [s] for the ``remaining`` runs after ``elapsed_s`` [s] of the sweep (NaN if unknown)."""
        predicted = sum(self.predict(labels) for labels in remaining)
        if predicted == 0.0:
            return 0.0
        if not (elapsed_s > 0.0 and self._done_wall_s > 0.0):
            return math.nan
        parallelism = max(self._done_wall_s / elapsed_s, 1e-9)
        return predicted / parallelism


def _cell(labels: Mapping[str, Any]) -> tuple[str, float]:
    return str(labels.get("scenario")), float(labels.get("density_veh_h_lane") or 0.0)


__all__ = ["EtaModel"]
