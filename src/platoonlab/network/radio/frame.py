"""The frame level: an event model of the shared medium (docs/network.md, "Frame level").

Every station (each vehicle, each background transmitter) sends its frames over one
medium, in continuous time:

- Access (IEEE 802.11-2016 10.3.4, DCF broadcast, no retransmission): a frame that finds
  the medium idle is sent once the medium has stayed idle for AIFS from its arrival (as
  ns-3 3.44 does: a backoff of 0 slots started at the arrival); one that finds it busy
  draws a backoff of K ~ U{0..CW} slots, counted down only while the medium has been idle
  for AIFS, frozen while busy. After each transmission the station draws a new backoff (post-backoff). A
  station's queue holds one beacon: a beacon not yet sent when the next is generated is
  dropped (Veins' beacons).
- Carrier sense: a station finds the medium busy while it transmits, while it receives a
  frame it locked on, and while a frame's power at it reaches ``cca_threshold_dbm``.
- Reception: a station locks on a frame when it is neither transmitting nor already
  receiving, the frame's power P clears the sensitivity and its SINR at the start clears
  the preamble-detection threshold. The frame's power at each station is drawn once per
  frame and station (path loss of :mod:`.pathloss` at the distance of the generation
  instant, Nakagami-m fading). Its SINR over time is P / (N + the sum of every other
  frame on the air at that station); it decodes when the SINR clears the threshold
  throughout (threshold model), or with the product of the chunk probabilities (P-3) of
  the SIGNAL field (BPSK 1/2) and the data (QPSK 1/2) over the intervals of constant
  interference (NIST model). A station that starts transmitting loses what it receives.
- Latency: from the beacon's generation to the end of its reception, plus propagation d / c.
"""

from __future__ import annotations

import heapq

import numpy as np

from .analytical import decode_threshold_w, frame_bytes
from .fading import draw_power
from .params import SPEED_OF_LIGHT, Radio80211p
from .pathloss import dbm_to_watt, mean_power
from .phy import DATA_BITS_PER_SYMBOL, PREAMBLE, SIGNAL, SYMBOL, airtime, chunk_success

TIE = 1e-12  # [s] accesses this close start together (neither can sense the other)


def max_latency(radio: Radio80211p, period: float) -> float:
    """The longest a beacon can take [s]: it starts within one period (the queue holds one
    beacon) and ends one airtime later, plus propagation (under a microsecond per 300 m)."""
    return period + airtime(frame_bytes(radio)) + 1e-5


class _Frame:
    __slots__ = ("sender", "tag", "t_gen", "start", "end", "power", "distance", "sensed", "locked", "size")

    def __init__(self, sender, tag, t_gen, size):
        self.sender, self.tag, self.t_gen, self.size = sender, tag, t_gen, size


