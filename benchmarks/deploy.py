"""Deployed run on loopback: 8 vehicle processes at 100 Hz for 60 s (issue 31's targets).

    .venv/bin/python benchmarks/deploy.py [--duration 60] [--priorities 0,10]
    .venv/bin/python benchmarks/deploy.py --kill-trials 20
    .venv/bin/python benchmarks/deploy.py --attacks
    .venv/bin/python benchmarks/deploy.py --dmpc [--duration 40]
    .venv/bin/python benchmarks/deploy.py --junction [--duration 40] [--kill-trials 5]
    .venv/bin/python benchmarks/deploy.py --dmpc-attacks [--duration 20]
    .venv/bin/python benchmarks/deploy.py --keys [--duration 20]

For each scheduler (0: the normal one; > 0: SCHED_FIFO at that priority, root only) it
runs ``platoonlab deploy deploy-lpf-loopback`` and reads its metrics.json: deadline-miss
fraction, loop jitter p50/p99 (wake-up after each release), beacon latency p50/p99 (kernel
receive timestamp - generation timestamp), and the twin check's RMS gap difference.
Reference, in the same run: one process alone sleeping to the same 10 ms releases for
10 s (what this machine's timers and load give any process), and the load average.
Results: benchmarks/results/deploy.json; figures in benchmarks/README.md. ``--dmpc``:
turtlebot3-dmpc (3 DMPC processes at 20 Hz, trajectories over UDP) with the sim plant and
with simulated TurtleBot3s over ROS 2 (ros2-sim), the reference sleeping to 50 ms releases;
results/deploy_dmpc.json. ``--junction``: deploy-junction-5g (3 vehicle processes and the
coordinator at 100 Hz, 5G-like latency and loss emulated), against the same scenario
simulated (`platoonlab run`) in the same run; with ``--kill-trials`` also that many runs of
a shorter crossing (the vehicles at 70 m, CZ 60 m, 14 s) with one vehicle killed at a drawn
instant; results/deploy_junction.json. ``--dmpc-attacks``: turtlebot3-dmpc with the attacker
forging follower 1's trajectories (falsified position, replay; unsigned and with --auth),
20 ms emulated latency; results/deploy_dmpc_attacks.json. ``--keys``: the cost of a beacon
signed with the run's HMAC key (--auth) and with its sender's Ed25519 key (--sign), encoded
and decoded in this process against the unsigned beacon, then deploy-lpf-loopback deployed
with each; results/deploy_keys.json.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from platoonlab.deploy.launcher import DeployOptions, deploy


def sleep_reference(seconds: float = 10.0, period: float = 0.01) -> dict:
    start = time.monotonic_ns() + 50_000_000
    late = []
    for k in range(int(seconds / period)):
        release = start + k * int(period * 1e9)
        wait = release - time.monotonic_ns()
        if wait > 0:
            time.sleep(wait * 1e-9)
        late.append((time.monotonic_ns() - release) * 1e-6)
    late = np.array(late)
    return {"jitter_p50_ms": float(np.percentile(late, 50)), "jitter_p99_ms": float(np.percentile(late, 99)),
            "late_over_period": float(np.mean(late > period * 1e3))}


def kill_trials(trials: int) -> None:
    """Issue 31's "killing one follower: no collision among the others in 20 trials, folder
    complete": 8 vehicles, 6 s, the leader accelerating 20 -> 26 m/s at 2 m/s^2 from 1 s and
    braking back from 4 s; follower V (drawn 1..7) SIGKILLed at T (drawn in [1, 5] s)."""
    from platoonlab.deploy.faults import Fault

    rng = np.random.default_rng(31)
    rows = []
    overrides = ["leader.t_start=1.0", "leader.v_cruise=26.0", "leader.accel=2.0", "leader.decel=2.0",
                 "leader.cruise_time=0.0"]
    for trial in range(trials):
        victim, at = int(rng.integers(1, 8)), round(float(rng.uniform(1.0, 5.0)), 2)
        folder = Path(tempfile.mkdtemp()) / "run"
        _, result = deploy("deploy-lpf-loopback", folder, DeployOptions(duration=6.0, faults=[Fault("kill", victim, at)]),
                           overrides=overrides, report=False, say=lambda s: None)
        rt = result["metrics"]["realtime"]
        complete = all((folder / f).is_file() for f in ("timeseries.parquet", "links.parquet", "metrics.json",
                                                         "manifest.json", "scenario.toml"))
        others_done = all(v["last_step"] == 600 for k, v in rt["vehicles"].items() if int(k) != victim)
        row = {"trial": trial, "killed": victim, "at": at, "exit_code": rt["exit_codes"][str(victim)],
               "collisions_among_running": rt["running"]["collisions"], "min_gap_running": rt["running"]["min_gap"],
               "folder_complete": complete, "others_finished": others_done, "load": os.getloadavg()[0]}
        rows.append(row)
        print(json.dumps(row), flush=True)
        shutil.rmtree(folder.parent, ignore_errors=True)
    path = Path(__file__).parent / "results" / "deploy_kill.json"
    path.write_text(json.dumps({"trials": rows}, indent=1) + "\n")


def attacks() -> None:
    """The attacker process on the sockets (docs/deploy.md, "Attacks"): the seed's
    falsification (resilient-falsification-v4-lpf, 8 vehicles, 100 s) and what its detector
    saw; a falsification with and without --auth (4 vehicles, 3 s); a DoS flood of vehicle 2
    (3 vehicles, 2 s) at two rates. Each row with the load it ran under."""
    rows = []
    falsify = 'attacks=[{ type = "falsification", targets = [1], field = "position", offset = 5.0, start = 0.5 }]'
    small = ["platoon.followers=3", "leader.t_start=0.3", "leader.v_cruise=22.0", "leader.accel=2.0", falsify]
    dos = 'attacks=[{ type = "dos", targets = [2], delivery = 0.5, start = 0.5 }]'
    cases = [("seed falsification", "resilient-falsification-v4-lpf", DeployOptions(), []),
             ("falsification, unsigned", "deploy-lpf-loopback", DeployOptions(duration=3.0), small),
             ("falsification, --auth", "deploy-lpf-loopback", DeployOptions(duration=3.0, auth=True), small)]
    cases += [(f"dos {rate:g}/s", "deploy-lpf-loopback", DeployOptions(duration=2.0, flood_rate=rate),
               ["platoon.followers=2", "leader.t_start=0.2", dos]) for rate in (20_000.0, 100_000.0)]
    for name, target, options, overrides in cases:
        folder = Path(tempfile.mkdtemp()) / "run"
        load = os.getloadavg()[0]
        _, result = deploy(target, folder, options, overrides=overrides, report=False, say=lambda s: None)
        m = result["metrics"]
        rt, att = m["realtime"], m["realtime"]["attacker"]
        row = {"case": name, "load": round(load, 1), "forged": att["forged"], "forged_accepted": att["forged_accepted"],
               "rejected": att["rejected_datagrams"], "flooded": att.get("flooded"),
               "read_limit_hits": {r: v["read_limit_hits"] for r, v in att["receivers"].items()},
               "deadline_misses": rt["deadline_misses"], "steps": rt["steps_logged"],
               "loss": {k: v.get("loss") for k, v in rt["links"].items()},
               "age_p99_ms": {k: v["age"]["p99_ms"] for k, v in rt["links"].items()},
               "twin_max_gap_difference_m": m["twin"]["max_gap_difference"], "collisions": rt["running"]["collisions"]}
        if "detection" in m:
            det = m["detection"]
            row["detection"] = {"false_positives": det["false_positives"],
                                "attacked_links": {k: v["time_to_detect_max"] for k, v in det["attacked_links"].items()}}
        rows.append(row)
        print(json.dumps(row), flush=True)
        shutil.rmtree(folder.parent, ignore_errors=True)
    path = Path(__file__).parent / "results" / "deploy_attacks.json"
    path.write_text(json.dumps({"cases": rows}, indent=1) + "\n")


def dmpc(duration: float) -> None:
    """turtlebot3-dmpc deployed: deadline misses, jitter, busy time (a follower's step with
    its Problem 1), the twin check, the DMPC's convergence and constraint violations."""
    rows = []
    reference = sleep_reference(period=0.05)
    plants = ["sim"]
    try:
        import cyclonedds.domain  # noqa: F401

        plants.append("ros2-sim")
    except ImportError:
        pass
    for plant in plants:
        folder = Path(tempfile.mkdtemp()) / "run"
        load = os.getloadavg()[0]
        _, result = deploy("turtlebot3-dmpc", folder, DeployOptions(duration=duration, plant=plant), report=False,
                           say=lambda s: None)
        m = result["metrics"]
        rt, c = m["realtime"], m["controller"]
        row = {"plant": plant, "duration_s": duration, "load": round(load, 1), "steps": rt["steps_logged"],
               "deadline_misses": rt["deadline_misses"], "skipped_steps": sum(v["skipped_steps"]
                                                                             for v in rt["vehicles"].values()),
               "jitter": rt["jitter"], "beacon_latency": rt["beacon_latency"],
               "busy_ms": {k: v["busy"] for k, v in rt["vehicles"].items()},
               "twin_rms_gap_difference_m": m["twin"]["rms_gap_difference"],
               "twin_max_gap_difference_m": m["twin"]["max_gap_difference"],
               "convergence_time_s": c["convergence_time"], "final_error_max": c["final_error_max"],
               "constraint_violation_max": c["constraint_violation_max"], "solves": c["solves"],
               "solve_time_median_ms": c["solve_time_median"] * 1e3, "solve_time_p99_ms": c["solve_time_p99"] * 1e3,
               "rounds": c["rounds"], "stale_links": c["stale_links"], "collisions": rt["running"]["collisions"]}
        rows.append(row)
        print(json.dumps(row), flush=True)
        shutil.rmtree(folder.parent, ignore_errors=True)
    out = {"reference_before": reference, "runs": rows, "reference_after": sleep_reference(period=0.05)}
    print(json.dumps({k: out[k] for k in ("reference_before", "reference_after")}))
    path = Path(__file__).parent / "results" / "deploy_dmpc.json"
    path.write_text(json.dumps(out, indent=1) + "\n")


