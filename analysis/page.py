"""HTML building blocks of the report: tables, column glossaries, docstrings as prose, the style sheet.

Tables show numbers to 4 significant digits (the CSV/JSON beside the report hold full precision), NaN as
"–" and infinities as "∞". Columns with one value in the whole report (e.g. a single scenario) are left
out of the tables and named above them instead; optional count or interval columns that are NaN or zero
in every row of a table (e.g. the Wilson interval of a non-binary measure) are left out of that table.
"""

from __future__ import annotations

import html
import math
import re
from collections.abc import Mapping, Sequence

import pandas as pd

from .measures import TTC_CAP_S

_NO_WRAP_CHARS = 24  # text cells up to this length (planner names, configs) never wrap
STYLE = """
body { font-family: sans-serif; margin: 2em; max-width: 110em; line-height: 1.35; }
nav a { margin-right: 1em; }
.scroll { overflow-x: auto; max-width: 100%; margin-bottom: 1.5em; }
table { border-collapse: collapse; font-size: 0.8em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.4em; text-align: right; }
th { background: #eee; } td.text { text-align: left; white-space: nowrap; }
td.long { white-space: normal; min-width: 11em; }
img { max-width: 100%; height: auto; display: block; margin-bottom: 0.3em; }
figure { margin: 0 0 1.5em 0; } figcaption { max-width: 60em; font-size: 0.9em; color: #333; }
.scope { color: #333; }
.answer { border: 2px solid #4a7; background: #f4fbf6; padding: 0.2em 1em; margin: 0.5em 0 1em 0; }
.answer h3 { margin: 0.5em 0 0.2em 0; font-size: 1.05em; } .answer ul { margin: 0.2em 0; }
table.outcome td { vertical-align: top; } table.outcome tr.baseline td { background: #f3f3f3; }
table.outcome tr.first td { border-top: 2px solid #888; }
.cmp { font-size: 0.85em; color: #444; white-space: nowrap; }
.legend { font-size: 0.9em; max-width: 70em; }
details { margin: 0.5em 0; } summary { cursor: pointer; font-weight: bold; }
li { margin-bottom: 0.4em; }
dl.glossary { font-size: 0.85em; columns: 2; column-gap: 3em; }
dl.glossary div { break-inside: avoid; }
dl.glossary dt { font-family: monospace; font-weight: bold; } dl.glossary dd { margin: 0 0 0.3em 1.5em; }
.method { max-width: 60em; border-left: 3px solid #ddd; padding-left: 1em; margin-bottom: 1em; }
"""

CELL_GLOSSARY: dict[str, str] = {
    "n_runs / n_failed": "runs planned in the cell / runs that failed (excluded)",
    "n": "values used: ok runs minus missing and infinite values",
    "n_capped": f"minimum TTC values ≥ {TTC_CAP_S:g} s (no conflict included) counted as {TTC_CAP_S:g} s",
    "n_infinite / n_missing": "values left out because infinite / not applicable (NaN)",
    "mean, sd, median": "of the n values, in the unit of the measure",
    "ci_t_low, ci_t_high": "95% t confidence interval of the mean (may leave the range of a bounded measure)",
    "ci_bca_low, ci_bca_high": "95% BCa bootstrap interval of the mean (method in bca_method)",
    "ci_wilson_low, ci_wilson_high": "95% Wilson score interval, for shares of runs (0/1 values) only",
}
PAIRED_GLOSSARY: dict[str, str] = {
    "n_pairs": "seeds with a usable value for both the planner and the baseline",
    "n_unmatched / n_dropped": "seeds with an ok run on one side only / pairs with an unusable value",
    "mean_diff": "mean of planner − baseline over the pairs, in the unit of the measure",
    "ci_low, ci_high": "95% paired t confidence interval of mean_diff",
    "p_t, p_wilcoxon": "two-sided paired t and Wilcoxon signed-rank p-values",
    "…_holm, …_bh": "the same after Holm (family-wise) and Benjamini-Hochberg (false discovery) correction",
    "d_z": "mean_diff / SD of the differences (±∞: the same non-zero difference in every seed)",
    "rank_biserial": "matched-pairs rank-biserial correlation, +1: planner larger in every pair",
}
ADEQUACY_GLOSSARY: dict[str, str] = {
    "half_width": "half-width of the cell's 95% t interval now, in the unit of the measure",
    "target": "the half-width aimed at (absolute, same unit)",
    "seeds_needed": "seeds for a half-width at or below the target, taking the cell's SD as the true SD",
}


