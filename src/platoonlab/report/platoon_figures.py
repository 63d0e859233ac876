"""The platoon kind's interactive figures (Plotly specifications, drawn by the page), built
from what :func:`platoonlab.report.reduce.read_series` read from the run folder in batches:

- spacing errors, speeds (with more than one run: per vehicle the median, the 5th-95th
  percentile band and the min-max envelope over runs at each instant, run 0 on demand),
  accelerations and commands per vehicle (run 0);
- per link: the information age (run 0), its mean / 95th percentile / max over every run
  and instant, and the beacon losses estimated from the age (below); adaptive gains;
  detection flags (Algorithm 1) as markers; attack windows shaded on every time axis;
- over runs: the distribution of each per-run metric (histograms).

Losses per link are not recorded as such: a delivered beacon fresher than the last one makes
the information age fall, so over R runs of duration T with beacon period P the delivered
fraction is about (number of falls) / (R T / P), exact to one beacon per run. Only when the
age is recorded at least once per beacon period (several deliveries between two records
would count once).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from . import interactive as ix
from .page import load_json
from .platoon import METRIC_COLUMNS
from .reduce import GAIN_UNITS, SKETCH_BINS, LinkSeries, VehicleSeries


def _label(v: int) -> str:
    return "leader" if v == 0 else f"vehicle {v}"


def _attack_windows(manifest: dict) -> list[tuple[float, float]]:
    return [(float(a), float(b)) for w in manifest.get("attack_windows", []) or []
            for a, b in (w.get("windows") or [])]


def _flag_onsets(links: LinkSeries | None):
    """(receiver, sender, onset times) of each link that run 0 flagged at some point."""
    if links is None or "flagged" not in links.first_run:
        return []
    out = []
    flagged = links.first_run["flagged"] > 0.5
    for k in np.flatnonzero(flagged.any(axis=1)):
        rises = np.flatnonzero(flagged[k, 1:] & ~flagged[k, :-1]) + 1
        if flagged[k, 0]:
            rises = np.r_[0, rises]
        out.append((int(links.receivers[k]), int(links.senders[k]), links.times[rises]))
    return out


def vehicle_figure(name: str, title: str, unit: str, series: VehicleSeries, column: str, *, skip_leader: bool,
                   windows, settling_band: float | None = None, onsets=()) -> dict:
    t, keys = series.times, series.vehicles
    palette = ix.colours(int(keys.max()) + 1 if keys.size else 1)
    first = series.first_run[column]
    spread = series.bands.get(column)
    grid = ix.PageGrid(t)
    data: list[dict] = []
    first_run_shown = False
    for k, v in enumerate(keys):
        v = int(v)
        if (skip_leader and v == 0) or np.isnan(first[k]).all():
            continue
        c, group = palette[v % len(palette)], f"v{v}"
        if spread is None:
            data.append(ix.line(grid, first[k], _label(v), c, group=group, unit=unit))
            continue
        data += ix.band(grid, spread.low[k], spread.high[k], f"{_label(v)} min–max", c, alpha=0.10, group=group)
        data += ix.band(grid, spread.p5[k], spread.p95[k], f"{_label(v)} 5th–95th", c, alpha=0.28, group=group)
        data.append(ix.line(grid, spread.median[k], _label(v), c, group=group, unit=unit))
        data.append(ix.line(grid, first[k], "run 0", c, dash="dot", width=1.0, group="run0", visible="legendonly",
                            showlegend=not first_run_shown, unit=unit))
        data[-1]["legendrank"] = 2000  # after the vehicles in the legend
        first_run_shown = True
    for r, s, at in onsets:  # Algorithm 1's flags: where observer r flagged s (run 0)
        if column == "spacing_error" and at.size:
            k = int(np.searchsorted(keys, r))
            y = np.interp(at, t, np.nan_to_num(first[k])) if k < keys.size and keys[k] == r else np.zeros(at.size)
            data.append({"type": "scatter", "mode": "markers", "name": f"flag {r}←{s}", "legendgroup": "flags",
                         "x": ix.times(at), "y": ix.numbers(y),
                         "marker": {"symbol": "x", "size": 9, "color": "#d62728"},
                         "hovertemplate": f"{r} flags {s}<br>t = %{{x:.2f}} s<extra></extra>"})
    shapes = ix.windows_shapes(windows)
    if settling_band:
        shapes += ix.hline_shapes([settling_band, -settling_band])
    note = "" if spread is None else f" — median and bands over {series.n_runs} runs"
    return ix.spec(name, "", data, ix.layout(title + note, "time [s]", f"{title} [{unit}]", shapes=shapes),
                   png=f"plots/{name}.png", grid=grid)


def acceleration_figure(series: VehicleSeries, windows) -> dict:
    t, keys = series.times, series.vehicles
    palette = ix.colours(int(keys.max()) + 1 if keys.size else 1)
    acc, ctrl = series.first_run["acceleration"], series.first_run.get("control")
    data, grid = [], ix.PageGrid(t)
    for k, v in enumerate(keys):
        v = int(v)
        c, group = palette[v % len(palette)], f"v{v}"
        data.append(ix.line(grid, acc[k], _label(v), c, group=group, unit="m/s²"))
        if ctrl is not None:
            data.append(ix.line(grid, ctrl[k], f"{_label(v)} command", c, dash="dash", width=0.9, group=group,
                                showlegend=False, unit="m/s²"))
    note = f" (run 0 of {series.n_runs})" if series.n_runs > 1 else ""
    return ix.spec("accelerations", "", data,
                   ix.layout("accelerations (solid) and commands (dashed)" + note, "time [s]", "[m/s²]",
                             shapes=ix.windows_shapes(windows)), png="plots/accelerations.png", grid=grid)


def _link_styles(links: LinkSeries):
    palette = ix.colours(int(max(links.receivers.max(), links.senders.max())) + 1)
    return [(int(r), int(s), palette[int(r) % len(palette)]) for r, s in
            zip(links.receivers[links.shown], links.senders[links.shown])]


def age_figure(links: LinkSeries, windows) -> dict:
    data, grid = [], ix.PageGrid(links.times)
    for k, (r, s, c) in zip(links.shown, _link_styles(links)):
        data.append(ix.line(grid, links.first_run["age"][k], f"{r}←{s}", c, width=0.9, unit="s",
                            shape="hv"))
    note = f" (run 0 of {links.n_runs})" if links.n_runs > 1 else ""
    return ix.spec("information_age", "", data,
                   ix.layout("information age per link i←j" + note, "time [s]", "age [s]",
                             shapes=ix.windows_shapes(windows)), png="plots/information_age.png", grid=grid)


def loss_estimate(links: LinkSeries, run_dir: Path, manifest: dict) -> np.ndarray | None:
    """Per shown link, the fraction of beacons lost over every run (see the module's note),
    or None without beacons or when the age is recorded more sparsely than they are sent."""
    try:
        network = tomllib.loads((run_dir / "scenario.toml").read_text(encoding="utf-8")).get("network", {})
    except (OSError, ValueError):
        return None
    period, duration = network.get("period"), manifest.get("duration")
    record = manifest.get("record_period") or manifest.get("dt")
    if network.get("type") != "beacon" or not all(isinstance(x, (int, float)) for x in (period, duration, record)):
        return None
    if links.age.resets is None or record > period * (1 + 1e-9) or duration <= 0:
        return None
    sent = links.n_runs * math.floor(duration / period + 1e-9)
    return np.clip(1.0 - links.age.resets / sent, 0.0, 1.0)


def link_statistics_figure(links: LinkSeries, losses: np.ndarray | None) -> dict:
    styles = _link_styles(links)
    names = [f"{r}←{s}" for r, s, _ in styles]
    cols = [c for _, _, c in styles]
    stats = links.age
    over = f"{links.n_runs} runs" if links.n_runs > 1 else "the run"
    data = [{"type": "bar", "name": "mean age", "x": names, "y": ix.numbers(stats.mean), "marker": {"color": cols},
             "hovertemplate": "%{x}: mean age %{y:.4g} s<extra></extra>"},
            {"type": "scatter", "mode": "markers", "name": "95th percentile" + (" (binned)" if stats.p95_binned else ""),
             "x": names, "y": ix.numbers(stats.p95), "marker": {"symbol": "line-ew-open", "size": 14, "color": "#222"},
             "hovertemplate": "%{x}: p95 %{y:.4g} s<extra></extra>"},
            {"type": "scatter", "mode": "markers", "name": "max", "x": names, "y": ix.numbers(stats.max),
             "marker": {"symbol": "x", "size": 7, "color": "#222"},
             "hovertemplate": "%{x}: max %{y:.4g} s<extra></extra>"}]
    extra = {"xaxis": {"title": {"text": "link i←j"}, "domain": [0, 0.62] if losses is not None else [0, 1]},
             "yaxis": {"title": {"text": "information age [s]"}, "gridcolor": "#eee"}}
    if losses is not None:
        data.append({"type": "bar", "name": "beacons lost", "x": names, "y": ix.numbers(100 * losses),
                     "xaxis": "x2", "yaxis": "y2", "marker": {"color": "#7f7f7f"},
                     "hovertemplate": "%{x}: %{y:.3g} % lost<extra></extra>"})
        extra.update({"xaxis2": {"title": {"text": "link i←j"}, "domain": [0.72, 1], "anchor": "y2"},
                      "yaxis2": {"title": {"text": "beacons lost [%]"}, "anchor": "x2", "gridcolor": "#eee",
                                 "range": [0, max(5.0, 110 * float(np.nanmax(losses, initial=0.0)))]}})
    lay = ix.layout(f"per link over {over}: information age" + (" and losses" if losses is not None else ""),
                    "", "", **extra)
    lay["xaxis"].update(extra["xaxis"])
    lay["yaxis"].update(extra["yaxis"])
    return ix.spec("link_statistics", "", data, lay, png=None)


def gains_figure(links: LinkSeries, windows) -> dict | None:
    gains = [g for g in ("rho", "beta", "gamma") if g in links.first_run
             and not np.isnan(links.first_run[g][links.shown]).all()]
    if not gains:
        return None
    n = len(gains)
    grid = ix.PageGrid(links.times)
    gap = 0.06
    height = (1 - gap * (n - 1)) / n
    data, lay = [], ix.layout(f"adaptive gains per link i←j" + (f" (run 0 of {links.n_runs})" if links.n_runs > 1
                                                                 else ""), "time [s]", "", height=230 * n + 80)
    for row, g in enumerate(gains):
        axis = "" if row == 0 else str(row + 1)
        top = 1 - row * (height + gap)
        lay[f"yaxis{axis}"] = {"title": {"text": f"{g} [{GAIN_UNITS[g]}]"}, "domain": [top - height, top],
                               "gridcolor": "#eee", "anchor": "x"}
        for k, (r, s, c) in zip(links.shown, _link_styles(links)):
            data.append(ix.line(grid, links.first_run[g][k], f"{r}←{s}", c, width=1.0, group=f"{r}←{s}",
                                showlegend=row == 0, unit=GAIN_UNITS[g], yaxis=f"y{axis}"))
    lay["xaxis"]["anchor"] = f"y{n if n > 1 else ''}"  # the time axis under the lowest panel
    lay["shapes"] = ix.windows_shapes(windows)
    return ix.spec("gains", "", data, lay, png="plots/gains.png", grid=grid)


def detection_figure(links: LinkSeries, windows) -> dict | None:
    if "flagged" not in links.first_run:
        return None
    flagged = links.first_run["flagged"] > 0.5
    rows = np.flatnonzero(flagged.any(axis=1))
    data, grid = [], ix.PageGrid(links.times)
    for y, k in enumerate(rows):
        r, s = int(links.receivers[k]), int(links.senders[k])
        on = np.where(flagged[k], float(y), np.nan)
        data.append({"type": "scatter", "mode": "lines", "name": f"{r}←{s}", "xshared": True,
                     "y": ix.numbers(grid.band(on, on)[1]),
                     "line": {"color": "#d62728", "width": 9}, "showlegend": False,
                     "hovertemplate": f"{r} flags {s}<br>t = %{{x:.2f}} s<extra></extra>"})
    for y, (r, s, at) in enumerate(_flag_onsets(links)):
        data.append({"type": "scatter", "mode": "markers", "name": f"flag {r}←{s}", "x": ix.times(at),
                     "y": [y] * at.size, "marker": {"symbol": "triangle-right", "size": 11, "color": "#222"},
                     "showlegend": y == 0, "legendgroup": "onset",
                     "hovertemplate": f"{r} starts flagging {s}<br>t = %{{x:.2f}} s<extra></extra>"})
    if not data:  # nobody flagged: an empty but drawn axis says so
        data.append({"type": "scatter", "mode": "markers", "name": "no flag", "x": ix.times(links.times[:1]),
                     "y": [0], "marker": {"opacity": 0}, "showlegend": False, "hoverinfo": "skip"})
    lay = ix.layout("detection (Algorithm 1): observer i flags j" + ("" if rows.size else " — nobody flagged")
                    + (f" (run 0 of {links.n_runs})" if links.n_runs > 1 else ""), "time [s]", "",
                    height=max(260, 120 + 32 * rows.size), shapes=ix.windows_shapes(windows))
    lay["yaxis"].update({"tickvals": list(range(rows.size)),
                         "ticktext": [f"{int(links.receivers[k])}←{int(links.senders[k])}" for k in rows],
                         "range": [-0.8, max(rows.size, 1) - 0.2]})
    if links.times.size:
        lay["xaxis"]["range"] = [float(links.times[0]), float(links.times[-1])]
    return ix.spec("detection", "", data, lay, png="plots/detection.png", grid=grid)


def metric_distributions_figure(metrics: dict | None) -> dict | None:
    """Histograms of each per-run metric (worst over vehicles), when there are several runs."""
    per_run = (metrics or {}).get("per_run")
    if not isinstance(per_run, dict):
        return None
    keys = [k for k in METRIC_COLUMNS if k in per_run] + [k for k in per_run if k not in METRIC_COLUMNS]
    values = {}
    for k in keys:
        v = per_run[k] if isinstance(per_run[k], list) else []
        finite = [float(x) for x in v if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)]
        if len(v) > 1 and finite:
            values[k] = (finite, len(v) - len(finite))
    if not values:
        return None
    n = len(values)
    ncol = min(3, n)
    nrow = -(-n // ncol)
    data, lay = [], ix.layout(f"distribution over {len(next(iter(per_run.values())))} runs of each run's metric "
                              "(worst over vehicles)", "", "", height=250 * nrow + 70)
    lay["showlegend"] = False
    lay["margin"]["t"] = 60
    del lay["xaxis"], lay["yaxis"]
    w, h, gx, gy = 1 / ncol, 1 / nrow, 0.07, 0.16
    for i, (k, (v, missing)) in enumerate(values.items()):
        row, col = divmod(i, ncol)
        axis = "" if i == 0 else str(i + 1)
        label, unit = METRIC_COLUMNS.get(k, (k.replace("_", " "), ""))
        title = f"{label} [{unit}]" if unit else label
        if missing:
            title += f" ({missing} undefined)"
        data.append({"type": "histogram", "x": ix.numbers(v), "name": label, "xaxis": f"x{axis}",
                     "yaxis": f"y{axis}", "marker": {"color": ix.TAB10[i % len(ix.TAB10)]},
                     "hovertemplate": f"{label}: %{{x}}<br>%{{y}} runs<extra></extra>"})
        x0, y1 = col * w + (gx / 2 if col else 0), 1 - row * h
        lay[f"xaxis{axis}"] = {"domain": [x0, (col + 1) * w - gx / 2], "anchor": f"y{axis}",
                               "title": {"text": title, "font": {"size": 11}}, "gridcolor": "#eee"}
        lay[f"yaxis{axis}"] = {"domain": [max(0.0, y1 - h + gy), y1 - (0.02 if row else 0)], "anchor": f"x{axis}",
                               "title": {"text": "runs" if col == 0 else ""}, "gridcolor": "#eee"}
    return ix.spec("metric_distributions", "", data, lay, png=None)


CAPTIONS = {
    "positions": "Position of each vehicle.",
    "spacing_errors": "Spacing error of each follower (gap minus desired spacing); dotted lines: settling band"
                      "; shaded red: attack windows; x: where the detection flags a link. Click a vehicle in the "
                      "legend to hide it, double-click to show it alone; drag to zoom.",
    "speeds": "Speed of each vehicle; shaded red: attack windows.",
    "accelerations": "Acceleration of each vehicle (solid) and its control command (dashed, same colour).",
    "information_age": "Age of the freshest information on each link i←j (i receives from j).",
    "link_statistics": "Per link, over every run and instant: mean information age (bar), 95th percentile and "
                       "maximum; beacons lost, estimated from how often the age fell (one per delivered fresher "
                       "beacon), exact to one beacon per run.",
    "gains": "Adaptive gains ρ, β, γ on each link i←j.",
    "detection": "Collaborative detection (Algorithm 1): a bar while observer i has flagged j, a triangle where "
                 "it starts; shaded red: attack windows.",
    "metric_distributions": "How each run's metric (worst over the vehicles) is distributed over the runs.",
    "roc": "Detection rate of attacked links against false-alarm rate of honest links as the threshold δ varies "
           "(largest ε per run and link); dotted: chance.",
}


def _band_note(n_runs: int) -> str:
    return (f" Over {n_runs} runs at each instant: median (line), 5th–95th percentile (darker band) and min–max "
            f"(light band); the percentiles come from a {SKETCH_BINS}-bin histogram per vehicle and instant "
            f"(each within 1/{SKETCH_BINS} of that instant's spread). Run 0 appears when clicked in the legend.")


def roc_figure(metrics: dict | None) -> dict | None:
    """Algorithm 1's ROC over the threshold delta (metrics.json ``detection.roc``), the seed's
    delta = 0.5 m and a cautious 2 m marked, as the PNG (plots.py) marks them."""
    roc = (metrics or {}).get("detection", {}).get("roc") if isinstance((metrics or {}).get("detection"), dict) else None
    if not roc or all(x is None for x in roc["detection_rate"]):
        return None
    fpr = np.array([np.nan if x is None else x for x in roc["false_alarm_rate"]], dtype=float)
    tpr = np.array([np.nan if x is None else x for x in roc["detection_rate"]], dtype=float)
    delta = np.asarray(roc["delta"], dtype=float)
    data = [{"type": "scatter", "mode": "lines+markers", "name": "Algorithm 1", "x": ix.numbers(fpr),
             "y": ix.numbers(tpr), "customdata": ix.numbers(delta), "line": {"color": ix.TAB10[0], "width": 1.5},
             "marker": {"size": 5}, "hovertemplate": "δ = %{customdata:.3g} m<br>false alarms %{x:.3g}<br>"
                                                      "detected %{y:.3g}<extra></extra>"},
            {"type": "scatter", "mode": "lines", "name": "chance", "x": [0, 1], "y": [0, 1], "hoverinfo": "skip",
             "line": {"color": "#999", "width": 1, "dash": "dot"}}]
    notes = []
    for d in (0.5, 2.0):  # the seed's delta, and a cautious one
        k = int(np.argmin(np.abs(delta - d)))
        if np.isfinite(fpr[k]) and np.isfinite(tpr[k]):
            notes.append({"x": float(fpr[k]), "y": float(tpr[k]), "text": f"δ = {delta[k]:g} m", "showarrow": True,
                          "arrowhead": 0, "ax": 30, "ay": 20 if d < 1 else -20, "font": {"size": 11}})
    lay = ix.layout("detection ROC over δ", "false-alarm rate (honest links)", "detection rate (attacked links)",
                    annotations=notes)
    lay["xaxis"]["range"] = lay["yaxis"]["range"] = [-0.02, 1.02]
    return ix.spec("roc", "", data, lay, png="plots/roc.png")


def build_figures(run_dir: Path, vehicles: VehicleSeries | None, links: LinkSeries | None) -> list[dict]:
    """Every interactive figure of a platoon run folder, in page order."""
    run_dir = Path(run_dir)
    manifest = load_json(run_dir / "manifest.json") or {}
    metrics = load_json(run_dir / "metrics.json")
    metrics = metrics if isinstance(metrics, dict) else None
    windows = _attack_windows(manifest)
    band = (metrics or {}).get("settling_band")
    band = float(band) if isinstance(band, (int, float)) and not isinstance(band, bool) and band > 0 else None
    onsets = _flag_onsets(links)
    out = []
    if vehicles is not None:
        out.append(vehicle_figure("positions", "position", "m", vehicles, "position", skip_leader=False,
                                  windows=windows))
        out.append(vehicle_figure("spacing_errors", "spacing error", "m", vehicles, "spacing_error",
                                  skip_leader=True, windows=windows, settling_band=band, onsets=onsets))
        out.append(vehicle_figure("speeds", "speed", "m/s", vehicles, "speed", skip_leader=False, windows=windows))
        out.append(acceleration_figure(vehicles, windows))
    if links is not None:
        out.append(age_figure(links, windows))
        out.append(link_statistics_figure(links, loss_estimate(links, run_dir, manifest)))
        out.append(gains_figure(links, windows))
        out.append(detection_figure(links, windows))
    out.append(metric_distributions_figure(metrics))
    out.append(roc_figure(metrics))
    out = [f for f in out if f is not None]
    n_runs = vehicles.n_runs if vehicles is not None else 1
    for f in out:
        f["caption"] = CAPTIONS.get(f["name"], f["name"].replace("_", " "))
        if not windows:  # no attack: no shading to explain
            f["caption"] = f["caption"].replace("; shaded red: attack windows", "")
        if not onsets:
            f["caption"] = f["caption"].replace("; x: where the detection flags a link", "")
        if n_runs > 1 and f["name"] in ("spacing_errors", "speeds"):
            f["caption"] += _band_note(n_runs)
        if f["name"] == "link_statistics" and not any(d.get("xaxis") == "x2" for d in f["data"]):
            f["caption"] = f["caption"].split("; beacons lost")[0] + " (no beacon-loss estimate: prescribed " \
                "delays, or the age recorded more sparsely than the beacons are sent)."
    return out
