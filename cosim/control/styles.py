"""Named driving styles as data, and the adaptive style selector (issue 19, docs/styles.md).

A **style** sets the few controller and planner parameters the seed paper's section 6.3 varies (and its
contribution 2 adapts online): the TTC threshold T_safe (``PlannerParameters.t_safe_s``: gap acceptance at
T_safe + ``accept_margin_s``, a running change abandoned below T_safe, the planner's TTC penalty), the safe
distance (``ControllerParameters.min_gap_m``: a plan coming closer than this to a car of the target lane is
unsafe whatever its TTC), the phase timing (``ControllerParameters.lane_change_duration_s``) and the comfort
bounds (``PlannerParameters.max_lat_acc_m_s2`` and ``max_lat_jerk_m_s3``). Four are bundled
(:data:`BUNDLED_STYLES`); a scenario file changes any of their values or adds styles of its own::

    [controller]
    style = "adaptive"                 # "" (none: the parameters as written), a style's name, or "adaptive"
    [controller.styles.conservative]
    t_safe_s = 5.0                     # the other values stay the bundled conservative ones
    [controller.adaptive]
    hold_s = 4.0

The **adaptive selector** (:class:`StyleSelector`) picks a rung of ``adaptive.ladder`` (least to most
conservative) every controller step, so at every replanning and gap acceptance, from the predicted risk
(:func:`predicted_risk`: the minimum TTC, the minimum bumper gap and the largest closing speed to the
vehicles the ego's predicted path overlaps within ``horizon_s``). Hysteresis: it moves to a more conservative rung at once when the risk passes that
rung's entry threshold, and back only once the risk has stayed below the lower release threshold (entry
threshold x ``release_factor`` for TTC and gap, / ``release_factor`` for the closing speed) for ``hold_s``.

This module knows nothing of the controller: :class:`StyleRuntime` turns a style into the controller
parameters and planners to decide with through a builder the controller hands it (one pair of planners
per style, built when the style is first used, then cached).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.errors import InputError
from cosim.planning.obstacles import ObstacleState, predict

ADAPTIVE = "adaptive"
NO_STYLE = ""
STYLE_FIELDS = ("t_safe_s", "min_gap_m", "lane_change_duration_s", "max_lat_acc_m_s2", "max_lat_jerk_m_s3")


@dataclass(frozen=True)
class Style:
    """One driving style; a value left out (None) is the bundled style's of the same name (a new name:
    ``baseline``'s). Units in the names."""

    t_safe_s: float | None = None               # [s] TTC threshold T_safe
    min_gap_m: float | None = None              # [m] safe distance: smallest bumper gap a change may plan
    lane_change_duration_s: float | None = None  # [s] nominal duration (phase time) of one lane change
    max_lat_acc_m_s2: float | None = None       # [m/s2] comfort bound on the lateral acceleration
    max_lat_jerk_m_s3: float | None = None      # [m/s3] comfort bound on the lateral jerk

    def __post_init__(self) -> None:
        for name in STYLE_FIELDS:
            value = getattr(self, name)
            if value is None:
                continue
            if name == "min_gap_m":
                if not (math.isfinite(value) and value >= 0):
                    raise InputError(f"expected a finite number >= 0, got {value!r}", field=name)
            elif not (math.isfinite(value) and value > 0):
                raise InputError(f"expected a positive finite number, got {value!r}", field=name)

    def filled(self, defaults: Style) -> Style:
        """This style with every value it leaves out taken from ``defaults``."""
        return Style(**{name: getattr(defaults, name) if getattr(self, name) is None else getattr(self, name)
                        for name in STYLE_FIELDS})


# The bundled styles. conservative / baseline / aggressive: the paper's section 6.3 TTC thresholds (4.5 /
# 3.0 / 1.5 s) and its baseline safe distance (5 m) and phase time (3 s); conservative takes its "large safe
# distance" (8 m) and a longer, gentler change (4 s, a_y 2 m/s2, j_y 4 m/s3); aggressive a 3 m distance.
# emergency: for an imminent conflict (the highest T_safe and distance, so that a running change is given
# up readily and no new one starts into a tight gap) with the paper's "fast lane change" phase time (2 s)
# and the relaxed bounds of its Table 6 setup (a_y 5 m/s2, j_y 10 m/s3): an abort or an evasive change is
# as quick as the vehicle allows.
BUNDLED_STYLES: dict[str, Style] = {
    "conservative": Style(t_safe_s=4.5, min_gap_m=8.0, lane_change_duration_s=4.0, max_lat_acc_m_s2=2.0,
                          max_lat_jerk_m_s3=4.0),
    "baseline": Style(t_safe_s=3.0, min_gap_m=5.0, lane_change_duration_s=3.0, max_lat_acc_m_s2=3.0,
                      max_lat_jerk_m_s3=6.0),
    "aggressive": Style(t_safe_s=1.5, min_gap_m=3.0, lane_change_duration_s=3.0, max_lat_acc_m_s2=3.0,
                        max_lat_jerk_m_s3=6.0),
    "emergency": Style(t_safe_s=4.5, min_gap_m=8.0, lane_change_duration_s=2.0, max_lat_acc_m_s2=5.0,
                       max_lat_jerk_m_s3=10.0),
}


