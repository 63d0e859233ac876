"""The page shell every kind's ``report.html`` shares: one stylesheet, the run's manifest,
the kind's own sections, its figures with captions, the resolved scenario and a footer.

The page loads nothing from the network: inline CSS, and for the interactive figures
plotly.js from ``report_assets/`` beside it (:mod:`platoonlab.report.interactive`). It is
rendered only from the files of a run folder, so it can be re-rendered at any time.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from html import escape
from pathlib import Path

from .. import __version__
from ..core.errors import InputError
from .scene import SCENE_CSS

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 2em auto;
       max-width: 1080px; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { margin-bottom: 0.2em; }
h2 { border-bottom: 1px solid #ddd; padding-bottom: 0.2em; margin-top: 1.8em; }
p.description { color: #444; margin-top: 0; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { border: 1px solid #ddd; padding: 0.3em 0.6em; text-align: left; vertical-align: top; }
th { background: #f4f4f4; }
table.metrics { display: block; overflow-x: auto; max-width: 100%; }  /* a wide table scrolls, not the page */
table.metrics td { text-align: right; font-variant-numeric: tabular-nums; }
table.metrics th { text-align: center; }
table.metrics th.row, table.metrics td.row { text-align: left; white-space: nowrap; }
table.metrics td.meaning { text-align: left; color: #555; font-size: 0.92em; }
table.metrics tr.overall td { font-weight: 600; background: #fafafa; }
table.kv th { white-space: nowrap; font-family: ui-monospace, monospace; font-weight: normal; }
td.na { color: #888; }
td.bad { color: #b00020; font-weight: 600; }
td.warn { color: #a85b00; }
.unit { font-weight: normal; color: #666; font-size: 0.9em; }
.alert { border: 1px solid #b00020; background: #fdecee; color: #6d0014; padding: 0.6em 1em;
         margin: 1em 0; border-radius: 4px; }
.alert ul { margin: 0.3em 0; }
.note { color: #666; font-size: 0.9em; }
ul.columns { margin: 0.4em 0; padding-left: 1.2em; }
.verdict { border-left: 4px solid #2c6fbb; background: #f1f6fc; padding: 0.5em 1em; margin: 1em 0; }
.verdict p { margin: 0.2em 0; font-size: 1.05em; }
.verdict ul.warnings { color: #8a4b00; margin: 0.4em 0 0.2em; }
.verdict ul.warnings li::marker { content: "⚠ "; }
figure { margin: 1.2em 0; }
figure img, figure video { max-width: 100%; height: auto; border: 1px solid #eee; }
div.plotly-figure { width: 100%; border: 1px solid #eee; }
figcaption a { margin-left: 0.4em; }
figcaption { color: #444; font-size: 0.9em; }
pre { background: #f7f7f7; border: 1px solid #e4e4e4; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
code, .mono { font-family: ui-monospace, SFMono-Regular, Menlo, monospace; }
footer { margin-top: 3em; color: #888; font-size: 0.8em; }
"""

#: Manifest keys every kind writes, in the order the page shows them (kind-specific keys follow).
MANIFEST_ORDER = ("kind", "scenario_name", "description", "source", "scenario_sha256", "seed", "runs", "dt",
                  "duration", "record_period", "engine", "integrator", "n_vehicles", "topology", "controller",
                  "network", "created", "elapsed_seconds", "platoonlab_version")
MANIFEST_UNITS = {"dt": "s", "duration": "s", "record_period": "s", "elapsed_seconds": "s"}


@dataclass(frozen=True)
class Section:
    """One ``<h2>`` section of the page: its heading and its (already escaped) HTML body."""

    heading: str
    body: str


@dataclass(frozen=True)
class Figure:
    """One figure of the page: a file relative to the run folder (a PNG, a GIF, or an MP4
    shown as a video) and its caption; with ``plot`` (a Plotly figure: ``data`` and
    ``layout``) it is drawn interactively when the page has plotly.js, the file linked."""

    path: str | None
    caption: str
    plot: dict | None = None
    name: str | None = None  # the element id's stem when ``path`` is None
    scene: dict | None = None  # an animation the page plays (platoonlab.report.scene); ``path`` its video

    @property
    def stem(self) -> str:
        return self.name or Path(self.path or "figure").stem