class Medium:
    """One run's medium with ``n`` stations; positions are given with each frame."""

    def __init__(self, radio: Radio80211p, n: int, rng: np.random.Generator):
        self.radio, self.n, self.rng = radio, n, rng
        self.noise = float(dbm_to_watt(radio.noise_dbm))
        self.sensitivity = float(dbm_to_watt(radio.sensitivity_dbm))
        self.cca = float(dbm_to_watt(radio.cca_threshold_dbm))
        self.snr_min = 10.0 ** (radio.snr_threshold_db / 10.0)
        self.decode_floor = decode_threshold_w(radio)
        self.aifs, self.slot, self.cw = radio.aifs, radio.slot, radio.cw_min
        self.busy = np.zeros(n, np.int64)  # frames (and own transmission) a station senses
        self.idle_since = np.zeros(n)
        self.backoff = np.full(n, -1, np.int64)  # slots left, -1: none pending
        self.access = np.full(n, np.inf)  # when the station transmits (or ends its post-backoff)
        self.transmitting = np.zeros(n, bool)
        self.receiving = np.zeros(n, bool)
        self.rx_frame: list[_Frame | None] = [None] * n  # the frame a station is locked on
        self.queued: list[_Frame | None] = [None] * n
        self.has_queued = np.zeros(n, bool)
        self.air: list[_Frame] = []  # frames on the medium
        self.recent: list[_Frame] = []  # frames that may still overlap one on the air
        self._ready: list = []  # heap of (time, seq, frame, positions)
        self._seq = 0
        self.busy_from = np.zeros(n)
        self.busy_time = np.zeros(n)
        self.dropped: list[_Frame] = []  # replaced in the queue before being sent
        self.received: list[tuple] = []  # (frame, receivers (R,), success (R,), t_rx (R,))

    # ------------------------------------------------------------------ input
    def submit(self, sender: int, t: float, xy: np.ndarray, size: int, tag=None) -> None:
        """A frame of ``size`` bytes (MAC overhead included) handed to ``sender``'s MAC at t,
        the stations at ``xy`` (n, 2) [m] at that instant."""
        frame = _Frame(sender, tag, t, size)
        frame.distance = np.hypot(*(xy - xy[sender]).T)
        heapq.heappush(self._ready, (t, self._seq, frame))
        self._seq += 1

    # ------------------------------------------------------------------ the event loop
    def run_until(self, until: float) -> None:
        """Process every event before ``until`` [s]."""
        while True:
            t_end = min((f.end for f in self.air), default=np.inf)
            t_access = float(self.access.min())
            t_ready = self._ready[0][0] if self._ready else np.inf
            t = min(t_end, t_access, t_ready)
            if t >= until:
                return
            if t_end <= t:  # ends first: a frame ending at t leaves the medium idle from t
                self._end(next(f for f in self.air if f.end == t_end), t)
            elif t_access <= t:
                self._access(t)
            else:
                _, _, frame = heapq.heappop(self._ready)
                self._arrive(frame, t)

    def _arrive(self, frame: _Frame, t: float) -> None:
        s = frame.sender
        if self.queued[s] is not None:
            self.dropped.append(self.queued[s])
        self.queued[s] = frame
        self.has_queued[s] = True
        if self.backoff[s] >= 0 or self.transmitting[s]:
            return  # the pending backoff (or post-backoff after this transmission) sends it
        if self.busy[s] > 0:
            self.backoff[s] = self.rng.integers(0, self.cw + 1)
        else:
            self.access[s] = max(t, self.idle_since[s]) + self.aifs

    def _access(self, t: float) -> None:
        due = np.flatnonzero(self.access <= t + TIE)
        sending = [s for s in due if self.has_queued[s]]
        done = due[~self.has_queued[due]]  # post-backoff over, nothing to send
        self.backoff[done] = -1
        self.access[done] = np.inf
        if sending:
            self._transmit(sending, t)

    def _transmit(self, senders: list[int], t: float) -> None:
        radio = self.radio
        new = []
        for s in senders:
            frame = self.queued[s]
            self.queued[s] = None
            self.has_queued[s] = False
            self.backoff[s], self.access[s] = -1, np.inf
            self.transmitting[s] = True
            if self.receiving[s]:  # a station that transmits loses what it was receiving
                self.rx_frame[s].locked[s] = False
                self.receiving[s], self.rx_frame[s] = False, None
            frame.start, frame.end = t, t + airtime(frame.size)
            d = frame.distance
            frame.power = draw_power(radio, mean_power(radio, d), d, self.rng)
            frame.power[s] = 0.0
            frame.locked = np.zeros(self.n, bool)
            new.append(frame)
        self.air += new
        self.recent += new
        total = np.sum([f.power for f in self.air], axis=0)  # every frame on the air, at every station
        for frame in new:
            interference = total - frame.power
            can = (~self.receiving & ~self.transmitting & (frame.power >= self.sensitivity)
                   & (frame.power >= self.snr_min * (self.noise + interference)))
            frame.locked = can
            self.receiving |= can
            for r in np.flatnonzero(can):
                self.rx_frame[r] = frame
            frame.sensed = can | (frame.power >= self.cca)
            frame.sensed[frame.sender] = True  # its own transmission
            self._busier(frame.sensed, t)

    def _busier(self, mask: np.ndarray, t: float) -> None:
        """Stations in ``mask`` sense one more frame from t: the idle ones freeze their backoff."""
        starting = mask & (self.busy == 0)
        self.busy += mask
        self.busy_from[starting] = t
        # Stations that transmit at t as well cannot have sensed this frame.
        freeze = starting & (self.access > t + TIE)
        counting = freeze & (self.backoff >= 0) & np.isfinite(self.access)
        if counting.any():
            slots = np.floor(np.maximum(t - (self.idle_since[counting] + self.aifs), 0.0) / self.slot)
            self.backoff[counting] = np.maximum(self.backoff[counting] - slots.astype(np.int64), 0)
        deferring = freeze & (self.backoff < 0) & self.has_queued  # waiting for AIFS: the medium turned busy
        if deferring.any():
            self.backoff[deferring] = self.rng.integers(0, self.cw + 1, int(deferring.sum()))
        self.access[freeze] = np.inf

    def _end(self, frame: _Frame, t: float) -> None:
        self.air.remove(frame)
        self.receiving &= ~frame.locked
        s = frame.sender
        self.transmitting[s] = False
        self.backoff[s] = self.rng.integers(0, self.cw + 1)  # post-backoff
        receivers = np.flatnonzero(frame.locked)
        if receivers.size:
            ok = self._decode(frame, receivers)
            self.received.append((frame, receivers, ok, t + frame.distance[receivers] / SPEED_OF_LIGHT))
        self.busy -= frame.sensed
        idle = frame.sensed & (self.busy == 0)
        self.idle_since[idle] = t
        self.busy_time[idle] += t - self.busy_from[idle]
        counting = idle & (self.backoff >= 0)
        self.access[counting] = t + self.aifs + self.backoff[counting] * self.slot
        waiting = idle & (self.backoff < 0) & self.has_queued
        self.access[waiting] = t + self.aifs
        first = min((f.start for f in self.air), default=t)
        self.recent = [f for f in self.recent if f.end > first and f is not frame]

    def _decode(self, frame: _Frame, receivers: np.ndarray) -> np.ndarray:
        """Which locked receivers decode ``frame`` (SINR over its duration)."""
        others = [g for g in self.recent if g is not frame and g.start < frame.end and g.end > frame.start]
        p = frame.power[receivers]
        # Intervals of constant interference: cut at every overlapping frame's start and end.
        cuts = sorted({frame.start, frame.end, *(x for g in others for x in (g.start, g.end)
                                                  if frame.start < x < frame.end)})
        header = (frame.start + PREAMBLE, frame.start + PREAMBLE + SIGNAL)
        nist = self.radio.error_model == "nist"
        success = np.ones(receivers.size)
        worst = np.full(receivers.size, np.inf)
        for a, b in zip(cuts[:-1], cuts[1:]):
            interference = sum((g.power[receivers] for g in others if g.start < b and g.end > a), np.zeros(p.size))
            sinr = p / (self.noise + interference)
            worst = np.minimum(worst, sinr)
            if nist:
                h = max(0.0, min(b, header[1]) - max(a, header[0]))
                dta = max(0.0, b - max(a, header[1]))
                if h > 0:
                    success *= chunk_success(sinr, h * 3e6, "bpsk")  # SIGNAL: 24 bits in 8 us
                if dta > 0:
                    success *= chunk_success(sinr, dta * DATA_BITS_PER_SYMBOL / SYMBOL, "qpsk")
        if not nist:
            return (worst >= self.snr_min) & (p >= self.decode_floor)
        return self.rng.random(receivers.size) < success

    def take_received(self) -> list[tuple]:
        out, self.received = self.received, []
        return out

    def take_dropped(self) -> list[_Frame]:
        out, self.dropped = self.dropped, []
        return out


