"""The attacker of a deployed run: the scenario's payload attacks, made on the real network
by a process of their own (docs/deploy.md, "Attacks").

The attacker eavesdrops on the beacons (wireless is a shared medium: every vehicle also
sends its beacons to the attacker's address, or, with a broadcast or multicast peers file,
the attacker listens on that port, a member of the group, as everyone does). For each genuine beacon of a target j
generated while an attack is on, it sends j's receivers a forged beacon in j's name:

- falsification: j's state with ``field`` moved by ``offset + ramp (t_gen - start)`` (plus
  Gaussian noise of ``noise_std``, a draw per forged beacon);
- replay: j's state ``lag`` seconds before t_gen, as the attacker recorded it.

A DoS floods its target receivers while it is on: ``flood_rate`` datagrams a second each
(the scenario's ``delivery`` is the simulation's model of the effect; on sockets the effect
is measured), every one a well-formed beacon from a sender outside the platoon, so that the
receiver reads it, decodes it and checks its tag where signed before it ignores it (counted
as ignored, or rejected when signed; never logged as a beacon).
A vehicle reads at most transport.READ_LIMIT datagrams a step; the rest of a flood waits in
its socket's buffer, which the kernel overflows, beacons and flood alike.

A DMPC follower's beacon carries its predicted trajectory (wire version 2), and the
forgery carries one too, made as the engine's payload attack moves it
(control/dmpc/controller.py): a falsified position, speed or acceleration shifts that row
of the whole trajectory by the same change (a falsified control leaves it), a replay sends
the trajectory (and its ``made`` step) that came with the replayed beacon. Without one the
receiver would reject the forgery (a follower's beacon must carry a trajectory).

The forgery carries the genuine beacon's sequence, so a receiver, which keeps a link's
freshest beacon by sequence (``>=``: the last one of a step wins), takes it in place of
the genuine one it follows by a few tens of microseconds; its t_gen is the genuine one
plus 1 ns, the mark by which the launcher tells the forged beacons a receiver accepted
(in its packet log) from the genuine. With ``--auth`` the vehicles sign their beacons
(HMAC-SHA256, wire.py) and the attacker, who has no key, sends unsigned forgeries: every
receiver rejects them. The sequence stops a plain re-send of a recorded datagram in
either case (an older sequence changes nothing), so the replay attacker rewrites it, as
an attacker who can forge must.

Run: ``python -m platoonlab.deploy.attacker CONFIG.json``; as a vehicle process it prints
``ready``, reads ``start <realtime ns>``, and stops at SIGTERM or at the run's end.
"""

from __future__ import annotations

import bisect
import json
import select
import sys
import time
import zlib
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..attacks.channel import DenialOfService
from ..attacks.payload import Falsification, Replay
from ..core.history import FIELDS
from . import wire
from .process import serve
from .transport import BeaconSocket

FORGED_DTYPE = np.dtype([("sender", "<i4"), ("sequence", "<i8"), ("t_gen", "<i8"), ("receiver", "<i4"),
                         ("kind", "u1")])
KINDS = {Falsification: 0, Replay: 1, DenialOfService: 2}
FLOOD_RATE = 20_000.0  # default datagrams per second and target receiver of a DoS (--flood-rate)


def unsupported(attacks: list) -> list[str]:
    """The attacks a deployed run cannot make (the attacker forges beacons and floods receivers)."""
    return sorted({type(a).__name__ for a in attacks if type(a) not in KINDS})