def junction(duration: float, trials: int) -> None:
    """deploy-junction-5g deployed, and simulated in the same run: deadline misses, jitter,
    latency, the orders' delay, the twin check, the crossing's metrics side by side."""
    from platoonlab.deploy.faults import Fault
    from platoonlab.junction.run import execute_junction
    from platoonlab.scenario.load import load

    overrides = [f"simulation.duration={duration!r}"]
    sim_start = time.perf_counter()
    simulated = execute_junction(load("deploy-junction-5g", overrides)).metrics["overall"]
    sim_wall = time.perf_counter() - sim_start
    keys = ("conflicts", "min_crossing_gap", "mean_delay", "cleared", "settled_before_first_entry")
    out = {"duration_s": duration, "reference_before": sleep_reference(),
           "simulated": {**{k: simulated.get(k) for k in keys}, "wall_s": round(sim_wall, 2)}}
    folder = Path(tempfile.mkdtemp()) / "run"
    load_before = os.getloadavg()
    t = time.perf_counter()
    _, result = deploy("deploy-junction-5g", folder, DeployOptions(duration=duration), report=False,
                       say=lambda s: None)
    m = result["metrics"]
    rt = m["realtime"]
    ages = [v["age"] for v in rt["links"].values()]
    out["deployed"] = {
        "wall_s": round(time.perf_counter() - t, 1), "load_before": load_before, "load_after": os.getloadavg(),
        "steps": rt["steps_logged"], "deadline_misses": rt["deadline_misses"],
        "deadline_miss_fraction": rt["deadline_miss_fraction"],
        "skipped_steps": sum(v["skipped_steps"] for v in rt["vehicles"].values()),
        "jitter": rt["jitter"], "beacon_latency": rt["beacon_latency"],
        "busy_p99_ms": max(v["busy"]["p99_ms"] for v in rt["vehicles"].values()),
        "age_p50_ms": [a["p50_ms"] for a in ages], "age_p99_ms": [a["p99_ms"] for a in ages],
        "emulated_drops": {k: v["emulated_drops"] for k, v in rt["links"].items()},
        "received": {k: v["received"] for k, v in rt["links"].items()},
        "orders": [{"version": o["version"], "step": o["step"], "joined": o["joined"]}
                   for o in rt["coordinator"]["orders"]],
        "crossing_order": [mm[0] for mm in rt["coordinator"]["orders"][-1]["members"]],
        "order_delay_s": {k: v["order_delay_s"] for k, v in rt["coordinator"]["per_vehicle"].items()},
        **{k: m["overall"].get(k) for k in keys},
        "twin_rms_position_difference_m": m["twin"]["rms_position_difference"],
        "twin_max_position_difference_m": m["twin"]["max_position_difference"]}
    print(json.dumps(out["deployed"]), flush=True)
    shutil.rmtree(folder.parent, ignore_errors=True)
    rng = np.random.default_rng(31)
    short = [f"vehicles.{i}.distance=70.0" for i in range(3)] + ["junction.cz_radius=60.0"]
    out["kill_trials"] = []
    for trial in range(trials):
        victim, at = int(rng.integers(0, 3)), round(float(rng.uniform(2.0, 9.0)), 2)
        folder = Path(tempfile.mkdtemp()) / "run"
        _, result = deploy("deploy-junction-5g", folder, DeployOptions(duration=14.0, faults=[Fault("kill", victim, at)]),
                           overrides=short, report=False, say=lambda s: None)
        m = result["metrics"]
        rt = m["realtime"]
        complete = all((folder / f).is_file() for f in ("timeseries.parquet", "vehicles.parquet", "links.parquet",
                                                         "metrics.json", "manifest.json", "scenario.toml"))
        crossed = [o["vehicle"] for o in m["occupancy_run0"] if o["ca_exit"] is not None]
        row = {"trial": trial, "killed": victim, "at": at, "exit_code": rt["exit_codes"][str(victim)],
               "conflicts_among_running": m["overall"]["conflicts"], "min_crossing_gap": m["overall"]["min_crossing_gap"],
               "crossed": crossed, "ran_to_the_end": rt["running"]["vehicles_to_the_end"], "folder_complete": complete,
               "twin_rms_position_difference_m": m["twin"]["rms_position_difference"], "load": os.getloadavg()[0]}
        out["kill_trials"].append(row)
        print(json.dumps(row), flush=True)
        shutil.rmtree(folder.parent, ignore_errors=True)
    out["reference_after"] = sleep_reference()
    print(json.dumps({k: out[k] for k in ("simulated", "reference_before", "reference_after")}))
    path = Path(__file__).parent / "results" / "deploy_junction.json"
    path.write_text(json.dumps(out, indent=1) + "\n")


