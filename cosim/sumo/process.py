"""libsumo's one simulation per process, as a reusable run process (``cosim.experiment.executors``) needs it
between runs: the import paid before the first run, and a simulation a failed run left loaded closed before
the next one."""

from __future__ import annotations

import contextlib


def preload_libsumo() -> None:
    """Import libsumo now (it takes seconds), so that a run process says it is ready only once it is."""
    import libsumo  # noqa: F401


def close_leftover_simulation() -> bool:
    """Close a simulation a run left loaded (one that failed before its kernel closed it); True when no
    simulation is loaded any more, i.e. the process can take the next run."""
    import libsumo

    if libsumo.simulation.isLoaded():
        with contextlib.suppress(Exception):
            libsumo.close()
    return not libsumo.simulation.isLoaded()


__all__ = ["close_leftover_simulation", "preload_libsumo"]
