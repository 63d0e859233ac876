"""The first screen of each kind's page, for docs/report.md: built as the browser check
builds them (tests/report/pages.py), shot by headless Chromium, shrunk to 800 px wide and
reduced to 128 colours (small PNGs under docs/img/).

    python -m tests.report.screenshots [FOLDER]    # default docs/img
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from .browser import Chromium
from .pages import KINDS, build_page

WIDTH = 800  # [px] in the docs


def main(out: Path) -> None:
    from PIL import Image

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="platoonlab-shots-") as tmp, Chromium(width=1200, height=900) as chromium:
        for kind in KINDS:
            folder = build_page(kind, Path(tmp))
            raw = Path(tmp) / f"{kind}.png"
            chromium.visit(folder / "report.html", screenshot=raw, full_page=False)
            image = Image.open(raw).convert("RGB")
            image = image.resize((WIDTH, round(image.height * WIDTH / image.width)), Image.LANCZOS)
            path = out / f"report-{kind}.png"
            image.quantize(colors=128, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
            print(f"{path}: {path.stat().st_size / 1024:.0f} KiB", flush=True)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/img"))
