"""Spawn one OS process per vehicle, run them on wall-clock time, collect their logs and
write the standard run folder (docs/deploy.md).

    DIR/timeseries.parquet, links.parquet   as `platoonlab run` writes them (ages measured)
    DIR/metrics.json   the platoon's metrics, plus ``realtime`` (deadline misses, loop
                       jitter, measured latency and loss per link, faults) and ``twin``
    DIR/manifest.json, scenario.toml, report.html

Every vehicle process is started, builds its controller and binds its socket, says
``ready``; then all are given one start instant (CLOCK_REALTIME, 0.3 s ahead). Kill and
freeze faults are signals the launcher sends at their times. Ctrl-C (or SIGTERM) stops
every process; the folder is then written from what they logged, its metrics saying the run
was interrupted and at which step. A vehicle whose process died has NaN rows from then on.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..network.beacons import BeaconConfig
from .attacker import outcome as attack_outcome
from .attacker import unsupported
from .faults import Fault, late_senders, vehicle_faults
from .logs import collect, running_collisions, sim_result
from .transport import parse_address

#: sim: each process integrates its vehicle; sumo: one SUMO server started here, each process
#: a TraCI client moving its vehicle (plant_sumo.py); ros2: a ROS 2 robot per vehicle on the DDS
#: domain $ROS_DOMAIN_ID (namespaces tb3_<i>); ros2-sim: the same, with simulated TurtleBot3s started here.
PLANTS = ("sim", "sumo", "ros2", "ros2-sim")
START_AHEAD = 0.3  # [s] from the last ``ready`` to the common start
READY_TIMEOUT = 120.0  # [s] for a process to import, build and bind (a busy machine)


@dataclass
class DeployOptions:
    duration: float | None = None
    plant: str = "sim"
    vehicles: list[int] | None = None  # None: all
    peers: Path | None = None
    faults: list[Fault] = field(default_factory=list)
    twin: bool = True
    rt_priority: int = 0  # > 0: SCHED_FIFO at this priority for the vehicle processes
    auth: bool = False  # sign and check every beacon (HMAC-SHA256 with a key of the run)
    flood_rate: float = 20_000.0  # a DoS attack's datagrams per second and target receiver
    sign: bool = False  # per-sender Ed25519 keys: each beacon signed by its sender (keys.py)
    stolen_key: int | None = None  # with sign: the attacker holds this vehicle's private key


def check_deployable(loaded, model) -> None:
    """InputError for what a deployed run cannot do (yet)."""
    sc = loaded.scenario
    if getattr(sc, "kind", "platoon") != "platoon":
        raise InputError("deploy runs platoon and junction scenarios only", field="kind", source=loaded.source)
    if not isinstance(model.network, BeaconConfig):
        raise InputError("deploy needs a beacon network (delays come from real sockets, not prescribed)",
                         field="network.type", source=loaded.source)
    if model.network.radio is not None:
        raise InputError("deploy does not emulate a radio channel (802.11p, C-V2X, 4G/5G Uu); use a stochastic "
                         "latency and loss", field="network.latency", source=loaded.source)
    if model.network.channel.loss_model is not None:
        raise InputError("deploy emulates the built-in losses only (none, bernoulli, gilbert-elliott), not a loss "
                         "component", field="network.loss", source=loaded.source)
    missing = unsupported(model.attacks)
    if missing:
        raise InputError(f"the deployed attacker forges beacons (falsification, replay) and floods (dos); it "
                         f"cannot make {', '.join(missing)} on real sockets", field="attacks", source=loaded.source)
    if sc.controller.type == "dmpc":
        from .wire import MAX_HORIZON

        if sc.controller.horizon > MAX_HORIZON:
            raise InputError(f"a deployed DMPC's trajectory travels in one datagram: horizon <= {MAX_HORIZON}",
                             field="controller.horizon", source=loaded.source)
    if sc.backend.type != "native":
        raise InputError("deploy moves the vehicles with --plant, not a back-end", field="backend.type",
                         source=loaded.source)
    if model.grid.record_every != 1:
        raise InputError("deploy records every step: remove simulation.record_period", field="simulation.record_period",
                         source=loaded.source)


def check_turtlebot_speeds(model) -> None:
    """InputError when the scenario asks for speeds a TurtleBot3 cannot drive (plant_ros2.V_MAX):
    refused at once, rather than after the robots' start-up (or, with none on the domain, the
    wait for their odometry)."""
    from .plant_ros2 import V_MAX

    top = max(float(np.max(model.leader_speed)), float(np.max(model.initial[1])))
    if top > V_MAX:
        raise InputError(f"the ros2 plants drive TurtleBot3s, at most {V_MAX} m/s; this scenario's speeds reach "
                         f"{top:.3g} m/s (leader profile or initial speeds)", field="--plant")


@dataclass
class Peers:
    addresses: list[tuple[str, int]]  # where each vehicle listens
    start_at: float | None = None  # the common start [s since the epoch]
    netns: dict[int, str] = field(default_factory=dict)  # vehicle -> network namespace
    broadcast: tuple[str, int] | None = None  # every beacon sent once, to this address
    attacker: tuple[str, int] | None = None  # where the attacker listens (default: a free loopback port)
    multicast_interface: str | None = None  # broadcast is then a multicast group, joined on this interface


def read_peers(path: Path, n: int) -> Peers:
    """The TOML peers file:

        start_at = 1767225600.0          # optional: the common start, for several machines
        [vehicles]
        0 = "192.168.1.10:47000"
        1 = "192.168.1.11:47000"
        [netns]                          # optional: run vehicle i in `ip netns exec NAME`
        0 = "car0"

    or, instead of [vehicles], ``broadcast = "127.255.255.255:47000"``: every vehicle
    listens on that port and sends each beacon once, to that address; or ``multicast =
    "239.255.0.1:47000"`` with ``interface = "192.168.1.10"`` (this host's address on the
    network; default 127.0.0.1): every vehicle joins the group there and sends to it. A scenario with
    attacks may give ``attacker = "host:port"``: where the attacker process eavesdrops.
    """
    where = dict(source=str(path))
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the peers file: {exc}", field="--peers", **where) from None
    broadcast, interface = None, None
    if "broadcast" in data and "multicast" in data:
        raise InputError("give either broadcast or multicast, not both", field="multicast", **where)
    group_key = "multicast" if "multicast" in data else "broadcast"
    if group_key in data:
        try:
            broadcast = parse_address(data[group_key], group_key)
        except ValueError as exc:
            raise InputError(str(exc).split(": ", 1)[1], field=group_key, **where) from None
        if "vehicles" in data:
            raise InputError(f"give either {group_key} or a [vehicles] table, not both", field=group_key, **where)
        if group_key == "multicast":
            try:
                first = int(socket.inet_aton(broadcast[0])[0])
                socket.inet_aton(str(data.get("interface", "127.0.0.1")))
            except OSError:
                raise InputError("a multicast group and an interface are IPv4 addresses", field="multicast",
                                 **where) from None
            if not 224 <= first <= 239:
                raise InputError(f"{broadcast[0]} is not a multicast group (224.0.0.0-239.255.255.255)",
                                 field="multicast", **where)
            interface = str(data.get("interface", "127.0.0.1"))
        data = {**data, "vehicles": {str(i): f"0.0.0.0:{broadcast[1]}" for i in range(n)}}
    table = data.get("vehicles")
    if not isinstance(table, dict):
        raise InputError("needs a [vehicles] table: index = \"host:port\"", field="vehicles", **where)
    addresses = []
    for i in range(n):
        if str(i) not in table:
            raise InputError(f"no address for vehicle {i}", field=f"vehicles.{i}", **where)
        try:
            addresses.append(parse_address(table[str(i)], f"vehicles.{i}"))
        except ValueError as exc:
            raise InputError(str(exc).split(": ", 1)[1], field=f"vehicles.{i}", **where) from None
    unknown = set(table) - {str(i) for i in range(n)}
    if unknown:
        raise InputError(f"vehicle {sorted(unknown)[0]} is not in the platoon (0..{n - 1})",
                         field=f"vehicles.{sorted(unknown)[0]}", **where)
    start_at = data.get("start_at")
    if start_at is not None and not isinstance(start_at, (int, float)):
        raise InputError("must be a number (seconds since the epoch)", field="start_at", **where)
    netns = data.get("netns", {})
    if not isinstance(netns, dict):
        raise InputError("must be a table: index = \"namespace\"", field="netns", **where)
    for key, name in netns.items():
        if key not in {str(i) for i in range(n)}:
            raise InputError(f"vehicle {key} is not in the platoon (0..{n - 1})", field=f"netns.{key}", **where)
        if not isinstance(name, str) or not name or "/" in name:
            raise InputError("must be a network namespace's name", field=f"netns.{key}", **where)
    attacker = None
    if "attacker" in data:
        try:
            attacker = parse_address(data["attacker"], "attacker")
        except ValueError as exc:
            raise InputError(str(exc).split(": ", 1)[1], field="attacker", **where) from None
    return Peers(addresses, start_at, {int(k): v for k, v in netns.items()}, broadcast, attacker, interface)


def free_loopback_ports(n: int) -> list[tuple[str, int]]:
    """n free UDP ports on 127.0.0.1 (bound and released: the processes bind them next)."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname() for s in socks]
    finally:
        for s in socks:
            s.close()