def cell_text(value: object) -> tuple[str, bool]:
    """(HTML text, is text rather than a number) of one table value."""
    if hasattr(value, "item"):
        value = value.item()  # type: ignore[union-attr]
    if isinstance(value, float):
        if math.isnan(value):
            return "–", False
        return (f"{value:.4g}" if math.isfinite(value) else ("∞" if value > 0 else "−∞")), False
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value), False
    return html.escape(str(value)), True


def empty_columns(frame: pd.DataFrame, candidates: Sequence[str]) -> list[str]:
    """Those of ``candidates`` that are NaN or zero in every row of ``frame`` (none if it has no rows)."""
    if frame.empty:
        return []
    return [column for column in candidates if column in frame.columns and bool((frame[column].fillna(0) == 0).all())]


def shown_columns(columns: Sequence[str], *left_out: Sequence[str]) -> list[str]:
    """``columns`` without any of the ``left_out`` ones, in order."""
    dropped = {column for group in left_out for column in group}
    return [column for column in columns if column not in dropped]


def html_table(frame: pd.DataFrame, columns: Sequence[str]) -> str:
    """An HTML table of ``columns`` of ``frame`` in a horizontally scrolling box."""
    if frame.empty:
        return "<p>(none)</p>"
    head = "".join(f"<th>{html.escape(column)}</th>" for column in columns)
    body = []
    for row in frame[list(columns)].itertuples(index=False):
        cells = []
        for value in row:
            text, is_text = cell_text(value)
            if not is_text:
                cells.append(f"<td>{text}</td>")
            else:  # names stay on one line; longer text (notes, methods) may wrap
                cells.append(f'<td class="text{" long" if len(text) > _NO_WRAP_CHARS else ""}">{text}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<div class='scroll'><table><tr>{head}</tr>{''.join(body)}</table></div>"


def glossary(entries: Mapping[str, str]) -> str:
    """A definition list of column names and their meaning (each term kept with its definition)."""
    items = "".join(f"<div><dt>{html.escape(term)}</dt><dd>{html.escape(text)}</dd></div>"
                    for term, text in entries.items())
    return f"<dl class='glossary'>{items}</dl>"


_MARKUP = (
    (re.compile(r":(?:func|mod|class|data|attr):`~?([^`]+)`"), r"\1"),
    (re.compile(r"``([^`]+)``"), r"\1"),
    (re.compile(r"\*\*([^*]+)\*\*"), r"\1"),
)


def plain(text: str) -> str:
    """A docstring without its reStructuredText markup (roles, literals, bold)."""
    for pattern, replacement in _MARKUP:
        text = pattern.sub(replacement, text)
    return text


def prose_html(text: str) -> str:
    """A docstring as HTML: blank-line separated paragraphs, ``* `` bullet lists, wrapped lines joined."""
    blocks: list[str] = []
    for block in re.split(r"\n\s*\n", plain(text).strip()):
        lines = [line.strip() for line in block.splitlines() if line.strip()]
        if not lines:
            continue
        if lines[0].startswith(("* ", "- ")) or re.match(r"\d+\. ", lines[0]):
            items: list[str] = []
            for line in lines:
                if line.startswith(("* ", "- ")) or re.match(r"\d+\. ", line):
                    items.append(re.sub(r"^(\* |- |\d+\. )", "", line))
                else:
                    items[-1] += " " + line
            tag = "ol" if re.match(r"\d+\. ", lines[0]) else "ul"
            blocks.append(f"<{tag}>" + "".join(f"<li>{html.escape(item)}</li>" for item in items) + f"</{tag}>")
        else:
            blocks.append(f"<p>{html.escape(' '.join(lines))}</p>")
    return f"<div class='method'>{''.join(blocks)}</div>"