class Attacker:
    def __init__(self, config: dict):
        from .vehicle import build

        self.config = config
        _, self.model = build(config)
        m = self.model
        self.attacks = [a for a in m.attacks if type(a) in KINDS]
        self.addresses = [tuple(a) for a in config["addresses"]]
        broadcast = config.get("broadcast")
        self.broadcast = tuple(broadcast) if broadcast else None
        self.listeners = {j: sorted({int(r) for r, s in zip(m.links.receiver, m.links.sender) if s == j})
                          for j in range(m.vehicles.n)}
        multicast = config.get("multicast_interface")
        self.socket = BeaconSocket(("", self.broadcast[1]) if self.broadcast else tuple(config["tap"]),
                                   broadcast=bool(self.broadcast) and not multicast,
                                   multicast=(self.broadcast[0], multicast) if multicast else None)
        self.rng = np.random.default_rng(np.random.SeedSequence(int(config.get("seed", 0)),
                                                                spawn_key=(zlib.crc32(b"deploy/attacker"),)))
        self.duration_ns = int(m.grid.n_steps * m.grid.dt * 1e9)
        # j -> (t_gen, (state, trajectory, made)) of every beacon heard
        self.recorded: dict[int, tuple[list, list]] = defaultdict(lambda: ([], []))
        self.forged: list = []
        self.flood_rate = float(config.get("flood_rate", FLOOD_RATE))
        self.flooded: dict[int, int] = defaultdict(int)  # target receiver -> datagrams sent
        self.floods = [a for a in self.attacks if isinstance(a, DenialOfService)]
        self.attacks = [a for a in self.attacks if not isinstance(a, DenialOfService)]
        self.mine: set = set()  # (sender, t_gen) of its forgeries
        self.heard = 0
        self.stop = False
        self.log_dir = Path(config["log_dir"])
        # --sign --stolen-key V: the attacker holds vehicle V's private key and signs forgeries in
        # V's name with it; every other forgery goes unsigned (it has no other key).
        signing = config.get("signing") or {}
        self.stolen_vehicle = signing.get("vehicle")
        self.stolen = None
        if signing.get("private"):
            from .keys import SenderKeys

            self.stolen = SenderKeys(signing["private"], {})

    def _forgery(self, attack, b: wire.Beacon, t_run: float):
        """(state, trajectory, made) attack ``attack`` claims for beacon b, or None (not its
        target, not on, nothing to replay); trajectory None for a beacon without one."""
        if b.sender not in attack.targets or not attack.schedule.active(t_run):
            return None
        state = list(b.state)
        if isinstance(attack, Falsification):
            change = attack.offset + attack.ramp * (t_run - attack.schedule.start)
            if attack.noise_std > 0:
                change += attack.noise_std * self.rng.standard_normal()
            row = FIELDS.index(attack.field)
            state[row] += change
            trajectory = b.trajectory
            if trajectory is not None and row < 3:  # rows: positions, speeds, accelerations (wire v2)
                samples = len(trajectory) // 3
                trajectory = tuple(value + change if row * samples <= q < (row + 1) * samples else value
                                   for q, value in enumerate(trajectory))
            return tuple(state), trajectory, b.made
        times, states = self.recorded[b.sender]
        at = bisect.bisect_right(times, b.t_gen_ns - int(attack.lag * 1e9)) - 1
        return states[at] if at >= 0 else None

    def handle(self, b: wire.Beacon, start_ns: int) -> None:
        times, states = self.recorded[b.sender]
        if not times or b.t_gen_ns > times[-1]:
            times.append(b.t_gen_ns)
            states.append((b.state, b.trajectory, b.made))
        t_run = (b.t_gen_ns - start_ns) * 1e-9
        for attack in self.attacks:
            forged = self._forgery(attack, b, t_run)
            if forged is None:
                continue
            state, trajectory, made = forged
            fake = wire.encode(wire.Beacon(b.sender, b.sequence, b.t_gen_ns + 1, state, b.command,
                                           trajectory=trajectory, made=made),
                               self.stolen if b.sender == self.stolen_vehicle else None)
            receivers = self.listeners[b.sender]
            self.socket.send(fake, [self.broadcast] if self.broadcast else [self.addresses[r] for r in receivers])
            kind = KINDS[type(attack)]
            self.mine.add((b.sender, b.t_gen_ns + 1))
            self.forged.extend((b.sender, b.sequence, b.t_gen_ns + 1, r, kind) for r in receivers)

    def _flood_datagram(self) -> bytes:
        outsider = self.model.vehicles.n  # no vehicle's index: decoded, then ignored
        return wire.encode(wire.Beacon(outsider, 0, time.time_ns(), (0.0, 0.0, 0.0, 0.0), 0.0))

    def flood(self, start_ns: int, since_ns: int, now_ns: int) -> None:
        """The DoS datagrams due between since_ns and now_ns, to each active target."""
        t_run = (now_ns - start_ns) * 1e-9
        count = int(self.flood_rate * (now_ns - since_ns) * 1e-9)
        for attack in self.floods:
            if not attack.schedule.active(t_run):
                continue
            for r in attack.targets:
                datagram, where = self._flood_datagram(), [self.broadcast or self.addresses[r]]
                for _ in range(count):
                    self.socket.send(datagram, where)
                self.flooded[r] += count

    def run(self, start_ns: int) -> None:
        end_ns = start_ns + self.duration_ns + 2_000_000_000
        last_flood = max(time.time_ns(), start_ns)
        while not self.stop and time.time_ns() < end_ns:
            ready, _, _ = select.select([self.socket.sock], [], [], 0.001 if self.floods else 0.05)
            if self.floods:
                now = time.time_ns()
                if now >= start_ns and now - last_flood >= 1_000_000:  # batches of >= 1 ms
                    self.flood(start_ns, last_flood, now)
                    last_flood = now
            if not ready:
                continue
            for datagram, _t_rx in self.socket.receive_all(time.time_ns()):
                try:
                    b = wire.decode(datagram)  # a signed beacon decodes too: the attacker reads, cannot sign
                except wire.WireError:
                    continue
                if b.sender >= self.model.vehicles.n or (b.sender, b.t_gen_ns) in self.mine:
                    continue  # not a vehicle's, or its own forgery heard back on the broadcast port
                self.heard += 1
                self.handle(b, start_ns)
        np.array(self.forged, dtype=FORGED_DTYPE).tofile(self.log_dir / "attacker.forged.bin")
        (self.log_dir / "attacker.json").write_text(json.dumps({
            "heard": self.heard, "forged": len(self.forged), "send_errors": self.socket.send_errors,
            "attacks": [type(a).__name__.lower() for a in self.attacks + self.floods],
            "flood_rate": self.flood_rate if self.floods else None,
            "flooded": {str(r): n for r, n in sorted(self.flooded.items())}}))
        self.socket.close()


