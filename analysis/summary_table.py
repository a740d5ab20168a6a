"""The outcome summary as HTML: per scenario (and config) two planner x density tables of the outcome
measures of :mod:`analysis.outcome` (:data:`TABLES`: mission and efficiency, and two of safety), narrow
enough for a 1400 px window; the baseline's row comes first in each density, and every other row's cell shows, below
its own value and CI, the baseline's value, the paired difference with its CI and the BH-adjusted p,
marked ★ when significant after Benjamini-Hochberg correction and ≡ when the difference is the same in
every pair (no test).
"""

from __future__ import annotations

import html
import math

import pandas as pd

from .headline import pct, signed, signed2
from .outcome import MEASURE_BY_COLUMN, OUTCOME_MEASURES, POOLED

_UNIT = {"tet_3s_s": "s", "tit_3s_s2": "s²", "min_ttc_s": "s", "min_pet_s": "s", "ego_time_loss_s": "s", "throughput_veh_h": "veh/h",
         "hdv_emergency_brakes": "", "hdv_brakes_caused": ""}
_HEADERS = {
    "mission_success": "mission success<br><small>runs, % [95% Wilson CI]</small>",
    "collisions": "collisions<br><small>runs with any [Wilson CI]</small>",
    "tet_3s_s": "TET@3s<br><small>runs exposed [CI]; mean if exposed</small>",
    "tit_3s_s2": "TIT@3s<br><small>runs exposed [CI]; mean if exposed</small>",
    "min_ttc_s": "min TTC (capped 10 s)<br><small>mean [95% t CI]</small>",
    "min_pet_s": "min PET (capped 5 s)<br><small>mean [95% t CI]</small>",
    "hdv_emergency_brakes": "HDV hard brakes within 100 m<br><small>runs with any [CI]; mean if any</small>",
    "hdv_brakes_caused": "HDV hard brakes caused (the ego their leader)<br><small>runs with any [CI]; mean if any</small>",
    "ego_time_loss_s": "ego time loss<br><small>mean [95% t CI]</small>",
    "throughput_veh_h": "throughput, all lanes<br><small>mean [95% t CI]</small>",
}


TABLES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Mission and efficiency", ("mission_success", "ego_time_loss_s", "throughput_veh_h")),
    ("Safety: collisions and rear-end conflicts", ("collisions", "tet_3s_s", "tit_3s_s2", "min_ttc_s")),
    ("Safety: other drivers' braking and crossing conflicts", ("hdv_brakes_caused", "hdv_emergency_brakes", "min_pet_s")),
)


def num(value: float, unit: str = "") -> str:
    """3 significant digits without exponent (whole numbers from 100 up), with the unit; "–" for NaN."""
    if not math.isfinite(value):
        return "–"
    text = f"{value:.0f}" if abs(value) >= 100 else f"{value:.3g}"
    return f"{text} {unit}" if unit else text


def value_html(row: pd.Series) -> str:
    """A cell's own value and CI."""
    kind = MEASURE_BY_COLUMN[row["measure"]].kind
    if not row["n"]:
        return "–"
    if kind in ("binary", "any"):
        return f"{int(row['k'])}/{int(row['n'])} · {pct(row['estimate'])}<br><small>[{pct(row['low'])}, {pct(row['high'])}]</small>"
    if kind == "exposure":
        unit = _UNIT[row["measure"]]
        exposed = f"; {num(row['exposed_mean'], unit)}" if math.isfinite(row["exposed_mean"]) else ""
        return f"{int(row['k'])}/{int(row['n'])}{exposed}<br><small>[{pct(row['low'])}, {pct(row['high'])}]</small>"
    unit = _UNIT[row["measure"]]
    interval = f"[{num(row['low'])}, {num(row['high'])}]" if math.isfinite(row["low"]) else "[n < 2]"
    return f"{num(row['estimate'], unit)}<br><small>{interval}</small>"


def _baseline_value(base: pd.Series) -> str:
    kind = MEASURE_BY_COLUMN[base["measure"]].kind
    if kind in ("binary", "any", "exposure"):
        return f"{int(base['k'])}/{int(base['n'])}" if base["n"] else "–"
    return num(base["estimate"], _UNIT[base["measure"]])


