"""The per-step ego controller: perceive -> predict -> decide -> plan -> track (DESIGN section 2)."""

from cosim.control.controller import EgoController
from cosim.control.controller_parameters import ControllerParameters
from cosim.control.mission import CrossMission, LaneMission, MergeMission, Mission, OvertakeMission, route_lane
from cosim.control.longitudinal import LongitudinalParameters, idm_acceleration, leaders, next_speed
from cosim.control.perception import neighbour_to_obstacle, perceive
from cosim.control.plan_safety import predicted_min_ttc
from cosim.control.step_log import ego_row

__all__ = ["ControllerParameters", "CrossMission", "EgoController", "LaneMission", "LongitudinalParameters",
           "MergeMission", "Mission", "OvertakeMission", "ego_row", "route_lane",
           "idm_acceleration", "leaders", "neighbour_to_obstacle", "next_speed", "perceive",
           "predicted_min_ttc"]
