"""The platoon kind: a leader and N followers, any controller (the seed's adaptive
synchronization, the PLEXE family, resilient consensus ...), the beacon network or
prescribed delays, attacks, Monte Carlo runs, and the SUMO back-end.

Run folder: ``timeseries.parquet`` (run, time, vehicle, position, speed, acceleration,
control, spacing_error, gap, speed_error [+ per-vehicle controller records]),
``links.parquet`` (run, time, receiver, sender, age [+ per-link controller records]),
metrics from :mod:`platoonlab.analysis.metrics`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from ..analysis.metrics import compute_metrics
from ..network.beacons import BeaconConfig
from ..scenario.schema import Scenario, SumoBackendSpec
from .contract import Execution, Requirement, ScenarioKind


def _order(x: np.ndarray) -> np.ndarray:
    """(R, B, M) -> rows ordered (run, time, m)."""
    return np.ascontiguousarray(np.transpose(x, (1, 0, 2))).ravel()


def timeseries_table(result) -> pa.Table:
    """Tidy long table, one row per (run, time, vehicle), sorted in that order."""
    R, B, N = result.position.shape
    nan_leader = lambda x: np.concatenate([np.full((R, B, 1), np.nan), x], axis=2)  # noqa: E731
    columns = {
        "run": np.repeat(np.arange(B, dtype=np.int32), R * N),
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


def links_table(result, links) -> pa.Table:
    """Per-link information age (and controller records), one row per (run, time, link)."""
    R, B, E = result.age.shape
    columns = {
        "run": np.repeat(np.arange(B, dtype=np.int32), R * E),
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


def _num(value) -> str:
    """A metric for the summary line; metrics.json holds null where the run gave NaN (diverged)."""
    return "n/a" if value is None else f"{value:.3f}"


class PlatoonKind(ScenarioKind):
    name = "platoon"
    summary = "a leader and N followers under one controller, network, attacks and back-end"
    commands = frozenset({"run", "validate", "report", "compare", "certify"})
    required_files = ("metrics.json", "timeseries.parquet", "links.parquet")

    @property
    def schema(self):
        return Scenario

    def requirements(self, scenario) -> list[Requirement]:
        if isinstance(scenario.backend, SumoBackendSpec):
            return [Requirement("libsumo", "sumo", "backend.type", "the SUMO back-end"),
                    Requirement("sumo", "sumo", "backend.type", "the SUMO back-end")]
        return []

    def command_requirements(self, command: str) -> list[Requirement]:
        if command == "certify":
            return [Requirement("cvxpy", "lmi", "certify", "certification (LMI solves)"),
                    Requirement("clarabel", "lmi", "certify", "certification (LMI solves)")]
        return []

    def build(self, loaded):
        from ..scenario.build import build_model

        return build_model(loaded)

    def execute(self, loaded, progress=None) -> Execution:
        from ..run.runner import execute

        sc = loaded.scenario
        steps = int(round(sc.simulation.duration / sc.simulation.dt))
        output = execute(loaded, progress=None if progress is None else (lambda k: progress(k, steps)))
        result, model = output.result, output.model
        metrics = compute_metrics(result, sc.metrics.settling_band)
        extra = getattr(model.controller, "extra_metrics", None)
        if extra is not None:
            metrics["controller"] = extra(result)
        overall = metrics["overall"]
        summary = [f"{sc.name}: simulated {sc.runs} x {steps} steps in {output.elapsed:.2f} s",
                   "  max |spacing error| {} m, min gap {} m, collisions {}".format(
                       _num(overall.get("spacing_error_max")), _num(overall.get("min_gap")),
                       overall.get("collisions"))]
        manifest = {
            "engine": getattr(result, "engine", "numpy"),
            "integrator": model.integrator,
            "n_vehicles": model.vehicles.n,
            "topology": sc.topology.type,
            "controller": sc.controller.type,
            "network": "beacon" if isinstance(model.network, BeaconConfig) else "prescribed-delay",
            "backend": sc.backend.type,
            "attack_windows": attack_windows(model),
        }
        tables = {"timeseries": timeseries_table(result), "links": links_table(result, model.links)}
        return Execution(manifest, metrics, tables, summary, output.elapsed, result=output,
                         extra_dirs=dict(output.extra_dirs), keep=list(output._keep))

    def write_plots(self, run_dir: Path) -> list[Path]:
        from ..report.plots import write_plots

        return write_plots(run_dir)

    def report_sections(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        from ..report.platoon import sections

        return sections(run_dir, metrics)

    def report_figures(self, run_dir: Path, manifest: dict, metrics: dict | None) -> list:
        from ..report.platoon import figures

        return figures(run_dir, (metrics or {}).get("runs", manifest.get("runs")))


KIND = PlatoonKind()
