"""The SUMO boundary (issue 16): outside ``cosim/sumo`` nothing reaches the libsumo/traci module through the
kernel (``kernel.api``); the runner and the GUI view use only methods the kernel protocols declare
(``SimulationKernel`` and its run-level extension ``RunKernel``), and the GUI view draws through them."""

from __future__ import annotations

import ast
import math
import re
import typing
from pathlib import Path

from cosim.experiment import gui_view, runner
from cosim.experiment.gui_view import EGO_HIGHLIGHT, NEIGHBOUR_HIGHLIGHT, POLYGON_ID, GuiView
from cosim.sumo.kernel import NeighbourState, RunKernel, SimulationKernel, VehicleState
from cosim.sumo.libsumo_kernel import LibsumoKernel

REPO = Path(__file__).resolve().parents[1]


def _protocol_members(protocol: type) -> set[str]:
    return {name for name in dir(protocol) if not name.startswith("_")}


def test_no_module_outside_cosim_sumo_uses_the_kernels_sumo_module() -> None:
    offenders = []
    for path in sorted((REPO / "cosim").rglob("*.py")):
        name = path.relative_to(REPO / "cosim").as_posix()
        if name.startswith(("sumo/", "analysis/")):
            continue
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"\.api\b", line.split("#")[0]):
                offenders.append(f"cosim/{name}:{number}: {line.strip()}")
    assert not offenders, offenders


SUMO_MODULES = ("libsumo", "traci", "sumolib")


