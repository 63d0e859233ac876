"""Headless Chromium driven over the Chrome DevTools Protocol (a small client on
websocket-client), to open a report page the way a person would and see what it did:
console errors and uncaught exceptions, every network request, what each figure drew, how
long it took, and a full-page screenshot.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
import threading
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

#: What the page reports of each figure once drawn (run in the page).
FIGURES_JS = r"""
(() => {
  const plots = [...document.querySelectorAll("div.plotly-figure")].map(div => ({
    id: div.id,
    svg: div.querySelectorAll(".main-svg").length,
    traces: div.querySelectorAll(".cartesianlayer .trace").length,
    // marks: the trace paths that draw something (lines, fills, bars, markers)
    marks: [...div.querySelectorAll(".cartesianlayer .trace path")].filter(
      p => (p.getAttribute("d") || "").length > 8).length,
  }));
  const images = [...document.querySelectorAll("figure img")].map(img => ({
    src: img.getAttribute("src"), ok: img.complete && img.naturalWidth > 0, width: img.naturalWidth }));
  const videos = [...document.querySelectorAll("figure video")].map(v => ({
    src: v.getAttribute("src"), ready: v.readyState, width: v.videoWidth, error: v.error ? v.error.code : null }));
  // the animations the page plays: frames drawn on the canvas, or why not
  const scenes = [...document.querySelectorAll("canvas.scene")].map(c => ({
    id: c.id, drawn: c.dataset.drawn === "1", frames: Number(c.dataset.frames || 0), error: c.dataset.error || null,
    width: c.width, inked: (() => { const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
      const seen = new Set(); for (let i = 0; i < d.length; i += 4 * 97) seen.add(d[i] << 16 | d[i + 1] << 8 | d[i + 2]);
      return seen.size; })() }));
  return JSON.stringify({plots, images, videos, scenes, figures: document.querySelectorAll("figure").length,
                         drawn: document.body.dataset.figuresDrawn || null,
                         start: document.body.dataset.figuresStart || null,
                         drawError: document.body.dataset.figuresError || null,
                         interactive: !!window.Plotly});
})()
"""


#: What a reader sees first, and every file the page refers to (run in the page): the first
#: element of the body after the title and description, the verdict's place against every
#: section heading, figure and table, and every relative link (a, img, video, script).
LAYOUT_JS = r"""
(() => {
  const skip = el => ["H1", "STYLE", "SCRIPT"].includes(el.tagName) || el.matches("p.description");
  const first = [...document.body.children].find(el => !skip(el));
  const verdict = document.getElementById("verdict");
  const top = el => el.getBoundingClientRect().top + window.scrollY;
  const others = [...document.querySelectorAll("h2, figure, table")].map(top);
  const refs = [...document.querySelectorAll("a[href], img[src], video[src], script[src], link[href]")].map(
    el => el.getAttribute(el.hasAttribute("href") ? "href" : "src"));
  return JSON.stringify({
    first: first ? (first.id || first.tagName.toLowerCase()) : null,
    verdict: verdict ? verdict.innerText.trim() : null,
    verdictTop: verdict ? top(verdict) : null,
    verdictBottom: verdict ? top(verdict) + verdict.getBoundingClientRect().height : null,
    firstOther: others.length ? Math.min(...others) : null,
    refs: refs.filter(r => r && !/^(https?:|data:|#|mailto:|javascript:)/.test(r)),
  });
})()
"""


def chromium_binary() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


@dataclass
class PageVisit:
    url: str
    console_errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    figures: dict = field(default_factory=dict)
    layout: dict = field(default_factory=dict)  # LAYOUT_JS: what comes first, the relative links
    load_ms: float | None = None  # navigation start to the load event, in the page's clock
    drawn_ms: float | None = None  # navigation start to every figure drawn
    start_ms: float | None = None  # navigation start to plotly.js loaded (the figures start drawing)
    screenshot: Path | None = None


class Chromium:
    """One headless Chromium; :meth:`visit` opens a page in a fresh tab."""

    def __init__(self, binary: str | None = None, width: int = 1200, height: int = 900):
        import websocket  # websocket-client, the [test] extra

        self._websocket = websocket
        self.binary = binary or chromium_binary()
        if self.binary is None:
            raise FileNotFoundError("no chromium on PATH")
        self.width, self.height = width, height
        self._profile = tempfile.TemporaryDirectory(prefix="platoonlab-chromium-")
        args = [self.binary, "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--no-first-run", "--no-default-browser-check", "--disable-extensions", "--mute-audio",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--remote-debugging-port=0", "--remote-allow-origins=*", f"--user-data-dir={self._profile.name}",
                f"--window-size={width},{height}", "about:blank"]
        self.process = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.port = self._wait_for_port()

    def _wait_for_port(self, timeout: float = 60.0) -> int:
        deadline = time.monotonic() + timeout
        seen = []
        while time.monotonic() < deadline:
            line = self.process.stderr.readline()
            if not line:
                if self.process.poll() is not None:
                    break
                continue
            seen.append(line)
            match = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
            if match:
                # Keep reading its stderr: a full pipe would block the browser.
                threading.Thread(target=self._drain, daemon=True).start()
                return int(match.group(1))
        self.close()
        raise RuntimeError("chromium did not start: " + "".join(seen[-20:]))

    def _drain(self) -> None:
        try:
            for _ in self.process.stderr:
                pass
        except (OSError, ValueError):  # closed by close()
            pass

    def _http(self, path: str, method: str = "GET"):
        request = urllib.request.Request(f"http://127.0.0.1:{self.port}{path}", method=method)
        with urllib.request.urlopen(request, timeout=30) as response:
            return json.loads(response.read().decode())

    def visit(self, page: Path, screenshot: Path | None = None, timeout: float = 120.0,
              full_page: bool = True) -> PageVisit:
        """Open ``page`` (a file) in a new tab; wait until it loaded and its figures drew.
        ``full_page`` False: the screenshot is the first screen only (what a reader sees first)."""
        url = Path(page).resolve().as_uri()
        target = self._http("/json/new?about:blank", method="PUT")
        ws = self._websocket.create_connection(target["webSocketDebuggerUrl"], timeout=timeout, suppress_origin=True)
        visit = PageVisit(url)
        ids = iter(range(1, 1 << 30))
        loaded = False

        def handle(message: dict) -> None:
            nonlocal loaded
            method, params = message.get("method"), message.get("params", {})
            if method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
                visit.console_errors.append(" ".join(str(a.get("value", a.get("description", "")))
                                                     for a in params.get("args", [])))
            elif method == "Runtime.exceptionThrown":
                details = params.get("exceptionDetails", {})
                visit.console_errors.append(details.get("exception", {}).get("description") or details.get("text", ""))
            elif method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
                entry = params["entry"]
                visit.console_errors.append(f"{entry.get('source')}: {entry.get('text')} {entry.get('url', '')}")
            elif method == "Network.requestWillBeSent":
                visit.requests.append(params["request"]["url"])
            elif method == "Network.loadingFailed":
                visit.failed.append(f"{params.get('errorText')} ({params.get('requestId')})")
            elif method == "Page.loadEventFired":
                loaded = True

        def call(method: str, **params):
            call_id = next(ids)
            ws.send(json.dumps({"id": call_id, "method": method, "params": params}))
            while True:
                message = json.loads(ws.recv())
                if message.get("id") == call_id:
                    if "error" in message:
                        raise RuntimeError(f"{method}: {message['error']}")
                    return message.get("result", {})
                handle(message)

        def evaluate(expression: str):
            result = call("Runtime.evaluate", expression=expression, returnByValue=True)
            return result.get("result", {}).get("value")

        try:
            for domain in ("Runtime", "Log", "Network", "Page"):
                call(f"{domain}.enable")
            call("Emulation.setDeviceMetricsOverride", width=self.width, height=self.height, deviceScaleFactor=1,
                 mobile=False)
            call("Page.navigate", url=url)
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                state = evaluate("document.readyState + '|' + (document.body ? (document.body.dataset.figuresDrawn"
                                 " || document.body.dataset.figuresError || '') : '') + '|' + "
                                 "(document.querySelector('div.plotly-figure') ? 'plotly' : 'static')")
                ready, drawn, kind = (state or "||").split("|")
                if loaded and ready == "complete" and (drawn or kind == "static"):
                    break
                time.sleep(0.05)
            time.sleep(0.3)  # late events (a video's metadata, a console message)
            visit.figures = json.loads(evaluate(FIGURES_JS))
            visit.layout = json.loads(evaluate(LAYOUT_JS))
            timing = json.loads(evaluate("JSON.stringify(performance.getEntriesByType('navigation')[0])") or "{}")
            visit.load_ms = timing.get("loadEventEnd")
            visit.drawn_ms = float(visit.figures["drawn"]) if visit.figures.get("drawn") else None
            visit.start_ms = float(visit.figures["start"]) if visit.figures.get("start") else None
            if screenshot is not None and not full_page:
                import base64

                shot = call("Page.captureScreenshot", format="png")
                screenshot.parent.mkdir(parents=True, exist_ok=True)
                screenshot.write_bytes(base64.b64decode(shot["data"]))
                visit.screenshot = screenshot
            elif screenshot is not None:
                metrics = call("Page.getLayoutMetrics")
                height = int(min(metrics["cssContentSize"]["height"], 16000))
                call("Emulation.setDeviceMetricsOverride", width=self.width, height=height, deviceScaleFactor=1,
                     mobile=False)
                time.sleep(0.5)  # plotly's responsive relayout
                shot = call("Page.captureScreenshot", format="png", captureBeyondViewport=True)
                import base64

                screenshot.parent.mkdir(parents=True, exist_ok=True)
                screenshot.write_bytes(base64.b64decode(shot["data"]))
                visit.screenshot = screenshot
            for _ in range(3):  # drain what is already queued
                ws.settimeout(0.2)
                try:
                    handle(json.loads(ws.recv()))
                except Exception:
                    break
        finally:
            ws.close()
            try:
                self._http(f"/json/close/{target['id']}")
            except Exception:
                pass
        return visit

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process.stderr:
            self.process.stderr.close()
        self._profile.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def missing_files(visit: PageVisit, folder: Path) -> list[str]:
    """The relative links of the page (LAYOUT_JS) that name no file under ``folder``."""
    from urllib.parse import unquote, urlparse

    root = Path(folder)
    return [ref for ref in visit.layout.get("refs", [])
            if not (root / unquote(urlparse(ref).path)).exists()]


def outside(visit: PageVisit, folder: Path) -> list[str]:
    """The requests of ``visit`` that leave ``folder`` (anything but file:// under it or data:)."""
    root = Path(folder).resolve().as_uri() + "/"
    return [u for u in visit.requests if not (u.startswith(root) or u.startswith("data:"))]


def artifact_dir() -> Path:
    """Where screenshots are kept: $PLATOONLAB_TEST_ARTIFACTS, else test-artifacts/ at the
    repository's root (ignored by git)."""
    env = os.environ.get("PLATOONLAB_TEST_ARTIFACTS")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "test-artifacts"
