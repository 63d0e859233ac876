"""`platoonlab deploy` of a junction scenario (docs/deploy.md, "The junction"): one process
per vehicle (deploy/junction_vehicle.py), the coordinator (deploy/coordinator.py), then the
junction kind's run folder from their logs, with the deployed run's realtime figures and
its twin check (deploy/junction_twin.py).

    DIR/timeseries.parquet, vehicles.parquet   as `platoonlab run` writes them, every step
    DIR/baseline.parquet   the uncoordinated baseline, simulated (each vehicle at its own
                           speed: no network is involved in it)
    DIR/links.parquet      per step and link: the measured information age and the
                           generation step of the beacon used
    DIR/metrics.json       the junction's metrics (conflicts, min crossing gap ...),
                           ``realtime`` (as a deployed platoon's, and the coordinator's
                           orders) and ``twin``
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pyarrow as pa

from ..core.errors import InputError
from .junction_vehicle import VEHICLE_RECORDS

#: The faults a junction vehicle's process can be given (reorder is the platoon's only).
JUNCTION_FAULTS = ("kill", "freeze", "late", "duplicate", "clock")


def check_junction_deployable(loaded, setup, options) -> None:
    """InputError for what a deployed junction cannot do (yet), naming the field."""
    sc, where = loaded.scenario, dict(source=loaded.source)
    if setup.n < 2:
        raise InputError("a deployed junction needs two vehicles or more", field="vehicles", **where)
    if sc.control.type != "virtual-platoon":
        raise InputError("deploy runs the virtual platoon (its coordinator orders it); the uncoordinated "
                         "crossing needs no network", field="control.type", **where)
    if sc.control.guard is not None:
        raise InputError("the deployed junction does not run the stale-information guard yet", field="control.guard",
                         **where)
    if sc.detection is not None and sc.detection.enabled:
        raise InputError("the deployed junction does not run the collaborative detection yet", field="detection",
                         **where)
    if sc.attacks:
        raise InputError("the deployed junction has no attacker process yet", field="attacks", **where)
    net = setup.network
    if net.radio is not None:
        raise InputError("deploy does not emulate a radio channel; use a stochastic latency and loss",
                         field="network.latency", **where)
    if net.channel.loss_model is not None:
        raise InputError("deploy emulates the built-in losses only (none, bernoulli, gilbert-elliott)",
                         field="network.loss", **where)
    rec = sc.simulation.record_period
    if abs(rec - sc.simulation.dt) > 1e-12 * sc.simulation.dt:
        raise InputError("deploy records every step: set simulation.record_period = simulation.dt",
                         field="simulation.record_period", **where)
    if options.plant != "sim":
        raise InputError("a junction vehicle deploys on the sim plant only (its route model)", field="--plant")
    if options.vehicles is not None and sorted(set(options.vehicles)) != list(range(setup.n)):
        raise InputError("the junction runs every vehicle and its coordinator here", field="--vehicles")
    if options.sign:
        raise InputError("the deployed junction signs with the run's key only (--auth)", field="--sign")
    if options.peers is not None:
        raise InputError("the junction deploys on loopback only (no peers file yet)", field="--peers")
    for f in options.faults:
        if f.kind not in JUNCTION_FAULTS:
            raise InputError(f"{f.text()}: a junction vehicle takes {', '.join(JUNCTION_FAULTS)}", field="--fault")
        if not 0 <= f.vehicle < setup.n:
            raise InputError(f"{f.text()}: vehicle {f.vehicle} is not in the scenario (0..{setup.n - 1})",
                             field="--fault")


def _logged_view(setup):
    """What logs.collect reads of a model, for the junction's vehicles."""
    return SimpleNamespace(grid=SimpleNamespace(n_steps=setup.n_steps, dt=setup.dt), vehicles=SimpleNamespace(n=setup.n),
                           links=setup.links, network=setup.network,
                           controller=SimpleNamespace(link_records=(), vehicle_records=VEHICLE_RECORDS))


