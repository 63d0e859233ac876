"""Render any run folder's plots and ``report.html`` from its files, with the kind the
manifest names (folders written before manifests named their kind are platoon runs)."""

from __future__ import annotations

import json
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


#: plots/.platoonlab: the files platoonlab drew into plots/ the last time (a JSON list of
#: names, as a campaign's plots/ has), so that the next drawing removes those it no longer draws.
PLOTS_INDEX = ".platoonlab"
VIDEOS = ("animation.mp4", "animation.gif")


def drawn_before(plots: Path) -> set[str] | None:
    """The names platoonlab drew into ``plots`` last time, or None for a folder from before the index."""
    if not plots.is_dir():  # a new folder: nothing drawn before (and figures.json not read back)
        return set()
    try:
        names = json.loads((plots / PLOTS_INDEX).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return {str(n) for n in names} if isinstance(names, list) else None


def forget_stale(plots: Path, before: set[str] | None, written) -> None:
    """Remove what platoonlab drew before and did not draw now (a PNG from an earlier
    ``--static`` of a figure the page now draws itself: it would be linked beside data it
    may no longer show), then record what it drew now. Files platoonlab did not write stay.
    A folder without the index (older versions): the PNGs of the page's figures
    (figures.json names them) and the videos are the ones platoonlab wrote."""
    from ..report.interactive import read_figures

    plots = Path(plots)
    now = {Path(p).name for p in written if Path(p).parent == plots}
    if before is None:
        before = {Path(f["png"]).name for f in read_figures(plots.parent) if isinstance(f.get("png"), str)}
        before |= set(VIDEOS)
    for name in before - now:
        if Path(name).name == name and name != PLOTS_INDEX:  # a bare file name, never a path
            (plots / name).unlink(missing_ok=True)
    if plots.is_dir():
        write_text_atomically(plots / PLOTS_INDEX, json.dumps(sorted(now)) + "\n")


def write_report(run_dir: Path, replot: bool = True, static: bool = False) -> Path:
    """Write ``run_dir/report.html`` (atomically) and return its path; the plots are drawn
    again first when ``replot`` is true or ``run_dir/plots`` is missing. Each figure is
    drawn once: by the page (interactive, from plots/figures.json; the bird's-eye scene) or,
    for figures the page cannot draw, as a PNG; ``static`` also writes a PNG of every
    figure and the animation as a video."""
    run_dir = Path(run_dir)
    kind, manifest = folder_kind(run_dir)
    with signals_deferred():  # pyarrow's native parts (matplotlib's: report.style.load_matplotlib, when a PNG is drawn)
        import pyarrow.parquet  # noqa: F401
    page_draws = plotly_available()  # the interactive figures: the page draws them, no PNG needed
    if replot or not (run_dir / "plots").is_dir():
        before = drawn_before(run_dir / "plots")
        written = kind.write_plots(run_dir, static=static, interactive=page_draws)
        forget_stale(run_dir / "plots", before, written)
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
