"""Bird's-eye animations played by the page itself: a *scene* is plain data (still shapes,
then per frame the moving ones), written to ``plots/animation.json`` and drawn on a canvas
by :data:`PLAYER_SCRIPT` (no plotting library, no video encoder, no network).

Drawing 200 frames with matplotlib and encoding them took 5-40 s per report; the scene
costs the numbers it holds (~100-300 kB). The GIF/MP4 of
:mod:`platoonlab.report.birdseye` is still written on request (``--static``).

World coordinates are metres, y up. A scene (JSON object):

- ``view`` [x0, x1, y0, y1], ``width`` / ``height`` [px], ``background``, ``title``;
- ``still``: shapes drawn under every frame: ``{"rect": [x, y, w, h], "fill"}``,
  ``{"circle": [cx, cy, r], "stroke", "dash"}``;
- ``times`` [s] and ``stamp`` (one text per frame, top left);
- ``layers``, drawn in order, each one of
  ``{"rects": {"x", "w", "y", "h"}, "fill", "stroke"}`` (``x``/``w`` per item or per frame
  and item; ``fill`` a colour per item, or ``{"values": per frame and item, "scale"}``),
  ``{"polygons": per frame and item a flat [x0, y0, x1, y1, ...], "fill"}``,
  ``{"dashes": {"offset": per frame, "spacing", "length", "y": [..]}, "stroke", "width"}``
  (lane marks of a moving camera),
  ``{"arcs": {"x0", "x1": per frame and item, "base", "height": per item, "style": per frame
  and item}, "styles": [{"stroke", "width", "dash"}]}``;
- ``legend`` [{"label", "colour", "dash"}] and ``colourbar`` {"label", "min", "max",
  "colours"} shown beside the canvas.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

SCENE_FILE = "animation.json"  # under plots/
FPS = 10


def coords(values, decimals: int = 2) -> list:
    """Nested lists of numbers rounded to ``decimals`` (cm for metres), None for NaN."""
    a = np.round(np.asarray(values, dtype=float), decimals)
    out = a.tolist()
    if np.isfinite(a).all():
        return out

    def clean(x):
        return [clean(v) for v in x] if isinstance(x, list) else (x if np.isfinite(x) else None)

    return clean(out)


#: matplotlib's colour maps at 11 even stops, as :func:`scale_colours` gives them, written out
#: so that a page's scene needs no matplotlib (tests/report check them against matplotlib).
SCALES = {"RdBu": ["#67001f", "#b1182b", "#d6604d", "#f3a481", "#fddbc7", "#f6f7f7", "#d1e5f0", "#90c4dd",
                   "#4393c3", "#2065ab", "#053061"]}


#: matplotlib's viridis as its 256-entry table (RRGGBB each), so that more than ten vehicles'
#: colours need no matplotlib either: cmap(x) is entry min(floor(256 x), 255).
VIRIDIS_256 = ("44015444025645045745055946075a46085c460a5d460b5e470d60470e61471063471164471365481467481668481769"
               "48186a481a6c481b6d481c6e481d6f481f70482071482173482374482475482576482677482878482979472a7a472c7a"
               "472d7b472e7c472f7d46307e46327e46337f463480453581453781453882443983443a83443b84433d84433e85423f85"
               "4240864241864142874144874045884046883f47883f48893e49893e4a893e4c8a3d4d8a3d4e8a3c4f8a3c508b3b518b"
               "3b528b3a538b3a548c39558c39568c38588c38598c375a8c375b8d365c8d365d8d355e8d355f8d34608d34618d33628d"
               "33638d32648e32658e31668e31678e31688e30698e306a8e2f6b8e2f6c8e2e6d8e2e6e8e2e6f8e2d708e2d718e2c718e"
               "2c728e2c738e2b748e2b758e2a768e2a778e2a788e29798e297a8e297b8e287c8e287d8e277e8e277f8e27808e26818e"
               "26828e26828e25838e25848e25858e24868e24878e23888e23898e238a8d228b8d228c8d228d8d218e8d218f8d21908d"
               "21918c20928c20928c20938c1f948c1f958b1f968b1f978b1f988b1f998a1f9a8a1e9b8a1e9c891e9d891f9e891f9f88"
               "1fa0881fa1881fa1871fa28720a38620a48621a58521a68522a78522a88423a98324aa8325ab8225ac8226ad8127ad81"
               "28ae8029af7f2ab07f2cb17e2db27d2eb37c2fb47c31b57b32b67a34b67935b77937b87838b9773aba763bbb753dbc74"
               "3fbc7340bd7242be7144bf7046c06f48c16e4ac16d4cc26c4ec36b50c46a52c56954c56856c66758c7655ac8645cc863"
               "5ec96260ca6063cb5f65cb5e67cc5c69cd5b6ccd5a6ece5870cf5773d05675d05477d1537ad1517cd2507fd34e81d34d"
               "84d44b86d54989d5488bd6468ed64590d74393d74195d84098d83e9bd93c9dd93ba0da39a2da37a5db36a8db34aadc32"
               "addc30b0dd2fb2dd2db5de2bb8de29bade28bddf26c0df25c2df23c5e021c8e020cae11fcde11dd0e11cd2e21bd5e21a"
               "d8e219dae319dde318dfe318e2e418e5e419e7e419eae51aece51befe51cf1e51df4e61ef6e620f8e621fbe723fde725")


def scale_colours(cmap_name: str, stops: int = 11) -> list[str]:
    """``stops`` evenly spaced colours of a matplotlib colour map, as hex (the page interpolates)."""
    if stops == 11 and cmap_name in SCALES:
        return list(SCALES[cmap_name])
    if cmap_name == "viridis" and stops > 1:
        at = [min(int(i / (stops - 1) * 256), 255) for i in range(stops)]
        return ["#" + VIRIDIS_256[6 * j:6 * j + 6] for j in at]
    from .style import load_matplotlib

    load_matplotlib()
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    cmap = colormaps[cmap_name]
    return [to_hex(cmap(i / (stops - 1))) for i in range(stops)]


def write_scene(plots_dir: Path, scene: dict) -> Path:
    """``plots/animation.json`` (deterministic bytes)."""
    from .style import write_bytes_atomically

    text = json.dumps({"version": 1, **scene}, separators=(",", ":"), allow_nan=False)
    return write_bytes_atomically(Path(plots_dir) / SCENE_FILE, text.encode("utf-8"))


def read_scene(run_dir: Path) -> dict | None:
    """The scene of ``run_dir/plots/animation.json``, or None when absent or unreadable."""
    try:
        scene = json.loads((Path(run_dir) / "plots" / SCENE_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return scene if isinstance(scene, dict) and isinstance(scene.get("times"), list) and scene["times"] else None


def legend_html(scene: dict) -> str:
    """The scene's legend and colour bar as HTML (beside the canvas, not drawn per frame)."""
    from html import escape

    parts = []
    bar = scene.get("colourbar")
    if isinstance(bar, dict):
        gradient = ", ".join(bar.get("colours") or ["#888", "#888"])
        parts.append(f'<span class="scene-bar"><span class="mono">{escape(str(bar.get("min")))}</span>'
                     f'<span class="scene-gradient" style="background: linear-gradient(to right, {escape(gradient)})">'
                     f'</span><span class="mono">{escape(str(bar.get("max")))}</span> {escape(str(bar.get("label", "")))}'
                     "</span>")
    for item in scene.get("legend") or []:
        style = "dotted" if item.get("dash") else "solid"
        parts.append(f'<span class="scene-key"><span class="scene-swatch" style="border-top: 3px {style} '
                     f'{escape(str(item.get("colour")))}"></span>{escape(str(item.get("label")))}</span>')
    return '<div class="scene-legend">' + "".join(parts) + "</div>" if parts else ""