# --------------------------------------------------------------------------- running
class Fleet:
    """The vehicle processes of this launcher."""

    def __init__(self, target: str, overrides, model, addresses, vehicles, faults, log_dir: Path, seed: int,
                 rt_priority: int = 0, netns: dict[int, str] | None = None, plant: str = "sim",
                 ros2_domain: int = 0, broadcast: tuple[str, int] | None = None,
                 tap: tuple[str, int] | None = None, key: str | None = None, multicast_interface: str | None = None,
                 flood_rate: float = 20_000.0, sumo_port: int | None = None,
                 module: str = "platoonlab.deploy.vehicle", extra: dict | None = None,
                 coordinator: dict | None = None, signing: dict | None = None):
        """tap: the attacker's address (it eavesdrops there; None: no attacker); key: the
        beacons' HMAC key in hex (None: unsigned); module: the vehicles' program (the
        junction's: deploy/junction_vehicle.py) and extra, added to each one's config;
        coordinator: the config of a junction's coordinator process (deploy/coordinator.py);
        signing: per-sender keys {"private": [hex per vehicle], "public": {i: hex}, "stolen":
        vehicle or None}: each vehicle gets its own private key and every public key, the
        attacker the stolen vehicle's private key only (keys.py)."""
        self.procs: dict[int, subprocess.Popen] = {}
        self.vehicles = vehicles
        self.log_dir = log_dir
        late = late_senders(faults)
        env = dict(os.environ, PYTHONDONTWRITEBYTECODE=os.environ.get("PYTHONDONTWRITEBYTECODE", ""))
        for position, i in enumerate(vehicles):
            # Releases staggered over the period (vehicle position p of the P here at k dt + p dt / P):
            # released at one instant, the processes queued for the two cores and the last woke
            # 2.4-2.6 ms late at p99 on a quiet machine; real vehicles' clocks are not in phase either.
            # Not with SUMO: its clients' simulationStep calls wait for one another every step.
            stagger = 0.0 if plant == "sumo" else position / len(vehicles)
            config = {"scenario": target, "release_offset": stagger,
                      "overrides": overrides, "vehicle": i, "addresses": addresses, "log_dir": str(log_dir),
                      "faults": vehicle_faults(faults, i), "late": late, "seed": seed,
                      "rt_priority": rt_priority, "plant": plant if plant in ("sim", "sumo") else "ros2",
                      "sumo_port": sumo_port, "sumo_clients": len(vehicles),
                      "ros2_domain": ros2_domain, "broadcast": list(broadcast) if broadcast else None,
                      "tap": list(tap) if tap else None, "key": key, "multicast_interface": multicast_interface,
                      **(extra or {})}
            if signing is not None:
                config["signing"] = {"private": signing["private"][i], "public": signing["public"]}
            path = log_dir / f"vehicle{i}.config.json"
            path.write_text(json.dumps(config))
            err = open(log_dir / f"vehicle{i}.stderr", "wb")
            # Its own process group: a terminal's Ctrl-C reaches the launcher, which stops them in order.
            prefix = ["ip", "netns", "exec", netns[i]] if netns and i in netns else []
            self.procs[i] = subprocess.Popen(prefix + [sys.executable, "-m", module, str(path)],
                                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err, env=env,
                                             start_new_session=True)
            err.close()
        self.attacker = None
        if tap is not None:  # the attacker: no key, its own process on the same network
            config = {"scenario": target, "overrides": overrides, "addresses": addresses, "log_dir": str(log_dir),
                      "seed": seed, "tap": list(tap), "broadcast": list(broadcast) if broadcast else None,
                      "multicast_interface": multicast_interface, "flood_rate": flood_rate}
            if signing is not None:
                stolen = signing.get("stolen")
                config["signing"] = {"private": None if stolen is None else signing["private"][stolen],
                                     "public": signing["public"], "vehicle": stolen}
            path = log_dir / "attacker.config.json"
            path.write_text(json.dumps(config))
            err = open(log_dir / "attacker.stderr", "wb")
            self.attacker = subprocess.Popen([sys.executable, "-m", "platoonlab.deploy.attacker", str(path)],
                                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err, env=env,
                                             start_new_session=True)
            err.close()

        self.coordinator = None
        if coordinator is not None:  # the junction's edge server, on the same network
            path = log_dir / "coordinator.config.json"
            path.write_text(json.dumps({**coordinator, "key": key, "seed": seed, "log_dir": str(log_dir)}))
            err = open(log_dir / "coordinator.stderr", "wb")
            self.coordinator = subprocess.Popen([sys.executable, "-m", "platoonlab.deploy.coordinator", str(path)],
                                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err, env=env,
                                                start_new_session=True)
            err.close()

    def _all(self) -> dict:
        """The processes to start and stop: the vehicles', the attacker's (key "attacker") and
        the coordinator's (key "coordinator")."""
        return {**self.procs, **({"attacker": self.attacker} if self.attacker is not None else {}),
                **({"coordinator": self.coordinator} if self.coordinator is not None else {})}

    def wait_ready(self) -> None:
        deadline = time.monotonic() + READY_TIMEOUT
        for i, p in self._all().items():
            line = b""
            while time.monotonic() < deadline:
                line = p.stdout.readline()
                if line.strip() == b"ready" or not line:
                    break
            if line.strip() != b"ready":
                self.stop_all()
                name = i if isinstance(i, str) else f"vehicle{i}"
                why = (self.log_dir / f"{name}.stderr").read_text(errors="replace").strip().splitlines()
                what = f"the {i}'s process" if isinstance(i, str) else f"vehicle {i}'s process"
                raise RuntimeError(f"{what} did not start: {why[-1] if why else 'no output'}")

    def start(self, start_ns: int) -> None:
        for p in self._all().values():
            p.stdin.write(f"start {start_ns}\n".encode())
            p.stdin.flush()

    def signal(self, i: int, sig: int) -> None:
        p = self.procs.get(i)
        if p is not None and p.poll() is None:
            os.kill(p.pid, sig)

    def running(self) -> bool:
        """A vehicle, or the coordinator (it ends at the run's last step too: a SIGTERM that
        came while it was exiting would end it with -15), is still running."""
        procs = list(self.procs.values()) + ([self.coordinator] if self.coordinator is not None else [])
        return any(p.poll() is None for p in procs)

    def say_failures(self, say) -> None:
        """The last stderr line of each vehicle process that ended neither well nor killed."""
        for i, p in self.procs.items():
            tail = (self.log_dir / f"vehicle{i}.stderr").read_text(errors="replace").strip()
            if tail and p.returncode not in (0, -signal.SIGKILL):
                say(f"  vehicle {i} (exit {p.returncode}): {tail.splitlines()[-1]}")

    def stop_all(self) -> None:
        for i, p in self._all().items():
            if p.poll() is None:
                try:
                    os.kill(p.pid, signal.SIGCONT)  # a frozen one must run to stop
                    os.kill(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for p in self._all().values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


class SimulatedRobots:
    """One simulated TurtleBot3 process per vehicle (ros2/turtlebot_sim.py), at the vehicle's
    initial position and speed, odometry at the control rate."""

    def __init__(self, model, vehicles, domain: int, log_dir: Path):
        self.procs = []
        for i in vehicles:
            err = open(log_dir / f"robot{i}.stderr", "wb")
            self.procs.append(subprocess.Popen(
                [sys.executable, "-m", "platoonlab.deploy.ros2.turtlebot_sim", "--ns", f"tb3_{i}",
                 "--x", repr(float(model.initial[0, i])), "--v", repr(float(model.initial[1, i])),
                 "--rate", repr(1.0 / model.grid.dt), "--domain", str(domain),
                 "--lag", repr(float(model.vehicles.lag[i]))],
                stdout=subprocess.PIPE, stderr=err, start_new_session=True))
            err.close()
        for i, p in zip(vehicles, self.procs):
            if p.stdout.readline().strip() != b"ready":
                self.stop()
                raise InputError(f"the simulated TurtleBot3 of vehicle {i} did not start (robot{i}.stderr)",
                                 field="--plant")

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def run_fleet(fleet: Fleet, faults: list[Fault], start_ns: int, duration: float) -> dict:
    """Start, apply kill/freeze at their times, wait for the end; returns what happened."""
    events = sorted([(f.at, "kill", f) for f in faults if f.kind == "kill"]
                    + [(f.at, "stop", f) for f in faults if f.kind == "freeze"]
                    + [(f.at + f.value, "cont", f) for f in faults if f.kind == "freeze"], key=lambda e: e[0])
    applied, interrupted = [], False
    fleet.start(start_ns)
    sigs = {"kill": signal.SIGKILL, "stop": signal.SIGSTOP, "cont": signal.SIGCONT}
    try:
        while fleet.running():
            now = (time.time_ns() - start_ns) * 1e-9
            while events and events[0][0] <= now:
                at, what, fault = events.pop(0)
                fleet.signal(fault.vehicle, sigs[what])
                applied.append({"fault": fault.text(), "signal": what, "at": round(now, 4)})
            time.sleep(0.005 if events else 0.05)
            if now > duration + 30.0:  # a process that does not end
                break
    except BaseException:  # Ctrl-C or SIGTERM (the CLI's handlers): stop all, keep what they logged
        interrupted = True
    finally:
        fleet.stop_all()
    return {"applied": applied, "interrupted": interrupted,
            "exit_codes": {str(i): p.returncode for i, p in fleet.procs.items()}}


def deploy(target: str, out: Path, options: DeployOptions, overrides: list[str] | None = None,
           force: bool = False, report: bool = True, say=print) -> tuple[Path, dict]:
    """Run the scenario deployed (one process per vehicle) and write its run folder."""
    from ..kinds import Execution
    from ..platoon.kind import LeaderTracking, links_table, timeseries_table
    from ..analysis.metrics import MetricsAccumulator
    from ..run.folders import ScratchDir, atomic_folder
    from ..run.pipeline import write_into
    from ..scenario.build import build_model
    from ..scenario.load import load

    overrides = list(overrides or [])
    if options.duration is not None:
        if not options.duration > 0:
            raise InputError("must be > 0 [s]", field="--duration")
        overrides.append(f"simulation.duration={options.duration!r}")
    if not options.flood_rate > 0:
        raise InputError("must be > 0 [datagrams/s]", field="--flood-rate")
    if options.sign and options.auth:
        raise InputError("give --auth (the run's key) or --sign (per-sender keys), not both", field="--sign")
    if options.stolen_key is not None and not options.sign:
        raise InputError("a stolen key is a vehicle's private key: it needs --sign", field="--stolen-key")
    if options.sign:
        from .keys import available

        if not available():
            raise InputError("per-sender signatures need the cryptography package: pip install 'platoonlab[deploy]'",
                             field="--sign")
    if options.plant not in PLANTS:
        raise InputError(f"unknown plant {options.plant!r}; expected one of {', '.join(PLANTS)}", field="--plant")
    if options.plant == "sumo":
        from ..adapters.sumo.tools import SumoUnavailable, binary

        try:
            binary("sumo")
            import traci  # noqa: F401
        except (SumoUnavailable, ImportError) as exc:
            raise InputError(f"the sumo plant needs SUMO and TraCI: pip install 'platoonlab[sumo]' ({exc})",
                             field="--plant") from None
    if options.plant.startswith("ros2"):
        try:
            import cyclonedds.domain  # noqa: F401
        except ImportError:
            raise InputError("the ros2 plants need Cyclone DDS: pip install 'platoonlab[deploy]'",
                             field="--plant") from None
    loaded = load(target, overrides)
    kind = getattr(loaded.scenario, "kind", "platoon")
    if kind == "junction":
        from .junction_launcher import deploy_junction

        return deploy_junction(loaded, target, out, options, overrides, force, report, say)
    if kind != "platoon":
        raise InputError("deploy runs platoon and junction scenarios only", field="kind", source=loaded.source)
    # The options are checked against the scenario before its model is built: a bad option is
    # refused in the time the scenario takes to load.
    n = loaded.scenario.platoon.followers + 1
    vehicles = list(range(n)) if options.vehicles is None else sorted(set(options.vehicles))
    bad = [v for v in vehicles if not 0 <= v < n]
    if bad:
        raise InputError(f"vehicle {bad[0]} is not in the platoon (0..{n - 1})", field="--vehicles")
    if options.plant == "sumo" and len(vehicles) != n:
        raise InputError("the sumo plant is one SUMO world for the whole platoon: run every vehicle here",
                         field="--vehicles")
    for f in options.faults:
        if f.vehicle not in vehicles:
            raise InputError(f"{f.text()}: vehicle {f.vehicle} does not run here (--vehicles)", field="--fault")
    peers = read_peers(options.peers, n) if options.peers is not None else Peers(free_loopback_ports(n))
    model = build_model(loaded)
    check_deployable(loaded, model)
    if options.plant.startswith("ros2"):
        check_turtlebot_speeds(model)
    addresses, start_at, netns = peers.addresses, peers.start_at, peers.netns
    tap = None
    if model.attacks:  # the attacker's own address, where the vehicles' beacons also go (attacker.py)
        tap = peers.attacker or (None if peers.broadcast else free_loopback_ports(1)[0])
        tap = tap or ("0.0.0.0", peers.broadcast[1])
    key = os.urandom(32).hex() if options.auth else None
    signing = None
    if options.sign:
        if options.stolen_key is not None and not 0 <= options.stolen_key < n:
            raise InputError(f"vehicle {options.stolen_key} is not in the platoon (0..{n - 1})", field="--stolen-key")
        from .keys import generate

        private, public = generate(n)
        signing = {"private": private, "public": public, "stolen": options.stolen_key}
    duration = model.grid.n_steps * model.grid.dt
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    with atomic_folder(out, force) as tmp:
        scratch = ScratchDir("deploy")
        robots = world = None
        try:
            log_dir = scratch.path
            if options.plant == "ros2-sim":
                robots = SimulatedRobots(model, vehicles, domain, log_dir)
            if options.plant == "sumo":
                from .plant_sumo import SumoWorld

                world = SumoWorld(model, len(vehicles), log_dir / "sumo")
            started = time.perf_counter()
            source = str(Path(target).resolve()) if Path(target).is_file() else target  # a file, or a built-in
            fleet = Fleet(source, overrides, model, [list(a) for a in addresses], vehicles, options.faults, log_dir,
                          loaded.scenario.seed, options.rt_priority, netns, options.plant, domain, peers.broadcast,
                          tap, key, peers.multicast_interface, options.flood_rate,
                          world.port if world is not None else None, signing=signing)
            try:
                fleet.wait_ready()
            except RuntimeError as exc:
                raise InputError(str(exc), field="deploy") from None
            start_ns = (int(start_at * 1e9) if start_at is not None
                        else time.time_ns() + int(START_AHEAD * 1e9))
            say(f"{loaded.scenario.name}: {len(vehicles)} vehicle processes, {1 / model.grid.dt:g} Hz, {duration:g} s")
            outcome = run_fleet(fleet, options.faults, start_ns, duration)
            elapsed = time.perf_counter() - started
            col = collect(model, log_dir, vehicles, start_ns)
            fleet.say_failures(say)
        except BaseException:
            scratch.cleanup()
            raise
        finally:
            if robots is not None:
                robots.stop()
            if world is not None:
                world.stop()
        result = sim_result(model, col)
        metrics_acc = MetricsAccumulator(loaded.scenario.metrics.settling_band,
                                         loaded.scenario.metrics.string_amplification_floor)
        metrics_acc.add(result)
        metrics = metrics_acc.finish()
        realtime = col.realtime
        realtime.update(outcome)
        realtime["faults"] = [f.text() for f in options.faults]
        realtime["running"] = running_collisions(model, col.states)
        realtime["completed_step"] = int(col.last_step[vehicles].max()) if vehicles else -1
        realtime["authenticated"] = bool(options.auth)
        realtime["signed"] = bool(options.sign)
        if options.sign:
            realtime["stolen_key"] = options.stolen_key
        if model.attacks:
            realtime["attacker"] = attack_outcome(log_dir, vehicles)
        metrics["realtime"] = realtime
        whole = col.last_step == model.grid.n_steps
        if hasattr(model.controller, "beacon_trajectory"):  # the DMPC's metrics, its solves those of the processes
            metrics["controller"] = dmpc_metrics_of(model, result, realtime["vehicles"], whole)
        if options.twin and len(vehicles) == n and whole[0]:
            gen = col.gen.copy()
            for e in range(gen.shape[1]):  # a dead receiver's links: its last generation step held
                gen[:, e] = np.maximum.accumulate(np.maximum(gen[:, e], 0))
            twin = twin_check_folder(model, gen, col.states, whole, loaded.scenario.seed)
            if realtime.get("attacker", {}).get("forged"):  # the forgeries against the engine's own attack
                attacked = twin_check_folder(model, gen, col.states, whole, loaded.scenario.seed, attacks=True)
                twin["with_attacks"] = {k: attacked.get(k) for k in ("rms_gap_difference", "max_gap_difference", "why")
                                        if k in attacked}
            metrics["twin"] = twin
        else:
            metrics["twin"] = {"rms_gap_difference": None, "why": "not every vehicle ran here to the end"
                               if len(vehicles) == n else "only a subset of vehicles ran here (--vehicles)"}
        leader = LeaderTracking(model)
        leader.add(result)
        sc = loaded.scenario
        manifest = {
            "engine": "deploy", "integrator": model.integrator, "n_vehicles": n, "topology": sc.topology.type,
            "controller": sc.controller.type, "network": "beacon", "channel": "udp + emulated",
            "backend": "deploy", "attack_windows": [], "leader": leader.finish(), "runs_per_chunk": 1,
            "deploy": {"plant": options.plant, "vehicles": vehicles,
                       "addresses": [f"{h}:{p}" for h, p in addresses], "netns": {str(k): v for k, v in netns.items()},
                       "broadcast": None if peers.broadcast is None or peers.multicast_interface
                       else "%s:%d" % peers.broadcast,
                       "multicast": None if peers.multicast_interface is None
                       else {"group": "%s:%d" % peers.broadcast, "interface": peers.multicast_interface},
                       "start_realtime_ns": start_ns,
                       "clock": realtime["clock"], "faults": realtime["faults"]},
        }
        rt = realtime
        summary = [f"{sc.name}: deployed {len(vehicles)} processes x {model.grid.n_steps} steps in {elapsed:.1f} s"
                   + (" (interrupted)" if outcome["interrupted"] else ""),
                   realtime_line(rt),
                   f"  collisions among running vehicles {rt['running']['collisions']}, twin RMS gap difference "
                   + ("n/a" if metrics["twin"]["rms_gap_difference"] is None
                      else f"{metrics['twin']['rms_gap_difference']:.3g} m")]
        if model.attacks:
            att = realtime["attacker"]
            flooded = sum(att.get("flooded", {}).values())
            summary.append(f"  attacker: {att.get('forged', 0)} forged beacons sent, {att.get('forged_accepted', 0)} "
                           f"accepted, {att.get('rejected_datagrams', 0)} datagrams rejected"
                           + (f", {flooded} flood datagrams" if flooded else "")
                           + (" (beacons signed: --auth)" if options.auth else ""))
        tables = {"timeseries": timeseries_table(result), "links": links_table(result, model.links)}
        execution = Execution(manifest, metrics, tables, summary, elapsed, result=result,
                              extra_dirs={"vehicles": log_dir})
        write_into(tmp, loaded, execution, report=report)
        scratch.cleanup()
    return Path(out), {"metrics": metrics, "summary": summary, "interrupted": outcome["interrupted"]}


def realtime_line(rt: dict) -> str:
    """The terminal summary's line of a deployed run's realtime figures (metrics.json ``realtime``)."""
    return (f"  deadline misses {rt['deadline_misses']} / {rt['steps_logged']}, jitter p50 "
            f"{_ms(rt['jitter']['p50_ms'])} p99 {_ms(rt['jitter']['p99_ms'])}, beacon latency p50 "
            f"{_ms(rt['beacon_latency']['p50_ms'])}")


def _ms(value) -> str:
    return "n/a" if value is None else f"{value:.3f} ms"


def twin_check_folder(model, gen, states, whole, seed, attacks: bool = False) -> dict:
    from .twin import twin_check

    try:
        out = twin_check(model, gen, states, whole, seed, attacks)
    except RuntimeError as exc:  # the DMPC's log cannot reach back to a link as old as measured (a dead sender)
        return {"rms_gap_difference": None, "why": str(exc)}
    out.pop("states")
    return out


def dmpc_metrics_of(model, result, per_vehicle: dict, whole: np.ndarray) -> dict:
    """controller.extra_metrics of the deployed run: records from the logs, solve times and
    outcomes gathered from each follower's process (each solves its own Problem 1 only).
    Over the whole platoon only: a follower that died leaves NaN states and counters."""
    from collections import Counter

    lost = [int(i) for i in np.flatnonzero(~whole)]
    if lost:
        return {"why": f"vehicle(s) {', '.join(map(str, lost))} did not run here to the end (killed, or on "
                       "another machine): the DMPC's metrics need every vehicle's whole run"}
    controller = model.controller
    times, outcomes = [], Counter()
    for summary in per_vehicle.values():
        times += summary.pop("solve_times", [])
        for solver, status, count in summary.pop("solver_outcomes", []):
            outcomes[(solver, status)] += count
    kept = controller.solve_times, controller.outcomes
    controller.solve_times, controller.outcomes = times, outcomes
    try:
        return controller.extra_metrics(result)
    finally:
        controller.solve_times, controller.outcomes = kept
