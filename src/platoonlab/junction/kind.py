"""The junction kind: vehicles crossing an unsignalized junction as a virtual platoon
(Petrillo 2018 seed, "Cooperative driving at traffic junction ... as Virtual Platoon").

Run folder: ``timeseries.parquet`` (run, time, vehicle, route, position = arc length along
the route, distance_to_ca, speed, control, rank), ``vehicles.parquet`` (each run's
vehicles: route, model), ``baseline.parquet`` (the uncoordinated baseline, when run),
metrics from :mod:`platoonlab.junction.metrics`.
"""

from __future__ import annotations

from html import escape
from pathlib import Path
from typing import NamedTuple

from ..kinds.contract import Execution, ScenarioKind


class JunctionModel(NamedTuple):
    """What run 0 of a junction scenario simulates."""

    junction: object  # junction.geometry.Junction
    vehicles: list  # junction.crossing.CrossingVehicle of run 0 (random arrivals differ per run)
    network: object  # network.beacons.BeaconConfig


def _num(value) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def _detection_table(d: dict) -> str:
    """Algorithm 1 on the virtual platoon: false positives, and per attacked link when it was detected."""
    from ..report.page import fmt_number

    head = (f'<p class="note">Threshold delta = {escape(fmt_number(d["delta"]))} m. False positives: '
            f'{d["false_positives"]} in {d["false_alarm_runs"]} of {d["runs"]} runs.</p>')
    if not d["attacked_links"]:
        return head
    cells = ("attack_start", "exposed_runs", "detected_runs", "never_engaged_runs", "time_to_detect_mean",
             "time_to_detect_max")
    rows = "".join(f"<tr><td class='row'>{escape(link)}</td>" + "".join(
        f"<td>{'—' if row[c] is None else escape(fmt_number(row[c]))}</td>" for c in cells) + "</tr>"
        for link, row in d["attacked_links"].items())
    titles = "".join(f"<th>{escape(c.replace('_', ' '))}</th>" for c in cells)
    return head + f"<table class='metrics'><tr><th class='row'>observer ← attacked</th>{titles}</tr>{rows}</table>"


def per_run_values(per_run: list[dict]) -> dict:
    """Each run's scalar metrics as arrays in run order (None -> NaN), detection flattened:
    ``detected`` (0/1, any attacked link detected), ``detection_time`` (earliest [s]) and
    ``false_positives``."""
    import numpy as np

    scalar = [k for k, v in per_run[0].items() if isinstance(v, (int, float)) or v is None]
    out = {k: np.array([np.nan if r.get(k) is None else float(r[k]) for r in per_run]) for k in scalar}
    if isinstance(per_run[0].get("detection"), dict):
        det = [r["detection"] for r in per_run]
        out["false_positives"] = np.array([float(d.get("false_positives", 0)) for d in det])
        times = [[row.get("time_to_detect_mean") for row in d.get("attacked_links", {}).values()] for d in det]
        if any(t for t in times):
            first = [min((x for x in t if x is not None), default=None) for t in times]
            out["detected"] = np.array([0.0 if f is None else 1.0 for f in first])
            out["detection_time"] = np.array([np.nan if f is None else f for f in first])
    return out


