"""Render a report in headless Chromium and say what a reader would see: screenshot, console, figures.

Chromium is driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``: commands are read
from file descriptor 3 and answers written to descriptor 4, one JSON message per NUL-terminated chunk),
so no websocket client or other Python dependency is needed. One render:

1. opens the page at a viewport ``width`` [CSS px] wide (device scale factor 1, so 1 CSS px = 1 image
   pixel), waits for the load event;
2. records every console message, uncaught exception and browser log entry of level warning or error
   (a failed resource load, a blocked URL) as a :class:`BrowserMessage`;
3. measures every ``<img>``: decoded (natural) size and rendered width [CSS px];
4. opens every ``<details>`` and measures the box of every line of text (a ``Range`` over each text
   node): a :class:`TextOverflow` for each that reaches beyond the viewport or, inside a horizontally
   scrolling box (``.scroll``), beyond that box (text a reader has to scroll to), the page's width and
   the boxes of the elements matching ``selectors``;
5. closes the ``<details>`` again and captures the whole page (``captureBeyondViewport``) as PNG, at most
   ``max_height`` px tall.

Chromium is the Debian package (``apt-get install -y chromium``, binary ``/usr/bin/chromium``).
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import re
import select
import signal
import struct
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
APT_COMMAND = "apt-get install -y chromium"
DEFAULT_WIDTH_PX = 1400  # [CSS px] viewport width of the render
DEFAULT_MAX_HEIGHT_PX = 32000  # [px] tallest screenshot (a 1400 x 32000 RGBA capture is ~180 MB in memory)
_FIRST_FREE_FD = 10  # pipe ends are parked at or above this descriptor before the shell maps them to 3 and 4
_MEASURE_IMAGES = """JSON.stringify({
  height: document.documentElement.scrollHeight,
  images: Array.from(document.images).map(i => ({
    alt: i.alt, complete: i.complete, natural_width: i.naturalWidth, natural_height: i.naturalHeight,
    left: i.getBoundingClientRect().left + window.scrollX, top: i.getBoundingClientRect().top + window.scrollY,
    rendered_width: i.getBoundingClientRect().width, rendered_height: i.getBoundingClientRect().height}))
})"""


_MEASURE_TEXT = """(() => {
  const details = Array.from(document.querySelectorAll('details'));
  const closed = details.filter(d => !d.open);
  closed.forEach(d => { d.open = true; });
  const width = document.documentElement.clientWidth;
  const found = [];
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  while (walker.nextNode()) {
    const node = walker.currentNode;
    if (!node.textContent.trim() || !node.parentElement) continue;
    const scroller = node.parentElement.closest('.scroll');
    const limits = scroller ? scroller.getBoundingClientRect() : {left: 0, right: width};
    const range = document.createRange();
    range.selectNodeContents(node);
    for (const box of Array.from(range.getClientRects())) {
      if (box.width === 0) continue;
      if (box.left < limits.left - 1 || box.right > limits.right + 1) {
        const section = node.parentElement.closest('details') ? 'details' : 'page';
        found.push({text: node.textContent.trim().slice(0, 80), left: box.left, right: box.right,
                    limit: limits.right, in_scroll_box: !!scroller, in_details: section === 'details'});
        break;
      }
    }
  }
  const pageWidth = document.documentElement.scrollWidth;
  closed.forEach(d => { d.open = false; });
  const boxes = {};
  for (const selector of SELECTORS) {
    boxes[selector] = Array.from(document.querySelectorAll(selector)).map(e => {
      const r = e.getBoundingClientRect();
      return {left: r.left + window.scrollX, top: r.top + window.scrollY, width: r.width, height: r.height,
              text: e.innerText};
    });
  }
  return JSON.stringify({overflow: found, page_width: pageWidth, boxes: boxes});
})()"""


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_DATA_URI = re.compile(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"')


def png_size(data: bytes) -> tuple[int, int]:
    """(width, height) [px] from a PNG's header (IHDR chunk); raises ValueError if it is not a PNG."""
    if len(data) < 24 or not data.startswith(_PNG_SIGNATURE) or data[12:16] != b"IHDR":
        raise ValueError("not a PNG image")
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)


def embedded_png_sizes(page_html: str) -> list[tuple[int, int]]:
    """Sizes of the PNG images embedded as ``data:image/png;base64`` sources, in page order."""
    return [png_size(base64.b64decode(encoded, validate=True)) for encoded in _DATA_URI.findall(page_html)]


class BrowserError(RuntimeError):
    """Chromium is missing, did not start, or did not answer in time."""


