"""The platoon kind: a leader and N followers, any controller (the seed's adaptive
synchronization, the PLEXE family, resilient consensus ...), the beacon network or
prescribed delays, attacks, Monte Carlo runs, and the SUMO back-end.

Run folder: ``timeseries.parquet`` (run, time, vehicle, position, speed, acceleration,
control, spacing_error, gap, speed_error [+ per-vehicle controller records]),
``links.parquet`` (run, time, receiver, sender, age [+ per-link controller records]),
metrics from :mod:`platoonlab.analysis.metrics`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..analysis.metrics import MetricsAccumulator
from ..components.metrics_run import ExtraMetrics
from ..core.resources import Footprint, gib, runs_per_chunk
from ..kinds.contract import SUMO_BACKEND, Execution, Requirement, ScenarioKind
from ..network.beacons import BeaconConfig
from ..scenario.schema import Scenario, SumoBackendSpec


def _order(x: np.ndarray) -> np.ndarray:
    """(R, B, M) -> rows ordered (run, time, m)."""
    return np.ascontiguousarray(np.transpose(x, (1, 0, 2))).ravel()


def timeseries_table(result, first_run: int = 0) -> pa.Table:
    """Tidy long table, one row per (run, time, vehicle), sorted in that order; the batch's
    runs are numbered from ``first_run``."""
    R, B, N = result.position.shape
    nan_leader = lambda x: np.concatenate([np.full((R, B, 1), np.nan), x], axis=2)  # noqa: E731
    columns = {
        "run": np.repeat(np.arange(first_run, first_run + B, dtype=np.int32), R * N),
        "time": np.tile(np.repeat(result.time, N), B),
        "vehicle": np.tile(np.arange(N, dtype=np.int32), R * B),
        "position": _order(result.position),
        "speed": _order(result.speed),
        "acceleration": _order(result.acceleration),
        "control": _order(result.control),
        "spacing_error": _order(nan_leader(result.spacing_error)),
        "gap": _order(nan_leader(result.gap)),
        "speed_error": _order(result.speed - result.speed[:, :, :1]),
    }
    for name, values in getattr(result, "vehicle_records", {}).items():
        columns[name] = _order(values)
    # The leader has no predecessor: its gap and spacing error are null, not NaN.
    for name in ("spacing_error", "gap"):
        columns[name] = pa.array(columns[name], mask=np.isnan(columns[name]))
    return pa.table(columns)


def links_table(result, links, first_run: int = 0) -> pa.Table:
    """Per-link information age (and controller records), one row per (run, time, link)."""
    R, B, E = result.age.shape
    columns = {
        "run": np.repeat(np.arange(first_run, first_run + B, dtype=np.int32), R * E),
        "time": np.tile(np.repeat(result.time, E), B),
        "receiver": np.tile(links.receiver.astype(np.int32), R * B),
        "sender": np.tile(links.sender.astype(np.int32), R * B),
        "age": _order(result.age),
    }
    for name, values in result.link_records.items():
        columns[name] = _order(values)
    return pa.table(columns)


def attack_windows(model) -> list[dict]:
    """Every attack's active intervals [start, stop) within the run, for plots and reports."""
    horizon = model.grid.n_steps * model.grid.dt
    out = []
    for attack in model.attacks:
        s = attack.schedule
        if s.period is None:
            spans = [(s.start, min(s.stop, horizon))]
        else:
            starts = np.arange(s.start, min(s.stop, horizon), s.period)
            spans = [(a, min(a + s.duration, s.stop, horizon)) for a in starts]
        out.append({"type": type(attack).__name__, "targets": list(getattr(attack, "targets", ())),
                    "windows": [[float(a), float(b)] for a, b in spans if b > a]})
    return out


#: Tables larger than this get a note with the record-period hint [B].
LARGE_TABLES = 512 * 2**20


