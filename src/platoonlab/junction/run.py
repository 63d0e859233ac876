"""Run a junction scenario: one crossing per run (and its uncoordinated baseline), metrics and tables."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from functools import partial, reduce

import numpy as np
import pyarrow as pa

from ..core.rng import RunKey
from ..network.outputs import network_metrics
from ..network.radio.stats import RadioStats
from ..core.timegrid import TimeGrid
from ..scenario.build import attack_models
from ..scenario.load import LoadedScenario
from .build import detection_of, gains_of, guard_of, junction_of, network_of, vehicles_of
from .crossing import CrossingResult, simulate_crossings
from .metrics import aggregate_detection, crossing_metrics, liar_starts, occupancy

RECORD_BYTES = 256 * 2**20  # a batch's records, so that many runs do not need them all at once


@dataclass
class JunctionOutput:
    loaded: LoadedScenario
    results: list[CrossingResult]  # one per run (random arrivals differ between runs)
    baselines: list[CrossingResult | None]
    metrics: dict
    elapsed: float


def execute_junction(loaded: LoadedScenario, progress=None, runs: range | None = None,
                     batch: int | None = None) -> JunctionOutput:
    """Every run's crossing (or those of ``runs``), simulated ``batch`` runs at a time (by
    default as many as RECORD_BYTES hold), each run with its own vehicles; ``progress(done,
    total)`` after each batch."""
    sc = loaded.scenario
    start = time.perf_counter()
    junction = junction_of(sc)
    keys = [RunKey(sc.seed, b) for b in (range(sc.runs) if runs is None else runs)]
    fleets = [vehicles_of(sc, junction, key) for key in keys]
    n = len(fleets[0])  # the same in every run
    net = network_of(sc, n, loaded.base_dir)
    results, baselines, channels = [], [], []
    for done, base, channel in _batches(sc, junction, net, fleets, keys, batch or runs_per_batch(sc, n)):
        results += done
        baselines += base
        channels.append(channel)
        if progress is not None:
            progress(len(results), len(keys))
    per_run = [crossing_metrics(res, base) for res, base in zip(results, baselines)]
    for metrics_of_run, res in zip(per_run, results):
        if res.radio is not None:  # beacons delivered / sent over every link of the run (a campaign's pdr)
            metrics_of_run["pdr"] = float(res.radio.run_pdr[0])
    metrics = _aggregate(per_run)
    if channels[0] is not None:  # the coordinated crossings' channel (the baseline's beacons steer nothing)
        radio = channel_totals([res.radio for res in results], channels)
        metrics["network"] = network_metrics(radio, net.radio, results[0].links.receiver, results[0].links.sender)
    return JunctionOutput(loaded, results, baselines, metrics, time.perf_counter() - start)


def _batches(sc, junction, net, fleets: list, keys: list[RunKey], size: int):
    """(coordinated crossings, baselines or Nones, the batch's channel counts) of ``size`` runs at a time."""
    n = len(fleets[0])
    # "all" targets every vehicle here (there is no leader to spare).
    specs = [a.model_copy(update={"targets": list(range(n))}) if getattr(a, "targets", None) == "all" else a
             for a in sc.attacks]
    crossing = partial(simulate_crossings, junction, gains=gains_of(sc), dt=sc.simulation.dt,
                       duration=sc.simulation.duration, beacons=net, record_every=steps_per_record(sc),
                       attacks=attack_models(specs, n, grid_of(sc)))
    coordinated = sc.control.type == "virtual-platoon"
    for first in range(0, len(keys), size):
        runs = {"fleets": fleets[first:first + size], "keys": keys[first:first + size]}
        done, channel = crossing(**runs, coordinated=coordinated, detection=detection_of(sc), guard=guard_of(sc))
        base = crossing(**runs, coordinated=False)[0] if sc.baseline and coordinated else [None] * len(done)
        yield done, base, channel


def steps_per_record(sc) -> int:
    return max(1, int(round(sc.simulation.record_period / sc.simulation.dt)))


def runs_per_batch(sc, n: int) -> int:
    """How many runs one batch simulates: their records (R, B, .) of the N vehicles and, with
    the detector, the N (N - 1) links, and the runs' own copies of them, within RECORD_BYTES."""
    records = int(round(sc.simulation.duration / sc.simulation.dt)) // steps_per_record(sc) + 1
    links = n * (n - 1) if detection_of(sc) is not None else 0
    per_run = 2 * records * 8 * (4 * n + 3 * links) * (2 if sc.baseline else 1)
    return max(1, RECORD_BYTES // per_run)


def channel_totals(run_channels: list, batch_channels: list):
    """The channel's counts over every run (radio/stats.RadioStats): the runs' own, summed in
    run order as one run at a time sums them, with the batches' latency histograms (a run's
    own has none)."""
    total = reduce(RadioStats.merge, run_channels)
    hists = [channel.latency_hist for channel in batch_channels]
    return replace(total, latency_hist=None if hists[0] is None else sum(hists[1:], hists[0]))


def grid_of(sc) -> TimeGrid:
    return TimeGrid.build(sc.simulation.dt, sc.simulation.duration, sc.simulation.record_period)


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


def _num(x):
    return None if np.isnan(x) else float(x)


def occupancy_rows(res: CrossingResult) -> list[dict]:
    """CA entry and exit of every vehicle of one run, for metrics.json."""
    occ = occupancy(res)[0]
    return [{"vehicle": i, "route": v.route.name, "mass": v.mass, "ca_entry": _num(occ[i, 0]),
             "ca_exit": _num(occ[i, 1])} for i, v in enumerate(res.vehicles)]


def crossing_table(results: list[CrossingResult], first_run: int = 0) -> pa.Table:
    """Tidy long table, one row per (run, time, vehicle): position is the arc length along
    the vehicle's route [m], distance_to_ca the seed's p_i [m], control the applied
    (saturated) acceleration command [m/s^2], rank the virtual-platoon rank (-1: none yet)."""
    cols = {k: [] for k in ("run", "time", "vehicle", "route", "position", "distance_to_ca", "speed", "control",
                            "rank")}
    for b, res in enumerate(results, first_run):
        R, _, n = res.s.shape
        cols["run"].append(np.full(R * n, b, dtype=np.int32))
        cols["time"].append(np.repeat(res.time, n))
        cols["vehicle"].append(np.tile(np.arange(n, dtype=np.int32), R))
        cols["route"].append(np.tile(np.array([v.route.name for v in res.vehicles]), R))
        cols["position"].append(res.s[:, 0].ravel())
        cols["distance_to_ca"].append(res.p[:, 0].ravel())
        cols["speed"].append(res.v[:, 0].ravel())
        cols["control"].append(res.a[:, 0].ravel())
        cols["rank"].append(res.rank[:, 0].ravel().astype(np.int32))
    return pa.table({k: np.concatenate(v) for k, v in cols.items()})


def detection_table(results: list[CrossingResult], first_run: int = 0) -> pa.Table | None:
    """One row per (run, time, link) of the runs' collaborative detection (None if it did not
    run): eps_ij [m] (NaN while not both members), flagged and engaged (0/1), and lie_start,
    the start of a falsification or replay of the sender [s] (inf: honest)."""
    if any(res.epsilon is None for res in results):
        return None
    cols = {k: [] for k in ("run", "time", "receiver", "sender", "epsilon", "flagged", "engaged", "lie_start")}
    for b, res in enumerate(results, first_run):
        R, _, E = res.epsilon.shape
        cols["run"].append(np.full(R * E, b, dtype=np.int32))
        cols["time"].append(np.repeat(res.time, E))
        cols["receiver"].append(np.tile(res.links.receiver.astype(np.int32), R))
        cols["sender"].append(np.tile(res.links.sender.astype(np.int32), R))
        cols["epsilon"].append(res.epsilon[:, 0].ravel())
        cols["flagged"].append(res.flagged[:, 0].ravel().astype(np.int8))
        cols["engaged"].append(res.engaged[:, 0].ravel().astype(np.int8))
        cols["lie_start"].append(np.tile(liar_starts(res), R))
    return pa.table({k: np.concatenate(v) for k, v in cols.items()})


VEHICLE_COLUMNS = ("arm", "turn", "model", "mass", "length", "a_min", "a_max", "v_max", "v_des", "s0", "v0")


def vehicles_table(results: list[CrossingResult], first_run: int = 0) -> pa.Table:
    """One row per (run, vehicle): its route and model, what the plots need to redraw a run."""
    rows = [(b, i, v) for b, res in enumerate(results, first_run) for i, v in enumerate(res.vehicles)]
    table = {"run": np.array([b for b, _, _ in rows], dtype=np.int32),
             "vehicle": np.array([i for _, i, _ in rows], dtype=np.int32)}
    for name in VEHICLE_COLUMNS:
        if name in ("arm", "turn"):
            table[name] = [getattr(v.route, name) for _, _, v in rows]
        elif name == "model":
            table[name] = [v.model for _, _, v in rows]
        else:
            table[name] = np.array([np.nan if getattr(v, name) is None else getattr(v, name) for _, _, v in rows],
                                   dtype=float)
    return pa.table(table)