def comparison_html(row: pd.Series, base: pd.Series | None) -> str:
    """The line under a non-baseline cell: baseline value, difference [CI], mark."""
    if base is None or row["planner"] == row["baseline"]:
        return ""
    beside = f"vs {_baseline_value(base)}"
    if not math.isfinite(row["diff"]):
        return f"<div class='cmp'>{beside} · {html.escape(str(row['note']) or 'no pairs')}</div>"
    if row["note"] in ("all differences zero", "no discordant pair"):
        return f"<div class='cmp'>{beside} · equal in every pair</div>"
    if MEASURE_BY_COLUMN[row["measure"]].kind in ("binary", "any"):
        delta = (f"Δ {signed(100 * row['diff'], 0)} pp [{signed(100 * row['diff_low'], 0)}, "
                 f"{signed(100 * row['diff_high'], 0)}]")
    else:
        delta = f"Δ {signed2(row['diff'])} [{signed2(row['diff_low'])}, {signed2(row['diff_high'])}]"
    if str(row["note"]).startswith("constant"):
        mark, title = " ≡", "the same difference in every pair: no test"
    elif row["significant"]:
        mark, title = " ★", f"{row['test']} p = {row['p']:.2g}, BH-adjusted p = {row['p_bh']:.2g}"
    elif math.isfinite(row["p"]):
        mark, title = "", f"{row['test']} p = {row['p']:.2g}, BH-adjusted p = {row['p_bh']:.2g}: not significant"
    else:
        mark, title = "", str(row["note"]) or "no test"
    p_note = f" · {row['p_bh']:.2g}" if math.isfinite(row["p_bh"]) else ""
    return f"<div class='cmp' title='{html.escape(title)}'>{beside} · {delta}{p_note}<b>{mark}</b></div>"


def outcome_html(table: pd.DataFrame, scenario: str, config: str) -> str:
    """The HTML tables (:data:`TABLES`) of one (scenario, config) group of the outcome table."""
    parts = ((title, _one_table(table, scenario, config, columns)) for title, columns in TABLES)
    return "".join(f"<h4>{html.escape(title)}</h4>{body}" for title, body in parts if body)


def _one_table(table: pd.DataFrame, scenario: str, config: str, columns: tuple[str, ...]) -> str:
    group = table[(table["scenario"] == scenario) & (table["config"] == config)]
    measures = [m.column for m in OUTCOME_MEASURES if m.column in set(group["measure"]) and m.column in columns]
    if not measures:
        return ""
    head = "<tr><th>demand<br><small>veh/h/lane</small></th><th>planner</th>" + "".join(
        f"<th>{_HEADERS.get(m, html.escape(m))}</th>" for m in measures) + "</tr>"
    body = []
    densities = [d for d in group["density"].unique() if d != POOLED] + ([POOLED] if POOLED in set(group["density"]) else [])
    for density in densities:
        rows = group[group["density"] == density]
        baseline = str(rows["baseline"].iloc[0])
        planners = sorted(rows["planner"].unique(), key=lambda name: (name != baseline, name))
        for index, planner in enumerate(planners):
            own = rows[rows["planner"] == planner].set_index("measure")
            base = rows[rows["planner"] == baseline].set_index("measure") if baseline in planners else None
            label = "all (pooled)" if density == POOLED else f"{float(density):g}"
            cells = [f"<td class='text' rowspan='{len(planners)}'>{label}</td>"] if index == 0 else []
            name = html.escape(planner) + (" <small>(baseline)</small>" if planner == baseline else "")
            cells.append(f"<td class='text'>{name}</td>")
            for measure in measures:
                row = own.loc[measure]
                row = pd.concat([row, pd.Series({"measure": measure})])
                base_row = None if base is None else pd.concat([base.loc[measure], pd.Series({"measure": measure})])
                cells.append(f"<td>{value_html(row)}{comparison_html(row, base_row)}</td>")
            classes = "baseline" if planner == baseline else ""
            body.append(f"<tr class='{classes}{' first' if index == 0 else ''}'>" + "".join(cells) + "</tr>")
    return f"<div class='scroll'><table class='outcome'>{head}{''.join(body)}</table></div>"
