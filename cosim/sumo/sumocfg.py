"""Reading a user's SUMO configuration (``.sumocfg``) and its demand, with errors that name file and line.

A scenario may point at a ``.sumocfg`` instead of a ``.net.xml``: its ``net-file``, ``route-files`` and
``additional-files`` (paths relative to the configuration's folder, as SUMO resolves them) are used, and
its routes are the run's HDV demand (scaled by the scenario's ``demand.scale`` through SUMO's ``--scale``).

Every output lands in the run's folder, whatever the configuration says (:func:`redirect_outputs`): its
additional files are copied into the run folder (``cfg.<name>``) with each output attribute (a detector's
``file``, a calibrator's ``output``, a timed event's ``dest``) pointing into the run folder and each input
reference (a rerouter's ``file``, an ``include``'s ``href``) made absolute; the configuration's own
``<output>`` and ``<report>`` file options are passed to SUMO with their files in the run folder.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import xml.parsers.expat
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import InputError


def parse_xml(path: str | Path) -> ET.ElementTree:
    """Parse an XML file; a missing file or a syntax error is an InputError naming the file and line."""
    source = Path(path)
    if not source.is_file():
        raise InputError("file not found", source=str(source))
    try:
        return ET.parse(source)
    except ET.ParseError as exc:
        line, column = exc.position
        raise InputError(_syntax_error(line, column, exc.code), source=str(source)) from None


def _syntax_error(line: int, column: int, code: int) -> str:
    """The one wording of an XML syntax error (``column`` counted from 0, as expat and ElementTree give it)."""
    return f"XML does not parse at line {line}, column {column} ({xml.parsers.expat.ErrorString(code)})"


def xml_root_tag(path: str | Path) -> str:
    """The root element's name of an XML file, the whole file checked for syntax at C speed without building a
    tree (a city network need not be held twice); a missing file or a syntax error is an InputError as in
    :func:`parse_xml`."""
    source = Path(path)
    if not source.is_file():
        raise InputError("file not found", source=str(source))
    parser = xml.parsers.expat.ParserCreate()
    root: list[str] = []

    def first_element(name: str, _attributes: dict[str, str]) -> None:
        root.append(name)
        parser.StartElementHandler = None  # only the root is needed

    parser.StartElementHandler = first_element
    try:
        with source.open("rb") as handle:
            parser.ParseFile(handle)
    except xml.parsers.expat.ExpatError as exc:
        raise InputError(_syntax_error(exc.lineno, exc.offset, exc.code), source=str(source)) from None
    return root[0] if root else ""


@dataclass(frozen=True)
class SumoConfig:
    """The files a ``.sumocfg`` names (absolute paths)."""

    path: Path
    net_file: Path
    route_files: tuple[Path, ...]
    additional_files: tuple[Path, ...]


def _files(root: ET.Element, option: str, folder: Path) -> tuple[Path, ...]:
    element = root.find(f".//{option}")
    if element is None or not element.get("value", "").strip():
        return ()
    return tuple((folder / name.strip()).resolve() for name in element.get("value", "").split(",") if name.strip())


def read_sumocfg(path: str | Path) -> SumoConfig:
    """The network, route and additional files of a configuration; InputError for a configuration without a
    network, or one whose referenced files are missing (naming the option and the file)."""
    source = Path(path).resolve()
    root = parse_xml(source).getroot()
    folder = source.parent
    nets = _files(root, "net-file", folder)
    if len(nets) != 1:
        raise InputError("expected exactly one net-file", source=str(source), field="input.net-file")
    config = SumoConfig(source, nets[0], _files(root, "route-files", folder), _files(root, "additional-files", folder))
    for option, files in (("net-file", nets), ("route-files", config.route_files),
                          ("additional-files", config.additional_files)):
        for file in files:
            if not file.is_file():
                raise InputError(f"references {file}, which does not exist", source=str(source),
                                 field=f"input.{option}")
    return config


def count_demand(route_files: tuple[Path, ...], end_s: float) -> int | None:
    """Vehicles the route files ask for up to ``end_s`` [s]: ``vehicle``/``trip`` elements departing before
    it plus ``flow`` elements (``number``, or ``vehsPerHour``/``period`` over [begin, min(end, end_s)]);
    ``None`` when a flow's size cannot be known (``probability`` flows)."""
    total = 0
    for file in route_files:
        for element in parse_xml(file).getroot():
            tag = element.tag
            if tag in ("vehicle", "trip"):
                depart = element.get("depart", "0")
                try:
                    total += float(depart) < end_s
                except ValueError:
                    total += 1  # "triggered" and friends: counted once
            elif tag == "flow":
                begin = float(element.get("begin", "0"))
                end = min(float(element.get("end", str(end_s))), end_s)
                if element.get("number") is not None:
                    total += int(element.get("number", "0"))
                elif element.get("vehsPerHour") is not None:
                    total += math.floor(max(0.0, end - begin) * float(element.get("vehsPerHour", "0")) / 3600.0)
                elif element.get("period") is not None and not element.get("period", "").startswith("exp"):
                    total += math.floor(max(0.0, end - begin) / float(element.get("period", "1")))
                else:
                    return None
    return total


