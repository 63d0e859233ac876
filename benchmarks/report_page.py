"""Size and load time of report.html in headless Chromium, for run folders given on the
command line (e.g. lpf-trapezoid with runs = 1 and runs = 200), beside the same folder's
static page (PNGs only, as without Plotly) as the reference of the same run.

    python benchmarks/report_page.py DIR [DIR ...] [--screenshots OUT]

Load time: navigation start to every figure drawn (the interactive page) or to the load
event (the static page), in the page's clock, median of 3 visits. Sizes: report.html, its
embedded figure data, and plotly.min.js beside it.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.report.browser import Chromium  # noqa: E402


def static_copy(folder: Path, into: Path) -> Path:
    """The folder's page rendered without Plotly, in a copy holding only what it loads."""
    import platoonlab.run.render as render

    copy = into / folder.name
    copy.mkdir(parents=True)
    for name in ("manifest.json", "metrics.json", "scenario.toml"):
        if (folder / name).is_file():
            shutil.copy(folder / name, copy / name)
    shutil.copytree(folder / "plots", copy / "plots")
    for name in ("timeseries.parquet", "links.parquet"):
        (copy / name).symlink_to(folder / name)  # not read: replot=False
    real = render.plotly_available
    render.plotly_available = lambda: False
    try:
        render.write_report(copy, replot=False)
    finally:
        render.plotly_available = real
    return copy / "report.html"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--screenshots", type=Path)
    parser.add_argument("--visits", type=int, default=3)
    args = parser.parse_args()
    with Chromium() as chromium, tempfile.TemporaryDirectory() as tmp:
        for folder in args.folders:
            page = folder / "report.html"
            html = page.stat().st_size
            js = (folder / "report_assets" / "plotly.min.js").stat().st_size
            data = (folder / "plots" / "figures.json").stat().st_size
            shot = args.screenshots / f"{folder.name}.png" if args.screenshots else None
            times = []
            for k in range(args.visits):
                visit = chromium.visit(page, screenshot=shot if k == 0 else None)
                assert not visit.console_errors, visit.console_errors
                times.append(visit.drawn_ms)
            static = static_copy(folder, Path(tmp))
            ref = statistics.median(chromium.visit(static).load_ms for _ in range(args.visits))
            drawn = statistics.median(times)
            print(f"{folder.name}: report.html {html / 1e6:.2f} MB (figure data {data / 1e6:.2f} MB) + plotly.min.js "
                  f"{js / 1e6:.2f} MB; every figure drawn {drawn:.0f} ms after navigation (median of {args.visits}); "
                  f"static PNG page {ref:.0f} ms; ratio {drawn / ref:.1f}")


if __name__ == "__main__":
    main()
