"""Screenshot a safety report in headless Chromium and say whether it rendered cleanly.

Usage: .venv/bin/python scripts/screenshot_report.py REPORT.html -o shot.png [--width 1400] [--max-height 32000]

Renders the page with :func:`analysis.browser.render_page` (Chromium from Debian: ``apt-get install -y
chromium``), writes the full-page PNG and prints the page size, every figure's decoded and rendered size
[px], every console/browser warning or error and every line of text beyond the window or hidden in a
sideways-scrolling box outside the collapsed detail tables. Exit code 0 when the page rendered cleanly: no
warning or error, every ``<img>`` decoded, no text beyond the window, and the screenshot is not blank
(grey-level standard deviation above ``BLANK_GREY_SD``); 1 otherwise; 2 for a missing file or browser.
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from analysis.browser import DEFAULT_MAX_HEIGHT_PX, DEFAULT_WIDTH_PX, BrowserError, render_page

BLANK_GREY_SD = 5.0  # [grey levels of 0..255] a screenshot with less spread than this is blank


def screenshot_grey_sd(png: bytes) -> float:
    """Standard deviation of the grey levels (0..255) of a PNG image."""
    return float(np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float).std())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("report", type=Path, help="the report's HTML file")
    parser.add_argument("-o", "--output", type=Path, required=True, help="PNG file to write")
    parser.add_argument("--width", type=int, default=DEFAULT_WIDTH_PX, help="viewport width [CSS px] (default 1400)")
    parser.add_argument("--max-height", type=int, default=DEFAULT_MAX_HEIGHT_PX,
                        help=f"tallest screenshot [px] (default {DEFAULT_MAX_HEIGHT_PX})")
    args = parser.parse_args(argv)
    try:
        render = render_page(args.report, width=args.width, max_height=args.max_height)
    except BrowserError as error:
        print(f"screenshot_report: error: {error}", file=sys.stderr)
        return 2
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_bytes(render.screenshot_png)
    grey_sd = screenshot_grey_sd(render.screenshot_png)
    shot_height = Image.open(io.BytesIO(render.screenshot_png)).size[1]
    print(f"{args.output}: {render.width} x {shot_height} px (page height {render.page_height} px), "
          f"grey-level SD {grey_sd:.1f}")
    for image in render.images:
        print(f"  figure {image.alt!r}: {image.natural_width} x {image.natural_height} px, rendered "
              f"{image.rendered_width:.0f} x {image.rendered_height:.0f} px")
    for message in render.messages:
        print(f"  {message.source} {message.level}: {message.text}")
    outside = [o for o in render.overflow if not o.in_scroll_box]
    hidden = [o for o in render.overflow if o.in_scroll_box and not o.in_details]
    for item in outside + hidden:
        where = "beyond the window" if not item.in_scroll_box else "hidden in a scrolling box"
        print(f"  text {where}: {item.text!r} ({item.left:.0f}..{item.right:.0f} px, limit {item.limit:.0f})")
    undecoded = [image.alt for image in render.images if not image.complete or image.natural_width == 0]
    clean = not render.problems and not undecoded and not outside and grey_sd > BLANK_GREY_SD
    print("clean render" if clean else
          f"NOT clean: {len(render.problems)} warning(s)/error(s), undecoded images {undecoded}, "
          f"{len(outside)} text(s) beyond the window, grey SD {grey_sd:.1f}")
    return 0 if clean else 1


if __name__ == "__main__":
    sys.exit(main())
