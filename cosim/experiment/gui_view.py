"""What ``cosim run --gui`` draws in sumo-gui: the ego tracked, its current plan, its leaders/followers.

The plan is a polyline ahead of the ego (POLYGON_ID), redrawn every step from the controller's active plan
(:meth:`cosim.control.EgoController.plan_preview`): its lateral displacement over the remaining plan time,
placed along the ego's lane path at the ego's speed. Its colour is the plan's predicted minimum TTC
(green: at least T_safe + the acceptance margin, yellow: at least T_safe, red: below). The ego is
highlighted; vehicles laterally overlapping the ego (its leaders and followers in every lane its body
occupies) are highlighted in their own colour. The view follows the ego. Only the traci backend with
sumo-gui supports this (the kernel's ``gui_*`` methods, ``cosim.sumo.kernel.RunKernel``); SUMO's pause/step buttons work as usual (traci waits while the GUI is paused).
"""

from __future__ import annotations

import math
from typing import Sequence

from cosim.control import EgoController
from cosim.sumo.kernel import NeighbourState, RunKernel

POLYGON_ID = "cosim_plan"
FOLLOW_ZOOM = 1200.0  # [%] sumo-gui zoom while following the ego
EGO_HIGHLIGHT_M, NEIGHBOUR_HIGHLIGHT_M = 4.0, 3.0  # [m] highlight ring radii
GREEN, YELLOW, RED = (0, 200, 0, 255), (200, 200, 0, 255), (230, 0, 0, 255)  # none is a vType colour or
#                                                                         SUMO's blinker amber
EGO_HIGHLIGHT = (255, 0, 255, 255)
NEIGHBOUR_HIGHLIGHT = (0, 160, 255, 255)
PLAN_LINE_WIDTH_M = 1.0  # [m]
PLAN_LAYER = 100         # drawn above roads and vehicles


def plan_colour(min_ttc_s: float, t_safe_s: float, margin_s: float) -> tuple[int, int, int, int]:
    if min_ttc_s >= t_safe_s + margin_s:
        return GREEN
    return YELLOW if min_ttc_s >= t_safe_s else RED


class GuiView:
    """Draws into a running sumo-gui through the kernel's drawing methods (module docstring)."""

    def __init__(self, kernel: RunKernel, ego_id: str) -> None:
        self.kernel, self.ego_id = kernel, ego_id
        self._tracking = False
        self._has_polygon = False
        self._highlighted: set[str] = set()

    def update(self, controller: EgoController | None, neighbours: Sequence[NeighbourState]) -> None:
        """Redraw for this step; ``controller`` None (the ``sumo`` baseline): no plan to draw."""
        kernel = self.kernel
        if not self._tracking:
            kernel.gui_follow(self.ego_id, FOLLOW_ZOOM)
            kernel.gui_highlight(self.ego_id, EGO_HIGHLIGHT, EGO_HIGHLIGHT_M)
            self._tracking = True
        ahead, lateral, min_ttc = controller.plan_preview() if controller is not None else ([], [], math.inf)
        if len(ahead) >= 2:
            shape = kernel.path_points(self.ego_id, ahead, lateral)
            p = controller.parameters
            kernel.gui_polyline(POLYGON_ID, shape, plan_colour(min_ttc, p.planner.t_safe_s, p.accept_margin_s),
                                layer=PLAN_LAYER, line_width_m=PLAN_LINE_WIDTH_M)
            self._has_polygon = True
        elif self._has_polygon:
            kernel.gui_polyline(POLYGON_ID, None)
            self._has_polygon = False
        ego = kernel.ego_state(self.ego_id)
        overlapping = {n.vehicle_id for n in neighbours
                       if abs(n.rel_d_m) < 0.5 * (ego.width_m + n.width_m) and abs(n.rel_s_m) < 80.0}
        for vehicle_id in overlapping - self._highlighted:
            kernel.gui_highlight(vehicle_id, NEIGHBOUR_HIGHLIGHT, NEIGHBOUR_HIGHLIGHT_M)
        self._highlighted = overlapping

    def screenshot(self, path: str) -> None:
        """Save the GUI view to ``path`` (PNG) at the end of the current step."""
        self.kernel.gui_screenshot(path)


__all__ = ["GuiView", "POLYGON_ID", "plan_colour"]
