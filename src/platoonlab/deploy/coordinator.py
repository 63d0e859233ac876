"""The junction's coordinator: an edge server on the (5G) network that orders the virtual
platoon from the vehicles' beacons and sends the order to every vehicle (docs/deploy.md,
"The junction").

Why a coordinator: in the seed's experiment (AstaZero, with Ericsson) the coordination ran
over a 5G network, and the virtual platoon needs one order that every member agrees on.
Each vehicle ranking itself from beacons 10-50 ms old (and lost at 5 %) could rank itself
differently from the others; one process deciding from what it received, and every
vehicle using the newest order it holds, cannot disagree (a vehicle may only hold an older
version for a latency).

The rule is the crossing simulation's (junction/crossing.py) applied to the freshest beacon
of each vehicle (x_j, v_j generated at step g_j): a vehicle not yet ranked whose beacon
shows it inside the cooperation zone (-x_j <= cz_radius) joins at the tail. Several joining
at one step are ranked closest to the CA first (the seed: "the closest vehicle crosses
first"), their distances compared at the coordinator's step k (x_j + v_j (k - g_j) dt: the
beacons are of different ages), rounded to the millimetre, ties by vehicle index. The
first member starts the virtual leader at its own beacon, x_L(g_j) = x_j; a later one gets
the slot D = max(tail + last slot, x_L(g_j) - x_j) (a latecomer already further back than
the tail slot keeps its place), the slots as in the simulation. Ranks and slots never
change; each step that adds members makes a new version of the order, sent at once to
every vehicle and again every beacon period (a lost order is repeated). Both directions
pass the scenario's channel, emulated at the receiver (transport.py), each link from its
own random stream.

Run: ``python -m platoonlab.deploy.coordinator CONFIG.json`` (``ready``, then ``start
<realtime ns>``); it logs every order it made (coordinator.json) and every beacon it got.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import wire
from .clock import Scheduler
from .junction_vehicle import load_setup
from .process import PACKET_DTYPE, serve
from .transport import READ_LIMIT, BeaconSocket, Inbox, link_emulator


@dataclass
class OrderBook:
    """The virtual platoon as the coordinator has ordered it."""

    ranks: dict[int, tuple[int, float]] = field(default_factory=dict)  # vehicle -> (rank, D [m])
    leader_step: int = 0
    leader_x: float = float("nan")
    tail: float = 0.0  # D of the last slot given
    last_slot: float = 0.0  # what the last member needs to clear the CA [m]
    version: int = 0
    made: list = field(default_factory=list)  # one entry per version, for the log


def join(book: OrderBook, k: int, fresh: dict[int, tuple[int, float, float]], cz_radius: float,
         slot: np.ndarray, speed: float, dt: float) -> bool:
    """Rank the vehicles that have entered the CZ (module docstring); fresh: vehicle ->
    (generation step g, x, v) of its freshest beacon. True if the order changed."""
    new = [j for j, (g, x, v) in fresh.items() if j not in book.ranks and -x <= cz_radius]
    if not new:
        return False
    new.sort(key=lambda j: (round(-(fresh[j][1] + fresh[j][2] * (k - fresh[j][0]) * dt), 3), j))
    for j in new:
        g, x, _ = fresh[j]
        if not book.ranks:
            book.leader_step, book.leader_x, d = g, x, 0.0
        else:
            d = max(book.tail + book.last_slot, book.leader_x + speed * (g - book.leader_step) * dt - x)
        book.ranks[j] = (len(book.ranks), d)
        book.tail, book.last_slot = d, float(slot[j])
    book.version += 1
    book.made.append({"version": book.version, "step": k, "leader_step": book.leader_step,
                      "leader_x": book.leader_x,
                      "members": [[j, r, d] for j, (r, d) in sorted(book.ranks.items(), key=lambda t: t[1][0])],
                      "joined": new, "beacons": {str(j): list(fresh[j]) for j in new}})
    return True


class CoordinatorProcess:
    def __init__(self, config: dict):
        self.setup = s = load_setup(config)
        self.n, self.dt, self.K = s.n, s.dt, s.n_steps
        self.slot = s.inside + s.column("length") + s.gains.margin
        self.addresses = [tuple(a) for a in config["addresses"]]
        self.key = bytes.fromhex(config["key"]) if config.get("key") else None
        seed = int(config.get("seed", 0))
        ch, links = s.network.channel, s.links
        # Uplink j -> coordinator: the channel of j's first outgoing link, its own stream.
        self.emulators = {j: link_emulator(ch, int(np.flatnonzero(links.sender == j)[0]), seed,
                                      f"deploy/emulation/coordinator{j}") for j in range(self.n)}
        self.period = s.network.period_steps
        self.socket = BeaconSocket(tuple(config["address"]))
        self.log_dir = Path(config["log_dir"])
        self.book = OrderBook()
        self.fresh: dict[int, tuple[int, float, float]] = {}
        self.packets: list = []
        self.sent = 0
        self.stop = False

    def _send(self, k: int) -> None:
        b = self.book
        members = tuple((j, r, d) for j, (r, d) in sorted(b.ranks.items(), key=lambda t: t[1][0]))
        data = wire.encode_order(wire.Order(b.version, k, b.leader_step, time.time_ns(), b.leader_x, members), self.key)
        self.socket.send(data, self.addresses)
        self.sent += 1

    def run(self, start_realtime_ns: int) -> None:
        sched = Scheduler(start_realtime_ns + time.monotonic_ns() - time.time_ns(), self.dt)
        inbox = Inbox(self.emulators, start_realtime_ns)
        radius, speed = self.setup.junction.cz_radius, self.setup.gains.crossing_speed
        k = -1
        while not self.stop and k < self.K:
            k = sched.next().step
            if k > self.K:
                break
            now = time.time_ns()
            for datagram, t_rx in self.socket.receive_all(now, READ_LIMIT):
                got = inbox.accept(datagram, t_rx, self.key)
                if got is not None:
                    b, t_rx, dropped = got
                    self.packets.append((b.sender, b.sequence, b.t_gen_ns, t_rx, dropped, k))
            for b in inbox.due(now):
                if b.sequence <= k and (b.sender not in self.fresh or b.sequence >= self.fresh[b.sender][0]):
                    self.fresh[b.sender] = (b.sequence, b.state[0], b.state[1])
            changed = join(self.book, k, self.fresh, radius, self.slot, speed, self.dt)
            if self.book.ranks and (changed or k % self.period == 0):
                self._send(k)
        self.socket.close()
        np.array(self.packets, dtype=PACKET_DTYPE).tofile(self.log_dir / "coordinator.packets.bin")
        (self.log_dir / "coordinator.json").write_text(json.dumps({
            "orders": self.book.made, "orders_sent": self.sent, "rejected_datagrams": inbox.rejected,
            "beacons_received": len(self.packets), "last_step": k}))


def main(argv: list[str]) -> int:
    return serve(CoordinatorProcess(json.loads(Path(argv[1]).read_text())))


if __name__ == "__main__":
    sys.exit(main(sys.argv))
