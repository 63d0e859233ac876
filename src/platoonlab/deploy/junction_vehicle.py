"""One junction vehicle's process (docs/deploy.md, "The junction"): at every control step,
receive beacons and orders, step the junction's per-vehicle controller
(junction/agent.py: the finite-time law of junction/law.py that the crossing simulation
runs) on what it holds, move its vehicle along its route, send its beacon.

Beacons go to every other vehicle (a cellular network: everyone hears everyone, as the
junction's simulated network) and to the coordinator, the edge server that orders the
virtual platoon (deploy/coordinator.py); the coordinator's orders come back as datagrams of
their own (wire.py, ``PLTO``). Both directions pass the scenario's channel, emulated at the
receiver as for the platoon (transport.py). The clock assumption, the scheduler, the log
format and the faults are the platoon vehicle's (deploy/vehicle.py): logs.collect reads
these logs too. Each step's row also holds the version of the order used and the rank.

Run: ``python -m platoonlab.deploy.junction_vehicle CONFIG.json`` (``ready``, then
``start <realtime ns>`` on stdin).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from ..junction.agent import Membership, RoutePlant, VirtualPlatoonAgent, setup_of
from . import wire
from .clock import Scheduler
from .process import StepLog, release_offset_ns, step_dtype, vehicle_main
from .transport import READ_LIMIT, BeaconSocket, Inbox, link_emulator

#: The per-step records of a junction vehicle (the ``vrec`` of its step rows).
VEHICLE_RECORDS = ("order_version", "rank")
COORDINATOR = -1  # the coordinator's index in a packet log (its orders)


def load_setup(config: dict):
    from ..scenario.load import load

    return setup_of(load(config["scenario"], config.get("overrides", [])))


class JunctionVehicleProcess:
    def __init__(self, config: dict):
        self.config = config
        self.i = i = int(config["vehicle"])
        self.setup = s = load_setup(config)
        self.dt, self.K, self.n = s.dt, s.n_steps, s.n
        self.agent = VirtualPlatoonAgent(s, i)
        self.plant = RoutePlant(s, i)
        self.in_links, self.in_senders = self.agent.in_links, self.agent.senders
        addresses = [tuple(a) for a in config["addresses"]]
        self.coordinator = tuple(config["coordinator"])
        self.peers = [addresses[j] for j in range(self.n) if j != i] + [self.coordinator]
        self.key = bytes.fromhex(config["key"]) if config.get("key") else None
        faults = config.get("faults", {})
        self.clock_offset_ns = int(round(float(faults.get("clock_offset", 0.0)) * 1e9))
        self.duplicate = bool(faults.get("duplicate", False))
        net = s.network
        self.period, self.phase = net.period_steps, int(net.phase_steps[i]) % net.period_steps
        late = {int(k): float(v) for k, v in config.get("late", {}).items()}
        seed = int(config.get("seed", 0))
        self.emulators = {int(j): link_emulator(net.channel, int(e), seed, f"deploy/emulation/link{int(e)}",
                                           late.get(int(j), 0.0))
                          for e, j in zip(self.in_links, self.in_senders)}
        # The order's downlink: the channel of this vehicle's first incoming link, its own stream.
        self.order_link = link_emulator(net.channel, int(self.in_links[0]), seed, f"deploy/emulation/order{i}")
        self.known = s.initial()  # the initial formation: every vehicle knows it at t = 0
        self.fresh = np.zeros(self.n, dtype=np.int64)
        self.order: Membership | None = None
        self.pending_orders: list = []  # (deliver_ns, Order)
        self.socket = BeaconSocket(addresses[i])
        self.stop = False
        self.rejected_orders = 0
        self.orders_received = 0
        self.read_limit_hits = 0
        self.log_dir = Path(config["log_dir"])
        self.dtype = step_dtype(self.in_links.size, 0, len(VEHICLE_RECORDS))
        (self.log_dir / f"vehicle{i}.json").write_text(json.dumps({
            "vehicle": i, "in_links": self.in_links.tolist(), "records": [],
            "vehicle_records": list(VEHICLE_RECORDS), "step_dtype": self.dtype.descr,
            "timestamps": self.socket.timestamps}, default=str))
        self.log = StepLog(self.log_dir, i, self.dtype)
        self.early: list = []
        # A throw-away step of the law (numpy's first calls) before ``ready``.
        probe = Membership.of(self.n, 0, 0, 0.0, [(j, j, 0.0) for j in range(self.n)])
        self.agent.command(0, self.plant.state, self.known, probe)

    # ------------------------------------------------------------------ one step
    def receive(self, k: int, now_ns: int) -> None:
        datagrams = self.socket.receive_all(now_ns, READ_LIMIT)
        self.read_limit_hits += len(datagrams) == READ_LIMIT
        for datagram, t_rx in datagrams:
            if wire.is_order(datagram):
                self._accept_order(datagram, t_rx, k)
                continue
            got = self.inbox.accept(datagram, t_rx, self.key)
            if got is not None:
                b, t_rx, dropped = got
                self.log.packets.append((b.sender, b.sequence, b.t_gen_ns, t_rx, dropped, k))
        if self.pending_orders:
            ready = [o for t, o in self.pending_orders if t <= now_ns]
            self.pending_orders = [(t, o) for t, o in self.pending_orders if t > now_ns]
            for o in ready:
                if self.order is None or o.version > self.order.version:
                    self.order = Membership.of(self.n, o.version, o.leader_step, o.leader_x, o.members)
        due = self.inbox.due(now_ns)
        if self.early:
            due, self.early = self.early + due, []
        for b in due:
            if b.sequence > k:  # from this vehicle's future (it runs behind): held until it gets there
                self.early.append(b)
                continue
            if b.sequence >= self.fresh[b.sender]:
                self.fresh[b.sender] = b.sequence
                self.known[b.sender] = b.state
                self.t_gen[b.sender] = b.t_gen_ns

    def _accept_order(self, datagram: bytes, t_rx: int, k: int) -> None:
        try:
            order = wire.decode_order(datagram, self.key)
        except wire.WireError:
            self.rejected_orders += 1
            return
        self.orders_received += 1
        dropped = self.order_link.lost()
        self.log.packets.append((COORDINATOR, order.version, order.t_gen_ns, t_rx, dropped, k))
        if not dropped:
            delay = int(self.order_link.latency((order.t_gen_ns - self.inbox.start_ns) * 1e-9) * 1e9)
            self.pending_orders.append((max(t_rx, order.t_gen_ns + delay), order))

    def send(self, k: int, u: float) -> None:
        """The beacon of step k: [x, v, a, u_{k-1}] at k (x relative to the CA entry) and the command u_k."""
        if (k - self.phase) % self.period:
            return
        beacon = wire.Beacon(self.i, k, time.time_ns() + self.clock_offset_ns, tuple(map(float, self.plant.state)), u)
        data = wire.encode(beacon, self.key)
        self.socket.send(data, self.peers)
        if self.duplicate:
            self.socket.send(data, self.peers)

    def _log(self, row, k: int, release: int, skipped: bool, u: float, t_read_ns: int | None) -> None:
        row["step"], row["release"], row["skipped"] = k, release, int(skipped)
        row["state"] = self.plant.state[:3].tolist() + [u]
        row["vrec"] = (-1 if self.order is None else self.order.version,
                       -1 if self.order is None else self.order.rank[self.i])
        if self.in_links.size:
            row["gen"] = self.fresh[self.in_senders]
            row["age"] = np.nan if t_read_ns is None else (t_read_ns - self.t_gen[self.in_senders]) * 1e-9

    def run(self, start_realtime_ns: int) -> None:
        sched = Scheduler(start_realtime_ns + time.monotonic_ns() - time.time_ns()
                          + release_offset_ns(self.config, self.dt), self.dt)
        self.inbox = Inbox(self.emulators, start_realtime_ns)
        self.t_gen = np.full(self.n, start_realtime_ns, dtype=np.int64)
        held_u, k = 0.0, -1
        while not self.stop and k < self.K:
            tick = sched.next()
            for s in range(k + 1, min(tick.step, self.K + 1)):  # skipped: the vehicle moves under its held command
                row = self.log.row()
                self._log(row, s, sched.release_of(s), True, held_u, None)
                row["missed"], row["lateness"], row["busy"] = 1, np.nan, np.nan
                if s < self.K:
                    self.plant.advance(held_u)
            k = tick.step
            if k > self.K:
                break
            now = time.time_ns()
            self.receive(k, now)
            u = self.agent.command(k, self.plant.state, self.known, self.order)
            row = self.log.row()
            self._log(row, k, tick.release_ns, False, u, now + self.clock_offset_ns)
            self.send(k, u)
            if k < self.K:
                self.plant.advance(u)
            held_u = u
            self.log.end_step(row, k, tick, sched)
        self.log.close()
        self.socket.close()
        (self.log_dir / f"vehicle{self.i}.end.json").write_text(json.dumps({
            "rejected_datagrams": self.inbox.rejected + self.rejected_orders, "ignored_beacons": self.inbox.ignored,
            "orders_received": self.orders_received, "send_errors": self.socket.send_errors,
            "read_limit_hits": self.read_limit_hits}))


def main(argv: list[str]) -> int:
    return vehicle_main(JunctionVehicleProcess, argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
