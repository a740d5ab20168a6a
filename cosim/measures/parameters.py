"""Thresholds of the per-run measures, as one frozen dataclass (DESIGN section 5).

Every number that changes a summary value lives here, so a summary can be recomputed from stored logs
with the same parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

from cosim.errors import InputError

TTC_SHARE_THRESHOLDS_S: tuple[float, ...] = (1.0, 2.0, 3.0)  # [s] paper's Figs. 20 and 23
EXPOSURE_TAUS_S: tuple[float, ...] = (1.5, 3.0)  # [s] Minderhoud & Bovy (2001) TET/TIT thresholds
EMERGENCY_DECEL_M_S2 = 4.5  # [m/s2] deceleration above which an HDV is braking hard
EMERGENCY_RADIUS_M = 100.0  # [m] centre distance to the ego within which a hard brake counts
CAUSED_DEMAND_M_S2 = 1.0  # [m/s2] a hard brake behind the ego is caused by it when the ego's motion asks
#                            at least this deceleration of the driver (events.follower_demand_m_s2)
TTC2D_HORIZON_S = 10.0  # [s] look-ahead of the 2-D rectangle TTC
MANOEUVRE_LATERAL_SPEED_M_S = 0.05  # [m/s] |lateral speed| above which the ego is manoeuvring
REFERENCE_JUMP_M = 1.5  # [m] one-step change of route_d_m taken as a change of manoeuvre frame
CURVATURE_MIN_SPEED_M_S = 1.0  # [m/s] below this path speed the curvature is not evaluated


@dataclass(frozen=True)
class MeasureParameters:
    """Parameters of :func:`cosim.measures.summary.summarise` (units in the field names).

    * ``emergency_decel_m_s2``: an HDV brakes hard while its acceleration is below ``-`` this value.
    * ``emergency_radius_m``: ... and its centre is within this Euclidean distance of the ego's centre.
    * ``caused_demand_m_s2``: a hard brake of an HDV whose leader is the ego counts as caused by it when
      the ego's motion asks at least this deceleration of it (``events.follower_demand_m_s2``).
    * ``ttc2d_horizon_s``: TTC_2D is +inf when the rectangles do not touch within this horizon.
    * ``manoeuvre_lateral_speed_m_s``: the ego manoeuvres while |d route_d / dt| exceeds this.
    * ``reference_jump_m``: a change of ``route_d_m`` larger than this within one step is a new
      manoeuvre frame (the runner re-references at each manoeuvre start), not motion; finite
      differences are not taken across it. Needs |lateral speed| x step length below this value.
    * ``curvature_min_speed_m_s``: path curvature is only evaluated where the finite-difference path
      speed exceeds this (curvature of a near-standstill path is noise).
    """

    emergency_decel_m_s2: float = EMERGENCY_DECEL_M_S2
    emergency_radius_m: float = EMERGENCY_RADIUS_M
    caused_demand_m_s2: float = CAUSED_DEMAND_M_S2
    ttc2d_horizon_s: float = TTC2D_HORIZON_S
    manoeuvre_lateral_speed_m_s: float = MANOEUVRE_LATERAL_SPEED_M_S
    reference_jump_m: float = REFERENCE_JUMP_M
    curvature_min_speed_m_s: float = CURVATURE_MIN_SPEED_M_S

    def __post_init__(self) -> None:
        for name in ("emergency_decel_m_s2", "emergency_radius_m", "caused_demand_m_s2", "ttc2d_horizon_s",
                     "manoeuvre_lateral_speed_m_s", "reference_jump_m", "curvature_min_speed_m_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0 and value < float("inf")):
                raise InputError(f"expected a finite positive number, got {value!r}", field=name)
