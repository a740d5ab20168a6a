"""Column names of every table the tool writes. ``analysis`` depends on these names and nothing else.

Units are part of the names (``_m``, ``_s``, ``_m_s``, ``_m_s2``, ``_m_s3``, ``_1_m``, ``_veh_h``).

Frames:
* global: SUMO network coordinates ``x_m``, ``y_m`` [m]; ``heading_rad`` is the mathematical angle
  (0 = east, counter-clockwise), not SUMO's navigation degrees.
* ego lane frame: ``rel_s_m`` is the signed longitudinal distance of a neighbour's centre ahead of the
  ego's centre along the ego's lane, ``rel_d_m`` the signed lateral offset of its front-bumper centre from
  the ego's (SUMO's lateral positions, whose difference SUMO's sublane collision check uses; left positive: towards higher lane indices, i.e. right in left-hand networks), ``rel_vs_m_s`` and ``rel_vd_m_s`` the neighbour's velocity components in that
  frame (absolute, not relative to the ego).
"""

from __future__ import annotations

# --- per-step ego table (one row per simulation step) ---------------------------------------------------
EGO_STEP_COLUMNS: tuple[str, ...] = (
    "time_s",
    "x_m",
    "y_m",
    "heading_rad",
    "speed_m_s",
    "accel_m_s2",
    "length_m",
    "width_m",
    "edge_id",
    "lane_index",
    "lane_pos_m",          # longitudinal position of the front bumper on its lane [m]
    "lateral_offset_m",    # SUMO lateral position: offset of the front-bumper centre from its lane centre [m]
    "route_d_m",           # lateral offset from the centre of the lane the current manoeuvre started in [m]
    "plan_d_m",            # lateral offset the plan asked for at this step (NaN when not controlled) [m]
    "planner_state",       # controller state name (e.g. "keep", "lane_change", "yield")
    "replanned",           # 1 when a new plan was made this step
    "planner_fallback",    # 1 when the planner failed and the fallback was used this step
)

# Columns of the controller's row after EGO_STEP_COLUMNS (a separate tuple: tables made without them, e.g.
# the synthetic ones of the measure tests, stay valid ego tables):
EGO_STYLE_COLUMNS: tuple[str, ...] = (
    "driving_style",       # the driving style in force at this step (cosim.control.styles; "" = none)
)

# Columns the runner adds to the ego table it writes (ego_steps.parquet), after EGO_STEP_COLUMNS and
# EGO_STYLE_COLUMNS:
EGO_RUNNER_COLUMNS: tuple[str, ...] = (
    "free_speed_m_s",      # speed the ego wanted at this step: speed_limit_factor x lane speed limit [m/s]
    "min_ttc_s",           # minimum car-following TTC over the neighbours at this step (inf: none) [s]
    "min_ttc2d_s",         # minimum TTC_2D over the neighbours at this step (inf: none) [s]
    "min_gap_m",           # minimum bumper gap to a laterally overlapping neighbour (NaN: none) [m]
)

# Columns that name the run on every row of each of its per-step tables (ego_steps.parquet and
# neighbour_steps.parquet), after the table's own columns, so that runs/*/ego_steps.parquet concatenate:
RUN_ID_COLUMNS: tuple[str, ...] = (
    "key",                 # the run's key (cosim.experiment.sweep.run_key; the runs/<key>/ folder of a sweep)
    "scenario",
    "planner",
    "config",
    "density_veh_h_lane",
    "seed",
)

# --- per-step neighbour table (one row per step and neighbour within range) -----------------------------
NEIGHBOUR_STEP_COLUMNS: tuple[str, ...] = (
    "time_s",
    "vehicle_id",
    "x_m",
    "y_m",
    "heading_rad",
    "speed_m_s",
    "accel_m_s2",
    "length_m",
    "width_m",
    "edge_id",
    "lane_index",
    "rel_s_m",
    "rel_d_m",
    "rel_vs_m_s",
    "rel_vd_m_s",
)

# --- per-run summary (one row per run) ------------------------------------------------------------------
SAFETY_SUMMARY_COLUMNS: tuple[str, ...] = (
    "min_ttc_s",
    "min_ttc2d_s",
    "share_ttc_below_1s",
    "share_ttc_below_2s",
    "share_ttc_below_3s",
    "tet_1_5s_s",
    "tet_3s_s",
    "tit_1_5s_s2",
    "tit_3s_s2",
    "max_drac_m_s2",
    "min_gap_m",
    "mean_gap_m",
    "collisions",
    "hdv_emergency_brakes",
    "ego_teleports",
)
# Crossing and merging conflicts (docs/measures.md). Written to every run summary after the
# RUN_SUMMARY_COLUMNS, not part of them, so that run tables written before they existed still load.
CROSSING_SUMMARY_COLUMNS: tuple[str, ...] = (
    "min_ttc2d_crossing_s",  # minimum TTC_2D over pairs with headings 30 degrees or more apart [s]
    "min_pet_s",             # minimum post-encroachment time of crossing / merging encounters [s]
    "hdv_brakes_caused",     # hard-braking episodes of HDVs whose leader is the ego while they brake
)
COMFORT_SUMMARY_COLUMNS: tuple[str, ...] = (
    "max_lat_jerk_m_s3",
    "rms_lat_jerk_m_s3",
    "max_lat_acc_m_s2",
    "max_curvature_1_m",
    "mean_curvature_1_m",
    "manoeuvre_s",
)
OUTCOME_SUMMARY_COLUMNS: tuple[str, ...] = (
    "mission_success",
    "mission_time_s",
    "ego_travel_time_s",
    "ego_time_loss_s",
    "planner_fallbacks",
)
THROUGHPUT_SUMMARY_COLUMNS: tuple[str, ...] = (
    "throughput_veh_h",
    "inserted",
    "demanded",
    "mean_speed_m_s",
)
RUN_META_COLUMNS: tuple[str, ...] = (
    "scenario",
    "planner",
    "density_veh_h_lane",
    "seed",
    "status",
    "error",
    "wall_s",
    "sim_s",
)
RUN_SUMMARY_COLUMNS: tuple[str, ...] = (
    RUN_META_COLUMNS
    + SAFETY_SUMMARY_COLUMNS
    + COMFORT_SUMMARY_COLUMNS
    + OUTCOME_SUMMARY_COLUMNS
    + THROUGHPUT_SUMMARY_COLUMNS
)

# --- planner-study table (`cosim plan --json`) ----------------------------------------------------------
PLAN_STUDY_COLUMNS: tuple[str, ...] = (
    "planner",
    "max_lat_jerk_m_s3",
    "rms_lat_jerk_m_s3",
    "max_lat_acc_m_s2",
    "max_curvature_1_m",
    "mean_curvature_1_m",
    "min_ttc_s",
    "ttc_violations",
    "min_distance_m",
    "duration_s",
    "solve_ms",
    "iterations",
)
