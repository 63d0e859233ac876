"""Run a junction scenario and write its run folder (data, metrics, plots, animation)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..core.rng import run_keys
from ..run.folders import atomic_folder
from ..run.results import scenario_identity
from ..scenario.load import LoadedScenario, dump
from ..core.timegrid import TimeGrid
from ..scenario.build import _attacks
from .build import detection_of, gains_of, junction_of, network_of, vehicles_of
from .crossing import CrossingResult, simulate_crossing
from .metrics import aggregate_detection, crossing_metrics, occupancy


@dataclass
class JunctionOutput:
    loaded: LoadedScenario
    results: list[CrossingResult]  # one per run (random arrivals differ between runs)
    baselines: list[CrossingResult | None]
    metrics: dict
    elapsed: float


def execute_junction(loaded: LoadedScenario) -> JunctionOutput:
    sc = loaded.scenario
    junction, gains = junction_of(sc), gains_of(sc)
    coordinated = sc.control.type == "virtual-platoon"
    every = max(1, int(round(sc.record_period / sc.dt)))
    start = time.perf_counter()
    results, baselines, per_run = [], [], []
    for key in run_keys(sc.seed, sc.runs):
        vehicles = vehicles_of(sc, junction, key)
        net = network_of(sc, len(vehicles), loaded.base_dir)
        # "all" targets every vehicle here (there is no leader to spare).
        specs = [a.model_copy(update={"targets": list(range(len(vehicles)))})
                 if getattr(a, "targets", None) == "all" else a for a in sc.attacks]
        attacks = _attacks(specs, len(vehicles), grid_of(sc))
        res = simulate_crossing(junction, vehicles, gains, sc.dt, sc.duration, net, [key], coordinated, every,
                                attacks, detection_of(sc))
        base = None
        if sc.baseline and coordinated:
            base = simulate_crossing(junction, vehicles, gains, sc.dt, sc.duration, net, [key], False, every,
                                     attacks)
        results.append(res)
        baselines.append(base)
        per_run.append(crossing_metrics(res, base))
    metrics = _aggregate(per_run)
    return JunctionOutput(loaded, results, baselines, metrics, time.perf_counter() - start)


def grid_of(sc) -> TimeGrid:
    return TimeGrid.build(sc.dt, sc.duration, sc.record_period)


def _aggregate(per_run: list[dict]) -> dict:
    keys = per_run[0].keys()
    out = {"runs": len(per_run), "per_run": per_run}
    summary = {}
    for k in keys:
        values = [r[k] for r in per_run if r.get(k) is not None]
        if k == "detection":
            summary[k] = aggregate_detection(values)
        elif not values:
            summary[k] = None
        elif k in ("conflicts", "conflicts_baseline", "cleared"):
            summary[k] = int(np.sum(values))
        elif k == "min_crossing_gap":
            summary[k] = float(np.min(values))
        else:
            summary[k] = float(np.mean(values))
    out["overall"] = summary
    return out


def write_junction_folder(output: JunctionOutput, out_dir: Path, force: bool = False, report: bool = True) -> Path:
    sc = output.loaded.scenario
    with atomic_folder(out_dir, force) as tmp:
        resolved = dump(sc)
        (tmp / "scenario.toml").write_text(resolved)
        manifest = {**scenario_identity(output.loaded, resolved, output.elapsed), "kind": "junction",
                    "seed": sc.seed, "runs": sc.runs, "dt": sc.dt, "duration": sc.duration,
                    "record_period": sc.record_period, "control": sc.control.type}
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
        metrics = dict(output.metrics)
        metrics["occupancy_run0"] = _occupancy_table(output.results[0])
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        pq.write_table(_table(output.results), tmp / "timeseries.parquet")
        if report:
            from .plots import write_junction_report

            write_junction_report(tmp, output, animation=sc.animation)
    return Path(out_dir)


def _occupancy_table(res: CrossingResult) -> list[dict]:
    occ = occupancy(res)[0]
    return [{"vehicle": i, "route": v.route.name, "mass": v.mass, "ca_entry": _num(occ[i, 0]),
             "ca_exit": _num(occ[i, 1])} for i, v in enumerate(res.vehicles)]


def _num(x):
    return None if np.isnan(x) else float(x)


def _table(results: list[CrossingResult]) -> pa.Table:
    cols = {k: [] for k in ("run", "time", "vehicle", "route", "s", "distance_to_ca", "speed", "acceleration",
                            "rank")}
    for b, res in enumerate(results):
        R, _, n = res.s.shape
        cols["run"].append(np.full(R * n, b, dtype=np.int32))
        cols["time"].append(np.repeat(res.time, n))
        cols["vehicle"].append(np.tile(np.arange(n, dtype=np.int32), R))
        cols["route"].append(np.tile(np.array([v.route.name for v in res.vehicles]), R))
        cols["s"].append(res.s[:, 0].ravel())
        cols["distance_to_ca"].append(res.p[:, 0].ravel())
        cols["speed"].append(res.v[:, 0].ravel())
        cols["acceleration"].append(res.a[:, 0].ravel())
        cols["rank"].append(res.rank[:, 0].ravel().astype(np.int32))
    return pa.table({k: np.concatenate(v) for k, v in cols.items()})