# (tag, attribute) of additional-file elements that name an output SUMO writes
_OUTPUT_ATTRIBUTES = {"file": ("inductionLoop", "e1Detector", "instantInductionLoop", "laneAreaDetector",
                                "e2Detector", "multiLaneAreaDetector", "entryExitDetector", "e3Detector",
                                "edgeData", "laneData", "edgeRelations", "tazRelations", "meanData", "routeProbe",
                                "vTypeProbe", "chargingEvents"),
                      "output": ("calibrator", "laneCalibrator", "routeCalibrator"),
                      "dest": ("timedEvent",)}
_INPUT_ATTRIBUTES = {"file": ("rerouter", "variableSpeedSign", "vss"), "href": ("include",)}
_FILE_OPTION_SUFFIXES = ("-output", "-dump", "-log")
_FILE_OPTIONS = ("log", "message-log", "error-log")
_EGO_OPTIONS = ("fcd-output", "device.ssm", "output-prefix", "save-configuration")  # set by the runner
COPY_PREFIX = "cfg."


def _redirected(value: str, run_dir: Path, taken: dict[str, str]) -> str:
    """The run-folder path [absolute] of an output named ``value``: its file name, numbered when two
    different outputs share a name."""
    name = Path(value).name or "output.xml"
    target = name
    index = 1
    while taken.get(target, value) != value:
        index += 1
        target = f"{Path(name).stem}.{index}{Path(name).suffix}"
    taken[target] = value
    return str((run_dir / target).resolve())


def redirect_outputs(config: SumoConfig, run_dir: str | Path) -> tuple[tuple[Path, ...], list[str]]:
    """(copies of the configuration's additional files in ``run_dir``, SUMO options for its own file
    outputs), every output in ``run_dir`` (module docstring)."""
    folder = Path(run_dir)
    folder.mkdir(parents=True, exist_ok=True)
    taken: dict[str, str] = {}
    copies = []
    for source in config.additional_files:
        tree = parse_xml(source)
        for element in tree.getroot().iter():
            for attribute, tags in _OUTPUT_ATTRIBUTES.items():
                if element.tag in tags and element.get(attribute):
                    element.set(attribute, _redirected(element.get(attribute, ""), folder, taken))
            for attribute, tags in _INPUT_ATTRIBUTES.items():
                if element.tag in tags and element.get(attribute):
                    element.set(attribute, str((source.parent / element.get(attribute, "")).resolve()))
        copy = folder / f"{COPY_PREFIX}{source.name}"
        tree.write(copy, encoding="unicode")
        copies.append(copy)
    options: list[str] = []
    root = parse_xml(config.path).getroot()
    for section in ("output", "report"):
        for element in root.findall(f".//{section}"):
            for option in element:
                name, value = option.tag, option.get("value", "")
                is_file = name.endswith(_FILE_OPTION_SUFFIXES) or name in _FILE_OPTIONS
                if not value or name.startswith(_EGO_OPTIONS) or f"--{name}" in options or \
                        (section == "report" and not is_file):
                    continue  # report options other than log files are the runner's (quiet, step log)
                options += [f"--{name}", _redirected(value, folder, taken) if is_file else value]
    return tuple(copies), options


__all__ = ["COPY_PREFIX", "SumoConfig", "count_demand", "parse_xml", "read_sumocfg", "redirect_outputs", "xml_root_tag"]


REPLAY_FILE = "run.sumocfg"
REPLAY_OUTPUT_PREFIX = "replay."  # a replay writes its outputs beside the run's, never over them
_SHORT_OPTIONS = {"-n": "net-file", "-r": "route-files", "-a": "additional-files", "-c": "configuration-file"}
_NOT_REPLAYED = ("fcd-output", "device.ssm", "save-configuration")  # the ego's own outputs; the ego is not in it


def write_replay_config(command: list[str], target: str | Path) -> Path:
    """A SUMO configuration that replays a run's HDV traffic: every ``--option value`` pair of ``command``
    (binary first, as ``LibsumoKernel.command_line`` gives it) as ``<option value="..."/>``, except the
    ego's own device and FCD options, with ``output-prefix`` "replay." so the replay's outputs (loop counts
    and the like) land beside the run's instead of over them. The ego, inserted over TraCI, is not in it.
    ``sumo-gui -c run.sumocfg`` shows the run's traffic."""
    root = ET.Element("configuration")
    pairs = command[1:]
    if len(pairs) % 2:
        raise ValueError(f"expected --option value pairs after the binary, got {pairs!r}")
    for flag, value in zip(pairs[::2], pairs[1::2]):
        name = _SHORT_OPTIONS.get(flag, flag.lstrip("-"))
        if name.startswith(_NOT_REPLAYED) or name == "output-prefix":
            continue
        ET.SubElement(root, name, value=value)
    ET.SubElement(root, "output-prefix", value=REPLAY_OUTPUT_PREFIX)
    path = Path(target)
    ET.indent(root)
    path.write_text(ET.tostring(root, encoding="unicode") + "\n", encoding="utf-8")
    return path
