"""Named SUMO bit masks and the command-line options every controlled run uses.

Bit meanings follow SUMO's TraCI documentation, "Change Vehicle State", sections *speed mode (0xb3)* and
*lane change mode (0xb6)* (SUMO 1.28). A set bit enables the check or behaviour it names, except the
two "disregard" bits of the speed mode, whose set state disables a rule.
"""

from __future__ import annotations

# --- speed mode (traci.vehicle.setSpeedMode) -------------------------------------------------------------
SPEED_MODE_REGARD_SAFE_SPEED = 1 << 0          # bit0: keep the car-following model's safe speed
SPEED_MODE_REGARD_MAX_ACCEL = 1 << 1           # bit1: do not exceed the vType's accel
SPEED_MODE_REGARD_MAX_DECEL = 1 << 2           # bit2: do not exceed the vType's decel
SPEED_MODE_REGARD_RIGHT_OF_WAY = 1 << 3        # bit3: right of way at intersections (foes approaching)
SPEED_MODE_BRAKE_FOR_RED_LIGHT = 1 << 4        # bit4: brake hard to avoid passing a red light
SPEED_MODE_DISREGARD_FOES_IN_JUNCTION = 1 << 5  # bit5: ignore right of way of foes already inside a junction
SPEED_MODE_DISREGARD_SPEED_LIMIT = 1 << 6      # bit6: ignore the lane speed limit
SPEED_MODE_ALL_CHECKS_OFF = 0                  # commanded speed applied as given; measured (SUMO 1.28):
#                                                a setSpeed above the lane limit is applied too
SPEED_MODE_DEFAULT = (SPEED_MODE_REGARD_SAFE_SPEED | SPEED_MODE_REGARD_MAX_ACCEL | SPEED_MODE_REGARD_MAX_DECEL
                      | SPEED_MODE_REGARD_RIGHT_OF_WAY | SPEED_MODE_BRAKE_FOR_RED_LIGHT)  # = 31
# The controlled ego near junctions and signals: SUMO's safe speed, right of way and red lights cap the
# commanded speed, but not the vType's accel/decel (the controller's emergency braking stays available).
SPEED_MODE_RESPECT_ROAD = (SPEED_MODE_REGARD_SAFE_SPEED | SPEED_MODE_REGARD_RIGHT_OF_WAY
                           | SPEED_MODE_BRAKE_FOR_RED_LIGHT)  # = 25

# --- lane change mode (traci.vehicle.setLaneChangeMode): two-bit fields --------------------------------
# Field values for the four "who may change" fields (strategic, cooperative, speed gain, right drive) and
# the sublane field: 0 = never, 1 = only if not in conflict with a TraCI request, 2 = even if overriding it.
LC_FIELD_NEVER = 0
LC_FIELD_UNLESS_TRACI = 1
LC_FIELD_OVERRIDE_TRACI = 2
LC_SHIFT_STRATEGIC = 0     # bits 1-0: change lanes to continue the route
LC_SHIFT_COOPERATIVE = 2   # bits 3-2: change to let others change
LC_SHIFT_SPEED_GAIN = 4    # bits 5-4: change to drive faster
LC_SHIFT_RIGHT_DRIVE = 6   # bits 7-6: obligation to keep right
LC_SHIFT_SAFETY = 8        # bits 9-8: how TraCI requests treat other drivers (values below)
LC_SHIFT_SUBLANE = 10      # bits 11-10: sublane (within-lane) movements of the sublane model
# Values of the safety field (bits 9-8):
LC_SAFETY_IGNORE_OTHERS = 0          # do not respect other drivers when following TraCI, adapt speed
LC_SAFETY_AVOID_COLLISIONS = 1       # avoid immediate collisions when following TraCI, adapt speed
LC_SAFETY_RESPECT_GAPS = 2           # respect others' speed / brake gaps, adapt speed
LC_SAFETY_RESPECT_GAPS_NO_ADAPT = 3  # respect others' speed / brake gaps, no speed adaptation