class PlatoonMedium:
    """The frame level in the platoon loop: one :class:`Medium` per run, the vehicles
    stations 0..N-1 on the road's axis, background transmitters after them.

    At step k each vehicle whose phase comes hands its beacon (the state of step k) to
    its MAC at t_k + o_j dt, o_j ~ U[0, 1) drawn per run and vehicle once: the continuous
    beacon timers of PLEXE that the step grid quantizes (without them, vehicles of one
    phase would all find the medium idle at the same instant and always collide). The
    medium then runs to t_{k+1}; each reception becomes an arrival at step
    k_gen + ceil(latency / dt).
    """

    def __init__(self, radio: Radio80211p, phase_steps, period, links, keys, dt: float, n_vehicles: int):
        self.radio, self.period, self.dt, self.links = radio, period, dt, links
        self.n_vehicles = N = n_vehicles
        self.phase = np.asarray(phase_steps) % period
        self.background = radio.background
        n = N + len(self.background)
        self.link_of = np.full((n, n), -1, np.int64)  # [receiver, sender] -> link
        self.link_of[links.receiver, links.sender] = np.arange(links.size)
        self.mediums, self.offsets, self.next_bg = [], [], []
        for key in keys:
            rng = np.random.Generator(np.random.PCG64(key.sequence("beacon/80211p-frame")))
            self.mediums.append(Medium(radio, n, rng))
            self.offsets.append(rng.random(N) * dt)
            self.next_bg.append(np.array([rng.random() / bg.rate for bg in self.background]))
        self.xy = np.zeros((n, 2))
        for i, bg in enumerate(self.background):
            self.xy[N + i] = (bg.x, bg.y)
        self.size = frame_bytes(radio)
        self.samples = [[] for _ in range(links.size)]

    def step(self, k: int, position: np.ndarray, stats) -> tuple:
        """Beacons of step k in; arrivals out: (runs, links, generation steps, arrival steps),
        every arrival at step k or later."""
        t0, t1 = k * self.dt, (k + 1) * self.dt
        sending = np.flatnonzero(self.phase == k % self.period)
        out_runs, out_edges, out_gen, out_arrival = [], [], [], []
        for b, medium in enumerate(self.mediums):
            xy = self.xy.copy()
            xy[:self.n_vehicles, 0] = position[b]
            for j in sending:
                medium.submit(j, t0 + self.offsets[b][j], xy, self.size, tag=k)
                edges = self.link_of[:, j][self.link_of[:, j] >= 0]
                stats.sent[b, edges] += 1
                stats.distance_sum[b, edges] += np.abs(position[b, j] - position[b, self.links.receiver[edges]])
            for i, bg in enumerate(self.background):
                while self.next_bg[b][i] < t1:
                    medium.submit(self.n_vehicles + i, self.next_bg[b][i], xy,
                                  bg.size + self.radio.mac_overhead_bytes, tag=None)
                    self.next_bg[b][i] += 1.0 / bg.rate
            medium.run_until(t1)
            medium.take_dropped()
            for frame, receivers, ok, t_rx in medium.take_received():
                if frame.tag is None:
                    continue
                edges = self.link_of[receivers, frame.sender]
                keep = (edges >= 0) & ok
                if not keep.any():
                    continue
                edges, t_rx = edges[keep], t_rx[keep]
                latency = t_rx - frame.tag * self.dt  # from the state's sampling, for the loop
                stats.delivered[b, edges] += 1
                for e, lat in zip(edges, t_rx - frame.t_gen):  # the MAC's and PHY's part, for the metrics
                    self.samples[e].append(lat)
                out_runs.append(np.full(edges.size, b))
                out_edges.append(edges)
                out_gen.append(np.full(edges.size, frame.tag))
                out_arrival.append(frame.tag + np.ceil(latency / self.dt - 1e-9).astype(np.int64))
        if not out_runs:
            empty = np.zeros(0, np.int64)
            return empty, empty, empty, empty
        return tuple(np.concatenate(x) for x in (out_runs, out_edges, out_gen, out_arrival))

    def busy_time(self) -> float:
        return float(sum(m.busy_time[:self.n_vehicles].sum() for m in self.mediums))

    def latency_samples(self) -> list:
        return [np.asarray(s) for s in self.samples]


