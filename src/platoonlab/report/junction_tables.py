"""The junction kind's tables on ``report.html``: the crossing metrics with their units and
what each means, and run 0's vehicles by name (model and route) with their passage through
the conflicting area (CA). Definitions: :mod:`platoonlab.junction.metrics`."""

from __future__ import annotations

import math
from html import escape
from pathlib import Path

from .page import fmt_number

#: key -> (label, unit, factor from the metrics.json value to the unit, what it means).
JUNCTION_METRICS = {
    "conflicts": ("conflicts", "", 1.0,
                  "pairs of vehicles on crossing paths inside the CA at the same time (summed over runs)"),
    "min_crossing_gap": ("min crossing gap", "s", 1.0,
                         "time from one vehicle leaving the CA to the next one entering it, smallest over "
                         "vehicles and runs (negative: two vehicles inside at once)"),
    "cleared": ("vehicles cleared", "", 1.0, "vehicles that entered and left the CA (summed over runs)"),
    "mean_delay": ("mean delay", "s", 1.0,
                   "time to clear the CA against the uncoordinated baseline (each vehicle at its own "
                   "cruise speed), mean over vehicles"),
    "energy": ("traction energy", "kJ", 1e-3,
               "Σᵢ Mᵢ ∫ max(0, aᵢ vᵢ) dt: positive traction work of all vehicles, mean over runs"),
    "energy_baseline": ("traction energy, uncoordinated", "kJ", 1e-3,
                        "the same for the uncoordinated baseline"),
    "settled_before_first_entry": ("settled before the first entry", "% of runs", 100.0,
                                   "runs where every vehicle was within 0.5 m of its slot spacing when the "
                                   "first one entered the CA"),
    "conflicts_baseline": ("conflicts, uncoordinated", "", 1.0,
                           "conflicts of the baseline, every vehicle at its own speed without coordination"),
}


def _value(value, factor: float) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    if isinstance(value, int) and factor == 1.0:
        return str(value)
    return f"{float(value) * factor:.4g}" if math.isfinite(value) else fmt_number(value)


def metrics_table(overall: dict) -> str:
    """metric | value [unit] | meaning, for every scalar of ``overall`` (known ones first)."""
    keys = [k for k in JUNCTION_METRICS if k in overall]
    keys += [k for k in overall if k not in JUNCTION_METRICS and not isinstance(overall[k], (dict, list))]
    rows = []
    for key in keys:
        label, unit, factor, meaning = JUNCTION_METRICS.get(key, (key.replace("_", " "), "", 1.0, ""))
        text = _value(overall[key], factor)
        if unit and text != "—":
            text += f" {unit}"
        rows.append(f'<tr><td class="row" title="{escape(key)}">{escape(label)}</td><td>{escape(text)}</td>'
                    f'<td class="meaning">{escape(meaning)}</td></tr>')
    return ('<table class="metrics junction"><thead><tr><th class="row">metric</th><th>value</th>'
            '<th class="row">what it measures</th></tr></thead>\n<tbody>\n' + "\n".join(rows) + "\n</tbody></table>")


def _vehicle_rows(run_dir: Path) -> list[dict]:
    """Run 0's rows of vehicles.parquet (model, arm, turn, mass ...), or [] without the file."""
    path = Path(run_dir) / "vehicles.parquet"
    if not path.is_file():
        return []
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    first = pc.min(table["run"]).as_py()
    return sorted(table.filter(pc.equal(table["run"], first)).to_pylist(), key=lambda r: r["vehicle"])


def vehicle_names(run_dir: Path) -> dict[int, str]:
    """vehicle index -> its name in run 0 ("0 Volvo XC90, S straight"); {} without vehicles.parquet."""
    from ..scenario.junction import vehicle_label

    return {int(r["vehicle"]): vehicle_label(int(r["vehicle"]), r.get("model"), r["arm"], r["turn"])
            for r in _vehicle_rows(run_dir)}


def vehicles_table(run_dir: Path, occupancy: list | None) -> str:
    """Run 0's vehicles by name: mass, limits, CA entry, exit and time inside."""
    rows = _vehicle_rows(run_dir)
    if not rows:
        return ""
    names = vehicle_names(run_dir)
    occ = {int(o["vehicle"]): o for o in (occupancy or []) if isinstance(o, dict) and "vehicle" in o}
    head = ('<tr><th class="row">vehicle</th><th>mass<br><span class="unit">[kg]</span></th>'
            '<th>acceleration range<br><span class="unit">[m/s²]</span></th>'
            '<th>CA entry<br><span class="unit">[s]</span></th><th>CA exit<br><span class="unit">[s]</span></th>'
            '<th>inside the CA<br><span class="unit">[s]</span></th></tr>')
    body = []
    for r in rows:
        i = int(r["vehicle"])
        o = occ.get(i, {})
        entry, exit_ = o.get("ca_entry"), o.get("ca_exit")
        inside = exit_ - entry if isinstance(entry, (int, float)) and isinstance(exit_, (int, float)) else None
        cells = [fmt_number(float(r["mass"])), f"{fmt_number(float(r['a_min']))} … {fmt_number(float(r['a_max']))}",
                 *(_value(x, 1.0) if x is None else f"{x:.3f}" for x in (entry, exit_, inside))]
        body.append(f'<tr><td class="row">{escape(names[i])}</td>' + "".join(f"<td>{escape(c)}</td>" for c in cells)
                    + "</tr>")
    return ('<table class="metrics"><thead>' + head + "</thead>\n<tbody>\n" + "\n".join(body) + "\n</tbody></table>")
