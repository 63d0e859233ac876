"""The event level of LTE-V2X Mode 4 (docs/network.md, "C-V2X event level").

:class:`Sidelink` holds the stations of B runs (vehicles on a road, positions given each subframe)
and steps them one subframe at a time, vectorized over runs: every vehicle whose reserved resource
falls in the subframe (and has a packet, ``active``) transmits with the semi-persistent scheduling of
:mod:`.sps`; the transmission reaches every station of its run with power P = P_t - PL(d) + X,
X ~ N(0, sigma^2) drawn per packet and receiver (:mod:`.propagation`); a receiver loses the packet,
in this order, to

- half-duplex (HD): it transmits in the same subframe;
- sensing (SEN): P < P_sen;
- propagation (PRO): u < BLER(SNR), SNR = P - N;
- collision (COL): u < BLER(SINR), SINR = P / (N + sum of every other transmission on the same
  subchannel in that subframe at the receiver);

with one uniform u per packet and receiver (BLER is monotone, so PRO implies a failure at any SINR).
Every station not transmitting senses: it decodes the SCI (the reservation) of each packet above
P_sen and measures each subchannel's S-RSSI, which feed its next resource selection: the
reservations heard in the last max(RRI, 100 ms) (those that reach into the selection window) and
the S-RSSI of the last 1000 ms.

:func:`highway_experiment` runs it on the paper's highway (vehicles 1 / beta apart on a ring road:
no edge, every vehicle sees the same traffic); network/cv2x/platoon.py in the platoon loop.
"""

from __future__ import annotations

import numpy as np

from . import sps
from .bler import bler
from .params import SidelinkMode4
from .propagation import mean_rx_dbm

OUTCOMES = ("ok", "hd", "sen", "pro", "col")
OK, HD, SEN, PRO, COL = range(5)