def footprint(model) -> Footprint:
    """Memory of one run while simulated and tabled, and its tidy rows (docs/architecture.md).

    Recorded: states (N x 4), ages and per-link records (E x (1 + L)), per-vehicle records
    (N x V), float64 at every recorded instant; tables: 4 + 8 + 4 bytes of keys and 8 per
    float per row, built from transposed copies (twice the size while converting)."""
    grid = model.grid
    n_rec = grid.n_steps // grid.record_every + 1
    n, e = model.vehicles.n, model.links.size
    link_fields = 1 + len(getattr(model.controller, "link_records", ()))
    vehicle_fields = len(getattr(model.controller, "vehicle_records", ()))
    recorded = n_rec * (n * (4 + vehicle_fields) + e * link_fields) * 8
    tables = n_rec * (n * (16 + 8 * (7 + vehicle_fields)) + e * (20 + 8 * link_fields))
    every = grid.record_every * grid.dt
    hint = (f"simulation.record_period = {10 * every:g} s (now {every:g} s) records 10x less"
            if n_rec > 20 else "fewer runs or vehicles")
    return Footprint(memory_per_run=recorded + 2 * tables, table_bytes_per_run=tables, hint=hint)


class LeaderTracking:
    """How far the leader's speed strays from its profile over the runs, beside what the
    profile asks of it (its acceleration against the leader's command limits): the report's
    warning when the leader cannot do what the scenario describes (manifest ``leader``)."""

    def __init__(self, model):
        self.time = model.grid.time
        self.v_ref, self.a_ref = model.leader_speed, model.leader_accel
        self.limits = (float(model.vehicles.u_min[0]), float(model.vehicles.u_max[0]))
        self.worst = 0.0

    def add(self, result) -> None:
        v_ref = np.interp(result.time, self.time, self.v_ref)
        with np.errstate(invalid="ignore"):
            error = np.nanmax(np.abs(result.speed[:, :, 0] - v_ref[:, None]), initial=0.0)
        self.worst = max(self.worst, float(error) if np.isfinite(error) else math.inf)

    def finish(self) -> dict:
        return {"speed_error_max": self.worst, "profile_speed_range": [float(self.v_ref.min()), float(self.v_ref.max())],
                "profile_accel_range": [float(self.a_ref.min()), float(self.a_ref.max())],
                "command_limits": list(self.limits)}


def _num(value) -> str:
    """A metric for the summary line; metrics.json holds null where the run gave NaN (diverged)."""
    return "n/a" if value is None else f"{value:.3f}"


#: Controllers with figures of their own, after the platoon's: type -> module with
#: ``controller_figures(run_dir, pngs) -> (Plotly specs, PNGs written)`` and ``PNG_CAPTIONS``.
CONTROLLER_PLOTS = {"dmpc": "platoonlab.report.dmpc_figures"}


def _controller_plots(controller: str | None):
    """The figures module of a controller with its own figures, else None."""
    if controller not in CONTROLLER_PLOTS:
        return None
    import importlib

    return importlib.import_module(CONTROLLER_PLOTS[controller])


def _channel(model) -> str | None:
    """The beacons' channel: "80211p analytical" / "80211p frame", "stochastic", or None."""
    if not isinstance(model.network, BeaconConfig):
        return None
    radio = model.network.radio
    return "stochastic" if radio is None else f"{getattr(radio, 'kind', '80211p')} {radio.level}"


