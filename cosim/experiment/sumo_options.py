"""Extra SUMO options of a run: the user's ``--sumo-arg OPTION=VALUE`` pass-through, FCD and SSM devices.

Output files always land in the run's ``sumo/`` folder, so parallel runs never overwrite each other: the
value of any output option (a name ending in ``-output`` or ``.output``, or one of
:data:`OUTPUT_OPTIONS`) is replaced by ``<run>/sumo/<file name of the value>``. Options the runner sets
itself (network, routes, additionals, step length, sublane resolution, seed, begin/end) cannot be
overridden: that is an InputError, as is an argument without ``=``. A boolean SUMO flag is given as
``OPTION=true``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from cosim.errors import InputError

OUTPUT_OPTIONS = frozenset({"netstate-dump", "device.ssm.file", "message-log", "error-log", "save-state.prefix",
                            "save-state.files"})
PROTECTED_OPTIONS = frozenset({"n", "net-file", "r", "route-files", "a", "additional-files", "c",
                               "configuration-file", "step-length", "lateral-resolution", "seed", "b", "begin",
                               "e", "end", "remote-port", "start", "quit-on-end"})
FCD_FILE = "fcd.xml"
FCD_RADIUS_M = 150.0  # [m] neighbourhood of the ego recorded in the FCD output (the controller's range)
SSM_FILE = "ssm.xml"


def is_output_option(name: str) -> bool:
    return name.endswith("-output") or name.endswith(".output") or name in OUTPUT_OPTIONS


def parse_sumo_args(arguments: Iterable[str], *, field: str = "--sumo-arg") -> tuple[tuple[str, str], ...]:
    """``["fcd-output=fcd.xml", "--tripinfo-output=t.xml"]`` -> ``(("fcd-output", "fcd.xml"), ...)``."""
    parsed = []
    for argument in arguments:
        name, separator, value = str(argument).partition("=")
        name = name.strip().lstrip("-")
        if not separator or not name or not value:
            raise InputError(f"expected OPTION=VALUE (e.g. fcd-output=fcd.xml), got {argument!r}", field=field)
        if name in PROTECTED_OPTIONS:
            raise InputError(f"SUMO option {name!r} is set by cosim for every run and cannot be overridden",
                             field=field)
        parsed.append((name, value))
    return tuple(parsed)


def sumo_arg_options(arguments: Iterable[str], sumo_dir: Path) -> list[str]:
    """Command-line options for the user's arguments, output paths moved into ``sumo_dir``."""
    options: list[str] = []
    for name, value in parse_sumo_args(arguments):
        if is_output_option(name):
            value = str(sumo_dir / Path(value).name)
        options += [f"--{name}", value]
    return options


def fcd_options(sumo_dir: Path, ego_id: str, radius_m: float = FCD_RADIUS_M) -> list[str]:
    """SUMO's FCD output for the ego and every vehicle within ``radius_m`` [m] of it, each step."""
    return ["--fcd-output", str(sumo_dir / FCD_FILE), "--device.fcd.explicit", ego_id,
            "--device.fcd.radius", repr(float(radius_m))]


SSM_MEASURES = "TTC DRAC PET"
SSM_THRESHOLDS = "10 0 5"  # [s], [m/s2], [s]: log every encounter with TTC <= 10 s, any DRAC, PET <= 5 s


def ssm_options(sumo_dir: Path, ego_id: str) -> list[str]:
    """SUMO options that equip ``ego_id`` with an SSM device logging TTC and DRAC per step and PET per
    conflict (DESIGN 4); thresholds so that every encounter is logged, for cross-checks.

    SSM writes its values with SUMO's output precision (``--precision``, 2 decimals by default). It is
    not set here, so that ``--sumo-arg precision=N`` composes with ``--ssm`` (SUMO rejects an option
    given twice: "A value for the option 'precision' was already set")."""
    return ["--device.ssm.explicit", ego_id, "--device.ssm.measures", SSM_MEASURES,
            "--device.ssm.trajectories", "true", "--device.ssm.range", "100",
            "--device.ssm.thresholds", SSM_THRESHOLDS,
            "--device.ssm.file", str(sumo_dir / SSM_FILE), "--device.ssm.write-lane-positions", "true"]


__all__ = ["FCD_FILE", "SSM_FILE", "fcd_options", "is_output_option", "parse_sumo_args", "ssm_options",
           "sumo_arg_options"]