def dmpc_attacks(duration: float) -> None:
    """What forged DMPC trajectories do to the followers: forgeries taken or rejected, the twin
    with the engine's attack (did the forgeries act as the simulated attack?) and without it
    (what the lie did), constraint violations, the smallest gap, the fallbacks."""
    latency = 'network.latency={type="constant", value=0.02}'
    falsify = 'attacks=[{type="falsification", targets=[1], field="position", offset=0.1, start=1.0}]'
    replay = 'attacks=[{type="replay", targets=[1], lag=1.0, start=2.0}]'
    cases = [("falsification +0.1 m, a_ij 0.01", [falsify], False),
             ("falsification +0.1 m, a_ij 1.0", [falsify, "topology.weight=1.0"], False),
             ("replay 1 s", [replay], False), ("falsification +0.1 m, --auth", [falsify], True)]
    rows = []
    for name, overrides, auth in cases:
        folder = Path(tempfile.mkdtemp()) / "run"
        load = os.getloadavg()[0]
        _, result = deploy("turtlebot3-dmpc", folder, DeployOptions(duration=duration, auth=auth),
                           overrides=overrides + [latency], report=False, say=lambda s: None)
        m = result["metrics"]
        rt, att, c, twin = m["realtime"], m["realtime"]["attacker"], m["controller"], m["twin"]
        row = {"case": name, "duration_s": duration, "load": round(load, 1), "forged": att["forged"],
               "forged_accepted": att["forged_accepted"], "rejected": att["rejected_datagrams"],
               "twin_without_attack_max_m": twin["max_gap_difference"],
               "twin_without_attack_rms_m": twin["rms_gap_difference"],
               "twin_with_attack_max_m": (twin.get("with_attacks") or {}).get("max_gap_difference"),
               "min_gap_m": m["overall"]["min_gap"], "constraint_violation_max": c["constraint_violation_max"],
               "fallbacks": c["fallbacks"], "terminal_mode_steps": c["terminal_mode_steps"],
               "convergence_time_s": c["convergence_time"], "collisions": rt["running"]["collisions"],
               "deadline_misses": rt["deadline_misses"], "steps": rt["steps_logged"]}
        rows.append(row)
        print(json.dumps(row), flush=True)
        shutil.rmtree(folder.parent, ignore_errors=True)
    path = Path(__file__).parent / "results" / "deploy_dmpc_attacks.json"
    path.write_text(json.dumps({"cases": rows}, indent=1) + "\n")