@dataclass(frozen=True)
class BrowserMessage:
    """One console message, uncaught exception or browser log entry of the page."""

    source: str  # "console", "exception" or "log"
    level: str  # e.g. "error", "warning"
    text: str


@dataclass(frozen=True)
class RenderedImage:
    """One ``<img>`` of the page: decoded size [image px], position on the page and rendered size [CSS px]."""

    alt: str
    complete: bool
    natural_width: int
    natural_height: int
    left: float
    top: float
    rendered_width: float
    rendered_height: float


@dataclass(frozen=True)
class TextOverflow:
    """A line of text beyond the viewport or beyond its scrolling box (positions [CSS px])."""

    text: str
    left: float
    right: float
    limit: float  # right edge of the viewport or of the scrolling box
    in_scroll_box: bool
    in_details: bool  # inside a <details> (collapsed until the reader opens it)


@dataclass(frozen=True)
class Render:
    """What the browser showed: the screenshot (PNG bytes), page height and width [CSS px] (``page_width`` >
    ``width``: the page scrolls sideways), images, texts beyond their box, and messages."""

    screenshot_png: bytes
    page_height: int
    width: int
    images: tuple[RenderedImage, ...]
    messages: tuple[BrowserMessage, ...]
    overflow: tuple[TextOverflow, ...] = ()
    page_width: int = 0
    boxes: dict[str, list[dict]] | None = None
    """Per CSS selector asked for: every matching element's box on the page [CSS px] and its text."""

    @property
    def problems(self) -> tuple[BrowserMessage, ...]:
        """Messages of level warning or error (what a broken page produces)."""
        return tuple(message for message in self.messages if message.level in ("error", "warning"))


class _Pipe:
    """The DevTools protocol over Chromium's debugging pipe; collects events while waiting for answers."""

    def __init__(self, to_browser: int, from_browser: int, timeout_s: float) -> None:
        self._to_browser = to_browser
        self._from_browser = from_browser
        self._timeout_s = timeout_s
        self._buffer = b""
        self._next_id = 0
        self.events: list[dict] = []

    def _read_message(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise BrowserError(f"Chromium did not answer within {self._timeout_s:g} s")
            ready, _, _ = select.select([self._from_browser], [], [], remaining)
            if ready:
                chunk = os.read(self._from_browser, 1 << 20)
                if not chunk:
                    raise BrowserError("Chromium closed the debugging pipe (it crashed or could not start)")
                self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method: str, session: str | None = None, **params: object) -> dict:
        """Send one command and return its result; raises :class:`BrowserError` on a protocol error."""
        self._next_id += 1
        command: dict[str, object] = {"id": self._next_id, "method": method, "params": params}
        if session:
            command["sessionId"] = session
        os.write(self._to_browser, json.dumps(command).encode() + b"\0")
        deadline = time.monotonic() + self._timeout_s
        while True:
            message = self._read_message(deadline)
            if message.get("id") == self._next_id:
                if "error" in message:
                    raise BrowserError(f"{method}: {message['error'].get('message', message['error'])}")
                return message.get("result", {})
            self.events.append(message)

    def wait_for(self, method: str, after: int = 0) -> dict:
        """Return the first event named ``method`` from ``events[after:]`` or arriving within the timeout."""
        for event in self.events[after:]:
            if event.get("method") == method:
                return event
        deadline = time.monotonic() + self._timeout_s
        while True:
            message = self._read_message(deadline)
            self.events.append(message)
            if message.get("method") == method:
                return message


def _messages(events: list[dict]) -> tuple[BrowserMessage, ...]:
    found: list[BrowserMessage] = []
    for event in events:
        method, params = event.get("method"), event.get("params", {})
        if method == "Runtime.consoleAPICalled":
            text = " ".join(str(arg.get("value", arg.get("description", ""))) for arg in params.get("args", []))
            level = {"warning": "warning", "error": "error", "assert": "error"}.get(params.get("type", ""), "info")
            found.append(BrowserMessage("console", level, text))
        elif method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            text = details.get("exception", {}).get("description") or details.get("text", "")
            found.append(BrowserMessage("exception", "error", text))
        elif method == "Log.entryAdded":
            entry = params.get("entry", {})
            found.append(BrowserMessage("log", entry.get("level", "info"), f"{entry.get('text', '')} {entry.get('url', '')}".strip()))
    return tuple(found)


def _log_tail(log: Path, lines: int = 5) -> str:
    """The last lines of Chromium's stderr, without its harmless complaints about a missing D-Bus."""
    if not log.exists():
        return ""
    kept = [line for line in log.read_text(errors="replace").splitlines() if "dbus" not in line.lower()]
    return " | ".join(kept[-lines:])


