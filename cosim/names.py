"""Names a command line needs before anything heavy is imported (``cosim --help`` stays fast).

``PLANNER_NAMES`` is the order of ``cosim.planning.PLANNERS`` (a test keeps the two equal) and
``SUMO_PLANNER`` the baseline in which SUMO's own models drive the ego.
"""

PLANNER_NAMES: tuple[str, ...] = ("ttc-double-quintic", "double-quintic", "quintic", "bezier", "bspline")
SUMO_PLANNER = "sumo"
RUN_PLANNER_NAMES: tuple[str, ...] = (*PLANNER_NAMES, SUMO_PLANNER)
