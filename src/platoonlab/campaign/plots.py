"""A campaign's figures, from its summary rows: each chosen metric against each varied
parameter, the mean with its 95 % confidence interval and a p5-p95 band across runs (a
proportion with its Wilson interval), one line per value of the other parameters."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..report.platoon import METRIC_COLUMNS
from ..report.style import new_figure, save_figure
from .grid import canonical, label
from .spec import Campaign
from .summary import RATES

#: What a campaign plots unless told: the first of these its runs have, in this order.
DEFAULT_METRICS = ("spacing_error_max", "min_gap", "collided", "detected", "detection_time", "min_crossing_gap",
                   "conflicts", "mean_delay")
#: Units of the per-run metrics: the platoon report's, and those only campaigns plot.
UNITS = {**{k: unit for k, (_, unit) in METRIC_COLUMNS.items() if unit not in ("", "-")},
         "detection_time": "s", "min_crossing_gap": "s", "mean_delay": "s", "pdr": "-"}
#: Units of the parameters a figure's x axis may carry (the schema's, for the keys sweeps vary).
AXIS_UNITS = {"network.channel.density": "vehicles/km", "network.period": "s", "network.loss.p": "-",
              "platoon.followers": "-", "simulation.dt": "s"}
#: Names of the metrics on a figure's y axis where the per-run name says too little.
TITLES = {"pdr": "packet delivery ratio, beacons delivered / sent"}
MAX_LINES = 10
#: A metric whose values over the grid spread by less than this share of their magnitude is
#: flat: its axis is not zoomed into that noise but shows +-MIN_SPAN/2 of its magnitude.
FLAT_RELATIVE = 1e-3
MIN_SPAN = 0.1
#: Below this magnitude (SI units: 1 nm, 1 ns) a value is rounding noise around zero: flat too.
FLAT_ABSOLUTE = 1e-9


def spread(values) -> tuple[float, float, bool]:
    """(lowest, highest, flat) of the finite values: flat when they spread by less than
    FLAT_RELATIVE of their magnitude (or are all equal), or all lie within FLAT_ABSOLUTE of 0."""
    x = np.asarray([v for v in values if v is not None], dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, False
    lo, hi = float(x.min()), float(x.max())
    magnitude = max(abs(lo), abs(hi))
    return lo, hi, hi - lo <= FLAT_RELATIVE * magnitude or magnitude < FLAT_ABSOLUTE


def _flatten(arrays: list) -> np.ndarray:
    return np.concatenate([np.ravel(np.asarray(a, dtype=float)) for a in arrays]) if arrays else np.array([])


def _sensible_ylim(ax, means: list, drawn: list) -> bool:
    """Keep a flat metric's axis from zooming into its noise (the 4th decimal drawn as a
    trend): when the means over the grid are flat (:func:`spread`), show +-MIN_SPAN/2 of
    their magnitude (widened to every band and interval drawn). True when flat."""
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    lo, hi, flat = spread(_flatten(means))
    if not flat:
        return False
    centre, half = 0.5 * (lo + hi), 0.5 * MIN_SPAN * max(abs(lo), abs(hi))
    if max(abs(lo), abs(hi)) < FLAT_ABSOLUTE:
        centre, half = 0.0, 1.0  # rounding noise around 0: any range shows it as 0
    every = _flatten(drawn)
    every = every[np.isfinite(every)]
    low, high = centre - half, centre + half
    if every.size:
        low, high = min(low, float(every.min())), max(high, float(every.max()))
    ax.set_ylim(low, high)
    return True


def integer_axis(axis) -> bool:
    """Every value an integer (a follower count): drawn and written as 4, not 4.0."""
    return all(isinstance(v, int) and not isinstance(v, bool) for v in axis.values)


def available(rows: list[dict]) -> list[str]:
    """Metrics (per-run names) the summary rows hold."""
    names = set()
    for row in rows:
        for key in row:
            if key.endswith("_mean"):
                names.add(key[:-5])
        names.update(r for r, out in RATES.items() if out in row)
    return sorted(names)


def chosen_metrics(rows: list[dict], asked: list[str] | None) -> list[str]:
    have = available(rows)
    if asked:
        return [m for m in asked if m in have]
    return [m for m in DEFAULT_METRICS if m in have][:4]


def _series(rows, metric):
    """(centre, low, high, band_low, band_high) columns of a metric in the summary rows."""
    if metric in RATES:
        out = RATES[metric]
        get = lambda r, k: r.get(k, math.nan)  # noqa: E731
        return ([get(r, out) for r in rows], [get(r, f"{out}_low") for r in rows], [get(r, f"{out}_high") for r in rows],
                None, None)
    g = lambda r, s: r.get(f"{metric}_{s}", math.nan)  # noqa: E731
    return ([g(r, "mean") for r in rows], [g(r, "ci_low") for r in rows], [g(r, "ci_high") for r in rows],
            [g(r, "p5") for r in rows], [g(r, "p95") for r in rows])


def _line_name(axis, value) -> str:
    """A line's legend: key=value; a channel's table by what it is (type, mode, level)."""
    if isinstance(value, dict) and "type" in value:
        return " ".join(str(value[k]) for k in ("type", "mode", "level") if k in value)
    return f"{axis.key}={label(value)}"


def write_campaign_plots(campaign: Campaign, rows: list[dict], folder: Path,
                         metrics: list[str] | None = None) -> list[tuple[Path, str]]:
    """PNG figures into folder/plots: [(path, caption)]."""
    out = []
    for metric in chosen_metrics(rows, metrics):
        for axis in campaign.axes:
            path, caption = _plot(campaign, rows, metric, axis, Path(folder) / "plots")
            out.append((path, caption))
    return out


def _plot(campaign, rows, metric, axis, plots_dir):
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in axis.values)
    labels = axis.labels()
    position = {canonical(v): i for i, v in enumerate(axis.values)}
    others = [a for a in campaign.axes if a.key != axis.key]
    groups: dict[str, list[dict]] = {}
    for row in rows:
        values = campaign.points[row["point"]]
        groups.setdefault(", ".join(_line_name(a, values[a.key]) for a in others), []).append(row)
    fig, (ax,) = new_figure()
    shown = list(groups.items())[:MAX_LINES]
    drawn, means = [], []
    for i, (name, group) in enumerate(shown):
        def x_of(r):
            value = campaign.points[r["point"]][axis.key]
            return float(value) if numeric else position[canonical(value)]

        group = sorted(group, key=x_of)
        x = np.array([x_of(r) for r in group], dtype=float)
        centre, low, high, band_low, band_high = (None if c is None else np.array(c, dtype=float)
                                                  for c in _series(group, metric))
        color = f"C{i % 10}"
        drawn += [c for c in (centre, low, high, band_low, band_high) if c is not None]
        means.append(centre)
        if band_low is not None and len(x) > 1:
            ax.fill_between(x, band_low, band_high, color=color, alpha=0.12, linewidth=0,
                            label="p5-p95 of runs" if i == 0 else None)
        err = np.vstack([centre - low, high - centre])
        err = np.where(np.isfinite(err), err, 0.0)
        ax.errorbar(x, centre, yerr=err, color=color, marker="o", markersize=4, capsize=3, linewidth=1.4,
                    label=name or ("mean, 95 % CI" if metric not in RATES else "rate, 95 % Wilson interval"))
    if not numeric:
        ax.set_xticks(range(len(labels)), labels, rotation=20 if max(len(s) for s in labels) > 8 else 0,
                      ha="right" if max(len(s) for s in labels) > 8 else "center")
    elif integer_axis(axis):
        ax.set_xticks([float(v) for v in axis.values], [str(v) for v in axis.values])
    title = RATES.get(metric, metric).replace("_", " ")
    unit = UNITS.get(metric)
    ax.set_ylabel(TITLES.get(metric, title) + (f" [{unit}]" if unit else ""))
    ax.set_xlabel(axis.key + (f" [{AXIS_UNITS[axis.key]}]" if axis.key in AXIS_UNITS else ""))
    flat = False
    if metric in RATES:
        ax.set_ylim(-0.03, 1.03)
    else:
        flat = _sensible_ylim(ax, means, drawn)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    stem = f"{RATES.get(metric, metric)}-vs-{axis.key.replace('.', '_')}"
    path = save_figure(fig, plots_dir / f"{stem}.png")
    more = f" (first {MAX_LINES} of {len(groups)} lines)" if len(groups) > MAX_LINES else ""
    what = ("proportion of runs, 95 % Wilson interval" if metric in RATES
            else "mean over runs with its 95 % confidence interval, band p5-p95 of runs")
    caption = f"{title} against {axis.key}: {what}" + (", one line per value of the other parameters" if others
                                                          else "") + more + "."
    if flat:
        caption += (f" Flat: the means agree within {FLAT_RELATIVE:.1%} of their value (no effect of the "
                    f"parameters beyond noise), drawn on ±{MIN_SPAN / 2:.0%} of it, not zoomed into the noise.")
    return path, caption
