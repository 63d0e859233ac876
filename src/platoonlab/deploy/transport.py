"""Beacons over UDP, and the scenario's channel emulated at the receiver, in user space.

Each vehicle owns one UDP socket bound to its address (``host:port``, loopback by default)
and sends each beacon by unicast to the vehicles that listen to it (the receivers of its
links), or once to a broadcast address that every vehicle listens on (peers file
``broadcast = "127.255.255.255:PORT"``) or to a multicast group every vehicle joins
(``multicast = "239.255.0.1:PORT"``, ``interface = "ADDRESS"``). The kernel stamps each datagram's arrival (SO_TIMESTAMPNS, CLOCK_REALTIME), so the
measured network latency ``t_rx - t_gen`` does not include how long the datagram waited in
the socket for the receiver's next tick.

Emulation (this kernel has no netem; it would also act on every link alike): the receiver
gives each arriving beacon of link e the scenario's fate on that link, drawn from its own
random stream: lost with the Gilbert-Elliott chain's probability (network/channel.py, the
chain advanced once per beacon received), else usable from ``max(t_rx, t_gen + L)`` with
L the scenario's latency (constant, uniform [low, high] per beacon, or the trace at the
generation time). So the information age the controller sees follows the scenario's
channel, while the real latency of the socket is still measured and reported.
"""

from __future__ import annotations

import heapq
import socket
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

from . import wire

READ_LIMIT = 256  # datagrams read per step at most: ~30x a platoon's beacons at 100 Hz
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)  # Linux; Python 3.11 does not export it
_TIMESPEC = struct.Struct("@qq")


def parse_address(text: str, field_name: str = "peers") -> tuple[str, int]:
    host, sep, port = str(text).rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"{field_name}: {text!r} is not host:port")
    return host or "127.0.0.1", int(port)


class BeaconSocket:
    """One vehicle's UDP socket: send to peers, receive with kernel timestamps."""

    def __init__(self, address: tuple[str, int], broadcast: bool = False,
                 multicast: tuple[str, str] | None = None):
        """broadcast: every vehicle binds the same port (SO_REUSEADDR) and sends to a
        broadcast address (127.255.255.255 on loopback: the kernel's local broadcast route
        delivers a copy to every socket bound to the port); receivers drop what is not
        theirs (Inbox). multicast = (group, interface address): the same, the datagrams
        sent to the group and the socket a member of it on that interface (TTL 1: one hop,
        the local network; looped back, so vehicles on one host hear each other)."""
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        if broadcast or multicast:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if broadcast:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        if multicast:
            group, interface = (socket.inet_aton(a) for a in multicast)
            self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, group + interface)
            self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, interface)
            self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
        self.timestamps = True
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        except OSError:
            self.timestamps = False  # then t_rx is the time the loop read the datagram
        self.sock.bind(address)
        self.sock.setblocking(False)
        self.send_errors = 0

    def send(self, datagram: bytes, peers: list[tuple[str, int]]) -> None:
        for peer in peers:
            try:
                self.sock.sendto(datagram, peer)
            except OSError:  # a peer not (yet / any more) listening: the beacon is simply lost
                self.send_errors += 1

    def receive_all(self, now_ns: int, limit: int | None = None) -> list[tuple[bytes, int]]:
        """Every datagram waiting (at most ``limit``), with its arrival time [ns, CLOCK_REALTIME]."""
        out = []
        while limit is None or len(out) < limit:
            try:
                data, anc, _flags, _addr = self.sock.recvmsg(512, 64)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:  # e.g. ICMP port unreachable reported on a later call
                continue
            t_rx = now_ns
            for level, kind, payload in anc:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(payload) >= _TIMESPEC.size:
                    sec, nsec = _TIMESPEC.unpack_from(payload)
                    t_rx = sec * 1_000_000_000 + nsec
            out.append((data, t_rx))
        return out

    def close(self) -> None:
        self.sock.close()


@dataclass
class LinkEmulator:
    """The scenario's loss and latency on one incoming link (module docstring)."""

    p: float
    r: float
    loss_good: float
    loss_bad: float
    latency_low: float  # [s]
    latency_high: float  # [s]
    trace: object = None  # network.channel.LatencyTrace, or None
    rng: np.random.Generator = field(default_factory=np.random.default_rng)
    extra_delay: float = 0.0  # [s], a "late packets" fault
    bad: bool = False

    def lost(self) -> bool:
        if self.loss_good == 0.0 and self.loss_bad == 0.0:
            return False
        if self.loss_good != self.loss_bad:
            self.bad = (self.rng.random() >= self.r) if self.bad else (self.rng.random() < self.p)
        return bool(self.rng.random() < (self.loss_bad if self.bad else self.loss_good))

    def latency(self, t_gen_run: float) -> float:
        if self.trace is not None:
            base = self.trace.at(t_gen_run)
        elif self.latency_high > self.latency_low:
            base = float(self.rng.uniform(self.latency_low, self.latency_high))
        else:
            base = self.latency_low
        return base + self.extra_delay


def link_emulator(channel, e: int, seed: int, name: str, extra_delay: float = 0.0) -> LinkEmulator:
    """The scenario's channel (network/channel.LinkChannelParams) of link e, from the random
    stream ``name`` of the run's seed; extra_delay [s]: a "late packets" fault."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0, zlib.crc32(name.encode()))))
    return LinkEmulator(float(channel.p[e]), float(channel.r[e]), float(channel.loss_good[e]),
                        float(channel.loss_bad[e]), float(channel.latency_low[e]), float(channel.latency_high[e]),
                        channel.traces.get(int(e)), rng, extra_delay=extra_delay)


class Inbox:
    """Received beacons waiting for their emulated delivery time, then the freshest per link."""

    def __init__(self, emulators: dict[int, LinkEmulator], start_realtime_ns: int, horizon: int | None = None,
                 trajectory_from: set[int] = frozenset()):
        """horizon: a trajectory (wire version 2) of another horizon is rejected;
        trajectory_from: senders whose beacons must carry one (a DMPC follower's)."""
        self.emulators = emulators  # sender -> its link's emulator
        self.horizon, self.trajectory_from = horizon, trajectory_from
        self.start_ns = start_realtime_ns
        self._pending: list = []  # heap of (deliver_ns, counter, beacon, t_rx)
        self._count = 0
        self.rejected = 0  # datagrams that are not beacons
        self.ignored = 0  # beacons from no incoming link (broadcast: everyone's, one's own included)

    def accept(self, datagram: bytes, t_rx: int, key: bytes | None = None):
        """Decode and schedule one datagram: (beacon, t_rx, dropped) or None if rejected."""
        try:
            beacon = wire.decode(datagram, key, self.horizon)
        except wire.WireError:
            self.rejected += 1
            return None
        if beacon.trajectory is None and beacon.sender in self.trajectory_from:
            self.rejected += 1
            return None
        emulator = self.emulators.get(beacon.sender)
        if emulator is None:
            self.ignored += 1
            return None
        if emulator.lost():
            return beacon, t_rx, True
        delay_ns = int(emulator.latency((beacon.t_gen_ns - self.start_ns) * 1e-9) * 1e9)
        deliver = max(t_rx, beacon.t_gen_ns + delay_ns)
        self._count += 1
        heapq.heappush(self._pending, (deliver, self._count, beacon))
        return beacon, t_rx, False

    def due(self, now_ns: int) -> list[wire.Beacon]:
        """The beacons whose delivery time has come, in delivery order."""
        out = []
        while self._pending and self._pending[0][0] <= now_ns:
            out.append(heapq.heappop(self._pending)[2])
        return out