class Sidelink:
    """B runs of V stations each on one sidelink (``ring`` [m]: distances around a ring road)."""

    def __init__(self, radio: SidelinkMode4, runs: int, stations: int, rng: np.random.Generator,
                 ring: float | None = None):
        self.radio, self.rng, self.ring = radio, rng, ring
        B, V = runs, stations
        self.B, self.V = B, V
        self.S, self.P = radio.subchannels, radio.rri_subframes
        R = self.P * self.S
        self.K = max(1, int(round(radio.sensing_window / radio.rri)))  # a resource's occurrences in the window
        # An SCI heard at t_m reserves t_m + q P for q = 1..Q, Q = 100 / P below 100 ms and 1 from it
        # (TS 36.213 14.1.1.6 step 6): only those of the last max(P, 100) subframes reach the window.
        self.reserving = max(self.P, 100)
        self.noise_mw = 10.0 ** (radio.noise_dbm / 10.0)
        self.sense_mw = 10.0 ** (radio.sensing_dbm / 10.0)
        self.resource = rng.integers(0, R, size=(B, V))  # subframe * S + subchannel
        self.counter = sps.new_counters(radio, rng, (B, V))
        self.rsrp = np.full((B, V, R), -np.inf)
        self.sensed_at = np.full((B, V, R), -10 * self.reserving, dtype=np.int64)
        self.rssi = np.full((B, V, self.K, R), self.noise_mw)
        self.busy, self.observed = 0.0, 0

    def _distance(self, x: np.ndarray, tx_b: np.ndarray, tx_v: np.ndarray) -> np.ndarray:
        d = np.abs(x[tx_b] - x[tx_b, tx_v][:, None])  # (T, V)
        return d if self.ring is None else np.minimum(d, self.ring - d)

    def subframe(self, t: int, x: np.ndarray, active: np.ndarray | None = None, measure: bool = True):
        """Subframe t with the stations at x (B, V) [m]: the transmitters (tx_b, tx_v) (T,) and each
        station's outcome (T, V) (codes OK..COL; the sender's own column is HD), or None if nobody
        transmits. ``active`` (B, V): who has a packet (None: everybody)."""
        radio, rng, S, P, V = self.radio, self.rng, self.S, self.P, self.V
        slot = t % P
        due = self.resource // S == slot
        if active is not None:
            due &= active
        tx_b, tx_v = np.nonzero(due)
        if tx_b.size == 0:
            return None
        tx_sc = self.resource[tx_b, tx_v] % S
        T = tx_b.size
        power = mean_rx_dbm(radio, self._distance(x, tx_b, tx_v)) + radio.shadowing_db * rng.standard_normal((T, V))
        power[np.arange(T), tx_v] = -np.inf
        mw = 10.0 ** (power / 10.0)
        flat = (tx_b[:, None] * V + np.arange(V)[None, :]) * S + tx_sc[:, None]  # (T, V) -> (b, v, sc)
        on_channel = np.bincount(flat.ravel(), weights=mw.ravel(), minlength=self.B * V * S).reshape(self.B, V, S)
        sending = np.zeros((self.B, V), bool)
        sending[tx_b, tx_v] = True
        # Outcomes, in the order of the error types.
        interference = np.maximum(on_channel[tx_b[:, None], np.arange(V)[None, :], tx_sc[:, None]] - mw, 0.0)
        u = rng.random((T, V))
        outcome = np.full((T, V), OK, np.int8)
        outcome[u < bler(radio.mcs, power - 10.0 * np.log10(self.noise_mw + interference))] = COL
        outcome[u < bler(radio.mcs, power - radio.noise_dbm)] = PRO
        outcome[power < radio.sensing_dbm] = SEN
        outcome[sending[tx_b]] = HD
        listening = ~sending
        if measure:
            self.busy += float(((on_channel > self.sense_mw) & listening[..., None]).sum())
            self.observed += int(listening.sum()) * S
        # Sensing by every station not sending: the SCI above P_sen, the S-RSSI of each subchannel.
        heard = (power >= radio.sensing_dbm) & listening[tx_b]
        row, hv = np.nonzero(heard)
        hb, r = tx_b[row], slot * S + tx_sc[row]
        latest = power[heard]  # the RSRP of the latest SCI on each resource
        order = np.argsort(latest, kind="stable")  # two in one resource: the strongest written last
        self.rsrp[hb[order], hv[order], r[order]] = latest[order]
        self.sensed_at[hb, hv, r] = t
        lb, lv = np.nonzero(listening)
        self.rssi[lb, lv, (t // P) % self.K, slot * S:(slot + 1) * S] = on_channel[lb, lv] + self.noise_mw
        # The senders' counters; those at 0 keep their resource or select a new one.
        self.counter[tx_b, tx_v] -= 1
        done = self.counter[tx_b, tx_v] <= 0
        if done.any():
            db, dv = tx_b[done], tx_v[done]
            keep = rng.random(db.size) < radio.keep_probability
            self.counter[db, dv] = sps.new_counters(radio, rng, db.size)
            db, dv = db[~keep], dv[~keep]
            if db.size:
                fresh = self.sensed_at[db, dv] > t - self.reserving
                self.resource[db, dv] = sps.select(radio, self.rsrp[db, dv], fresh, self.rssi[db, dv].mean(axis=1),
                                                   self.resource[db, dv], rng)
        return tx_b, tx_v, outcome

    @property
    def busy_ratio(self) -> float:
        """Subchannels whose S-RSSI exceeded P_sen, per listening station and subframe measured."""
        return self.busy / self.observed if self.observed else 0.0


def highway_experiment(radio: SidelinkMode4, runs: int, duration: float, seed: int, ring: float = 2000.0,
                       warmup: float = 2.0, bin_width: float = 25.0, max_distance: float = 500.0) -> dict:
    """Simulate ``duration`` [s] after ``warmup`` [s]; return per distance bin (centres ``distance``
    [m]) the counts of each outcome (``counts`` (5, D), in OUTCOMES order), the channel busy ratio
    and the delivered packets' latency histogram (1 ms bins, ``latency_ms`` counts from 0; each
    vehicle generates its packet in a subframe of the RRI drawn once)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    V = int(round(ring * radio.density))
    P = radio.rri_subframes
    x = np.broadcast_to(np.arange(V) * (ring / V), (runs, V))
    link = Sidelink(radio, runs, V, rng, ring=ring)
    generated = rng.integers(0, P, size=(runs, V))  # subframe of the RRI each vehicle generates its packet
    bins = int(round(max_distance / bin_width))
    counts = np.zeros((len(OUTCOMES), bins + 1), np.int64)
    latency_ms = np.zeros(P + 2, np.int64)
    first = int(round(warmup * 1000))
    for t in range(first + int(round(duration * 1000))):
        measure = t >= first
        step = link.subframe(t, x, measure=measure)
        if step is None or not measure:
            continue
        tx_b, tx_v, outcome = step
        d = link._distance(x, tx_b, tx_v)
        b = np.where(d < bins * bin_width, np.floor(d / bin_width).astype(np.int64), bins)
        b[np.arange(tx_v.size), tx_v] = bins  # the sender itself: not counted
        counts += np.bincount((outcome.astype(np.int64) * (bins + 1) + b).ravel(),
                              minlength=len(OUTCOMES) * (bins + 1)).reshape(len(OUTCOMES), bins + 1)
        wait = (t % P - generated[tx_b, tx_v] - 1) % P + 1  # subframes from generation to sending
        delivered = ((outcome == OK) & (b < bins)).sum(axis=1)
        latency_ms += np.bincount(np.repeat(wait + 1, delivered), minlength=P + 2)[:P + 2]
    centres = (np.arange(bins) + 0.5) * bin_width
    return {"distance": centres, "counts": counts[:, :bins], "busy_ratio": link.busy_ratio, "latency_ms": latency_ms}


def error_rates(result: dict) -> dict:
    """Each outcome's share of the packets sent per distance bin (OUTCOMES names, "pdr" for "ok")."""
    counts = result["counts"]
    share = counts / np.maximum(counts.sum(axis=0), 1)
    out = {name: share[q] for q, name in enumerate(OUTCOMES)}
    out["pdr"] = out.pop("ok")
    return out
