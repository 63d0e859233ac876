"""The event level of LTE-V2X Mode 4 on a highway (docs/network.md, "C-V2X event level").

Vehicles 1 / beta apart on a ring road (no edge: every vehicle sees the same traffic), each sending one
packet per RRI with the semi-persistent scheduling of :mod:`.sps`, simulated subframe by subframe,
vectorized over runs. In each subframe every transmission reaches every vehicle of its run with power
P = P_t - PL(d) + X, X ~ N(0, sigma^2) drawn per packet and receiver (:mod:`.propagation`); a receiver
loses the packet, in this order, to

- half-duplex (HD): it transmits in the same subframe;
- sensing (SEN): P < P_sen;
- propagation (PRO): u < BLER(SNR), SNR = P - N;
- collision (COL): u < BLER(SINR), SINR = P / (N + sum of every other transmission on the same
  subchannel in that subframe at the receiver);

with one uniform u per packet and receiver (BLER is monotone, so PRO implies a failure at any SINR). Every
vehicle not transmitting senses: it decodes the SCI (the reservation) of each packet above P_sen, and
measures each subchannel's S-RSSI, which feed its next resource selection: the reservations heard in the
last max(RRI, 100 ms) (those that reach into the selection window) and the S-RSSI of the last 1000 ms.
"""

from __future__ import annotations

import numpy as np

from . import sps
from .bler import bler
from .params import SidelinkMode4
from .propagation import mean_rx_dbm

OUTCOMES = ("ok", "hd", "sen", "pro", "col")


