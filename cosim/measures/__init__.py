"""Per-step and per-run safety, comfort and outcome measures: pure numpy/pandas, no SUMO import.

Definitions and references: docs/measures.md.

* :mod:`cosim.measures.pairwise`  per step and neighbour: overlap, gaps, TTC, TTC_2D, DRAC, footprints
* :mod:`cosim.measures.following` car following between oriented outlines: follower, overlap, gap, TTC
* :mod:`cosim.measures.geometry`  oriented-rectangle overlap, exact time to touch, gap along a path
* :mod:`cosim.measures.encroachment` post-encroachment time of crossing and merging encounters
* :mod:`cosim.measures.exposure`  TET / TIT / shares of the ego's per-step minimum TTC
* :mod:`cosim.measures.comfort`   lateral jerk / acceleration, path curvature, manoeuvre time
* :mod:`cosim.measures.events`    collisions by vehicle pair, HDV hard-braking episodes
* :mod:`cosim.measures.summary`   ``summarise``: one run's safety and comfort summary row
* :mod:`cosim.measures.outcome`   mission, travel time, time loss, throughput helpers
"""

from cosim.measures.pairwise import PAIRWISE_COLUMNS, pairwise_measures
from cosim.measures.parameters import MeasureParameters
from cosim.measures.ssm import read_ssm_steps
from cosim.measures.summary import EGO_MEASURE_COLUMNS, ego_step_measures, summarise

__all__ = ["EGO_MEASURE_COLUMNS", "PAIRWISE_COLUMNS", "MeasureParameters", "ego_step_measures",
           "pairwise_measures", "read_ssm_steps", "summarise"]
