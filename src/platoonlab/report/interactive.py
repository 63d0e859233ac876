"""Interactive figures of ``report.html``: Plotly figure specifications built as plain data
(lists and dicts, no plotting library needed to build them), written to
``plots/figures.json`` with the PNGs, and drawn in the page by plotly.js.

Only the page needs Plotly (the ``[report]`` extra): its JavaScript bundle is written once
next to the page (``report_assets/plotly.min.js``), so the page loads nothing from the
network. Without Plotly the page shows the PNGs and says how to get the interactive ones.

Long time series are decimated for the page only (never in the Parquet files): per bucket
of consecutive samples the smallest and the largest value are kept, so every peak that a
figure at screen resolution could show is still there (:func:`decimate`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import math
from pathlib import Path

import numpy as np

#: Buckets per decimated trace: about twice this many points (min and max of each bucket).
PAGE_BUCKETS = 1000
SIGNIFICANT = 4  # digits kept per value in the page (the Parquet files keep them all)
FIGURES_FILE = "figures.json"  # under plots/
ASSET_DIR = "report_assets"
PLOTLY_JS = "plotly.min.js"
ATTACK_FILL = "rgba(214,39,40,0.10)"
#: Ten distinguishable colours (matplotlib's tab10, as the PNGs use).
TAB10 = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
         "#17becf")


# --------------------------------------------------------------------------- data


class PageGrid:
    """The time axis a figure's traces share in the page, and the decimation onto it.

    A series of at most ``2 * buckets + 2`` samples is kept whole. A longer one is cut into
    ``buckets`` buckets of consecutive samples; each bucket gives two points, at its first
    and middle instants, holding its smallest and largest value in the order they occur
    (the last sample is kept as well). Every extreme is thus in the page, displaced by at
    most half a bucket in time (under a pixel at the page's width), and all traces of a
    figure share one time axis, written once.
    """

    def __init__(self, t: np.ndarray, buckets: int = PAGE_BUCKETS):
        t = np.asarray(t, dtype=float)
        self.n = t.size
        if self.n <= 2 * buckets + 2:
            self.size = None
            self.x = t
            return
        self.size = -(-self.n // buckets)
        self.buckets = -(-self.n // self.size)
        starts = np.arange(self.buckets) * self.size
        mids = np.minimum(starts + self.size // 2, self.n - 1)
        self.x = np.r_[np.stack([t[starts], t[mids]], axis=1).ravel(), t[-1]]

    def _blocks(self, y: np.ndarray) -> np.ndarray:
        pad = self.buckets * self.size - self.n
        y = np.asarray(y, dtype=float)
        return (np.pad(y, (0, pad), mode="edge") if pad else y).reshape(self.buckets, self.size)

    def line(self, y: np.ndarray) -> np.ndarray:
        """``y`` (T,) on the grid: per bucket its min and max in time order (a NaN wins both: a gap)."""
        if self.size is None:
            return np.asarray(y, dtype=float)
        blocks = self._blocks(y)
        i_min, i_max = blocks.argmin(axis=1), blocks.argmax(axis=1)
        rows = np.arange(self.buckets)
        lo, hi = blocks[rows, i_min], blocks[rows, i_max]
        first = np.where(i_min <= i_max, lo, hi)
        second = np.where(i_min <= i_max, hi, lo)
        return np.r_[np.stack([first, second], axis=1).ravel(), float(np.asarray(y, dtype=float)[-1])]

    def band(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A band low..high (T,) on the grid, conservatively: per bucket its lowest low and
        highest high, held over the bucket (NaN ignored)."""
        if self.size is None:
            return np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        with np.errstate(invalid="ignore"):
            lo = np.fmin.reduce(self._blocks(low), axis=1)
            hi = np.fmax.reduce(self._blocks(high), axis=1)
        return (np.r_[np.repeat(lo, 2), float(np.asarray(low, dtype=float)[-1])],
                np.r_[np.repeat(hi, 2), float(np.asarray(high, dtype=float)[-1])])


def numbers(values, significant: int = SIGNIFICANT) -> list:
    """JSON-ready numbers, None (a gap) for NaN and ±inf, rounded to ``significant`` digits of
    the series' largest magnitude (not of each value: 1e-15 beside 0.5 is 0, and short)."""
    a = np.asarray(values, dtype=float).ravel()
    finite = np.isfinite(a)
    if not finite.any():
        return [None] * a.size
    top = float(np.abs(a[finite]).max())
    if top == 0.0:
        return [0.0 if ok else None for ok in finite.tolist()]
    exponent = math.floor(math.log10(top)) - (significant - 1)
    if exponent < -300:  # a subnormal scale: 10^-exponent is no float; such values print short as they are
        return [float(v) if ok else None for v, ok in zip(a.tolist(), finite.tolist())]
    with np.errstate(invalid="ignore"):
        steps = np.round(a / 10.0 ** exponent)
    if exponent >= 0:
        scale = 10 ** exponent
        if exponent > 14:  # beyond int64 (|q| <= 10^4): Python's integers
            return [int(q) * scale if ok else None for q, ok in zip(steps.tolist(), finite.tolist())]
        out = (np.where(finite, steps, 0.0).astype(np.int64) * scale).tolist()
    else:
        # q / 10^d: the shortest float that prints as the rounded value. Divided in numpy, as
        # Python's float / int does it (float(10^d) the divisor): the same IEEE quotients.
        with np.errstate(invalid="ignore"):
            out = (steps / float(10 ** -exponent)).tolist()
    if not finite.all():
        for i in np.flatnonzero(~finite).tolist():
            out[i] = None
    return out


def times(values) -> list:
    """Time stamps to the microsecond [s]."""
    return [round(v, 6) if math.isfinite(v) else None for v in np.asarray(values, dtype=float).ravel().tolist()]


def colours(n: int) -> list[str]:
    """Colour of index 0..n-1: tab10 up to ten, viridis beyond (as the PNGs)."""
    if n <= len(TAB10):
        return list(TAB10[:max(n, 1)])
    from .scene import scale_colours  # viridis written out: importing matplotlib took ~1 s of a 50-vehicle report

    return scale_colours("viridis", n)


def rgba(hex_colour: str, alpha: float) -> str:
    r, g, b = (int(hex_colour[i:i + 2], 16) for i in (1, 3, 5))
    return f"rgba({r},{g},{b},{alpha:g})"


def line(grid: PageGrid, y, name: str, colour: str, *, dash: str | None = None, width: float = 1.3,
         group: str | None = None, showlegend: bool = True, visible=True, unit: str = "", shape: str | None = None,
         yaxis: str | None = None) -> dict:
    """A line trace of ``y`` on the figure's shared time axis ``grid`` (decimated)."""
    trace = {"type": "scatter", "mode": "lines", "name": name, "xshared": True, "y": numbers(grid.line(y)),
             "line": {"color": colour, "width": width}, "showlegend": showlegend,
             "hovertemplate": f"{name}<br>t = %{{x:.2f}} s<br>%{{y:.4g}} {unit}<extra></extra>"}
    if dash:
        trace["line"]["dash"] = dash
    if shape:
        trace["line"]["shape"] = shape
    if group is not None:
        trace["legendgroup"] = group
    if visible is not True:
        trace["visible"] = visible
    if yaxis:
        trace["yaxis"] = yaxis
    return trace


def band(grid: PageGrid, low, high, name: str, colour: str, alpha: float = 0.25, group: str | None = None,
         showlegend: bool = False) -> list[dict]:
    """Two traces filling low..high (the upper one fills down to the lower one)."""
    lo, hi = grid.band(low, high)
    common = {"type": "scatter", "mode": "lines", "xshared": True, "line": {"width": 0, "color": colour},
              "hoverinfo": "skip", "legendgroup": group if group is not None else name}
    lower = {**common, "y": numbers(lo), "name": name, "showlegend": False}
    upper = {**common, "y": numbers(hi), "name": name, "fill": "tonexty", "fillcolor": rgba(colour, alpha),
             "showlegend": showlegend}
    return [lower, upper]


def windows_shapes(windows, label: bool = True) -> list[dict]:
    """Shaded attack windows [start, stop) over the whole height of the plot."""
    return [{"type": "rect", "xref": "x", "yref": "paper", "x0": float(a), "x1": float(b), "y0": 0, "y1": 1,
             "fillcolor": ATTACK_FILL, "line": {"width": 0}, "layer": "below"} for a, b in windows]


def hline_shapes(values, dash: str = "dot", colour: str = "#666") -> list[dict]:
    return [{"type": "line", "xref": "paper", "x0": 0, "x1": 1, "yref": "y", "y0": float(v), "y1": float(v),
             "line": {"color": colour, "width": 1, "dash": dash}} for v in values]


def layout(title: str, xtitle: str, ytitle: str, height: int = 430, shapes=(), **extra) -> dict:
    out = {"title": {"text": title, "font": {"size": 15}}, "height": height,
           "margin": {"l": 64, "r": 24, "t": 48, "b": 52},
           "xaxis": {"title": {"text": xtitle}, "zeroline": False, "showgrid": True, "gridcolor": "#eee"},
           "yaxis": {"title": {"text": ytitle}, "zeroline": False, "showgrid": True, "gridcolor": "#eee"},
           "legend": {"font": {"size": 11}}, "hovermode": "closest", "plot_bgcolor": "white",
           "paper_bgcolor": "white"}
    if shapes:
        out["shapes"] = list(shapes)
    out.update(extra)
    return out


def spec(name: str, caption: str, data: list, layout_: dict, png: str | None = None,
         grid: PageGrid | None = None) -> dict:
    """One figure of ``plots/figures.json``: its name, caption, PNG counterpart (for papers and
    for pages without Plotly), the Plotly traces and layout, and the time axis ``x`` that the
    traces marked ``xshared`` share (the page fills it in: see :func:`materialize`)."""
    out = {"name": name, "caption": caption, "png": png, "data": data, "layout": layout_}
    if grid is not None:
        out["x"] = times(grid.x)
    return out


def materialize(figure: dict) -> dict:
    """The figure as plotly.js takes it (what the page's script does): each trace marked
    ``xshared`` gets the shared time axis as its ``x``."""
    data = []
    for trace in figure["data"]:
        trace = dict(trace)
        if trace.pop("xshared", False):
            trace["x"] = figure["x"]
        data.append(trace)
    return {"data": data, "layout": figure["layout"]}


#: The figures.json this process wrote last: its path, file signature, figures and each
#: figure's JSON text. The page embeds those texts, and reading that file back returns those
#: figures: a 50-vehicle run's ~3.5 MB were otherwise decoded and encoded again (~0.4 s).
_written: tuple | None = None


def _signature(path: Path) -> tuple[int, int, int]:
    st = path.stat()
    return st.st_ino, st.st_mtime_ns, st.st_size


def write_figures(plots_dir: Path, figures: list[dict]) -> Path:
    """``plots/figures.json`` (deterministic: the same files give the same bytes), each figure
    encoded once (the bytes of encoding the whole document at once)."""
    global _written
    from .style import write_bytes_atomically

    texts = [json.dumps(f, separators=(",", ":"), allow_nan=False) for f in figures]
    text = '{"version":1,"figures":[' + ",".join(texts) + "]}"
    path = write_bytes_atomically(Path(plots_dir) / FIGURES_FILE, text.encode("utf-8"))
    _written = (path.resolve(), _signature(path), list(figures), texts)
    return path


def read_figures(run_dir: Path) -> list[dict]:
    """The figures of ``run_dir/plots/figures.json`` ([] when absent or unreadable); those this
    process has just written there, unchanged since, are returned as they are (not decoded)."""
    path = Path(run_dir) / "plots" / FIGURES_FILE
    if _written is not None:
        try:
            fresh = path.resolve() == _written[0] and _signature(path) == _written[1]
        except OSError:
            fresh = False
        if fresh:
            return [f for f in _written[2] if isinstance(f, dict) and "data" in f]
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    figures = doc.get("figures") if isinstance(doc, dict) else None
    return [f for f in figures if isinstance(f, dict) and "data" in f] if isinstance(figures, list) else []


def embed_figure(figure: dict) -> str:
    """``figure`` as JSON for the page's <script> element: the text write_figures wrote for
    this very object when it did, else encoded now (the same text either way)."""
    text = None
    if _written is not None:
        text = next((t for f, t in zip(_written[2], _written[3]) if f is figure), None)
    if text is None:
        text = json.dumps(figure, separators=(",", ":"), allow_nan=False)
    return text.replace("</", "<\\/")


# --------------------------------------------------------------------------- page


def plotly_available() -> bool:
    """Is the Plotly package (the [report] extra) installed? It carries plotly.js."""
    try:
        return importlib.util.find_spec("plotly") is not None
    except (ImportError, ValueError):
        return False


def write_plotly_asset(run_dir: Path) -> Path:
    """``run_dir/report_assets/plotly.min.js`` from the installed Plotly, written only when
    missing or different (the page loads it with a relative URL: offline)."""
    from plotly.offline import get_plotlyjs

    from .style import write_bytes_atomically

    data = get_plotlyjs().encode("utf-8")
    path = Path(run_dir) / ASSET_DIR / PLOTLY_JS
    if path.is_file() and path.stat().st_size == len(data) and \
            hashlib.sha256(path.read_bytes()).digest() == hashlib.sha256(data).digest():
        return path
    return write_bytes_atomically(path, data)


def embed_json(value) -> str:
    """JSON safe inside a <script> element (no '</' that would close it)."""
    return json.dumps(value, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


#: Draws every figure of the page once plotly.js has loaded; a figure that fails shows why.
DRAW_SCRIPT = """
(function () {
  var config = {responsive: true, displaylogo: false, scrollZoom: false,
                toImageButtonOptions: {format: "png", scale: 2}};
  var drawn = [];
  document.body.dataset.figuresStart = String(Math.round(performance.now()));  // plotly.js is loaded
  document.querySelectorAll("div.plotly-figure").forEach(function (div) {
    var spec = JSON.parse(document.getElementById(div.id + "-data").textContent);
    spec.data.forEach(function (trace) {  // the time axis the traces share, written once
      if (trace.xshared) { trace.x = spec.x; delete trace.xshared; }
    });
    drawn.push(Plotly.newPlot(div, spec.data, spec.layout, config));
  });
  // When every figure is drawn, the body says so (and when: ms after navigation started).
  Promise.all(drawn).then(function () {
    document.body.dataset.figuresDrawn = String(Math.round(performance.now()));
  }, function (error) {
    document.body.dataset.figuresError = String(error);
    console.error("platoonlab report: a figure failed to draw: " + error);
  });
})();
"""