def crossing_of(setup, states: np.ndarray, rank: np.ndarray):
    """The CrossingResult of logged states (K+1, n, 4) [x, v, a, u]: CA entry and exit times
    found between consecutive steps as the simulation finds them (junction/crossing.py)."""
    from ..junction.crossing import CrossingResult, ca_crossings

    K1, n = states.shape[:2]
    x, v = states[:, None, :, 0], states[:, None, :, 1]
    inside, length = setup.inside, setup.column("length")
    thresholds = np.stack([np.zeros(n), inside + length])
    ca = np.full((1, n, 2), np.nan)
    with np.errstate(invalid="ignore"):
        ca[..., 0] = np.where(x[0] >= thresholds[0], 0.0, np.nan)
        ca[..., 1] = np.where(x[0] > thresholds[1], 0.0, np.nan)
        for k in range(K1 - 1):
            ca_crossings(ca, k * setup.dt, setup.dt, x[k], v[k], x[k + 1], v[k + 1], thresholds)
    time_ = np.arange(K1) * setup.dt
    return CrossingResult(time_, x + setup.s_in, v, states[:, None, :, 3], rank[:, None].astype(int), setup.vehicles,
                          setup.junction, True, setup.links, ca_times=ca)


def orders_of(log_dir: Path, n: int) -> tuple[dict, dict]:
    """(version -> Membership, the coordinator's summary) from coordinator.json."""
    from ..junction.agent import Membership

    path = log_dir / "coordinator.json"
    if not path.is_file():
        return {}, {"ended": "without its summary"}
    data = json.loads(path.read_text())
    orders = {o["version"]: Membership.of(n, o["version"], o["leader_step"], o["leader_x"],
                                          [tuple(m) for m in o["members"]]) for o in data["orders"]}
    return orders, data


def links_table(setup, col) -> pa.Table:
    """One row per (step, link): the measured age [s] and the generation step used."""
    K1, E = col.ages.shape
    gen = np.where(col.gen >= 0, col.gen, np.nan).astype(float)
    return pa.table({"run": np.zeros(K1 * E, dtype=np.int32), "time": np.repeat(np.arange(K1) * setup.dt, E),
                     "receiver": np.tile(setup.links.receiver.astype(np.int32), K1),
                     "sender": np.tile(setup.links.sender.astype(np.int32), K1),
                     "age": col.ages.ravel(), "generation_step": gen.ravel()})


def order_delivery(setup, col, coordinator: dict) -> dict:
    """Per vehicle: the step its rank was decided and the first step it used an order with it."""
    made = {}
    for o in coordinator.get("orders", []):
        for j in o["joined"]:
            made[int(j)] = o["step"]
    ranks = col.vehicle_records.get("rank")
    out = {}
    for i in range(setup.n):
        used = None
        if ranks is not None:
            has = np.flatnonzero(np.nan_to_num(ranks[:, i], nan=-1) >= 0)
            used = int(has[0]) if has.size else None
        out[str(i)] = {"ranked_at_step": made.get(i), "rank_used_from_step": used,
                       "order_delay_s": None if used is None or i not in made else (used - made[i]) * setup.dt}
    return out