class JunctionKind(ScenarioKind):
    name = "junction"
    summary = "vehicles from the arms of an unsignalized junction crossing as a virtual platoon"
    commands = frozenset({"run", "validate", "report"})
    required_files = ("metrics.json", "timeseries.parquet", "vehicles.parquet", "scenario.toml")

    @property
    def schema(self):
        from ..scenario.junction import JunctionScenario

        return JunctionScenario

    def vehicle_count(self, scenario) -> int:
        return len(scenario.vehicles) if scenario.arrivals is None else scenario.arrivals.vehicles

    def footprint(self, loaded):
        """Every run is held until the tables are made (junction/run.py): 5 recorded float
        arrays per vehicle (s, p, v, a, rank), per link 3 more with detection, for the
        coordinated crossing and its baseline; tidy rows of ~68 B (9 columns), built from
        copies (twice while converting). A batch's records, while it is split into its runs'
        copies, are held twice (within run.RECORD_BYTES, below the tables' peak)."""
        from ..core.resources import Footprint
        from ..core.scale import Scale

        sc = loaded.scenario
        scale = Scale.of(sc.simulation, self.vehicle_count(sc))
        n, rec = scale.vehicles, scale.recorded
        crossings = 2 if sc.baseline and sc.control.type == "virtual-platoon" else 1
        links = n * (n - 1) if sc.detection is not None and sc.detection.enabled else 0
        recorded = rec * (5 * n * crossings + 3 * links) * 8
        tables = rec * (68 * n * crossings + 40 * links)
        return Footprint(memory_per_run=recorded + 2 * tables, table_bytes_per_run=tables, chunked=False,
                         hint="fewer runs, or a larger simulation.record_period")

    def build(self, loaded):
        """Run 0's :class:`JunctionModel`, raising InputError located in the file."""
        from ..core.errors import InputError
        from ..core.rng import run_keys
        from .build import junction_of, network_of, vehicles_of

        sc = loaded.scenario
        try:
            junction = junction_of(sc)
            vehicles = vehicles_of(sc, junction, run_keys(sc.seed, 1)[0])
            return JunctionModel(junction, vehicles, network_of(sc, len(vehicles), loaded.base_dir))
        except InputError as exc:
            raise exc.located(source=loaded.source) from None

    def execute(self, loaded, progress=None, sink=None, runs: range | None = None) -> Execution:
        from .run import crossing_table, detection_table, execute_junction, occupancy_rows, vehicles_table

        radio = self.build(loaded).network.radio
        output = execute_junction(loaded, progress, runs)
        sc = loaded.scenario
        first = 0 if runs is None else runs.start
        metrics = dict(output.metrics)
        metrics["occupancy_run0"] = occupancy_rows(output.results[0])
        tables = {"timeseries": lambda: crossing_table(output.results, first),
                  "vehicles": lambda: vehicles_table(output.results, first)}
        if all(b is not None for b in output.baselines):
            tables["baseline"] = lambda: crossing_table(output.baselines, first)
        if all(res.epsilon is not None for res in output.results):
            tables["links"] = lambda: detection_table(output.results, first)
        for name, table in tables.items():
            if sink.accepts(name):
                sink.write(name, table())
        m = metrics["overall"]
        summary = [f"{sc.name}: {sc.runs} run{'s' if sc.runs > 1 else ''} in {output.elapsed:.2f} s",
                   f"  conflicts {m['conflicts']}, min crossing gap {_num(m.get('min_crossing_gap'))} s, "
                   f"mean delay {_num(m.get('mean_delay'))} s"]
        manifest = {"control": sc.control.type, "n_vehicles": [len(r.vehicles) for r in output.results],
                    "baseline": "baseline" in tables,
                    "channel": "stochastic" if radio is None else f"{getattr(radio, 'kind', '80211p')} {radio.level}"}
        if "network" in metrics:
            pdr = [link["pdr"] for link in metrics["network"]["links"] if link["pdr"] is not None]
            summary.append(f"  beacons delivered: {min(pdr):.3f}-{max(pdr):.3f} per link, channel busy ratio "
                           f"{_num(metrics['network']['busy_ratio'])}")
        return Execution(manifest, metrics, {}, summary, output.elapsed, result=output,
                         per_run=per_run_values(metrics["per_run"]))

    def write_plots(self, run_dir: Path, static: bool = False, interactive: bool = True) -> list[Path]:
        """The interactive figures (plots/figures.json), the animated scene, the PNGs the page
        does not draw itself (all of them with ``static`` or when not ``interactive``), the video with ``static``."""
        from .figures import crossing_figures
        from .plots import read_crossing, write_plots
        from ..report.interactive import write_figures
        from ..report.junction_figures import build_figures
        from ..report.page import load_json
        from ..report.radio import pdr_figure, write_pdr_plot
        from ..report.reduce import scenario_name

        runs = (load_json(Path(run_dir) / "manifest.json") or {}).get("runs")
        crossing = read_crossing(run_dir)
        figures = build_figures(run_dir, scenario_name(Path(run_dir)), runs) + crossing_figures(crossing)
        pdr = pdr_figure(Path(run_dir))  # a radio channel's PDR against distance
        figures += [pdr] if pdr is not None else []
        written = [write_figures(Path(run_dir) / "plots", figures)]
        page_draws = tuple(Path(f["png"]).name for f in figures if f.get("png")) if interactive else ()
        written += write_plots(run_dir, static=static, page_draws=page_draws, crossing=crossing)
        if pdr is None or static or not interactive:
            png = write_pdr_plot(Path(run_dir))  # also removes a stale one
            written += [png] if png is not None else []
        return written

    def report_sections(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        from ..report.junction_tables import metrics_table, vehicles_table
        from ..report.page import Section

        if metrics is None:
            return [Section("Metrics", '<p class="note">No metrics.json in this folder.</p>')]
        runs = metrics.get("runs")
        overall = metrics.get("overall") or {}
        note = f'<p class="note">Over {escape(str(runs))} run(s); CA: the conflicting area.</p>'
        out = [Section("Metrics", note + metrics_table(overall))]
        vehicles = vehicles_table(run_dir, metrics.get("occupancy_run0"))
        if vehicles:
            out.append(Section("Vehicles", '<p class="note">Run 0: each vehicle by model and route (arm it '
                                           'comes from, its turn).</p>' + vehicles))
        if isinstance(overall.get("detection"), dict):
            out.append(Section("Detection", _detection_table(overall["detection"])))
        if isinstance(metrics.get("realtime"), dict):  # a deployed run (platoonlab deploy, docs/deploy.md)
            from ..report.realtime import realtime_section

            out.append(Section("Real time", realtime_section(metrics["realtime"])))
        return out

    def report_figures(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        """The animation (the scene the page plays, its video linked when ``--static`` wrote
        one), the interactive figures with their PNGs, then the other PNGs."""
        from .plots import ANIMATION_CAPTION, CAPTIONS
        from ..report.page import Figure
        from ..report.platoon import interactive_figures
        from ..report.scene import read_scene

        runs = manifest.get("runs")
        note = " Run 0 shown." if isinstance(runs, int) and runs > 1 else ""
        plots = run_dir / "plots"
        videos = [f"plots/{n}" for n in ("animation.mp4", "animation.gif") if (plots / n).is_file()]
        scene = read_scene(run_dir)
        animation = []
        if scene is not None:
            animation = [Figure(videos[0] if videos else None, ANIMATION_CAPTION + note, scene=scene, name="animation")]
        elif videos:
            animation = [Figure(videos[0], ANIMATION_CAPTION + note)]
        interactive = interactive_figures(run_dir)
        covered = {f.path for f in interactive if f.path}
        out = [Figure(f"plots/{name}", caption + note) for name, caption in CAPTIONS.items()
               if not name.startswith("animation.") and (plots / name).is_file() and f"plots/{name}" not in covered]
        if (plots / "pdr.png").is_file() and "plots/pdr.png" not in covered:
            from ..report.radio import CAPTION

            out.append(Figure("plots/pdr.png", CAPTION))
        return animation + interactive + out


KIND = JunctionKind()
