"""Planner-only study cases with the paper's parameters (Tables 3, 4, 6 and section 6.3).

Each case is a list of ``StudyCase`` (a request plus the parameters to plan it with); ``ablation`` has one
per configuration and scenario. Lane width 3.5 m as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

from cosim.errors import InputError
from cosim.planning.base import EgoState, PlanRequest
from cosim.planning.manoeuvres import consecutive_lane_change, half_lane_change, lane_change, overtaking
from cosim.planning.obstacles import ObstacleState
from cosim.planning.parameters import PlannerParameters

LANE = 3.5  # [m]


@dataclass(frozen=True)
class StudyCase:
    case: str
    config: str
    request: PlanRequest
    parameters: PlannerParameters


# Table 6 at the paper's fixed duration: no delay, no speed change, T = 5 s exactly; the comfort bounds are
# relaxed to a_y <= 5 m/s2 and j_y <= 10 m/s3 because no lateral motion of 18 m in 5 s meets 3 m/s2 and
# 6 m/s3 together (the closed form peaks at 4.16 m/s2 and 8.64 m/s3).
FIXED_T5 = dict(duration_scales=(1.0,), start_delays_s=(0.0,), speed_changes_m_s=(0.0,),
                max_lat_acc_m_s2=5.0, max_lat_jerk_m_s3=10.0)


def lane_change_jerk() -> list[StudyCase]:
    """Table 6 setup: T = 5 s, 18 m shift, ego 18 m/s, HDV 40 m ahead at 12 m/s, T_safe 2.5 s, l1 1, l2 5.

    Two rows per planner: ``free-duration`` (the planner's own search and default comfort bounds; only the
    TTC-penalised double quintic searches) and ``fixed-T5`` (every planner at T = 5 s, FIXED_T5), the
    comparison at equal duration. At T = 5 s no trajectory can have an RMS jerk below 3.86 m/s3 (the
    minimum-jerk bound 720 D^2 / T^5); the paper's improved row (5.4146 / 2.4689 / 0.00913) is what a plain
    quintic over T = 5.84 s sampled at 0.1 s on [0, 5.8] gives (DESIGN 7)."""
    request = PlanRequest(EgoState(speed=18.0), lane_change(18.0, 5.0),
                          (ObstacleState(40.0, 0.0, 12.0, name="HDV1"),))
    paper = PlannerParameters(t_safe_s=2.5, lambda_jerk=1.0, lambda_ttc=5.0)
    return [StudyCase("lane-change-jerk", "free-duration", request, paper),
            StudyCase("lane-change-jerk", "fixed-T5", request, paper.replace(**FIXED_T5))]


# Section 6.3 ablation: (TTC threshold [s], safe distance [m], lane-change phase time [s])
ABLATION = {
    "baseline": (3.0, 5.0, 3.0),
    "conservative-ttc": (4.5, 5.0, 3.0),
    "aggressive-ttc": (1.5, 5.0, 3.0),
    "large-safe-distance": (3.0, 8.0, 3.0),
    "fast-lane-change": (3.0, 5.0, 2.0),
}


def consecutive(config: str = "baseline") -> StudyCase:
    """Scenario 1 (Table 3): ego 0/0/15; HDVs 10/0/15, 3/3.5/13, 12/7.0/10; two lane changes 0 -> 3.5 -> 7 m."""
    t_safe, distance, phase = ABLATION[config]
    request = PlanRequest(EgoState(speed=15.0), consecutive_lane_change(LANE, 2 * LANE, phase, phase),
                          (ObstacleState(10.0, 0.0, 15.0, name="HDV1"),
                           ObstacleState(3.0, LANE, 13.0, name="HDV2"),
                           ObstacleState(12.0, 2 * LANE, 10.0, name="HDV3")))
    return StudyCase("consecutive", config, request,
                     PlannerParameters(t_safe_s=t_safe, safe_distance_m=distance))


def overtaking_case(config: str = "baseline") -> StudyCase:
    """Scenario 2 (Table 4): ego 0/0/20, HDV 30/0/12; eq. (40) with T1 = 0, lane-change phases of
    ``phase`` seconds and a 3 s hold in the passing lane."""
    t_safe, distance, phase = ABLATION[config]
    request = PlanRequest(EgoState(speed=20.0), overtaking(LANE, 0.0, phase, phase + 3.0, 2 * phase + 3.0),
                          (ObstacleState(30.0, 0.0, 12.0, name="HDV1"),))
    return StudyCase("overtaking", config, request,
                     PlannerParameters(t_safe_s=t_safe, safe_distance_m=distance))


def half_lane() -> StudyCase:
    """The half-lane change of the paper's Figs. 28-29, with the positions its text does not give stated here
    (assumptions): the ego at 22 m/s moves half a lane (1.75 m) to the left over a nominal 3 s; a braking
    HDV 35 m ahead in its lane (22 m/s, -1.5 m/s2); a steady HDV 25 m behind in the left lane at 24 m/s; a
    slower HDV 60 m ahead in the left lane at 18 m/s. T_safe 2.5 s, lambda1 1, lambda2 5. The paper reports
    a peak lateral speed of about 1.1 m/s and lateral acceleration within +-1 m/s2."""
    request = PlanRequest(EgoState(speed=22.0), half_lane_change(LANE, 3.0),
                          (ObstacleState(35.0, 0.0, 22.0, acceleration=-1.5, name="braking HDV"),
                           ObstacleState(-25.0, LANE, 24.0, name="steady HDV"),
                           ObstacleState(60.0, LANE, 18.0, name="slow HDV")))
    return StudyCase("half-lane", "paper", request, PlannerParameters(t_safe_s=2.5, lambda_jerk=1.0, lambda_ttc=5.0))


def study_cases(name: str) -> list[StudyCase]:
    """The cases of a named study; an unknown name is an InputError listing the known ones."""
    if name == "lane-change-jerk":
        return lane_change_jerk()
    if name == "consecutive":
        return [consecutive()]
    if name == "overtaking":
        return [overtaking_case()]
    if name == "half-lane":
        return [half_lane()]
    if name == "ablation":
        return [builder(config) for builder in (consecutive, overtaking_case) for config in ABLATION]
    if name == "intersection-avoidance":  # its levels are not StudyCases: cosim.planning.intersection.study
        raise InputError("intersection-avoidance is a level study: use cosim.planning.intersection.report",
                         field="case")
    raise InputError(f"unknown case {name!r} (expected one of: {', '.join(CASE_NAMES)})", field="case")


CASE_NAMES = ("lane-change-jerk", "consecutive", "overtaking", "half-lane", "ablation", "intersection-avoidance")