def deploy_junction(loaded, target: str, out: Path, options, overrides, force: bool, report: bool, say):
    from ..core.rng import RunKey
    from ..junction.agent import setup_of
    from ..junction.crossing import simulate_crossing
    from ..junction.metrics import crossing_metrics
    from ..junction.run import _aggregate, crossing_table, occupancy_rows, vehicles_table
    from ..kinds import Execution
    from ..run.folders import ScratchDir, atomic_folder
    from ..run.pipeline import write_into
    from .junction_twin import twin_check
    from .launcher import Fleet, free_loopback_ports, realtime_line, run_fleet
    from .logs import collect

    setup = setup_of(loaded)
    check_junction_deployable(loaded, setup, options)
    sc, n, K, dt = loaded.scenario, setup.n, setup.n_steps, setup.dt
    addresses = free_loopback_ports(n + 1)
    coordinator = addresses[-1]
    addresses = [list(a) for a in addresses[:n]]
    key = os.urandom(32).hex() if options.auth else None
    source = str(Path(target).resolve()) if Path(target).is_file() else target
    vehicles = list(range(n))
    with atomic_folder(out, force) as tmp:
        scratch = ScratchDir("deploy")
        try:
            log_dir = scratch.path
            started = time.perf_counter()
            fleet = Fleet(source, overrides, None, addresses, vehicles, options.faults, log_dir, sc.seed,
                          options.rt_priority, key=key, module="platoonlab.deploy.junction_vehicle",
                          extra={"coordinator": list(coordinator)},
                          coordinator={"scenario": source, "overrides": overrides, "addresses": addresses,
                                       "address": list(coordinator)})
            try:
                fleet.wait_ready()
            except RuntimeError as exc:
                raise InputError(str(exc), field="deploy") from None
            start_ns = time.time_ns() + int(0.3 * 1e9)
            say(f"{sc.name}: {n} vehicle processes and a coordinator, {1 / dt:g} Hz, {K * dt:g} s")
            outcome = run_fleet(fleet, options.faults, start_ns, K * dt)
            elapsed = time.perf_counter() - started
            col = collect(_logged_view(setup), log_dir, vehicles, start_ns)
            orders, coord = orders_of(log_dir, n)
            fleet.say_failures(say)
        except BaseException:
            scratch.cleanup()
            raise
        rank = np.nan_to_num(col.vehicle_records.get("rank", np.full((K + 1, n), -1.0)), nan=-1.0)
        res = crossing_of(setup, col.states, rank)
        base = simulate_crossing(setup.junction, setup.vehicles, setup.gains, dt, K * dt, setup.network,
                                 [RunKey(sc.seed, 0)], False, 1) if sc.baseline else None
        per_run = crossing_metrics(res, base)
        metrics = _aggregate([per_run])
        metrics["occupancy_run0"] = occupancy_rows(res)
        realtime = col.realtime
        realtime.update(outcome)
        realtime["faults"] = [f.text() for f in options.faults]
        realtime["completed_step"] = int(col.last_step.max())
        realtime["authenticated"] = bool(options.auth)
        whole = col.last_step == K
        realtime["running"] = {"vehicles_to_the_end": [int(i) for i in np.flatnonzero(whole)],
                               "conflicts": per_run["conflicts"], "min_crossing_gap": per_run["min_crossing_gap"]}
        realtime["coordinator"] = {
            "exit_code": None if fleet.coordinator is None else fleet.coordinator.returncode,
            "orders": coord.get("orders", []), "orders_sent": coord.get("orders_sent"),
            "beacons_received": coord.get("beacons_received"), "rejected_datagrams": coord.get("rejected_datagrams"),
            "per_vehicle": order_delivery(setup, col, coord)}
        metrics["realtime"] = realtime
        versions = np.nan_to_num(col.vehicle_records.get("order_version", np.full((K + 1, n), np.nan)), nan=-2.0)
        if whole.any():
            twin = twin_check(setup, col.gen, versions.astype(int), orders, col.states, whole)
            twin_res = crossing_of(setup, twin.pop("states"), rank)
            twin_metrics = crossing_metrics(twin_res)
            twin.update({"conflicts": twin_metrics["conflicts"], "min_crossing_gap": twin_metrics["min_crossing_gap"]})
            metrics["twin"] = twin
        else:
            metrics["twin"] = {"rms_position_difference": None, "why": "no vehicle ran to the end"}
        manifest = {"engine": "deploy", "control": sc.control.type, "n_vehicles": [n], "baseline": base is not None,
                    "deploy": {"plant": "sim", "vehicles": vehicles, "coordinator": "%s:%d" % tuple(coordinator),
                               "addresses": [f"{h}:{p}" for h, p in addresses], "start_realtime_ns": start_ns,
                               "clock": realtime["clock"], "faults": realtime["faults"],
                               "baseline": "simulated (uncoordinated: no network)"}}
        m, rt, tw = metrics["overall"], realtime, metrics["twin"]
        summary = [f"{sc.name}: deployed {n} vehicle processes and a coordinator x {K} steps in {elapsed:.1f} s"
                   + (" (interrupted)" if outcome["interrupted"] else ""),
                   realtime_line(rt),
                   f"  conflicts {m['conflicts']}, min crossing gap {_num(m.get('min_crossing_gap'))} s, "
                   f"{len(orders)} order version(s), twin RMS position difference "
                   + ("n/a" if tw.get("rms_position_difference") is None else f"{tw['rms_position_difference']:.3g} m")]
        tables = {"timeseries": crossing_table([res]), "vehicles": vehicles_table([res]),
                  "links": links_table(setup, col)}
        if base is not None:
            tables["baseline"] = crossing_table([base])
        execution = Execution(manifest, metrics, tables, summary, elapsed, result=res,
                              extra_dirs={"vehicles": log_dir})
        write_into(tmp, loaded, execution, report=report)
        scratch.cleanup()
    return Path(out), {"metrics": metrics, "summary": summary, "interrupted": outcome["interrupted"]}


def _num(value) -> str:
    return "n/a" if value is None else f"{value:.3g}"

