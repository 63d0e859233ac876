"""The event level's subframe, written once in Numba's subset (:mod:`platoonlab.core.jitable`):
compiled when Numba imports, plain Python otherwise. The law is :mod:`.event`'s (its docstring),
the resource selection :func:`_select`'s; one run per :class:`State`, no allocation inside.
Reselection counters: U{5..15} for an RRI of 100 ms or more, U{10..30} for 50 ms, U{25..75} for
20 ms (3GPP TS 36.321 5.14.1.1, TS 38.321 5.22.1.1; params.SidelinkMode4.reselection). Time is in
slots: LTE's 1 ms subframes, NR's 1 / 2^mu ms (nr.py).

Random numbers per subframe, in this order: a standard normal per (transmitter, station) pair
(shadowing), a uniform per pair (the BLER draw); per sender whose counter expires a uniform (keep),
a new counter, and for a reselection the pick among the candidates.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from ...core.jitable import below, compiled, jitable
from .params import SidelinkMode4

OK, HD, SEN, PRO, COL = 0, 1, 2, 3, 4
PATHLOSS = {"winner-b1": 0, "highway": 1, "free-space": 2}

# The mean received power P_t - PL(d) [dBm] on a grid of TABLE_STEP to TABLE_REACH (exact at the nodes,
# linear between: within 0.003 dB of (C-1)/(C-2)), beyond it the exact law.
TABLE_STEP, TABLE_REACH = 0.1, 5000.0  # [m]
Params = namedtuple("Params", "P S K reserving noise_mw sense_mw noise_dbm sensing_dbm sigma keep needed step_db "
                              "resel_low resel_high bler_x bler_y pathloss f_ghz h tx_dbm ring mean_dbm "
                              "t1 t2 rank")
State = namedtuple("State", "resource counter rsrp sensed_at rssi busy observed tx n_tx power outcome on_channel "
                            "sending score chosen")


def params_of(radio: SidelinkMode4, ring: float = 0.0) -> Params:
    x, y = radio.bler_curve
    low, high = radio.reselection
    t1, t2 = radio.window
    return Params(radio.rri_slots, radio.subchannels, radio.rssi_occasions if radio.rank_by_rssi else 1,
                  radio.reservation_horizon, 10.0 ** (radio.noise_dbm / 10.0),
                  10.0 ** (radio.sensing_dbm / 10.0), radio.noise_dbm, radio.sensing_dbm, radio.shadowing_db,
                  radio.keep_probability, int(np.ceil(radio.min_candidates * radio.resources)),
                  radio.threshold_step_db, low, high, np.ascontiguousarray(x), np.ascontiguousarray(y),
                  PATHLOSS[radio.pathloss], radio.frequency_ghz, radio.antenna_height, radio.tx_power_dbm,
                  float(ring), _mean_table(radio), int(t1), int(t2), bool(radio.rank_by_rssi))


def _mean_table(radio: SidelinkMode4) -> np.ndarray:
    from .propagation import mean_rx_dbm

    return np.ascontiguousarray(mean_rx_dbm(radio, np.arange(0.0, TABLE_REACH + TABLE_STEP / 2, TABLE_STEP)))


@jitable(inline=True)
def mean_dbm_at(p, d):
    """P_t - PL(d) [dBm] from the table (the exact law beyond it)."""
    x = d / TABLE_STEP
    i = int(x)
    if i + 1 >= p.mean_dbm.size:
        return p.tx_dbm - pathloss_at(p, d)
    a = p.mean_dbm[i]
    return a + (x - i) * (p.mean_dbm[i + 1] - a)


def new_state(p: Params, stations: int, rng: np.random.Generator) -> State:
    V, R = stations, p.P * p.S
    resource = rng.integers(0, R, size=V)
    counter = rng.integers(p.resel_low, p.resel_high + 1, size=V)
    return State(resource.astype(np.int64), counter.astype(np.int64), np.full((V, R), -np.inf),
                 np.full((V, R), -10 * p.reserving, np.int64), np.full((V, p.K, R), p.noise_mw), np.zeros(1),
                 np.zeros(1, np.int64), np.zeros(V, np.int64), np.zeros(1, np.int64), np.zeros((V, V)),
                 np.zeros((V, V), np.int8), np.zeros((V, p.S)), np.zeros(V, np.bool_), np.zeros(R),
                 np.zeros(R, np.int64))


@jitable(inline=True)
def pathloss_at(p, d):
    """propagation.pathloss_db for one distance d [m]."""
    d = max(abs(d), 3.0)
    if p.pathloss == 1:
        return 32.4 + 20.0 * math.log10(d) + 20.0 * math.log10(p.f_ghz)
    if p.pathloss == 2:
        return 20.0 * math.log10(4.0 * math.pi * d * p.f_ghz * 1e9 / 299792458.0)
    breakpoint = 4.0 * p.h * p.h * p.f_ghz * 1e9 / 3e8
    if d < breakpoint:
        pl = 22.7 * math.log10(d) + 27.0 + 20.0 * math.log10(p.f_ghz)
    else:
        pl = 40.0 * math.log10(d) + 7.56 - 2 * 17.3 * math.log10(p.h) + 2.7 * math.log10(p.f_ghz)
    free = 20.0 * math.log10(d) + 46.4 + 20.0 * math.log10(p.f_ghz / 5.0)
    return max(pl, free)


@jitable(inline=True)
def bler_at(p, sinr):
    """bler.bler for one SINR [dB] (np.interp's rule: 1 below the first point, the last value beyond)."""
    x, y = p.bler_x, p.bler_y
    if sinr < x[0]:
        return 1.0
    if sinr > x[x.size - 1]:
        return y[y.size - 1]
    for i in range(x.size - 1):
        if sinr <= x[i + 1]:
            if x[i + 1] == x[i]:
                return y[i + 1]
            return y[i] + (sinr - x[i]) * (y[i + 1] - y[i]) / (x[i + 1] - x[i])
    return y[y.size - 1]


@jitable
def subframe(m, p, rng, t, x, active, measure):
    """Subframe t of one run's sidelink, stations at x (V,) [m], ``active`` (V,) who has a packet:
    m.tx[:m.n_tx[0]] the transmitters and m.outcome[q, v] each station's outcome of the q-th."""
    V = x.size
    S, P = p.S, p.P
    slot = t % P
    n = 0
    for v in range(V):
        m.sending[v] = False
        if active[v] and m.resource[v] // S == slot:
            m.tx[n] = v
            n += 1
            m.sending[v] = True
    m.n_tx[0] = n
    if n == 0:  # an idle slot: every station measures noise alone (S-RSSI, CBR's denominator)
        occ = (t // P) % p.K
        for v in range(V):
            for c in range(S):
                m.rssi[v, occ, slot * S + c] = p.noise_mw
        if measure:
            m.observed[0] += V * S
        return
    for v in range(V):
        for c in range(S):
            m.on_channel[v, c] = 0.0
    for q in range(n):
        s = m.tx[q]
        c = m.resource[s] % S
        for v in range(V):
            d = abs(x[v] - x[s])
            if p.ring > 0.0:
                d = min(d, p.ring - d)
            power = mean_dbm_at(p, d) + p.sigma * rng.standard_normal()
            if v == s:
                power = -np.inf
            m.power[q, v] = power
            m.on_channel[v, c] += 10.0 ** (power / 10.0)
    for q in range(n):
        s = m.tx[q]
        c = m.resource[s] % S
        for v in range(V):
            power = m.power[q, v]
            u = rng.random()
            if m.sending[v]:
                m.outcome[q, v] = HD
            elif power < p.sensing_dbm:
                m.outcome[q, v] = SEN
            elif u < bler_at(p, power - p.noise_dbm):
                m.outcome[q, v] = PRO
            else:
                interference = max(m.on_channel[v, c] - 10.0 ** (power / 10.0), 0.0)
                if u < bler_at(p, power - 10.0 * math.log10(p.noise_mw + interference)):
                    m.outcome[q, v] = COL
                else:
                    m.outcome[q, v] = OK
    # Sensing by every station not sending: the SCI above P_sen (the strongest of a resource), S-RSSI.
    occ = (t // P) % p.K
    for v in range(V):
        if m.sending[v]:
            continue
        for c in range(S):
            m.rssi[v, occ, slot * S + c] = m.on_channel[v, c] + p.noise_mw
            if measure:
                m.observed[0] += 1
                if m.on_channel[v, c] > p.sense_mw:
                    m.busy[0] += 1.0
    for q in range(n):
        s = m.tx[q]
        r = slot * S + m.resource[s] % S
        for v in range(V):
            power = m.power[q, v]
            if m.sending[v] or power < p.sensing_dbm:
                continue
            if m.sensed_at[v, r] == t:
                m.rsrp[v, r] = max(m.rsrp[v, r], power)
            else:
                m.rsrp[v, r] = power
                m.sensed_at[v, r] = t
    # Counters; those at 0 keep their resource or select a new one (_select).
    for q in range(n):
        s = m.tx[q]
        m.counter[s] -= 1
        if m.counter[s] > 0:
            continue
        keep = rng.random() < p.keep
        m.counter[s] = p.resel_low + below(rng, p.resel_high - p.resel_low + 1)
        if not keep:
            m.resource[s] = _select(m, p, rng, t, s)


@jitable
def _select(m, p, rng, t, s):
    """A new resource for station s reselecting at slot t (index slot * S + subchannel).

    SB-SPS, 3GPP TS 36.213 14.1.1.6 / TS 38.214 8.1.4: candidates are the resources of the slots
    t + T1 .. t + T2 (LTE: the whole next RRI); Step 2 excludes the slot s did not monitor (its own,
    where it transmitted: step 5) and the resources whose reservation, an SCI decoded in the last
    ``reserving`` slots (the last period, step 6's Q rule; NR: at most the sensing window), has an RSRP above
    the threshold (P_sen), raising the threshold by 3 dB while fewer than X (20 %) of the window's N
    resources remain; LTE's Step 3 picks uniformly among the 20 % of N with the lowest S-RSSI averaged
    over the 1000 ms sensing window, NR's MAC among all that remain (TS 38.321 5.22.1.1)."""
    R = p.P * p.S
    own = m.resource[s] // p.S
    threshold = p.sensing_dbm
    for _ in range(40):  # Step 2, the threshold raised by step_db while < X remain
        count = 0
        for r in range(R):
            reserved = m.sensed_at[s, r] > t - p.reserving and m.rsrp[s, r] > threshold
            if r // p.S != own and not reserved and _in_window(p, t, r):
                count += 1
        if count >= p.needed:
            break
        threshold += p.step_db
    n = 0
    for r in range(R):  # Step 3: average S-RSSI of the available ones, inf for the others
        reserved = m.sensed_at[s, r] > t - p.reserving and m.rsrp[s, r] > threshold
        if r // p.S == own or reserved or not _in_window(p, t, r):
            m.score[r] = np.inf
        elif p.rank:
            total = 0.0
            for k in range(p.K):
                total += m.rssi[s, k, r]
            m.score[r] = total / p.K
        else:
            m.chosen[n] = r
            n += 1
    if p.rank:  # LTE: the `needed` lowest (ties by index); NR: the n left
        for i in range(p.needed):
            best = -1
            for r in range(R):
                if m.score[r] < np.inf and (best < 0 or m.score[r] < m.score[best]):
                    best = r
            m.chosen[i] = best
            m.score[best] = np.inf
        n = p.needed
    return m.chosen[below(rng, n)]  # one of them at random


@jitable
def _in_window(p, t, r):
    """Resource r's slot lies in [t + T1, t + T2] (modulo the reservation period P)."""
    delta = (r // p.S - t - 1) % p.P + 1
    return p.t1 <= delta <= p.t2


def subframe_kernel():
    return compiled(subframe)