LANE_CHANGE_MODE_ALL_OFF = 0   # no autonomous changes at all; TraCI lateral commands ignore others (our ego)
# A waiting ego that asks for a discretionary change (DESIGN 8): no autonomous changes (bits 0-7 = 0), TraCI
# requests respect the others' gaps (bits 8-9 = 2). With ``changeLane(ego, target, 1.0)`` every waiting
# step SL2015 advises the target-lane blockers to open a gap. Never bits 8-9 = 0 or 1: SUMO then cuts in
# itself (one probe collided).
LANE_CHANGE_MODE_ASK = LC_SAFETY_RESPECT_GAPS << LC_SHIFT_SAFETY  # = 512
LANE_CHANGE_MODE_DEFAULT = (   # = 1621 = 0b011001010101, SUMO's default
    (LC_FIELD_UNLESS_TRACI << LC_SHIFT_STRATEGIC)
    | (LC_FIELD_UNLESS_TRACI << LC_SHIFT_COOPERATIVE)
    | (LC_FIELD_UNLESS_TRACI << LC_SHIFT_SPEED_GAIN)
    | (LC_FIELD_UNLESS_TRACI << LC_SHIFT_RIGHT_DRIVE)
    | (LC_SAFETY_RESPECT_GAPS << LC_SHIFT_SAFETY)
    | (LC_FIELD_UNLESS_TRACI << LC_SHIFT_SUBLANE)
)

# --- run defaults ---------------------------------------------------------------------------------------
STEP_LENGTH_S = 0.1            # [s] simulation step of every controlled run
LATERAL_RESOLUTION_M = 0.8     # [m] sublane width; must exceed (lane width - vehicle width) / 2 (DESIGN 4)
EGO_MAX_SPEED_LAT_M_S = 10.0   # [m/s] ego vType maxSpeedLat: above any planned peak lateral speed
EGO_LC_ACCEL_LAT_M_S2 = 100.0  # [m/s2] ego lcAccelLat: maxSpeedLat / step length, so a step can reach it
EGO_LC_STRATEGIC = 10.0        # [-] ego laneChangeModel.lcStrategic: SUMO deems a route-needed change
#                                urgent at once, so target-lane drivers start opening a gap at once (DESIGN 8)
ASK_MAX_SPEED_LAT_M_S = 1e-6   # [m/s] ego maxSpeedLat while it asks for a discretionary change: SUMO
#                                computes and advertises the change but cannot execute it itself
ASK_DURATION_S = 1.0           # [s] duration of the changeLane request renewed every waiting step


def controlled_run_options(
    *,
    step_length_s: float = STEP_LENGTH_S,
    lateral_resolution_m: float | None = LATERAL_RESOLUTION_M,
    seed: int = 0,
    quiet: bool = True,
) -> list[str]:
    """SUMO options (no binary, no input files) that every controlled run uses.

    * ``--step-length`` [s]; Euler position update (SUMO's default), so a commanded speed ``v`` moves a
      vehicle exactly ``v * step_length`` along its lane in one step.
    * ``--lateral-resolution`` [m] activates the sublane model that the ego takeover needs; ``None``
      switches it off (only for runs without a lateral takeover).
    * collisions: ``--collision.action warn`` (nobody is removed or teleported),
      ``--collision.check-junctions true`` and ``--collision.mingap-factor 0`` (only touching bodies count,
      not a gap below minGap).
    * ``--seed`` fixes SUMO's random numbers; ``quiet`` drops the step log and the warnings.
    """
    if step_length_s <= 0.0:
        raise ValueError(f"step_length_s must be positive, got {step_length_s}")
    options = [
        "--step-length", repr(float(step_length_s)),
        "--collision.action", "warn",
        "--collision.check-junctions", "true",
        "--collision.mingap-factor", "0",
        "--seed", str(int(seed)),
        "--no-step-log", "true",
    ]
    if lateral_resolution_m is not None:
        if lateral_resolution_m <= 0.0:
            raise ValueError(f"lateral_resolution_m must be positive, got {lateral_resolution_m}")
        options += ["--lateral-resolution", repr(float(lateral_resolution_m))]
    if quiet:
        options += ["--no-warnings", "true"]
    return options
