"""What the vehicle processes logged, turned into the run's arrays and ``realtime`` metrics.

Each vehicle wrote (vehicle.py) ``vehicle<i>.json`` (its incoming links and record layout),
``vehicle<i>.steps.bin`` (one row per control step: release, lateness, busy time, missed,
skipped, state, generation step and age per incoming link) and ``vehicle<i>.packets.bin``
(every beacon received: sender, sequence, t_gen, kernel t_rx, dropped by the emulation).
A killed process leaves its files up to its last flush; a partial last record is dropped.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.history import POS
from .process import PACKET_DTYPE, step_dtype


def read_logs(log_dir: Path, i: int):
    """(meta, step rows, packet rows) of vehicle i; a partial last record (a kill) is dropped."""
    meta_path = log_dir / f"vehicle{i}.json"
    if not meta_path.is_file():
        return None, None, None
    meta = json.loads(meta_path.read_text())
    dtype = step_dtype(len(meta["in_links"]), len(meta["records"]), len(meta.get("vehicle_records", [])))
    def rows(name, dt):
        path = log_dir / name
        data = path.read_bytes() if path.is_file() else b""
        return np.frombuffer(data[:len(data) // dt.itemsize * dt.itemsize], dtype=dt)
    return meta, rows(f"vehicle{i}.steps.bin", dtype), rows(f"vehicle{i}.packets.bin", PACKET_DTYPE)


def _percentiles(x: np.ndarray, scale: float = 1e3) -> dict:
    """p50 / p99 / max of x [s] in [ms] (None when empty)."""
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"p50_ms": None, "p99_ms": None, "max_ms": None}
    p50, p99 = np.percentile(x, [50, 99])
    return {"p50_ms": float(p50 * scale), "p99_ms": float(p99 * scale), "max_ms": float(x.max() * scale)}


@dataclass
class Collected:
    states: np.ndarray  # (K+1, N, 4), NaN where a vehicle's process did not log
    ages: np.ndarray  # (K+1, E) measured age [s]
    gen: np.ndarray  # (K+1, E) generation step used
    records: dict  # name -> (K+1, E)
    last_step: np.ndarray  # (N,) last step each vehicle logged (-1: none)
    realtime: dict
    vehicle_records: dict = field(default_factory=dict)  # name -> (K+1, N), each vehicle its own column (DMPC)


def collect(model, log_dir: Path, vehicles: list[int], start_ns: int) -> Collected:
    K1, N, E = model.grid.n_steps + 1, model.vehicles.n, model.links.size
    dt = model.grid.dt
    names = tuple(getattr(model.controller, "link_records", ()))
    states = np.full((K1, N, 4), np.nan)
    ages = np.full((K1, E), np.nan)
    gen = np.full((K1, E), -1, dtype=np.int64)
    records = {name: np.full((K1, E), np.nan) for name in names}
    vehicle_records = {name: np.full((K1, N), np.nan) for name in getattr(model.controller, "vehicle_records", ())}
    last = np.full(N, -1)
    per_vehicle, packets, sent = {}, {}, {}
    lateness_all, misses_all, steps_all = [], 0, 0
    for i in vehicles:
        meta, steps, pk = read_logs(log_dir, i)
        if meta is None or steps.size == 0:
            per_vehicle[str(i)] = {"steps": 0}
            continue
        ok = steps["step"] < K1
        steps = steps[ok]
        k = steps["step"]
        states[k, i] = steps["state"]
        last[i] = int(k.max())
        ins = np.asarray(meta["in_links"], dtype=int)
        if ins.size:
            ages[k[:, None], ins[None]] = steps["age"]
            gen[k[:, None], ins[None]] = steps["gen"]
            for q, name in enumerate(meta["records"]):
                records[name][k[:, None], ins[None]] = steps["records"][:, q]
        for q, name in enumerate(meta.get("vehicle_records", [])):
            vehicle_records[name][k, i] = steps["vrec"][:, q]
        run = steps["skipped"] == 0
        late = steps["lateness"][run]
        lateness_all.append(late)
        n_missed = int(steps["missed"].sum())
        misses_all += n_missed
        steps_all += int(steps.size)
        miss_steps = k[steps["missed"] == 1]
        end = log_dir / f"vehicle{i}.end.json"
        per_vehicle[str(i)] = {
            **(json.loads(end.read_text()) if end.is_file() else {"ended": "without its summary (killed)"}),
            "scheduler": meta.get("scheduler"), "steps": int(steps.size), "last_step": int(k.max()), "deadline_misses": n_missed,
            "skipped_steps": int(steps["skipped"].sum()), "missed_steps": miss_steps.tolist()[:1000],
            "jitter": _percentiles(late), "busy": _percentiles(steps["busy"][run])}
        period, phase = model.network.period_steps, int(model.network.phase_steps[i]) % model.network.period_steps
        sent[i] = k[run][((k[run] - phase) % period) == 0]  # the steps it sent a beacon at
        packets[i] = pk
    links = {}
    for e, (r, s) in enumerate(zip(model.links.receiver, model.links.sender)):
        pk = packets.get(int(r))
        if pk is None:
            continue
        mine = pk[pk["sender"] == s]
        unique = np.unique(mine["sequence"]).size
        latency = (mine["t_rx"] - mine["t_gen"]) * 1e-9
        entry = {"received": int(mine.size), "unique": int(unique),
                 "emulated_drops": int(mine["dropped"].sum()), "latency": _percentiles(latency),
                 "min_one_way_delay_ms": float(latency.min() * 1e3) if latency.size else None}
        if int(s) in sent:  # sent while the receiver was running (a beacon of its last step may come too late)
            n_sent = int(np.sum(sent[int(s)] < last[int(r)]))
            got = int(np.unique(mine["sequence"][mine["sequence"] < last[int(r)]]).size)
            entry["sent"] = n_sent
            entry["loss"] = float(1 - got / n_sent) if n_sent else None
        age = ages[:, e]
        entry["age"] = _percentiles(age[np.isfinite(age)])
        links[f"{int(r)}<-{int(s)}"] = entry
    lateness = np.concatenate(lateness_all) if lateness_all else np.empty(0)
    all_latency = np.concatenate([(p["t_rx"] - p["t_gen"]) * 1e-9 for p in packets.values()]) if packets else np.empty(0)
    realtime = {
        "clock": "CLOCK_MONOTONIC schedule; timestamps CLOCK_REALTIME, clocks assumed synchronized",
        "control_period_s": dt, "steps_logged": steps_all, "deadline_misses": misses_all,
        "deadline_miss_fraction": misses_all / steps_all if steps_all else None,
        "jitter": _percentiles(lateness), "beacon_latency": _percentiles(all_latency),
        "vehicles": per_vehicle, "links": links}
    return Collected(states, ages, gen, records, last, realtime,
                     {name: v for name, v in vehicle_records.items() if np.isfinite(v).any()})


def running_collisions(model, states: np.ndarray) -> dict:
    """Collisions among the vehicles whose process was running: consecutive live vehicles
    (a dead one's neighbours become each other's) with bumper gap <= 0."""
    length = model.vehicles.length
    alive = np.isfinite(states[..., POS])  # (K+1, N)
    smallest, hits = np.inf, []
    for k in range(states.shape[0]):
        idx = np.flatnonzero(alive[k])
        if idx.size < 2:
            continue
        r = states[k, idx, POS]
        gaps = r[:-1] - length[idx[:-1]] - r[1:]
        smallest = min(smallest, float(gaps.min()))
        for a, b, g in zip(idx[:-1], idx[1:], gaps):
            if g <= 0 and (not hits or hits[-1][:2] != [int(a), int(b)]):
                hits.append([int(a), int(b), k])
    return {"collisions": len(hits), "events": [{"ahead": a, "behind": b, "step": k} for a, b, k in hits[:100]],
            "min_gap": smallest if np.isfinite(smallest) else None}


def sim_result(model, col: Collected):
    """The SimResult of the deployed run (one run), as the platoon kind's tables and metrics take it."""
    from ..core.collisions import CollisionMonitor
    from ..core.model import SimResult

    states = col.states[:, None]  # (K+1, 1, N, 4): one run
    monitor = CollisionMonitor(1, model.vehicles.length, model.grid.dt)
    for k in range(states.shape[0]):
        monitor.record(states[k])
    monitor.flush()
    link_records = {name: values[:, None] for name, values in col.records.items()}
    link_records["generation_step"] = np.where(col.gen >= 0, col.gen, np.nan).astype(float)[:, None]
    return SimResult(time=model.grid.time.copy(), states=states, age=col.ages[:, None], link_records=link_records,
                     min_gap=monitor.min_gap, collisions=monitor.events, model=model, engine="deploy",
                     vehicle_records={name: values[:, None] for name, values in col.vehicle_records.items()})