def main(argv: list[str]) -> int:
    return serve(Attacker(json.loads(Path(argv[1]).read_text())))


if __name__ == "__main__":
    sys.exit(main(sys.argv))


def outcome(log_dir: Path, vehicles: list[int]) -> dict:
    """What the attacker did and what the receivers made of it: forged beacons sent, and
    per receiver how many reached it (in its packet log, by the forged t_gen mark), how many
    its emulated channel dropped, the datagrams it rejected (a bad or missing tag), the
    flood it was sent and the steps it read its limit of datagrams."""
    from .logs import read_logs

    summary_file = log_dir / "attacker.json"
    if not summary_file.is_file():
        return {"ran": False}
    summary = json.loads(summary_file.read_text())
    forged = np.fromfile(log_dir / "attacker.forged.bin", dtype=FORGED_DTYPE)
    flooded = summary.get("flooded", {})
    receivers = {}
    for r in vehicles:
        _, _, packets = read_logs(log_dir, r)
        mine = forged[forged["receiver"] == r]
        if packets is None or (mine.size == 0 and str(r) not in flooded):
            continue
        got = np.zeros(packets.size, bool)  # the packets that are forgeries sent to r: by sender, then t_gen mark
        for sender in np.unique(mine["sender"]):
            got |= (packets["sender"] == sender) & np.isin(packets["t_gen"], mine["t_gen"][mine["sender"] == sender])
        end = log_dir / f"vehicle{r}.end.json"
        ended = json.loads(end.read_text()) if end.is_file() else {}
        receivers[str(r)] = {"forged_sent": int(mine.size), "forged_received": int(got.sum()),
                             "forged_dropped_by_channel": int(packets["dropped"][got].sum()) if got.size else 0,
                             "rejected_datagrams": ended.get("rejected_datagrams"),
                             "flooded": int(flooded.get(str(r), 0)), "read_limit_hits": ended.get("read_limit_hits")}
    return {"ran": True, **summary, "receivers": receivers,
            "forged_accepted": sum(v["forged_received"] - v["forged_dropped_by_channel"] for v in receivers.values()),
            "rejected_datagrams": sum(v["rejected_datagrams"] or 0 for v in receivers.values())}