def keys(duration: float) -> None:
    """Per-sender signatures against the run's HMAC key and no tag: microseconds to encode and
    decode one beacon (median of 5 batches of 2000), and a deployed run with each."""
    from platoonlab.deploy import wire
    from platoonlab.deploy.keys import SenderKeys, generate

    private, public = generate(2)
    signer = SenderKeys(private[1], public)
    beacon = wire.Beacon(1, 42, time.time_ns(), (10.0, 20.0, 0.5, 0.25), 0.125)
    out = {"load_before": os.getloadavg(), "per_beacon_us": {}, "runs": []}
    for name, key in (("unsigned", None), ("hmac (--auth)", os.urandom(32)), ("ed25519 (--sign)", signer)):
        data = wire.encode(beacon, key)
        times = {"encode": [], "decode": []}
        for _ in range(5):
            t = time.perf_counter()
            for _ in range(2000):
                wire.encode(beacon, key)
            times["encode"].append((time.perf_counter() - t) / 2000 * 1e6)
            t = time.perf_counter()
            for _ in range(2000):
                wire.decode(data, key)
            times["decode"].append((time.perf_counter() - t) / 2000 * 1e6)
        out["per_beacon_us"][name] = {k: float(np.median(v)) for k, v in times.items()} | {"bytes": len(data)}
    print(json.dumps(out["per_beacon_us"]), flush=True)
    for name, options in (("--auth", DeployOptions(duration=duration, auth=True)),
                          ("--sign", DeployOptions(duration=duration, sign=True))):
        folder = Path(tempfile.mkdtemp()) / "run"
        load = os.getloadavg()[0]
        _, result = deploy("deploy-lpf-loopback", folder, options, report=False, say=lambda s: None)
        rt = result["metrics"]["realtime"]
        row = {"case": name, "duration_s": duration, "load": round(load, 1), "steps": rt["steps_logged"],
               "deadline_misses": rt["deadline_misses"], "jitter": rt["jitter"],
               "busy_p50_ms": float(np.median([v["busy"]["p50_ms"] for v in rt["vehicles"].values()])),
               "busy_p99_ms": max(v["busy"]["p99_ms"] for v in rt["vehicles"].values()),
               "rejected": sum(v.get("rejected_datagrams") or 0 for v in rt["vehicles"].values()),
               "twin_rms_gap_difference_m": result["metrics"]["twin"]["rms_gap_difference"]}
        out["runs"].append(row)
        print(json.dumps(row), flush=True)
        shutil.rmtree(folder.parent, ignore_errors=True)
    path = Path(__file__).parent / "results" / "deploy_keys.json"
    path.write_text(json.dumps(out, indent=1) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--priorities", default="0,10")
    ap.add_argument("--kill-trials", type=int, default=0, help="run only the kill trials, this many")
    ap.add_argument("--attacks", action="store_true", help="run only the attack cases")
    ap.add_argument("--dmpc", action="store_true", help="run only turtlebot3-dmpc (sim and ros2-sim plants)")
    ap.add_argument("--junction", action="store_true", help="run only deploy-junction-5g (and its kill trials)")
    ap.add_argument("--dmpc-attacks", action="store_true", help="run only turtlebot3-dmpc with forged trajectories")
    ap.add_argument("--keys", action="store_true", help="run only the signature costs (--auth, --sign)")
    args = ap.parse_args()
    if args.keys:
        keys(args.duration if args.duration != 60.0 else 20.0)
        return
    if args.dmpc_attacks:
        dmpc_attacks(args.duration if args.duration != 60.0 else 20.0)
        return
    if args.junction:
        junction(args.duration if args.duration != 60.0 else 40.0, args.kill_trials)
        return
    if args.dmpc:
        dmpc(args.duration if args.duration != 60.0 else 40.0)
        return
    if args.attacks:
        attacks()
        return
    if args.kill_trials:
        kill_trials(args.kill_trials)
        return
    out = {"duration_s": args.duration, "cpus": os.cpu_count(), "runs": []}
    out["reference_before"] = sleep_reference()
    for prio in [int(p) for p in args.priorities.split(",")]:
        folder = Path(tempfile.mkdtemp()) / "run"
        load_before = os.getloadavg()
        t = time.perf_counter()
        _, result = deploy("deploy-lpf-loopback", folder, DeployOptions(duration=args.duration, rt_priority=prio),
                           report=False, say=lambda s: None)
        m = result["metrics"]
        rt = m["realtime"]
        schedulers = sorted({v.get("scheduler") for v in rt["vehicles"].values()})
        row = {"rt_priority": prio, "scheduler": schedulers, "wall_s": round(time.perf_counter() - t, 1),
               "load_before": load_before, "load_after": os.getloadavg(),
               "steps": rt["steps_logged"], "deadline_misses": rt["deadline_misses"],
               "deadline_miss_fraction": rt["deadline_miss_fraction"],
               "skipped_steps": sum(v["skipped_steps"] for v in rt["vehicles"].values()),
               "jitter": rt["jitter"], "beacon_latency": rt["beacon_latency"],
               "busy_p99_ms": max(v["busy"]["p99_ms"] for v in rt["vehicles"].values()),
               "twin_rms_gap_difference_m": m["twin"]["rms_gap_difference"],
               "twin_max_gap_difference_m": m["twin"]["max_gap_difference"],
               "collisions": rt["running"]["collisions"]}
        out["runs"].append(row)
        print(json.dumps(row), flush=True)
        shutil.rmtree(folder.parent, ignore_errors=True)
    out["reference_after"] = sleep_reference()
    print(json.dumps({k: out[k] for k in ("reference_before", "reference_after")}))
    path = Path(__file__).parent / "results" / "deploy.json"
    path.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
