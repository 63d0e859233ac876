"""DIR/report.html of a campaign: the grid, a table of the chosen metrics per point, the
figures against each parameter, and the base scenario (the page shell of every report)."""

from __future__ import annotations

import math
from html import escape
from pathlib import Path

from ..report.page import Figure, Section, fmt_number, kv_table, render_page, write_text_atomically
from ..report.verdict import Verdict
from .grid import label
from .plots import FLAT_ABSOLUTE, FLAT_RELATIVE, UNITS, chosen_metrics, spread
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
        # the point's own values (TOML-typed: 4 followers, not the summary's 4.0)
        cells = "".join(f"<td class='row'>{escape(label(values[a.key]))}</td>" for a in campaign.axes)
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
    return write_text_atomically(folder / "report.html", render_page(folder, manifest, sections, figures,
                                                                     verdict=sweep_verdict(campaign, rows, metrics)))


def _range(axis) -> str:
    labels = axis.labels()
    return f"{axis.key} {labels[0]}" + (f" to {labels[-1]}" if len(labels) > 1 else "")


def sweep_verdict(campaign: Campaign, rows: list[dict], metrics: list[str] | None = None) -> Verdict:
    """What the sweep found, per chosen metric: its value at every point when flat (the means
    within FLAT_RELATIVE of each other), else its range over the grid with the points where it
    is lowest and highest; rates as events in runs. Warnings: missing runs, flat metrics."""
    done = sum(r["runs"] for r in rows)
    what = (f"{len(campaign.points)} points x {campaign.runs} runs of {campaign.base.get('name', 'a scenario')} "
            f"over {', '.join(_range(a) for a in campaign.axes)}")
    clauses, warnings = [], []
    for m in chosen_metrics(rows, metrics):
        title = RATES.get(m, m).replace("_", " ")
        if m in RATES:
            out = RATES[m]
            events = sum(round(r.get(out, 0.0) * r.get(f"{out}_n", 0)) for r in rows
                         if isinstance(r.get(out), (int, float)) and not math.isnan(r[out]))
            runs = sum(r.get(f"{out}_n", 0) for r in rows)
            verb = {"collided": "collided", "detected": "detected an attack"}.get(m, m)
            clauses.append(f"{events} of {runs} runs {verb}")
            continue
        means = [r.get(f"{m}_mean") for r in rows]
        lo, hi, flat = spread(means)
        if math.isnan(lo):
            continue
        unit = UNITS.get(m, "")
        unit = f" {unit}" if unit else ""
        if flat and max(abs(lo), abs(hi)) < FLAT_ABSOLUTE:
            clauses.append(f"{title} 0{unit} at every point (below {FLAT_ABSOLUTE:g}: rounding noise)")
            warnings.append(f"{title} is 0 at every point: nothing excites it in this scenario")
        elif flat:
            clauses.append(f"{title} {fmt_number(float(f'{0.5 * (lo + hi):.4g}'))}{unit} at every point")
            warnings.append(f"{title} does not change over the grid (the means agree within {FLAT_RELATIVE:.1%}): "
                            "these parameters have no effect on it here")
        else:
            finite = [(v, r) for v, r in zip(means, rows) if isinstance(v, (int, float)) and not math.isnan(v)]
            low_row, high_row = min(finite, key=lambda p: p[0])[1], max(finite, key=lambda p: p[0])[1]
            clauses.append(f"{title} from {lo:.4g}{unit} ({low_row['label']}) to {hi:.4g}{unit} ({high_row['label']})")
    missing = len(campaign.points) * campaign.runs - done
    if missing > 0:
        warnings.insert(0, f"{missing} runs are missing: the campaign is not finished")
    return Verdict(f"{what}: " + ("; ".join(clauses) if clauses else "no metrics") + ".", tuple(warnings))


def _name(campaign: Campaign) -> str:
    name = campaign.base.get("name")
    return f"{name} sweep" if isinstance(name, str) else "sweep"
