"""The controller's settings: :class:`ControllerParameters` (units in the field comments) and the planner
parameters the controller plans with in the loop (:func:`loop_planner_parameters`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cosim.control.gaps import GapParameters
from cosim.control.longitudinal import LongitudinalParameters
from cosim.control.styles import AdaptiveParameters, Style, settle_styles
from cosim.errors import InputError
from cosim.planning import PlannerParameters
from cosim.sumo.constants import EGO_MAX_SPEED_LAT_M_S


@dataclass(frozen=True)
class ControllerParameters:
    """Controller settings (units in the comments); planner and speed-controller parameters nested."""

    planner: PlannerParameters = field(default_factory=PlannerParameters)
    longitudinal: LongitudinalParameters = field(default_factory=LongitudinalParameters)
    lane_change_duration_s: float = 4.0     # [s] nominal duration of one lane change
    replan_interval_s: float = 1.0          # [s] periodic replanning during a change
    min_replan_duration_s: float = 1.5      # [s] a replanned change takes at least this long; periodic
                                            # replans stop when less than this remains
    gap_retry_interval_s: float = 0.0       # [s] wait between refused gap acceptances (0 = every step)
    check_after_s: float = 1.0              # [s] the TTC check runs this long past the plan's end
    min_gap_m: float = 3.0                  # [m] a plan whose bumper gap to a laterally overlapping vehicle
                                            # drops below this is unsafe whatever its TTC
    accept_margin_s: float = 0.5            # [s] a change starts only if its predicted TTC >= T_safe + this;
                                            # it is abandoned below T_safe (hysteresis against flip-flopping)
    check_step_s: float = 0.1               # [s] sampling of the TTC check
    acceleration_filter_s: float = 1.0      # [s] time constant of the neighbours' acceleration smoothing
    neighbour_radius_m: float = 150.0       # [m] perception range around the ego's centre
    max_lateral_speed_m_s: float = EGO_MAX_SPEED_LAT_M_S  # [m/s] handed to SimulationKernel.take_over
    speed_limit_factor: float = 0.9         # [-] desired speed = min(longitudinal desired, factor x limit)
    respect_right_of_way_m: float = 50.0   # [m] SUMO's right of way and signals cap the ego's speed this close
                                           # to the end of its lane and on internal (junction) edges; 0 = never
    gaps: GapParameters = field(default_factory=GapParameters)  # gap selection and acceptance (MOBIL)
    planner_chooses_timing: bool = False    # False: the gap selection decides when a change starts, so the
                                            # planner's start-delay search is off in the loop (it still
                                            # chooses duration, shape and a speed change that keeps the plan
                                            # collision-free, and refuses colliding plans; the executed
                                            # speed is the speed controller's, which also slows behind leaders)
    # driving styles (cosim/control/styles.py, docs/styles.md): "" = none (the values above as written), a
    # style's name (its T_safe, min gap, duration and comfort bounds replace those above), or "adaptive"
    style: str = ""
    styles: dict[str, Style] = field(default_factory=dict)  # bundled styles' changes and new styles
    adaptive: AdaptiveParameters = field(default_factory=AdaptiveParameters)

    def __post_init__(self) -> None:
        settle_styles(self)  # driving styles: resolved, a fixed style's values in the fields (styles.py)
        for name in ("lane_change_duration_s", "replan_interval_s", "min_replan_duration_s", "check_step_s",
                     "speed_limit_factor", "acceleration_filter_s",
                     "neighbour_radius_m", "max_lateral_speed_m_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"expected a positive finite number, got {value!r}", field=name)
        for name in ("gap_retry_interval_s", "check_after_s", "respect_right_of_way_m", "accept_margin_s",
                     "min_gap_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"expected a finite number >= 0, got {value!r}", field=name)


def loop_planner_parameters(parameters: ControllerParameters) -> PlannerParameters:
    """The planner parameters the controller plans with: the scenario's, with the planner's start-delay
    search off unless ``planner_chooses_timing`` (the gap selection decides when in the loop). The speed
    search stays on: a plan at constant speed would be judged as rear-ending every slower car ahead within
    its window (measured: 184 of 208 plans "colliding" at 2000 veh/h/lane on the ramp), while the ego's
    speed controller does slow down behind them."""
    if parameters.planner_chooses_timing:
        return parameters.planner
    return parameters.planner.replace(start_delays_s=(0.0,))


__all__ = ["ControllerParameters", "loop_planner_parameters"]
