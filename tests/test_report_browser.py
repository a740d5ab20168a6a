"""The report in a real headless browser (Debian's Chromium), for three result sets: the main job's grid
(4 planners x 3 densities x 5 seeds, one failed run), a single density with 2 seeds, and an ablation
study with configs. Per set: no console error; no text beyond the viewport, and none hidden in a
scrolling box of the outcome summary or the failures table; every figure at least 600 CSS px wide, inside
the window, decoded at twice its shown size and on screen as drawn; the answer box within the first
screen. That no figure text leaves its figure or runs into a title is checked on matplotlib's drawn text
boxes for the same three sets in tests/test_analysis_figures.py (it needs no browser).

Skips only where /usr/bin/chromium is absent (install: apt-get install -y chromium).
"""

from __future__ import annotations

import base64
import io
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from analysis import figures
from analysis.browser import APT_COMMAND, CHROMIUM, Render, embedded_png_sizes, render_page
from analysis.report import build_report
from analysis.stats import SummaryOptions
from analysis.synthetic import report_result_sets, write_results

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason=f"{CHROMIUM} not installed ({APT_COMMAND})")

WIDTH_PX = 1400  # [CSS px] viewport of a normal desktop window
FIRST_SCREEN_PX = 900  # [CSS px] height of the first screen
MIN_FIGURE_WIDTH_PX = 600  # [CSS px] narrowest figure that stays readable at normal size
BLANK_GREY_SD = 5.0  # [grey levels] a region with less spread than this shows nothing
SCALE = figures.DPI / figures.CSS_PX_PER_IN  # image pixels per CSS pixel
RESULT_SETS: dict[str, pd.DataFrame] = report_result_sets()


@pytest.fixture(scope="module", params=sorted(RESULT_SETS))
def rendered(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path, Render]:
    root = tmp_path_factory.mktemp(request.param)
    results = write_results(root / "results", RESULT_SETS[request.param])
    html_path = build_report(results, root / "report" / "report.html", "quintic", options=SummaryOptions(n_resamples=199))
    return request.param, html_path, render_page(html_path, width=WIDTH_PX, selectors=(".answer", "table.outcome"))


def _grey(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=np.float32)


def test_no_console_errors(rendered: tuple[str, Path, Render]) -> None:
    _, _, render = rendered
    assert render.problems == (), [f"{m.source} {m.level}: {m.text}" for m in render.problems]


def test_no_text_beyond_the_window_or_hidden_in_the_summary(rendered: tuple[str, Path, Render]) -> None:
    name, _, render = rendered
    assert render.page_width <= WIDTH_PX, f"{name}: the page scrolls sideways ({render.page_width} px)"
    outside = [o for o in render.overflow if not o.in_scroll_box]
    assert outside == [], f"{name}: text beyond the window: {outside[:3]}"
    hidden = [o for o in render.overflow if o.in_scroll_box and not o.in_details]
    assert hidden == [], f"{name}: summary text one has to scroll to: {hidden[:3]}"
    assert render.boxes is not None and render.boxes["table.outcome"], name
    for table in render.boxes["table.outcome"]:
        assert table["left"] + table["width"] <= WIDTH_PX, name


def test_every_figure_is_wide_sharp_and_inside_the_window(rendered: tuple[str, Path, Render]) -> None:
    name, html_path, render = rendered
    embedded = embedded_png_sizes(html_path.read_text(encoding="utf-8"))
    assert len(embedded) == len(render.images) >= 7, name  # 6 per scenario + the example traces
    for (width, height), image in zip(embedded, render.images):
        assert image.complete and (image.natural_width, image.natural_height) == (width, height), image.alt
        assert image.rendered_width == pytest.approx(width / SCALE, abs=1), image.alt
        assert image.rendered_height == pytest.approx(height / SCALE, abs=1), image.alt
        assert image.rendered_width >= MIN_FIGURE_WIDTH_PX, f"{name}: {image.alt}"
        assert image.left + image.rendered_width <= WIDTH_PX, f"{name}: {image.alt} is cut off at the right edge"


def test_screenshot_shows_the_whole_page_and_the_figures(rendered: tuple[str, Path, Render]) -> None:
    name, html_path, render = rendered
    shot = _grey(render.screenshot_png)
    assert shot.shape == (render.page_height, WIDTH_PX)
    assert shot.std() > BLANK_GREY_SD
    for top in range(0, shot.shape[0] - FIRST_SCREEN_PX, FIRST_SCREEN_PX):
        assert shot[top:top + FIRST_SCREEN_PX].std() > 1.0, f"{name}: blank band at y = {top} px"
    sources = re.findall(r'src="data:image/png;base64,([^"]+)"', html_path.read_text(encoding="utf-8"))
    for encoded, image in zip(sources, render.images):
        drawn = Image.open(io.BytesIO(base64.b64decode(encoded))).convert("L")
        size = (round(image.rendered_width), round(image.rendered_height))
        figure = np.asarray(drawn.resize(size, Image.Resampling.BOX), dtype=np.float32)
        top, left = round(image.top), round(image.left)
        on_screen = shot[top:top + size[1], left:left + size[0]]
        assert on_screen.shape == figure.shape, image.alt
        assert figure.std() > BLANK_GREY_SD, f"{image.alt} is blank"
        assert np.abs(on_screen - figure).mean() < 4.0, image.alt  # the browser's downscaling differs slightly


def test_the_answer_is_on_the_first_screen(rendered: tuple[str, Path, Render]) -> None:
    name, _, render = rendered
    assert render.boxes is not None
    (answer,) = render.boxes[".answer"]
    first = answer["text"]
    assert answer["top"] + min(answer["height"], 400) <= FIRST_SCREEN_PX, name
    for text in ("Mission success. Most often: ", "Conflicts (safety). Fewest: ", "runs with TTC below 3 s",
                 "Efficiency. Least time lost: ", "How sure: ", "95% CI"):
        assert text in first, (name, text)
    assert ("significant after correction" in first) or ("the data cannot tell" in first) or ("no difference" in first)


def test_the_checks_can_fail(tmp_path: Path) -> None:
    page = tmp_path / "wide.html"
    page.write_text(
        "<!DOCTYPE html><html><head><meta charset='utf-8'></head><body>"
        f"<p style='white-space: nowrap'>{'far too wide a line of text ' * 20}</p>"
        f"<div class='scroll' style='overflow-x: auto'><table><tr><td style='white-space: nowrap'>{'cell ' * 400}"
        "</td></tr></table></div></body></html>", encoding="utf-8")
    render = render_page(page, width=WIDTH_PX)
    assert render.page_width > WIDTH_PX
    assert any(not o.in_scroll_box for o in render.overflow) and any(o.in_scroll_box for o in render.overflow)


def test_a_broken_page_is_caught(tmp_path: Path) -> None:
    page = tmp_path / "broken.html"
    page.write_text(
        "<!DOCTYPE html><html><head><meta charset='utf-8'></head><body><p>text</p>"
        "<img alt='missing' src='nowhere.png'><img alt='corrupt' src='data:image/png;base64,iVBORw0KGgoAAAA='>"
        "<script>console.error('planted error'); undefinedFunction();</script></body></html>",
        encoding="utf-8",
    )
    render = render_page(page)
    texts = " ".join(message.text for message in render.problems)
    assert "planted error" in texts and "undefinedFunction" in texts
    assert any("nowhere.png" in message.text for message in render.problems)
    assert [image.natural_width for image in render.images] == [0, 0]
