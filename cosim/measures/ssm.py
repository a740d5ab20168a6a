"""Reading SUMO's SSM device output (``--device.ssm.trajectories true``) into one row per logged step.

The SSM file (SUMO docs, "Simulation/Output/SSM Device") holds one ``<conflict ego=.. foe=..>`` element per
encounter; with trajectories on, each carries space-separated per-step lists: ``timeSpan`` [s],
``typeSpan`` (encounter type codes, below), ``TTCSpan`` [s], ``DRACSpan`` [m/s2] and, with
``--device.ssm.write-lane-positions true``, ``egoLane``/``foeLane`` (SUMO lane ids) and
``egoLanePosition``/``foeLanePosition`` (front-bumper position along that lane [m]). SUMO writes ``NA``
where a measure is undefined (e.g. TTC when not closing); here that becomes NaN. A measure that was not
requested, or lane data that was not written, gives a column of NaN (numbers) or "" (lane ids).

Encounter type codes (``MSDevice_SSM::EncounterType``, eclipse-sumo/sumo ``MSDevice_SSM.h``): 0 no
conflict ahead, 1 following, **2 following with the ego as follower**, **3 following with the ego as
leader**, 4 adjacent lanes, 5-8 merging, 9-11 crossing (10: the ego reaches the conflict point first, 11:
the foe does), 12/13 ego/foe entered the conflict area, 14/15 ego/foe left it, 16 both entered, 17 both
left, 18/19 following/merging passed, 20 oncoming, 111 collision. Only codes 2 and 3 are car-following
conflicts on one lane; 9-17 are crossing encounters in their phases.

Per conflict, SSM also writes its extremes (``<minTTC>``, ``<maxDRAC>``, ``<PET>``: time, position,
type, value; ``NA`` when undefined); :func:`read_ssm_pets` reads the PETs. SSM's PET of a crossing is
the second vehicle's entry into the conflict area minus the first one's exit from it, interpolated
within the step. Along each vehicle's path the conflict area begins where the path enters the other's
lane (a crossing encounter's distance is "the distance until the entry point to the conflicting lane")
and is the other vehicle's width long whatever the crossing angle (``MSDevice_SSM::
updatePassedEncounter``, whose TODO says so); the vehicle has left it when its back is past that length.

How SSM computes the following-type values (``MSDevice_SSM::classifyEncounter`` / ``determineTTCandDRAC``,
eclipse-sumo/sumo ``src/microsim/devices/MSDevice_SSM.cpp``): on a shared lane the gap is the leader's
back position minus the follower's front position along the lane (bumper to bumper, *no* minGap),
TTC = gap / (v_follower - v_leader) with the speeds SUMO reports after the step (NA when not closing,
0 when gap <= 0), DRAC = (v_follower - v_leader)^2 / (2 gap).

Time stamps: SSM stamps a data point with the simulation time at the *start* of the step whose result it
records (measured in SUMO 1.28: the ego inserted in the step 60.0 -> 60.1 appears at ``time`` 60.00 with
its depart position). cosim's per-step tables log the same state before the next step, at time
``time + step length``; :data:`SSM_TIME_OFFSET_STEPS` is that shift.

Pure XML parsing (``xml.etree.ElementTree.iterparse``, one conflict element in memory at a time).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.errors import InputError

ENCOUNTER_FOLLOWING_FOLLOWER = 2  # ego follows the foe on a shared lane
ENCOUNTER_FOLLOWING_LEADER = 3    # ego leads the foe on a shared lane
SSM_TIME_OFFSET_STEPS = 1  # [steps] cosim time_s of a state = SSM time + this many step lengths

SSM_STEP_COLUMNS: tuple[str, ...] = (
    "time_s",              # SSM time stamp [s] (start of the step that produced the state; see above)
    "ego_id",              # the equipped vehicle
    "foe_id",
    "encounter_type",      # SSM encounter type code (int; see the module docstring)
    "ssm_ttc_s",           # SSM's TTC [s], NaN where SSM wrote NA
    "ssm_drac_m_s2",       # SSM's DRAC [m/s2], NaN where SSM wrote NA
    "ego_lane",            # SUMO lane id of the ego ("" when lane positions were not written)
    "foe_lane",
    "ego_lane_pos_m",      # front-bumper position along ego_lane [m]
    "foe_lane_pos_m",
)

_NUMERIC_SPANS = {"ssm_ttc_s": "TTCSpan", "ssm_drac_m_s2": "DRACSpan",
                  "ego_lane_pos_m": "egoLanePosition", "foe_lane_pos_m": "foeLanePosition"}
_TEXT_SPANS = {"ego_lane": "egoLane", "foe_lane": "foeLane"}


def _numbers(text: str, *, source: str, field: str) -> np.ndarray:
    """Space-separated numbers, ``NA`` as NaN."""
    try:
        return np.array([np.nan if token == "NA" else float(token) for token in text.split()], dtype=float)
    except ValueError:
        raise InputError("expected space-separated numbers or NA", source=source, field=field) from None


def _conflict_rows(conflict: ET.Element, source: str) -> dict[str, np.ndarray]:
    ego_id, foe_id = conflict.get("ego"), conflict.get("foe")
    if ego_id is None or foe_id is None:
        raise InputError("a <conflict> element lacks its ego or foe attribute", source=source, field="conflict")
    spans = {child.tag: child.get("values", "") for child in conflict}
    if "timeSpan" not in spans:
        raise InputError("no per-step timeSpan: run SUMO with --device.ssm.trajectories true",
                         source=source, field="timeSpan")
    field = f"conflict ego={ego_id} foe={foe_id}"
    times = _numbers(spans["timeSpan"], source=source, field=f"{field} timeSpan")
    n = times.size
    types = _numbers(spans.get("typeSpan", ""), source=source, field=f"{field} typeSpan")
    if types.size != n or np.isnan(types).any():
        raise InputError(f"expected {n} integer encounter types", source=source, field=f"{field} typeSpan")
    rows: dict[str, np.ndarray] = {"time_s": times, "ego_id": np.full(n, ego_id, dtype=object),
                                   "foe_id": np.full(n, foe_id, dtype=object),
                                   "encounter_type": types.astype(np.int64)}
    for column, tag in _NUMERIC_SPANS.items():
        values = _numbers(spans[tag], source=source, field=f"{field} {tag}") if tag in spans \
            else np.full(n, np.nan)
        if values.size != n:
            raise InputError(f"expected {n} values like timeSpan, got {values.size}", source=source,
                             field=f"{field} {tag}")
        rows[column] = values
    for column, tag in _TEXT_SPANS.items():
        values = np.array(spans[tag].split(), dtype=object) if tag in spans else np.full(n, "", dtype=object)
        if values.size != n:
            raise InputError(f"expected {n} lane ids like timeSpan, got {values.size}", source=source,
                             field=f"{field} {tag}")
        rows[column] = values
    return rows


def read_ssm_steps(ssm_file: str | Path) -> pd.DataFrame:
    """One row per (conflict, logged step) of an SSM output file, columns :data:`SSM_STEP_COLUMNS`.

    Rows are in file order (conflict by conflict, time order within one). InputError names the file and
    the element when the file is missing, is not XML, or lacks per-step trajectories.
    """
    path = Path(ssm_file)
    source = str(path)
    if not path.is_file():
        raise InputError("SSM output file not found (run with --ssm)", source=source)
    parts: list[dict[str, np.ndarray]] = []
    try:
        for _event, element in ET.iterparse(path, events=("end",)):
            if element.tag == "conflict":
                parts.append(_conflict_rows(element, source))
                element.clear()
    except ET.ParseError as exc:
        raise InputError(f"not a well-formed XML file ({exc})", source=source) from None
    if not parts:
        return pd.DataFrame({column: pd.Series(dtype=_dtype(column)) for column in SSM_STEP_COLUMNS})
    table = pd.DataFrame({column: np.concatenate([part[column] for part in parts])
                          for column in SSM_STEP_COLUMNS})
    return table.astype({column: _dtype(column) for column in SSM_STEP_COLUMNS})


SSM_PET_COLUMNS: tuple[str, ...] = (
    "ego_id",
    "foe_id",
    "pet_s",               # SSM's post-encroachment time [s]
    "time_s",              # SSM's time of the PET [s] (when the second vehicle entered the conflict area)
    "encounter_type",      # the encounter type at that time
)


def read_ssm_pets(ssm_file: str | Path) -> pd.DataFrame:
    """One row per conflict of an SSM output file with a PET (``<PET value=..>`` not NA), columns
    :data:`SSM_PET_COLUMNS`, in file order. Errors as :func:`read_ssm_steps`."""
    path = Path(ssm_file)
    source = str(path)
    if not path.is_file():
        raise InputError("SSM output file not found (run with --ssm)", source=source)
    rows: list[tuple[str, str, float, float, int]] = []
    try:
        for _event, element in ET.iterparse(path, events=("end",)):
            if element.tag != "conflict":
                continue
            pet = element.find("PET")
            if pet is not None and pet.get("value", "NA") != "NA":
                field = f"conflict ego={element.get('ego')} foe={element.get('foe')} PET"
                value, time = (_numbers(pet.get(name, "NA"), source=source, field=field) for name in ("value", "time"))
                kind = _numbers(pet.get("type", "NA"), source=source, field=field)
                if value.size != 1 or time.size != 1 or kind.size != 1 or np.isnan(kind).any():
                    raise InputError("expected one value, time and type", source=source, field=field)
                rows.append((element.get("ego"), element.get("foe"), float(value[0]), float(time[0]), int(kind[0])))
            element.clear()
    except ET.ParseError as exc:
        raise InputError(f"not a well-formed XML file ({exc})", source=source) from None
    table = pd.DataFrame(rows, columns=list(SSM_PET_COLUMNS))
    return table.astype({"ego_id": object, "foe_id": object, "pet_s": float, "time_s": float,
                         "encounter_type": "int64"})


def _dtype(column: str) -> str:
    if column == "encounter_type":
        return "int64"
    return "object" if column in ("ego_id", "foe_id", "ego_lane", "foe_lane") else "float64"


__all__ = ["ENCOUNTER_FOLLOWING_FOLLOWER", "ENCOUNTER_FOLLOWING_LEADER", "SSM_PET_COLUMNS", "SSM_STEP_COLUMNS",
           "SSM_TIME_OFFSET_STEPS", "read_ssm_pets", "read_ssm_steps"]
