"""SUMO options for every run of a sweep (``cosim sweep --sumo-arg OPTION=VALUE --fcd``).

The options become part of each run's spec, so they enter its key: a sweep with other SUMO options is a
different set of runs and never resumes from results made without them. Output files land in each run's
own ``sumo/`` folder (:mod:`cosim.experiment.sumo_options`), so parallel runs never overwrite each other.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Iterable

from cosim.errors import InputError
from cosim.experiment.sumo_options import parse_sumo_args
from cosim.experiment.sweep import Experiment, run_key


def with_sumo_options(experiment: Experiment, *, sumo_args: Iterable[str] = (), fcd: bool = False) -> Experiment:
    """``experiment`` with ``sumo_args`` appended to and ``fcd`` switched on in every run (keys recomputed)."""
    extra = tuple(sumo_args)
    parse_sumo_args(extra)
    if not extra and not fcd:
        return experiment
    by_name = {inputs.name: inputs for inputs in experiment.scenarios.values()}
    runs = []
    for planned in experiment.runs:
        inputs = by_name.get(planned.labels["scenario"])
        if inputs is None:
            raise InputError(f"scenario {planned.labels['scenario']!r} has no recorded inputs", field="scenarios")
        spec = replace(planned.spec, sumo_args=planned.spec.sumo_args + extra, fcd=planned.spec.fcd or fcd)
        runs.append(replace(planned, spec=spec, key=run_key(spec, inputs)))
    return replace(experiment, runs=tuple(runs))


__all__ = ["with_sumo_options"]
