"""Progress of long work: the sweep's time-to-go estimate (:class:`EtaModel`) and the progress lines of one
run, an animation and a report (:class:`ProgressLine`, always on stderr so that stdout, e.g. ``--json``,
stays parseable).

The sweep's time-to-go estimate is learnt from the runs that finished.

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
import sys
import time
from collections import defaultdict
from typing import Any, Callable, Iterable, Mapping, TextIO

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


class ProgressLine:
    """Lines ``LABEL: DONE/TOTAL UNIT (P %), E s elapsed, about R s to go`` on ``stream`` (stderr), one each
    time another ``every`` units are done (the first once ``every`` are done) and one when ``total`` is
    reached, so a run of 180 simulated seconds with ``every = 10`` prints 18 lines whatever the machine's speed.
    The time to go extrapolates the wall time per unit so far. :meth:`note` prints a free-form stage line."""

    def __init__(self, label: str, total: float, unit: str, every: float, *, stream: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not (every > 0 and math.isfinite(every)):
            raise ValueError(f"expected a progress interval > 0, got {every}")
        self.label, self.total, self.unit, self.every = label, float(total), unit, float(every)
        self._stream, self._clock = stream, clock
        self._started = clock()
        self._next = self.every
        self._finished = False

    @property
    def stream(self) -> TextIO:
        return self._stream if self._stream is not None else sys.stderr  # looked up late: tests redirect stderr

    def update(self, done: float) -> None:
        """Report ``done`` units (cumulative) if another interval, or the total, was reached."""
        if self._finished or done + 1e-9 < min(self._next, self.total):
            return
        self._finished = done + 1e-9 >= self.total
        while self._next <= done + 1e-9:
            self._next += self.every
        elapsed = self._clock() - self._started
        share = done / self.total if self.total > 0 else 1.0
        to_go = elapsed * (1.0 - share) / share if share > 0 else math.nan
        tail = "" if self._finished or not math.isfinite(to_go) else f", about {to_go:.0f} s to go"
        self._print(f"{self.label}: {done:g}/{self.total:g} {self.unit} ({100 * share:.0f} %), "
                    f"{elapsed:.0f} s elapsed{tail}")

    def note(self, text: str) -> None:
        """A stage line: ``LABEL: TEXT (E s elapsed)``."""
        self._print(f"{self.label}: {text} ({self._clock() - self._started:.0f} s elapsed)")

    def _print(self, line: str) -> None:
        print(line, file=self.stream, flush=True)


def stderr_notes(label: str) -> Callable[[str], None]:
    """A ``progress(text)`` callable printing stage lines of ``label`` on stderr (:meth:`ProgressLine.note`)."""
    return ProgressLine(label, 1.0, "", 1.0).note


__all__ = ["EtaModel", "ProgressLine", "stderr_notes"]