def load_json(path: Path):
    """The parsed JSON file, or None when it does not exist; unreadable files are InputError."""
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", source=str(path)) from None
    except ValueError as exc:
        raise InputError(f"invalid JSON: {exc}", source=str(path)) from None


def fmt_number(value) -> str:
    """A number as the page shows it: six significant digits, NaN, ∞."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int):
        return str(value)
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    return f"{value:.6g}"


def fmt_value(value) -> str:
    """Plain text of a manifest or metrics value (not yet escaped)."""
    if value is None:
        return "—"
    if isinstance(value, (bool, int, float)):
        return fmt_number(value)
    if isinstance(value, str):
        return value
    return json.dumps(value, ensure_ascii=False, sort_keys=False)


def kv_table(items: dict, units: dict | None = None, mono: tuple[str, ...] = ()) -> str:
    """A two-column table of key -> value."""
    units = units or {}
    rows = []
    for key, value in items.items():
        text = escape(fmt_value(value))
        unit = units.get(key)
        if unit and isinstance(value, (int, float)) and not isinstance(value, bool):
            text += f" {escape(unit)}"
        cls = ' class="mono"' if key in mono else ""
        rows.append(f"<tr><th>{escape(str(key))}</th><td{cls}>{text}</td></tr>")
    return '<table class="kv">\n' + "\n".join(rows) + "\n</table>"


def manifest_section(manifest: dict) -> Section:
    keys = [k for k in MANIFEST_ORDER if k in manifest] + [k for k in manifest if k not in MANIFEST_ORDER]
    items = {k: manifest[k] for k in keys if k != "description"}  # the description is under the title
    if not items:
        return Section("Run", '<p class="note">manifest.json is empty.</p>')
    return Section("Run", "<details><summary>How it was run (manifest.json: seeds, versions, engine ...)</summary>\n"
                          + kv_table(items, MANIFEST_UNITS, mono=("scenario_sha256", "source")) + "</details>")


def _media(path: str, stem: str) -> str:
    if path.endswith(".mp4"):
        return (f'<video src="{escape(path)}" controls loop muted playsinline preload="metadata" '
                f'aria-label="{escape(stem)}"></video>')
    return f'<img src="{escape(path)}" alt="{escape(stem)}">'


def figures_section(figures: list[Figure], heading: str = "Plots", interactive: bool = False) -> Section:
    """The figures; with ``interactive`` those with a Plotly ``plot`` are drawn by plotly.js
    (their PNG linked for papers), otherwise their PNG is shown (figures with no PNG are left
    out, and a note says how to get the interactive page)."""
    if not figures:
        return Section(heading, '<p class="note">No plots.</p>')
    from ..core.extras import install_command
    from .interactive import FIGURES_FILE, embed_figure

    parts = []
    if any(fig.plot is not None for fig in figures):
        parts.append(f'<p class="note">Figure data, decimated for this page: <a href="plots/{FIGURES_FILE}">'
                     f'plots/{FIGURES_FILE}</a>; at full resolution in the Parquet files.</p>')
    if not interactive and any(fig.plot is not None for fig in figures):
        parts.append(f'<p class="note">Static figures: the interactive ones (zoom, pan, values on hover, '
                     f'vehicles toggled in the legend) need Plotly: <code>{escape(install_command("report"))}</code>, '
                     f'then <code>platoonlab report DIR</code>.</p>')
    for fig in figures:
        stem = fig.stem
        if fig.scene is not None:
            parts.append(_scene_figure(fig, stem))
        elif interactive and fig.plot is not None:
            height = int(fig.plot.get("layout", {}).get("height", 430))
            link = f'<a href="{escape(fig.path)}">PNG</a>' if fig.path else ""
            parts.append(f'<figure id="plot-{escape(stem)}"><div class="plotly-figure" id="fig-{escape(stem)}" '
                         f'style="height:{height}px"></div>\n<script type="application/json" '
                         f'id="fig-{escape(stem)}-data">{embed_figure(fig.plot)}'
                         f'</script><figcaption>{escape(fig.caption)}{link}</figcaption></figure>')
        elif fig.path:
            parts.append(f'<figure id="plot-{escape(stem)}">{_media(fig.path, stem)}'
                         f'<figcaption>{escape(fig.caption)}</figcaption></figure>')
    return Section(heading, "\n".join(parts))


def _scene_figure(fig: Figure, stem: str) -> str:
    """A canvas the player script animates, its controls, legend and caption."""
    from .scene import SCENE_FILE, legend_html

    scene = fig.scene
    title = escape(str(scene.get("title", "")))
    link = f' <a href="plots/{SCENE_FILE}">data</a>' + (f' <a href="{escape(fig.path)}">video</a>' if fig.path else "")
    return (f'<figure class="scene" id="plot-{escape(stem)}"><div class="note">{title}</div>'
            f'<canvas class="scene" id="scene-{escape(stem)}" aria-label="{title}"></canvas>'
            f'<script type="application/json" id="scene-{escape(stem)}-data">{_embed(scene)}</script>'
            '<div class="scene-controls"><button type="button">play</button><input type="range" min="0" value="0" '
            f'aria-label="frame"></div>{legend_html(scene)}<figcaption>{escape(fig.caption)}{link}</figcaption>'
            "</figure>")


def _embed(value) -> str:
    from .interactive import embed_json

    return embed_json(value)


def scenario_section(run_dir: Path) -> Section:
    toml_path = run_dir / "scenario.toml"
    if not toml_path.is_file():
        return Section("Scenario", '<p class="note">No scenario.toml in this folder.</p>')
    try:
        toml = toml_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", source=str(toml_path)) from None
    return Section("Scenario", "<details><summary>Resolved scenario (scenario.toml)</summary>\n"
                               f"<pre><code>{escape(toml)}</code></pre></details>")


def render_page(run_dir: Path, manifest: dict, sections: list[Section], figures: list[Figure],
                interactive: bool = False, verdict=None) -> str:
    """The whole page: title, description, the verdict (what happened, warnings), the kind's
    sections, Plots, then the run's metadata and the scenario, collapsed. With
    ``interactive`` the page loads ``report_assets/plotly.min.js`` (written beside it by
    :func:`platoonlab.report.interactive.write_plotly_asset`) and draws the Plotly figures."""
    name = str(manifest.get("scenario_name") or Path(run_dir).name)
    description = manifest.get("description")
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f"<title>{escape(name)} — platoonlab report</title>", f"<style>{CSS}{SCENE_CSS}</style>", "</head>", "<body>",
           f"<h1>{escape(name)}</h1>"]
    if description:
        out.append(f'<p class="description">{escape(str(description))}</p>')
    if verdict is not None:
        from .verdict import verdict_html

        out.append(verdict_html(verdict))
    interactive = interactive and any(fig.plot is not None for fig in figures)
    scenes = any(fig.scene is not None for fig in figures)
    shell = [*sections, figures_section(figures, interactive=interactive), manifest_section(manifest),
             scenario_section(Path(run_dir))]
    for section in shell:
        out += [f"<h2>{escape(section.heading)}</h2>", section.body]
    out.append(f"<footer>Rendered by platoonlab {escape(__version__)} from the files of this run folder."
               "</footer>")
    if scenes:
        from .scene import PLAYER_SCRIPT

        out.append(f"<script>{PLAYER_SCRIPT}</script>")
    if interactive:
        from .interactive import ASSET_DIR, DRAW_SCRIPT, PLOTLY_JS

        out += [f'<script src="{ASSET_DIR}/{PLOTLY_JS}" charset="utf-8"></script>', f"<script>{DRAW_SCRIPT}</script>"]
    out += ["</body>", "</html>", ""]
    return "\n".join(out)


def write_text_atomically(path: Path, text: str) -> Path:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path
