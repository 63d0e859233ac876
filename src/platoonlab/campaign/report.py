"""DIR/report.html of a campaign: the grid, a table of the chosen metrics per point, the
figures against each parameter, and the base scenario (the page shell of every report)."""

from __future__ import annotations

import math
from html import escape
from pathlib import Path

from ..report.page import Figure, Section, fmt_number, kv_table, render_page, write_text_atomically
from .plots import UNITS, chosen_metrics
from .spec import Campaign
from .summary import RATES


def _cell(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "<td class='na'>—</td>"
    return f"<td>{escape(fmt_number(value))}</td>"


def _points_table(campaign: Campaign, rows: list[dict], metrics: list[str]) -> str:
    head = "".join(f"<th>{escape(a.key)}</th>" for a in campaign.axes) + "<th>runs</th>"
    for m in metrics:
        name = RATES.get(m, m).replace("_", " ")
        unit = UNITS.get(m)
        head += (f"<th>{escape(name)}{f' <span class=unit>[{escape(unit)}]</span>' if unit else ''}"
                 f"<br><span class=unit>{'rate [95 % Wilson]' if m in RATES else 'mean [95 % CI] · p95'}</span></th>")
    body = []
    for row in rows:
        values = campaign.points[row["point"]]
        cells = "".join(f"<td class='row'>{escape(str(row.get(a.key, values[a.key])))}</td>" for a in campaign.axes)
        cells += _cell(row["runs"])
        for m in metrics:
            if m in RATES:
                out = RATES[m]
                rate, lo, hi = row.get(out), row.get(f"{out}_low"), row.get(f"{out}_high")
                text = "—" if rate is None or math.isnan(rate) else f"{rate:.3g} [{lo:.3g}, {hi:.3g}]"
            else:
                mean, lo, hi, p95 = (row.get(f"{m}_{s}") for s in ("mean", "ci_low", "ci_high", "p95"))
                if mean is None or math.isnan(mean):
                    text = "—"
                elif lo is None or math.isnan(lo):
                    text = f"{fmt_number(mean)} · {fmt_number(p95)}"
                else:
                    text = f"{fmt_number(mean)} [{fmt_number(lo)}, {fmt_number(hi)}] · {fmt_number(p95)}"
            cells += f"<td>{escape(text)}</td>"
        body.append(f"<tr>{cells}</tr>")
    return (f"<table class='metrics'><tr>{head}</tr>\n" + "\n".join(body) + "</table>"
            "<p class='note'>All statistics of every metric: summary.csv / summary.parquet (one row per point).</p>")


def write_campaign_report(campaign: Campaign, rows: list[dict], folder: Path, plots: list[tuple[Path, str]],
                          metrics: list[str] | None = None) -> Path:
    """``metrics``: the ones asked for the figures (default: :func:`chosen_metrics`'s)."""
    folder = Path(folder)
    done = sum(r["runs"] for r in rows)
    manifest = {"kind": f"{campaign.kind} campaign", "scenario_name": _name(campaign),
                "description": f"{len(campaign.points)} points x {campaign.runs} runs "
                               f"({'zipped' if campaign.zipped else 'grid'} over "
                               f"{', '.join(a.key for a in campaign.axes)})",
                "source": campaign.source, "points": len(campaign.points), "runs_per_point": campaign.runs,
                "runs_done": done, "units": len(campaign.units), "runs_per_unit": campaign.chunk,
                "identity_sha256": campaign.identity_sha()}
    grid = kv_table({a.key: ", ".join(a.labels()) for a in campaign.axes})
    missing = len(campaign.points) * campaign.runs - done
    note = (f"<div class='alert'>{missing} runs are missing: the campaign is not finished "
            "(run the same command again to resume).</div>" if missing > 0 else "")
    sections = [Section("Grid", grid),
                Section("Results per point", note + _points_table(campaign, rows, chosen_metrics(rows, metrics)))]
    figures = [Figure(str(path.relative_to(folder)), caption) for path, caption in plots]
    return write_text_atomically(folder / "report.html", render_page(folder, manifest, sections, figures))


def _name(campaign: Campaign) -> str:
    name = campaign.base.get("name")
    return f"{name} sweep" if isinstance(name, str) else "sweep"