@dataclass(frozen=True)
class AdaptiveParameters:
    """The adaptive selector: ``ladder`` from the least to the most conservative style; rung k >= 1 is
    entered when the predicted minimum TTC drops below ``enter_ttc_s[k-1]``, or the minimum gap below
    ``enter_gap_m[k-1]``, or the closing speed (to a vehicle within ``closing_range_m``) rises above
    ``enter_closing_m_s[k-1]`` (each list has one value per rung above the first, the risk rising along
    it); see the module docstring for the release."""

    ladder: tuple[str, ...] = ("aggressive", "baseline", "conservative", "emergency")
    enter_ttc_s: tuple[float, ...] = (8.0, 4.0, 2.0)        # [s] decreasing
    enter_gap_m: tuple[float, ...] = (15.0, 8.0, 3.0)       # [m] decreasing
    enter_closing_m_s: tuple[float, ...] = (4.0, 7.0, 10.0)  # [m/s] increasing
    closing_range_m: float = 30.0   # [m] the closing speed counts for vehicles this close (bumper gap)
    release_factor: float = 1.5     # [-] > 1: release thresholds are the entry ones times (TTC, gap) or
    #                                 over (closing speed) this
    hold_s: float = 3.0             # [s] the risk stays below the release threshold this long before a
    #                                 less conservative rung
    horizon_s: float = 4.0          # [s] prediction horizon of the risk
    step_s: float = 0.2             # [s] its sampling

    def __post_init__(self) -> None:
        if len(self.ladder) < 2 or len(set(self.ladder)) != len(self.ladder) or ADAPTIVE in self.ladder \
                or NO_STYLE in self.ladder:
            raise InputError(f"expected at least two distinct style names, got {list(self.ladder)}", field="ladder")
        rungs = len(self.ladder) - 1
        for name, increasing in (("enter_ttc_s", False), ("enter_gap_m", False), ("enter_closing_m_s", True)):
            values = getattr(self, name)
            if len(values) != rungs:
                raise InputError(f"expected {rungs} values (one per rung above {self.ladder[0]!r}), got "
                                 f"{len(values)}", field=name)
            if any(not (math.isfinite(v) and v >= 0) for v in values):
                raise InputError(f"expected finite numbers >= 0, got {list(values)}", field=name)
            ordered = all(b >= a for a, b in itertools.pairwise(values)) if increasing \
                else all(b <= a for a, b in itertools.pairwise(values))
            if not ordered:
                raise InputError(f"expected the values {'increasing' if increasing else 'decreasing'} along the "
                                 f"ladder (rising risk), got {list(values)}", field=name)
        if not (math.isfinite(self.release_factor) and self.release_factor >= 1.0):
            raise InputError(f"expected a number >= 1, got {self.release_factor!r}", field="release_factor")
        for name in ("hold_s", "closing_range_m"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise InputError(f"expected a finite number >= 0, got {getattr(self, name)!r}", field=name)
        for name in ("horizon_s", "step_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise InputError(f"expected a positive finite number, got {getattr(self, name)!r}", field=name)


def resolve_styles(given: Mapping[str, Style], style: str, adaptive: AdaptiveParameters) -> dict[str, Style]:
    """Every style with all its values: the bundled ones with the scenario's changes, and the scenario's own
    (filled from ``baseline``); InputError (field ``style`` or ``adaptive.ladder``) when ``style`` or a rung
    of the ladder names no style."""
    base = {name: given.get(name, Style()).filled(bundled) for name, bundled in BUNDLED_STYLES.items()}
    for name, values in given.items():
        if name in (ADAPTIVE, NO_STYLE):
            raise InputError(f"{name!r} is not a style name", field=f"styles.{name}")
        if name not in base:
            base[name] = values.filled(base["baseline"])
    known = ", ".join(map(repr, (*base, ADAPTIVE)))
    if style not in (NO_STYLE, ADAPTIVE, *base):
        raise InputError(f"unknown style {style!r} (expected \"\" for none or one of {known})", field="style")
    for name in adaptive.ladder:
        if name not in base:
            raise InputError(f"unknown style {name!r} in the ladder (expected one of {', '.join(map(repr, base))})",
                             field="adaptive.ladder")
    return base


def settle_styles(parameters: Any) -> None:
    """``ControllerParameters.__post_init__``'s hook: its ``styles`` resolved (:func:`resolve_styles`) and, for
    a fixed style, that style's values written into the fields it sets (so that the parameters, and a
    run's ``resolved.json``, hold the values the controller decides with; ``adaptive`` keeps the fields as
    written, the selector's styles replace them step by step)."""
    styles = resolve_styles(parameters.styles, parameters.style, parameters.adaptive)
    object.__setattr__(parameters, "styles", styles)
    if parameters.style not in (NO_STYLE, ADAPTIVE):
        style = styles[parameters.style]
        planner = parameters.planner.replace(t_safe_s=style.t_safe_s, max_lat_acc_m_s2=style.max_lat_acc_m_s2,
                                             max_lat_jerk_m_s3=style.max_lat_jerk_m_s3)
        for name, value in (("planner", planner), ("min_gap_m", style.min_gap_m),
                            ("lane_change_duration_s", style.lane_change_duration_s)):
            object.__setattr__(parameters, name, value)


def styled(parameters: Any, style: Style) -> Any:
    """``parameters`` (``ControllerParameters``) with the style's values; ``style`` "" stays "" (so that the
    copy is not styled again)."""
    planner = parameters.planner.replace(t_safe_s=style.t_safe_s, max_lat_acc_m_s2=style.max_lat_acc_m_s2,
                                         max_lat_jerk_m_s3=style.max_lat_jerk_m_s3)
    return dataclasses.replace(parameters, planner=planner, min_gap_m=style.min_gap_m,
                               lane_change_duration_s=style.lane_change_duration_s, style=NO_STYLE)


# --- the predicted risk -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Risk:
    """Predicted risk (:func:`predicted_risk`): minimum TTC [s] (inf: no closing vehicle), minimum bumper gap
    [m] (inf: nobody on the ego's path) and largest closing speed [m/s] to a vehicle within the closing range
    (0: none), over the vehicles the ego's predicted path overlaps laterally within the horizon."""

    ttc_s: float = math.inf
    gap_m: float = math.inf
    closing_m_s: float = 0.0


def predicted_risk(obstacles: Sequence[ObstacleState], *, ego_speed_m_s: float, ego_length_m: float,
                   ego_width_m: float, ego_d_m: Callable[[np.ndarray], np.ndarray],
                   parameters: AdaptiveParameters) -> Risk:
    """The :class:`Risk` of the ego driving on at constant speed ``ego_speed_m_s`` [m/s] from ``s = 0``
    along its lateral path ``ego_d_m(t)`` [m] (the running plan, the change it waits for, or its present
    offset), against ``obstacles`` predicted at constant acceleration (:func:`cosim.planning.predict`,
    lateral speed held), sampled every ``step_s`` to ``horizon_s``. Each vehicle counts at the first sample
    where the bodies overlap laterally (where its conflict with the ego begins: at once for a car in the
    ego's lane, later for one the ego's change or its own cut-in brings onto the ego's path), with its
    bumper gap, closing speed and TTC = gap / closing speed there; one ahead of the ego at t = 0 is a
    leader, one behind a follower; a gap at or below 0 is TTC 0. At constant speeds a leader's risk is
    thus its present TTC, not the TTC it would reach were the ego never to brake."""
    p = parameters
    times = np.arange(0.0, p.horizon_s + 0.5 * p.step_s, p.step_s)
    ego_s = ego_speed_m_s * times
    ego_d = np.broadcast_to(np.asarray(ego_d_m(times), dtype=float), times.shape)
    ttc, gap, closing = math.inf, math.inf, 0.0
    for o in obstacles:
        motion = predict(o, times)
        overlap = np.abs(np.asarray(motion.d) - ego_d) < 0.5 * (o.width + ego_width_m)
        if not overlap.any():
            continue
        k = int(np.argmax(overlap))
        ahead = o.s >= 0.0
        centres = float(motion.s[k] - ego_s[k]) if ahead else float(ego_s[k] - motion.s[k])
        bumper = centres - 0.5 * (o.length + ego_length_m)
        closes = (ego_speed_m_s - float(motion.vs[k])) if ahead else (float(motion.vs[k]) - ego_speed_m_s)
        ttc = min(ttc, 0.0 if bumper <= 0.0 else (bumper / closes if closes > 0.0 else math.inf))
        gap = min(gap, max(bumper, 0.0))
        if bumper <= p.closing_range_m:
            closing = max(closing, closes)
    return Risk(ttc, gap, closing)


def candidate_path(offset_m: float, target_d_m: float, duration_s: float) -> Callable[[float], float]:
    """The lateral path d(t) [m] of a change the ego waits to make, as if it started now: the rest-to-rest
    quintic from ``offset_m`` to ``target_d_m`` over ``duration_s`` [s], then the target."""
    def path(t: float) -> float:
        u = min(max(t / duration_s, 0.0), 1.0)
        return offset_m + (target_d_m - offset_m) * u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u)
    return path


# --- the selector ---------------------------------------------------------------------------------------------

class StyleSelector:
    """Adaptive style selection with hysteresis (module docstring); :meth:`update` is driven by any clock
    (a test's fake one or the kernel's)."""

    def __init__(self, parameters: AdaptiveParameters) -> None:
        self.parameters = parameters
        self.rung = 0
        self._calm_since: float | None = None  # [s] since when the risk is below the current rung's release
        self._calm_rung = 0  # the most conservative rung the risk's release level reached since then

    @property
    def style(self) -> str:
        return self.parameters.ladder[self.rung]

    def entry_level(self, risk: Risk) -> int:
        """The most conservative rung whose entry threshold the risk passes (0: none)."""
        return self._level(risk, 1.0)

    def release_level(self, risk: Risk) -> int:
        """The most conservative rung whose release threshold the risk still passes (>= the entry level)."""
        return self._level(risk, self.parameters.release_factor)

    def _level(self, risk: Risk, factor: float) -> int:
        p, level = self.parameters, 0
        for k in range(1, len(p.ladder)):
            if risk.ttc_s < p.enter_ttc_s[k - 1] * factor or risk.gap_m < p.enter_gap_m[k - 1] * factor \
                    or risk.closing_m_s > p.enter_closing_m_s[k - 1] / factor:
                level = k
        return level

    def update(self, time_s: float, risk: Risk) -> str:
        """The style in force at ``time_s`` [s] given this step's ``risk``: a more conservative rung at once;
        a less conservative one (the most conservative release level seen meanwhile) once the risk stayed
        below the current rung's release threshold for ``hold_s``."""
        entry, release = self.entry_level(risk), self.release_level(risk)
        if entry > self.rung:
            self.rung, self._calm_since = entry, None
        elif release < self.rung:
            if self._calm_since is None:
                self._calm_since, self._calm_rung = time_s, release
            self._calm_rung = max(self._calm_rung, release)
            if time_s - self._calm_since >= self.parameters.hold_s - 1e-9:
                self.rung, self._calm_since = self._calm_rung, None
                if release < self.rung:  # the hold towards the next rung down starts now
                    self._calm_since, self._calm_rung = time_s, release
        else:
            self._calm_since = None
        return self.style


@dataclass
class StyleRuntime:
    """The style in force for one controller: ``parameters`` the controller's (its ``style``, ``styles`` and
    ``adaptive``), ``build(styled parameters) -> (planner, fitting planner)``. :meth:`at` returns the
    (parameters, planner, fitting planner) to decide with this step, each style's built once."""

    parameters: Any
    build: Callable[[Any], tuple[Any, Any]]
    current: str = NO_STYLE
    _cache: dict[str, tuple[Any, Any, Any]] = field(default_factory=dict)
    _selector: StyleSelector | None = None

    def __post_init__(self) -> None:
        style = self.parameters.style
        if style == ADAPTIVE:
            self._selector = StyleSelector(self.parameters.adaptive)
            self.current = self._selector.style
        else:
            self.current = style

    @property
    def enabled(self) -> bool:
        return self.current != NO_STYLE

    @property
    def adaptive(self) -> bool:
        return self._selector is not None

    def risk(self, obstacles: Sequence[ObstacleState], vehicle: Any, path: Callable[[float], float]) -> Risk:
        """:func:`predicted_risk` of ``vehicle`` (a ``VehicleState``: speed, length, width) on its lateral
        ``path(t)`` [m] (t [s] from now) against ``obstacles``, with the selector's parameters."""
        return predicted_risk(obstacles, ego_speed_m_s=vehicle.speed_m_s, ego_length_m=vehicle.length_m,
                              ego_width_m=vehicle.width_m, ego_d_m=lambda times: np.array([path(t) for t in times]),
                              parameters=self.parameters.adaptive)

    def at(self, time_s: float, risk: Callable[[], Risk | None]) -> tuple[Any, Any, Any]:
        """The style's (parameters, planner, fitting planner) at ``time_s`` [s]; ``risk()`` is asked only
        when adaptive (None: no estimate this step, the style stays)."""
        if self._selector is not None:
            estimate = risk()
            if estimate is not None:
                self.current = self._selector.update(time_s, estimate)
        if self.current not in self._cache:
            parameters = styled(self.parameters, self.parameters.styles[self.current])
            self._cache[self.current] = (parameters, *self.build(parameters))
        return self._cache[self.current]


__all__ = ["ADAPTIVE", "BUNDLED_STYLES", "NO_STYLE", "STYLE_FIELDS", "AdaptiveParameters", "Risk", "Style",
           "StyleRuntime", "StyleSelector", "candidate_path", "predicted_risk", "resolve_styles", "settle_styles",
           "styled"]