SCENE_CSS = """
figure.scene canvas { border: 1px solid #eee; max-width: 100%; display: block; }
.scene-controls { display: flex; gap: 0.6em; align-items: center; font-size: 0.9em; margin: 0.3em 0; }
.scene-controls input[type=range] { flex: 1; }
.scene-legend { font-size: 0.85em; color: #444; display: flex; flex-wrap: wrap; gap: 1em; align-items: center; }
.scene-gradient { display: inline-block; width: 8em; height: 0.8em; margin: 0 0.3em; vertical-align: middle; }
.scene-swatch { display: inline-block; width: 1.6em; margin-right: 0.3em; vertical-align: middle; }
"""

#: Plays every ``canvas.scene`` of the page from its embedded scene (see the module's docstring).
PLAYER_SCRIPT = """
(function () {
  function colourAt(scale, v) {
    var c = scale.colours, t = (v - scale.min) / ((scale.max - scale.min) || 1);
    t = Math.max(0, Math.min(1, t)) * (c.length - 1);
    var i = Math.min(Math.floor(t), c.length - 2), f = t - i;
    var a = parseInt(c[i].slice(1), 16), b = parseInt(c[i + 1].slice(1), 16), out = [];
    for (var s = 16; s >= 0; s -= 8) out.push(Math.round(((a >> s) & 255) * (1 - f) + ((b >> s) & 255) * f));
    return "rgb(" + out.join(",") + ")";
  }
  function pick(v, f, k) { return Array.isArray(v) ? (Array.isArray(v[0]) ? v[f][k] : v[k]) : v; }
  function setup(canvas) {
    var scene = JSON.parse(document.getElementById(canvas.id + "-data").textContent);
    var ratio = window.devicePixelRatio || 1, W = scene.width, H = scene.height, v = scene.view;
    canvas.width = W * ratio; canvas.height = H * ratio; canvas.style.width = W + "px";
    var ctx = canvas.getContext("2d"), sx = W / (v[1] - v[0]), sy = H / (v[3] - v[2]);
    function X(x) { return (x - v[0]) * sx; }
    function Y(y) { return (v[3] - y) * sy; }
    function fillOf(fill, f, k) {
      if (fill && fill.scale) { var x = fill.values[f][k]; return x === null ? "#ffffff" : colourAt(fill.scale, x); }
      return pick(fill, f, k);
    }
    function draw(f) {
      ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
      ctx.fillStyle = scene.background || "#fff"; ctx.fillRect(0, 0, W, H);
      (scene.still || []).forEach(function (s) {
        ctx.setLineDash(s.dash || []);
        if (s.rect) { ctx.fillStyle = s.fill; ctx.fillRect(X(s.rect[0]), Y(s.rect[1] + s.rect[3]), s.rect[2] * sx, s.rect[3] * sy); }
        if (s.circle) { ctx.strokeStyle = s.stroke; ctx.beginPath();
          ctx.ellipse(X(s.circle[0]), Y(s.circle[1]), s.circle[2] * sx, s.circle[2] * sy, 0, 0, 2 * Math.PI); ctx.stroke(); }
      });
      (scene.layers || []).forEach(function (L) {
        ctx.setLineDash([]);
        if (L.rects) {
          var r = L.rects, n = Array.isArray(r.x[0]) ? r.x[f].length : r.x.length;
          for (var k = 0; k < n; k++) {
            var x = pick(r.x, f, k), w = pick(r.w, f, k);
            if (x === null || w === null) continue;
            ctx.fillStyle = fillOf(L.fill, f, k);
            ctx.fillRect(X(x), Y(r.y + r.h), w * sx, r.h * sy);
            if (L.stroke) { ctx.strokeStyle = L.stroke; ctx.lineWidth = 0.8; ctx.strokeRect(X(x), Y(r.y + r.h), w * sx, r.h * sy); }
          }
        }
        if (L.polygons) {
          L.polygons[f].forEach(function (p, k) {
            if (!p || p[0] === null) return;
            ctx.fillStyle = fillOf(L.fill, f, k); ctx.beginPath(); ctx.moveTo(X(p[0]), Y(p[1]));
            for (var i = 2; i < p.length; i += 2) ctx.lineTo(X(p[i]), Y(p[i + 1]));
            ctx.closePath(); ctx.fill();
          });
        }
        if (L.dashes) {
          var d = L.dashes, o = d.offset[f], x0 = v[0] - ((v[0] - o) % d.spacing + d.spacing) % d.spacing;
          ctx.strokeStyle = L.stroke; ctx.lineWidth = L.width || 1.5; ctx.beginPath();
          d.y.forEach(function (y) { for (var x = x0; x < v[1]; x += d.spacing) { ctx.moveTo(X(x), Y(y)); ctx.lineTo(X(x + d.length), Y(y)); } });
          ctx.stroke();
        }
        if (L.arcs) {
          var a = L.arcs;
          for (var k = 0; k < a.height.length; k++) {
            var x0 = a.x0[f][k], x1 = a.x1[f][k];
            if (x0 === null || x1 === null) continue;
            var st = L.styles[a.style[f][k]];
            ctx.strokeStyle = st.stroke; ctx.lineWidth = st.width; ctx.setLineDash(st.dash || []);
            ctx.beginPath(); ctx.moveTo(X(x0), Y(a.base));  // a parabola of apex height h: control point at 2h
            ctx.quadraticCurveTo(X((x0 + x1) / 2), Y(a.base + 2 * a.height[k]), X(x1), Y(a.base)); ctx.stroke();
          }
        }
      });
      ctx.setLineDash([]); ctx.fillStyle = "#222"; ctx.font = "12px ui-monospace, monospace";
      ctx.fillText(scene.stamp ? scene.stamp[f] : "t = " + scene.times[f] + " s", 6, 15);
    }
    var figure = canvas.closest("figure"), slider = figure.querySelector("input[type=range]");
    var button = figure.querySelector("button"), frame = 0, timer = null, n = scene.times.length;
    slider.max = String(n - 1);
    function show(f) { frame = f; slider.value = String(f); draw(f); }
    function play() { button.textContent = "pause"; timer = setInterval(function () { show((frame + 1) % n); }, 1000 / (scene.fps || 10)); }
    function stop() { button.textContent = "play"; clearInterval(timer); timer = null; }
    button.addEventListener("click", function () { if (timer) stop(); else play(); });
    slider.addEventListener("input", function () { stop(); show(parseInt(slider.value, 10)); });
    show(0);
    canvas.dataset.frames = String(n); canvas.dataset.drawn = "1";
    if (!window.matchMedia || !window.matchMedia("(prefers-reduced-motion: reduce)").matches) play();
  }
  document.querySelectorAll("canvas.scene").forEach(function (canvas) {
    try { setup(canvas); } catch (error) {
      canvas.dataset.error = String(error); console.error("platoonlab report: the animation failed: " + error);
    }
  });
})();
"""