def _launch(profile: str, log: Path) -> tuple[subprocess.Popen, int, int]:
    """Start Chromium with its debugging pipe on descriptors 3 (commands in) and 4 (answers out)."""
    commands_read, commands_write = os.pipe()
    answers_read, answers_write = os.pipe()
    child_in = fcntl.fcntl(commands_read, fcntl.F_DUPFD, _FIRST_FREE_FD)
    child_out = fcntl.fcntl(answers_write, fcntl.F_DUPFD, _FIRST_FREE_FD)
    for descriptor in (commands_read, answers_write):
        os.close(descriptor)
    arguments = [
        "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
        "--no-default-browser-check", "--disable-extensions", "--mute-audio", "--remote-debugging-pipe",
        f"--user-data-dir={profile}", "about:blank",
    ]
    # bash (dash takes single-digit descriptors only) maps the parked descriptors (>= 10, so neither mapping
    # clobbers the other) onto 3 and 4 and execs Chromium.
    script = f'exec "$0" "$@" 3<&{child_in} 4>&{child_out} {child_in}<&- {child_out}>&-'
    with log.open("wb") as stderr_file:
        process = subprocess.Popen(
            ["/bin/bash", "-c", script, str(CHROMIUM), *arguments], pass_fds=(child_in, child_out),
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=stderr_file, start_new_session=True,
        )
    os.close(child_in)
    os.close(child_out)
    return process, commands_write, answers_read


def render_page(
    html_path: str | Path,
    width: int = DEFAULT_WIDTH_PX,
    max_height: int = DEFAULT_MAX_HEIGHT_PX,
    timeout_s: float = 60.0,
    selectors: tuple[str, ...] = (),
) -> Render:
    """Render ``html_path`` in headless Chromium (see module docstring); raises :class:`BrowserError`."""
    if not CHROMIUM.exists():
        raise BrowserError(f"{CHROMIUM} not found; install it with: {APT_COMMAND}")
    page = Path(html_path).resolve()
    if not page.is_file():
        raise BrowserError(f"{page}: no such file")
    with tempfile.TemporaryDirectory(prefix="cosim-chromium-") as profile:
        log = Path(profile) / "chromium-stderr.log"
        process, to_browser, from_browser = _launch(profile, log)
        pipe = _Pipe(to_browser, from_browser, timeout_s)
        try:
            target = pipe.call("Target.createTarget", url="about:blank")["targetId"]
            session = pipe.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
            for domain in ("Page", "Runtime", "Log"):
                pipe.call(f"{domain}.enable", session)
            pipe.call("Emulation.setDeviceMetricsOverride", session, width=width, height=900,
                      deviceScaleFactor=1, mobile=False)
            before_navigation = len(pipe.events)  # a late load event of about:blank must not count
            navigation = pipe.call("Page.navigate", session, url=page.as_uri())
            if navigation.get("errorText"):
                raise BrowserError(f"{page}: {navigation['errorText']}")
            pipe.wait_for("Page.loadEventFired", after=before_navigation)
            measured = json.loads(pipe.call("Runtime.evaluate", session, expression=_MEASURE_IMAGES,
                                            returnByValue=True)["result"]["value"])
            expression = _MEASURE_TEXT.replace("SELECTORS", json.dumps(list(selectors)))
            text = json.loads(pipe.call("Runtime.evaluate", session, expression=expression,
                                        returnByValue=True)["result"]["value"])
            height = int(min(measured["height"], max_height))
            shot = pipe.call("Page.captureScreenshot", session, format="png", captureBeyondViewport=True,
                             clip={"x": 0, "y": 0, "width": width, "height": height, "scale": 1})
            pipe.call("Runtime.evaluate", session, expression="0")  # flush events queued during the capture
            try:
                pipe.call("Browser.close")
            except BrowserError:
                pass  # the browser may close the pipe before it answers
        except BrowserError as error:
            raise BrowserError(f"{error}; Chromium's stderr ends: {_log_tail(log)}") from None
        finally:
            for descriptor in (to_browser, from_browser):
                os.close(descriptor)
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)  # the group of the browser started above, renderers included
                process.wait()
    images = tuple(RenderedImage(**image) for image in measured["images"])
    overflow = tuple(TextOverflow(**item) for item in text["overflow"])
    return Render(base64.b64decode(shot["data"]), int(measured["height"]), width, images, _messages(pipe.events),
                  overflow, int(text["page_width"]), text["boxes"])