class PlatoonKind(ScenarioKind):
    name = "platoon"
    summary = "a leader and N followers under one controller, network, attacks and back-end"
    commands = frozenset({"run", "validate", "report", "compare", "certify"})
    required_files = ("metrics.json", "timeseries.parquet", "links.parquet")

    @property
    def schema(self):
        return Scenario

    def requirements(self, scenario) -> list[Requirement]:
        out = []
        if isinstance(scenario.backend, SumoBackendSpec):
            out += list(SUMO_BACKEND)
        solver = getattr(scenario.controller, "solver", None)
        if scenario.controller.type == "dmpc" and solver is not None:
            from ..scenario.dmpc import SOLVER_MODULES

            out += [Requirement(m, "mpc", "controller.solver", f"the {solver} DMPC solver") for m in SOLVER_MODULES[solver]]
        return out

    def command_requirements(self, command: str) -> list[Requirement]:
        if command == "certify":
            return [Requirement("cvxpy", "lmi", "certify", "certification (LMI solves)"),
                    Requirement("clarabel", "lmi", "certify", "certification (LMI solves)")]
        return []

    def build(self, loaded):
        from ..scenario.build import build_model

        return build_model(loaded)

    def vehicle_count(self, scenario) -> int:
        return scenario.platoon.followers + 1

    def footprint(self, loaded) -> Footprint:
        return footprint(self.build(loaded))

    def execute(self, loaded, progress=None, sink=None, runs: range | None = None) -> Execution:
        """Simulate in chunks of runs (batch == singles, bit for bit, so the chunking changes
        no number), each chunk's rows written to ``sink`` and reduced to metrics at once."""
        from ..core.rng import RunKey
        from .run import execute_runs

        sc = loaded.scenario
        model = self.build(loaded)
        keys = [RunKey(sc.seed, b) for b in (range(sc.runs) if runs is None else runs)]
        steps = model.grid.n_steps
        fp = footprint(model)
        # A SUMO back-end keeps one folder per run; a controller with its own metrics reads every run.
        whole = isinstance(sc.backend, SumoBackendSpec) or hasattr(model.controller, "extra_metrics")
        chunk = len(keys) if whole else runs_per_chunk(fp, len(keys))
        metrics = MetricsAccumulator(sc.metrics.settling_band, sc.metrics.string_amplification_floor)
        extra_metrics = ExtraMetrics(sc.metrics.extra) if sc.metrics.extra else None
        wanted = {name: sink.accepts(name) for name in ("timeseries", "links")}
        elapsed, output, radio = 0.0, None, None
        leader = LeaderTracking(model)
        for first in range(0, len(keys), chunk):
            batch = keys[first:first + chunk]
            done = first // chunk * (steps + 1)
            report = None if progress is None else (
                lambda k, done=done: progress(done + k, -(-len(keys) // chunk) * (steps + 1)))
            output = execute_runs(loaded, model, batch, report)
            elapsed += output.elapsed
            metrics.add(output.result)
            if extra_metrics is not None:
                extra_metrics.add(output.result)
            leader.add(output.result)
            part = getattr(output.result, "radio", None)  # an 802.11p channel's counts
            if part is not None:
                radio = part if radio is None else radio.merge(part)
            if wanted["timeseries"]:
                sink.write("timeseries", timeseries_table(output.result, batch[0].index))
            if wanted["links"]:
                sink.write("links", links_table(output.result, model.links, batch[0].index))
        result = output.result
        per_run = metrics.per_run()
        if radio is not None and radio.run_pdr is not None:  # a radio channel's beacons delivered / sent
            per_run["pdr"] = radio.run_pdr
        metrics = metrics.finish()
        if extra_metrics is not None:  # metric components (components/metric.py)
            metrics["extra"], values = extra_metrics.finish()
            per_run.update(values)
        extra = getattr(model.controller, "extra_metrics", None)
        if extra is not None:
            metrics["controller"] = extra(result)
        if radio is not None:
            from ..network.outputs import network_metrics

            metrics["network"] = network_metrics(radio, model.network.radio, model.links.receiver, model.links.sender)
        overall = metrics["overall"]
        summary = [f"{sc.name}: simulated {sc.runs} x {steps} steps in {elapsed:.2f} s"
                   + (f" ({-(-len(keys) // chunk)} chunks of {chunk} runs)" if chunk < len(keys) else ""),
                   "  max |spacing error| {} m, min gap {} m, collisions {}".format(
                       _num(overall.get("spacing_error_max")), _num(overall.get("min_gap")),
                       overall.get("collisions"))]
        tables = fp.table_bytes_per_run * len(keys)
        if tables > LARGE_TABLES:
            summary.append(f"  note: {gib(tables)} of tables before compression; {fp.hint}")
        manifest = {
            "engine": getattr(result, "engine", "numpy"),
            "integrator": model.integrator,
            "n_vehicles": model.vehicles.n,
            "topology": sc.topology.type,
            "controller": sc.controller.type,
            "network": "beacon" if isinstance(model.network, BeaconConfig) else "prescribed-delay",
            "channel": _channel(model),
            "backend": sc.backend.type,
            "attack_windows": attack_windows(model),
            "leader": leader.finish(),
            "runs_per_chunk": chunk,
        }
        one_batch = chunk == len(keys)
        return Execution(manifest, metrics, {}, summary, elapsed, result=output if one_batch else None,
                         extra_dirs=dict(output.extra_dirs), keep=list(output._keep), per_run=per_run)

    def write_plots(self, run_dir: Path, static: bool = False, interactive: bool = True) -> list[Path]:
        """From one batched read of the Parquet files: the interactive figures
        (plots/figures.json), the bird's-eye scene the page animates, the PNGs the page does
        not draw itself (all of them with ``static`` or when not ``interactive``), the video with
        ``static``; then the controller's own figures."""
        from ..report.birdseye import write_animation
        from ..report.birdseye_scene import platoon_scene
        from ..report.interactive import write_figures
        from ..report.page import load_json
        from ..report.platoon_figures import build_figures
        from ..report.plots import PLOT_NAMES, write_plots
        from ..report.reduce import read_series, scenario_name
        from ..report.scene import SCENE_FILE, write_scene

        from ..report.radio import pdr_figure, write_pdr_plot

        run_dir = Path(run_dir)
        series = read_series(run_dir)
        figures = build_figures(run_dir, *series)
        pdr = pdr_figure(run_dir)  # radio channels: PDR against distance
        figures += [pdr] if pdr is not None else []
        extra = _controller_plots((load_json(run_dir / "manifest.json") or {}).get("controller"))
        extra_written = []
        if extra is not None:  # the controller's figures follow the platoon's, drawn by the page too
            specs, extra_written = extra.controller_figures(run_dir, pngs=static or not interactive)
            figures += specs
        written = [write_figures(run_dir / "plots", figures)]
        drawn_by_page = {f["name"] for f in figures} if interactive and not static else set()
        written += write_plots(run_dir, series, names=[n for n in PLOT_NAMES if n not in drawn_by_page])
        title = f"{scenario_name(run_dir)}: bird's-eye view"
        scene = platoon_scene(run_dir, series[0], series[1], title) if series[0] is not None else None
        if scene is not None:
            written.append(write_scene(run_dir / "plots", scene))
        else:
            (run_dir / "plots" / SCENE_FILE).unlink(missing_ok=True)
        if static and series[0] is not None:
            written += write_animation(run_dir, series[0], series[1], title)
        if pdr is None or static or not interactive:
            png = write_pdr_plot(run_dir)  # also removes a stale one
            written += [png] if png is not None else []
        return written + extra_written

    def report_sections(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        from ..report.platoon import sections

        return sections(run_dir, metrics)

    def report_figures(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        """The animation, the interactive figures (each with its PNG), the PNGs that have no
        interactive counterpart, then the controller's own figures."""
        from ..report.page import Figure
        from ..report.platoon import animation_figures, figures, interactive_figures

        interactive = interactive_figures(run_dir)
        covered = {f.path for f in interactive if f.path}
        out = animation_figures(run_dir) + interactive
        out += [f for f in figures(run_dir, (metrics or {}).get("runs", manifest.get("runs"))) if f.path not in covered]
        if (run_dir / "plots" / "pdr.png").is_file() and "plots/pdr.png" not in covered:
            from ..report.radio import CAPTION

            out.append(Figure("plots/pdr.png", CAPTION))
        extra = _controller_plots(manifest.get("controller"))
        if extra is not None:  # PNGs without a figure of figures.json: a folder from before them
            drawn = {f.stem for f in interactive}
            out += [Figure(f"plots/{name}", caption) for name, caption in extra.PNG_CAPTIONS.items()
                    if Path(name).stem not in drawn and (run_dir / "plots" / name).is_file()]
        return out


KIND = PlatoonKind()