def test_no_module_outside_cosim_sumo_imports_a_sumo_module() -> None:
    """libsumo, traci and sumolib are imported in ``cosim/sumo`` alone (the report code included)."""
    offenders = []
    for path in sorted([*(REPO / "cosim").rglob("*.py"), *(REPO / "analysis").rglob("*.py")]):
        name = path.relative_to(REPO).as_posix()
        if name.startswith("cosim/sumo/") or "/analysis/" in name and name.startswith("cosim/"):
            continue  # cosim/analysis is the analysis folder itself
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            imported = [alias.name for alias in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else []
            offenders += [f"{name}:{node.lineno}: {module}" for module in imported
                          if module.split(".")[0] in SUMO_MODULES]
    assert not offenders, offenders


def _network_error(text: str, folder: Path) -> tuple[tuple[str | None, str], tuple[str | None, str]]:
    """The error of the same broken network file through scenario loading and through authoring."""
    from cosim.errors import InputError
    from cosim.experiment.authoring import new_scenario_text
    from cosim.experiment.scenario import load_scenario

    network = folder / "user.net.xml"
    network.write_text(text, encoding="utf-8")
    scenario = folder / "s.toml"
    scenario.write_text((REPO / "scenarios" / "ramp.toml").read_text(encoding="utf-8").replace(
        'network = "ramp"', 'network = "user.net.xml"'), encoding="utf-8")
    messages = []
    for read in (lambda: load_scenario(scenario), lambda: new_scenario_text(network)):
        try:
            read()
        except InputError as error:
            messages.append((error.source, error.message))
        else:
            raise AssertionError("the broken network was read")
    return messages[0], messages[1]


def test_scenario_loading_and_authoring_read_a_network_through_one_function(tmp_path: Path) -> None:
    """``cosim.sumo.netbuild.load_net`` is the one reader: a network file that does not parse, is not a
    network, or that sumolib cannot read gives the same error, naming the file, whether a scenario is loaded
    or written for it."""
    from cosim.sumo.netbuild import net_file

    ramp = net_file("ramp").read_text(encoding="utf-8")
    unreadable = re.sub(r'(<connection from="ramp_in" to="merge" fromLane="0" toLane=")\d+"', r'\g<1>7"', ramp,
                        count=1)
    broken = ramp.replace("<edge ", "<edge id=unquoted ", 1)
    expected = {"<routes/>\n": "expected a SUMO network (root element <net>), got <routes>",
                unreadable: "not a readable SUMO network (",
                broken: "XML does not parse at line "}
    for text, start in expected.items():
        loaded, authored = _network_error(text, tmp_path)
        assert loaded == authored, (loaded, authored)
        assert authored[0] == str(tmp_path / "user.net.xml") and authored[1].startswith(start), authored


def _kernel_attributes(module: object, names: tuple[str, ...]) -> set[str]:
    """Attributes read off ``kernel``/``self.kernel`` in a module's source."""
    tree = ast.parse(Path(module.__file__).read_text(encoding="utf-8"))  # type: ignore[attr-defined]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            owner = node.value
            if (isinstance(owner, ast.Name) and owner.id in names) or \
                    (isinstance(owner, ast.Attribute) and owner.attr in names):
                found.add(node.attr)
    return found


def test_the_runner_and_the_gui_view_use_only_the_kernel_protocols() -> None:
    assert _protocol_members(SimulationKernel) < _protocol_members(RunKernel)
    assert isinstance(LibsumoKernel(), RunKernel)
    used = _kernel_attributes(runner, ("kernel",)) | _kernel_attributes(gui_view, ("kernel",))
    assert used and used <= _protocol_members(RunKernel), used - _protocol_members(RunKernel)
    hints = typing.get_type_hints(runner._Run.execute)
    assert hints["kernel"] is RunKernel
    assert typing.get_type_hints(GuiView.__init__)["kernel"] is RunKernel


class DrawingKernel:
    """Records the drawing calls GuiView makes (the rest of RunKernel is not needed here)."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def gui_follow(self, vehicle_id: str, zoom: float) -> None:
        self.calls.append(("follow", vehicle_id))

    def gui_highlight(self, vehicle_id: str, colour: tuple, size_m: float) -> None:
        self.calls.append(("highlight", vehicle_id, colour))

    def gui_polyline(self, polyline_id: str, shape, colour=(0, 0, 0, 255), *, layer: int = 0,
                     line_width_m: float = 1.0) -> None:
        self.calls.append(("polyline", polyline_id, None if shape is None else len(shape), colour))

    def gui_screenshot(self, path: str) -> None:
        self.calls.append(("screenshot", path))

    def path_points(self, ego_id, ahead_m, lateral_m):
        return [(a, d) for a, d in zip(ahead_m, lateral_m)]

    def ego_state(self, ego_id: str) -> VehicleState:
        return _vehicle(VehicleState, vehicle_id=ego_id)


class Planning:
    """A controller stand-in whose plan preview is set by the test."""

    class parameters:  # attribute access as on ControllerParameters
        accept_margin_s = 0.5

        class planner:
            t_safe_s = 2.5

    def __init__(self) -> None:
        self.preview: tuple[list[float], list[float], float] = ([], [], math.inf)

    def plan_preview(self) -> tuple[list[float], list[float], float]:
        return self.preview


def _vehicle(kind: type, **values: object):
    fields: dict[str, object] = {name: 0.0 for name in kind.__dataclass_fields__}
    fields.update(length_m=5.0, width_m=1.8, edge_id="e", lane_id="e_0", lane_index=0, **values)
    return kind(**fields)


def _neighbour(vehicle_id: str, rel_s_m: float, rel_d_m: float) -> NeighbourState:
    return _vehicle(NeighbourState, vehicle_id=vehicle_id, rel_s_m=rel_s_m, rel_d_m=rel_d_m)


def test_the_gui_view_draws_the_plan_and_highlights_through_kernel_methods() -> None:
    kernel, controller = DrawingKernel(), Planning()
    view = GuiView(kernel, "ego")  # type: ignore[arg-type]
    controller.preview = ([0.0, 10.0, 20.0], [0.0, 1.0, 3.2], 1.0)  # a TTC below T_safe: red
    view.update(controller, [_neighbour("leader", 30.0, 0.2), _neighbour("aside", 0.0, 3.5)])  # type: ignore[arg-type]
    assert kernel.calls[:2] == [("follow", "ego"), ("highlight", "ego", EGO_HIGHLIGHT)]
    assert ("polyline", POLYGON_ID, 3, gui_view.RED) in kernel.calls
    assert ("highlight", "leader", NEIGHBOUR_HIGHLIGHT) in kernel.calls and \
        not any(call[:2] == ("highlight", "aside") for call in kernel.calls)
    kernel.calls.clear()
    controller.preview = ([], [], math.inf)  # the plan ended: its line is removed once
    view.update(controller, [])  # type: ignore[arg-type]
    view.update(controller, [])  # type: ignore[arg-type]
    assert [call for call in kernel.calls if call[0] == "polyline"] == [("polyline", POLYGON_ID, None, (0, 0, 0, 255))]
    view.screenshot("/tmp/x.png")
    assert kernel.calls[-1] == ("screenshot", "/tmp/x.png")