def highway_experiment(radio: SidelinkMode4, runs: int, duration: float, seed: int, ring: float = 2000.0,
                       warmup: float = 2.0, bin_width: float = 25.0, max_distance: float = 500.0) -> dict:
    """Simulate ``duration`` [s] after ``warmup`` [s]; return per distance bin (centres ``distance``
    [m]) the counts of each outcome (``counts`` (5, D), in OUTCOMES order), the channel busy ratio
    (subchannels whose S-RSSI exceeds P_sen, averaged over vehicles and subframes) and the delivered
    packets' latency histogram (1 ms bins, ``latency_ms`` counts from 0)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    B = runs
    V = int(round(ring * radio.density))
    S, P = radio.subchannels, radio.rri_subframes
    R = P * S
    K = max(1, int(round(radio.sensing_window / radio.rri)))  # occurrences of a resource in the window
    window = int(round(radio.sensing_window * 1000))
    # An SCI heard at t_m reserves t_m + q P for q = 1..Q, Q = 100 / P below 100 ms and 1 from it
    # (TS 36.213 14.1.1.6 step 6): only those of the last max(P, 100) subframes reach the selection window.
    reserving = max(P, 100)
    offset = np.arange(V)
    gap = np.minimum(offset, V - offset) * (ring / V)  # ring distance of vehicles `offset` apart
    mean_by_offset = mean_rx_dbm(radio, gap)
    bins = int(round(max_distance / bin_width))
    bin_by_offset = np.where(gap < bins * bin_width, np.floor(gap / bin_width).astype(np.int64), bins)
    bin_by_offset[0] = bins  # the sender itself: not counted
    noise_mw = 10.0 ** (radio.noise_dbm / 10.0)
    sense_mw = 10.0 ** (radio.sensing_dbm / 10.0)

    resource = rng.integers(0, R, size=(B, V))  # subframe * S + subchannel
    counter = sps.new_counters(radio, rng, (B, V))
    generated = rng.integers(0, P, size=(B, V))  # subframe of the RRI each vehicle generates its packet
    rsrp = np.full((B, V, R), -np.inf)
    sensed_at = np.full((B, V, R), -10 * window, dtype=np.int64)
    rssi = np.full((B, V, K, R), noise_mw)
    counts = np.zeros((len(OUTCOMES), bins + 1), np.int64)
    latency_ms = np.zeros(P + 2, np.int64)
    busy, observed = 0.0, 0
    first = int(round(warmup * 1000))
    total = first + int(round(duration * 1000))
    runs_v = np.repeat(np.arange(B), V).reshape(B, V)

    for t in range(total):
        slot = t % P
        tx_b, tx_v = np.nonzero(resource // S == slot)
        if tx_b.size == 0:
            continue
        tx_sc = resource[tx_b, tx_v] % S
        T = tx_b.size
        rel = (np.arange(V)[None, :] - tx_v[:, None]) % V  # (T, V) receiver offset from the sender
        power = mean_by_offset[rel] + radio.shadowing_db * rng.standard_normal((T, V))  # [dBm]
        power[np.arange(T), tx_v] = -np.inf
        mw = 10.0 ** (power / 10.0)
        flat = ((tx_b[:, None] * V + np.arange(V)[None, :]) * S + tx_sc[:, None])  # (T, V) -> (b, v, sc)
        on_channel = np.bincount(flat.ravel(), weights=mw.ravel(), minlength=B * V * S).reshape(B, V, S)
        sending = np.zeros((B, V), bool)
        sending[tx_b, tx_v] = True
        if t >= first:
            interference = on_channel[tx_b[:, None], np.arange(V)[None, :], tx_sc[:, None]] - mw
            u = rng.random((T, V))
            snr_fail = u < bler(radio.mcs, power - radio.noise_dbm)
            sinr_fail = u < bler(radio.mcs, power - 10.0 * np.log10(noise_mw + np.maximum(interference, 0.0)))
            hd = sending[tx_b]  # (T, V)
            sen = ~hd & (power < radio.sensing_dbm)
            pro = ~hd & ~sen & snr_fail
            col = ~hd & ~sen & ~pro & sinr_fail
            ok = ~hd & ~sen & ~pro & ~col
            b = bin_by_offset[rel]
            for q, mask in enumerate((ok, hd, sen, pro, col)):
                counts[q] += np.bincount(b[mask], minlength=bins + 1)
            wait = (slot - generated[tx_b, tx_v] - 1) % P + 1  # subframes from generation to sending
            latency_ms += np.bincount(np.repeat(wait + 1, ok.sum(axis=1)), minlength=P + 2)[:P + 2]
            listening = ~sending
            busy += float(((on_channel > sense_mw) & listening[..., None]).sum())
            observed += int(listening.sum()) * S
        # Sensing by every vehicle not sending: the SCI above P_sen, the S-RSSI of each subchannel.
        heard = (power >= radio.sensing_dbm) & ~sending[tx_b]
        hb, hv = np.broadcast_to(tx_b[:, None], (T, V))[heard], np.nonzero(heard)[1]
        r = slot * S + tx_sc[np.nonzero(heard)[0]]
        latest = power[heard]  # the RSRP of the latest SCI on each resource
        order = np.argsort(latest, kind="stable")  # two in one resource: the strongest written last
        rsrp[hb[order], hv[order], r[order]] = latest[order]
        sensed_at[hb, hv, r] = t
        occ = (t // P) % K
        lb, lv = np.nonzero(~sending)
        rssi[lb, lv, occ, slot * S:(slot + 1) * S] = on_channel[lb, lv] + noise_mw
        # The senders' counters; those at 0 keep their resource or select a new one.
        counter[tx_b, tx_v] -= 1
        done = counter[tx_b, tx_v] <= 0
        if done.any():
            db, dv = tx_b[done], tx_v[done]
            keep = rng.random(db.size) < radio.keep_probability
            counter[db, dv] = sps.new_counters(radio, rng, db.size)
            db, dv = db[~keep], dv[~keep]
            if db.size:
                fresh = sensed_at[db, dv] > t - reserving
                chosen = sps.select(radio, rsrp[db, dv], fresh, rssi[db, dv].mean(axis=1), resource[db, dv], rng)
                resource[db, dv] = chosen
    del runs_v
    centres = (np.arange(bins) + 0.5) * bin_width
    return {"distance": centres, "counts": counts[:, :bins], "busy_ratio": busy / observed if observed else 0.0,
            "latency_ms": latency_ms}


def error_rates(result: dict) -> dict:
    """Each outcome's share of the packets sent per distance bin (OUTCOMES names, "pdr" for "ok")."""
    counts = result["counts"]
    total = counts.sum(axis=0)
    share = counts / np.maximum(total, 1)
    out = {name: share[q] for q, name in enumerate(OUTCOMES)}
    out["pdr"] = out.pop("ok")
    return out
