"""Render any run folder's plots and ``report.html`` from its files, with the kind the
manifest names (folders written before manifests named their kind are platoon runs)."""

from __future__ import annotations

from pathlib import Path

from ..core.errors import InputError
from ..core.signals import signals_deferred
from ..kinds import DEFAULT_KIND, get_kind, require_command
from ..report.interactive import plotly_available, write_plotly_asset
from ..report.page import load_json, render_page, write_text_atomically


def folder_kind(run_dir: Path):
    """The kind of the run folder ``run_dir``, after checking it holds what that kind needs."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        what = "not a folder" if run_dir.exists() else "no such folder"
        raise InputError(f"not a run folder ({what})", source=str(run_dir))
    manifest = load_json(run_dir / "manifest.json")
    if not isinstance(manifest, dict):
        raise InputError("not a run folder: manifest.json is missing or not an object", source=str(run_dir))
    kind = get_kind(manifest.get("kind", DEFAULT_KIND), field="kind", source=str(run_dir / "manifest.json"))
    require_command(kind, "report", str(run_dir))
    for name in kind.required_files:
        if not (run_dir / name).is_file():
            raise InputError(f"not a run folder: {name} is missing (a {kind.name} run folder holds "
                             f"{', '.join(('manifest.json',) + kind.required_files)})", source=str(run_dir))
    return kind, manifest


def write_report(run_dir: Path, replot: bool = True, static: bool = False) -> Path:
    """Write ``run_dir/report.html`` (atomically) and return its path; the plots are drawn
    again first when ``replot`` is true or ``run_dir/plots`` is missing. Each figure is
    drawn once: by the page (interactive, from plots/figures.json; the bird's-eye scene) or,
    for figures the page cannot draw, as a PNG; ``static`` also writes a PNG of every
    figure and the animation as a video."""
    run_dir = Path(run_dir)
    kind, manifest = folder_kind(run_dir)
    with signals_deferred():  # matplotlib's and pyarrow's native parts, whichever plot imports them first
        import matplotlib.backends.backend_agg  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    page_draws = plotly_available()  # the interactive figures: the page draws them, no PNG needed
    if replot or not (run_dir / "plots").is_dir():
        kind.write_plots(run_dir, static=static, interactive=page_draws)
    metrics = load_json(run_dir / "metrics.json")
    metrics = metrics if isinstance(metrics, dict) else None
    figures = kind.report_figures(run_dir, manifest, metrics)
    interactive = any(f.plot is not None for f in figures) and page_draws
    if interactive:
        write_plotly_asset(run_dir)
    from ..report.verdict import verdict

    text = render_page(run_dir, manifest, kind.report_sections(run_dir, manifest, metrics), figures, interactive,
                       verdict=verdict(manifest, metrics))
    return write_text_atomically(run_dir / "report.html", text)
