"""The event level of LTE-V2X Mode 4 and NR-V2X Mode 2 (docs/network.md, "C-V2X event level"; NR's
slots, window and selection: nr.py).

A :class:`Sidelink` holds one run's stations (vehicles on a road, positions given each subframe) and
steps them one subframe at a time with the compiled kernel of :mod:`.kernel`: every station whose
reserved resource falls in the subframe (and has a packet, ``active``) transmits, with the
semi-persistent scheduling of kernel._select (3GPP TS 36.213 14.1.1.6); the transmission reaches
every station with power P = P_t - PL(d) + X, X ~ N(0, sigma^2) drawn per packet and receiver
(:mod:`.propagation`); a receiver loses the packet, in this order, to

- half-duplex (HD): it transmits in the same subframe;
- sensing (SEN): P < P_sen;
- propagation (PRO): u < BLER(SNR), SNR = P - N;
- collision (COL): u < BLER(SINR), SINR = P / (N + sum of every other transmission on the same
  subchannel in that subframe at the receiver);

with one uniform u per packet and receiver (BLER is monotone, so PRO implies a failure at any SINR).
Every station not transmitting senses: it decodes the SCI (the reservation) of each packet above
P_sen and measures each subchannel's S-RSSI, which feed its next resource selection: the
reservations heard in the last RRI (those that reach into the selection window, TS 36.213 step 6) and
the S-RSSI of the last 1000 ms.

:func:`highway_experiment` runs it on the paper's highway (vehicles 1 / beta apart on a ring road:
no edge, every vehicle sees the same traffic), run after run; network/cv2x/platoon.py in the
platoon loop.
"""

from __future__ import annotations

import numpy as np

from . import kernel
from .params import SidelinkMode4

OUTCOMES = ("ok", "hd", "sen", "pro", "col")
OK, HD, SEN, PRO, COL = range(5)


class Sidelink:
    """One run of V stations on one sidelink (``ring`` [m]: distances around a ring road)."""

    def __init__(self, radio: SidelinkMode4, stations: int, rng: np.random.Generator, ring: float | None = None):
        self.radio, self.rng, self.V = radio, rng, stations
        self.params = kernel.params_of(radio, 0.0 if ring is None else ring)
        self.state = kernel.new_state(self.params, stations, rng)
        self._step = kernel.subframe_kernel()
        self._everybody = np.ones(stations, np.bool_)

    def subframe(self, t: int, x: np.ndarray, active: np.ndarray | None = None, measure: bool = True):
        """Subframe t with the stations at x (V,) [m]: the transmitters (T,) and each station's outcome
        (T, V) (codes OK..COL; the sender's own column is HD), views valid until the next call; None if
        nobody transmits. ``active`` (V,): who has a packet (None: everybody)."""
        m = self.state
        self._step(m, self.params, self.rng, int(t), np.ascontiguousarray(x, dtype=float),
                   self._everybody if active is None else active, bool(measure))
        n = int(m.n_tx[0])
        if n == 0:
            return None
        return m.tx[:n], m.outcome[:n]

    @property
    def busy_ratio(self) -> float:
        """Subchannels whose S-RSSI exceeded P_sen, per listening station and subframe measured."""
        observed = int(self.state.observed[0])
        return float(self.state.busy[0]) / observed if observed else 0.0


def highway_experiment(radio: SidelinkMode4, runs: int, duration: float, seed: int, ring: float = 2000.0,
                       warmup: float = 2.0, bin_width: float = 25.0, max_distance: float = 500.0) -> dict:
    """Simulate ``duration`` [s] after ``warmup`` [s] in each of ``runs`` runs (run b's stream:
    SeedSequence(seed).spawn(runs)[b]); return per distance bin (centres ``distance`` [m]) the
    counts of each outcome (``counts`` (5, D), in OUTCOMES order), the channel busy ratio (mean over
    runs) and the delivered packets' latency histogram (bins of one slot, ``latency_slots`` counts from
    0, ``slot`` [s]; each vehicle generates its packet in a slot of the RRI drawn once)."""
    V = int(round(ring * radio.density))
    P = radio.rri_slots
    x = np.arange(V) * (ring / V)
    offset = np.arange(V)
    gap = np.minimum(offset, V - offset) * (ring / V)  # ring distance of stations `offset` apart
    bins = int(round(max_distance / bin_width))
    bin_of_offset = np.where(gap < bins * bin_width, np.floor(gap / bin_width).astype(np.int64), bins)
    bin_of_offset[0] = bins  # the sender itself: not counted
    counts = np.zeros((len(OUTCOMES), bins + 1), np.int64)
    latency = np.zeros(P + 2, np.int64)
    first = int(round(warmup / radio.slot))
    busy = []
    for sequence in np.random.SeedSequence(seed).spawn(runs):
        rng = np.random.Generator(np.random.PCG64(sequence))
        link = Sidelink(radio, V, rng, ring=ring)
        generated = rng.integers(0, P, size=V)  # subframe of the RRI each vehicle generates its packet
        for t in range(first + int(round(duration / radio.slot))):
            measure = t >= first
            step = link.subframe(t, x, measure=measure)
            if step is None or not measure:
                continue
            tx, outcome = step
            b = bin_of_offset[(offset[None, :] - tx[:, None]) % V]
            counts += np.bincount((outcome.astype(np.int64) * (bins + 1) + b).ravel(),
                                  minlength=len(OUTCOMES) * (bins + 1)).reshape(len(OUTCOMES), bins + 1)
            wait = (t % P - generated[tx] - 1) % P + 1  # slots from generation to sending
            delivered = ((outcome == OK) & (b < bins)).sum(axis=1)
            latency += np.bincount(np.repeat(wait + 1, delivered), minlength=P + 2)[:P + 2]
        busy.append(link.busy_ratio)
    centres = (np.arange(bins) + 0.5) * bin_width
    return {"distance": centres, "counts": counts[:, :bins], "busy_ratio": float(np.mean(busy)),
            "latency_slots": latency, "slot": radio.slot}


def error_rates(result: dict) -> dict:
    """Each outcome's share of the packets sent per distance bin (OUTCOMES names, "pdr" for "ok")."""
    counts = result["counts"]
    share = counts / np.maximum(counts.sum(axis=0), 1)
    out = {name: share[q] for q, name in enumerate(OUTCOMES)}
    out["pdr"] = out.pop("ok")
    return out
