"""Whether a figure's text fits: every drawn text inside the figure, no title or axis label on another text.

Boxes are matplotlib's window extents of the texts it draws (tick labels only for ticks inside the view
limits), so the check sees what the PNG shows.
"""

from __future__ import annotations

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text


def text_problems(figure: Figure, dpi: int = 200, tolerance_px: float = 1.0) -> list[str]:
    """Texts of ``figure`` that leave it, or titles/axis labels that overlap another text (empty if none).

    Draws the figure at ``dpi`` (the report's :data:`analysis.figures.DPI`) and compares every visible, non-empty text's window extent with the figure.
    """
    canvas = FigureCanvasAgg(figure)
    figure.set_dpi(dpi)
    canvas.draw()
    renderer = canvas.get_renderer()
    width, height = figure.bbox.width, figure.bbox.height
    boxes = [(t, t.get_window_extent(renderer)) for t in _drawn_texts(figure)]
    problems = []
    for text, box in boxes:
        if box.x0 < -tolerance_px or box.y0 < -tolerance_px or box.x1 > width + tolerance_px or box.y1 > height + tolerance_px:
            problems.append(f"{text.get_text()!r} leaves the figure ({box.x0:.0f}..{box.x1:.0f} x {box.y0:.0f}..{box.y1:.0f} "
                            f"of {width:.0f} x {height:.0f} px)")
    headings = {id(t) for t in _headings(figure)}
    for index, (text, box) in enumerate(boxes):
        for other, other_box in boxes[index + 1:]:
            if (id(text) in headings or id(other) in headings) and box.overlaps(other_box):
                overlap_w = min(box.x1, other_box.x1) - max(box.x0, other_box.x0)
                overlap_h = min(box.y1, other_box.y1) - max(box.y0, other_box.y0)
                if overlap_w > tolerance_px and overlap_h > tolerance_px:
                    problems.append(f"{text.get_text()!r} overlaps {other.get_text()!r}")
    return problems


def _all_axes(figure: Figure) -> list[Axes]:
    """The figure's axes and their child axes (e.g. secondary y axes)."""
    found: list[Axes] = []
    for axis in figure.axes:
        found += [axis, *[child for child in axis.child_axes if isinstance(child, Axes)]]
    return found


def _drawn_texts(figure: Figure) -> list[Text]:
    """Visible non-empty texts that are drawn: tick labels only for ticks inside the view limits."""
    tick_labels: set[int] = set()
    drawn_ticks: list[Text] = []
    for axes in _all_axes(figure):
        for axis in (axes.xaxis, axes.yaxis):
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                tick_labels.update((id(tick.label1), id(tick.label2)))
            if axes.get_visible():
                for tick in axis._update_ticks():  # private API: the ticks matplotlib will draw
                    drawn_ticks += [label for label in (tick.label1, tick.label2) if label.get_visible()]
    others = [t for t in figure.findobj(Text) if id(t) not in tick_labels]
    return [t for t in others + drawn_ticks
            if t.get_visible() and t.get_text().strip() and (t.axes is None or t.axes.get_visible())]


def _headings(figure: Figure) -> list[Text]:
    found: list[Text] = [figure._suptitle] if figure._suptitle is not None else []  # private: the suptitle Text itself
    for axis in figure.axes:
        found += [axis.title, axis._left_title, axis._right_title, axis.xaxis.label, axis.yaxis.label]
    return found