def line_experiment(radio: Radio80211p, n: int, spacing: float, rate: float, duration: float, seed: int,
                    warmup: float = 1.0, offsets: np.ndarray | None = None) -> dict:
    """Stations in a line ``spacing`` apart, each broadcasting ``rate`` frames per second
    from its offset in the first period (given, or drawn uniformly), ns-3's case in
    benchmarks/ns3_80211p.py.

    Returns per ordered pair (receiver, sender): ``distance`` (n, n) [m], ``sent`` and
    ``delivered`` (n, n) counts over the frames generated after ``warmup`` and at least
    one period before the end, and ``latency`` (list of delivered latencies [s])."""
    rng = np.random.Generator(np.random.PCG64(seed))
    medium = Medium(radio, n, rng)
    xy = np.zeros((n, 2))
    xy[:, 0] = -spacing * np.arange(n)
    size = frame_bytes(radio)
    period = 1.0 / rate
    offsets = rng.random(n) * period if offsets is None else np.asarray(offsets, dtype=float)
    times = [(offsets[j] + i * period, j) for j in range(n) for i in range(int((duration - offsets[j]) / period) + 1)]
    times.sort()
    bg_times = [(rng.random() / bg.rate + i / bg.rate, n + q) for q, bg in enumerate(radio.background)
                for i in range(int(duration * bg.rate))]
    if radio.background:
        medium = Medium(radio, n + len(radio.background), rng)
        xy = np.vstack([xy, [(bg.x, bg.y) for bg in radio.background]])
    for t, j in times:
        medium.submit(j, t, xy, size, tag=j)
    for t, q in bg_times:
        medium.submit(q, t, xy, radio.background[q - n].size + radio.mac_overhead_bytes, tag=None)
    medium.run_until(duration + 1.0)
    sent = np.zeros((n, n), np.int64)
    counted = lambda t: warmup <= t <= duration - period  # noqa: E731
    for t, j in times:
        if counted(t):
            sent[:, j] += 1
    np.fill_diagonal(sent, 0)
    delivered = np.zeros((n, n), np.int64)
    latency = []
    for frame, receivers, ok, t_rx in medium.received:
        if frame.tag is None or not counted(frame.t_gen):
            continue
        mine = receivers < n
        r, good = receivers[mine & ok], (t_rx - frame.t_gen)[mine & ok]
        delivered[r, frame.sender] += 1
        latency.extend(good.tolist())
    distance = np.abs(xy[:n, 0][:, None] - xy[:n, 0][None, :])
    return {"distance": distance, "sent": sent, "delivered": delivered, "latency": np.asarray(latency)}
