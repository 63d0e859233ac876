"""The frame level's shared medium, as arrays (docs/network.md, "Frame level").

Every station (each vehicle, each background transmitter) sends its frames over one
medium, in continuous time:

- Access (IEEE 802.11-2016 10.3.4, DCF broadcast, no retransmission): a frame that finds
  the medium idle is sent once the medium has stayed idle for AIFS from its arrival (as
  ns-3 3.44 does: a backoff of 0 slots started at the arrival); one that finds it busy
  draws a backoff of K ~ U{0..CW} slots, counted down only while the medium has been idle
  for AIFS, frozen while busy. After each transmission the station draws a new backoff
  (post-backoff). A station's queue holds one beacon: a beacon not yet sent when the next
  is generated is dropped (Veins' beacons).
- Carrier sense: a station finds the medium busy while it transmits, while it receives a
  frame it locked on, and while a frame's power at it reaches ``cca_threshold_dbm``.
- Reception: a station locks on a frame when it is neither transmitting nor already
  receiving, the frame's power P clears the sensitivity and its SINR at the start clears
  the preamble-detection threshold. The frame's power at each station is drawn once per
  frame and station (path loss of :mod:`.pathloss` at the distance of the hand-off to the
  MAC, Nakagami-m fading). At its end a locked station decodes it against the frames
  still on the air (docs/network.md, "Interference, as implemented"): when the SINR clears the
  threshold throughout (threshold model), or with the product of the chunk probabilities
  (P-3) of the SIGNAL field (BPSK 1/2) and the data (QPSK 1/2) over the intervals of
  constant interference (NIST model). A station that starts transmitting loses what it
  receives.
- Latency: from the hand-off to the end of its reception, plus propagation d / c.

The law is written once, in Numba's subset (:mod:`platoonlab.core.jitable`): the numpy
engine calls it compiled through :mod:`.frame`, the compiled tick from its loop, and
without Numba it runs as Python. One run's medium is a :class:`State` of arrays: the
stations, a table of frames (slots reused through a free list), the frames not yet
handed to their MAC in a binary heap ordered by (time, submission order), the frames on
the air in the order they started, and a log of receptions that :func:`run_until` fills
and its caller empties (it returns early, between two events, when the log is full).
Events at one instant go ends first, then accesses, then hand-offs (in submission
order); a frame ending at t leaves the medium idle from t.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from ...core.jitable import below, jitable
from .analytical import decode_threshold_w
from .fading import faded_power
from .params import SPEED_OF_LIGHT, Radio80211p
from .pathloss import dbm_to_watt, mean_power_at
from .phy import DATA_BITS_PER_SYMBOL, PREAMBLE, SIGNAL, SYMBOL, airtime, chunk_success_at

TIE = 1e-12  # [s] accesses this close start together (neither can sense the other)
HEADER_RATE = 3e6  # [bit/s] the SIGNAL field: 24 bits in 8 us
DONE, LOG_FULL, TABLE_FULL = 0, 1, 2  # what run_until / submit report

# The radio's numbers (watts, seconds, linear SNR), and its path loss and fading:
# pathloss.mean_power_at's and fading.faded_power's arguments.
Phy = namedtuple("Phy", "noise sensitivity cca snr_min decode_floor aifs slot cw nist "
                        "two_ray p_t wavelength alpha epsilon_r antenna_height m_from m_bands")
# Stations (n,): busy counts the frames (own transmission included) a station senses;
# backoff: slots left, -1 none pending; access: when the station transmits (or ends its
# post-backoff), inf if it does not count down; rx_frame: the frame it is locked on;
# queued: its queued frame, -1 none.
# Frames (C,) and (C, n): sender, tag (-1: no beacon), hand-off time, size [bytes], start,
# end, power at and distance to every station, whom it keeps busy (sensed), who is locked.
# free[:n_free[0]]: unused frame slots; heap_*[:n_heap[0]]: frames waiting for their
# hand-off; air[:n_air[0]]: frames on the air; log_*[:n_log[0]]: receptions.
State = namedtuple("State", "busy idle_since backoff access transmitting receiving rx_frame queued busy_from "
                            "busy_time f_sender f_tag f_t_gen f_size f_start f_end f_power f_distance f_sensed "
                            "f_locked free n_free heap_t heap_seq heap_frame n_heap seq air n_air log_sender "
                            "log_tag log_t_gen log_receiver log_ok log_t_rx n_log total cuts interference sinr "
                            "success worst receivers dropped")


def phy_of(radio: Radio80211p) -> Phy:
    return Phy(float(dbm_to_watt(radio.noise_dbm)), float(dbm_to_watt(radio.sensitivity_dbm)),
               float(dbm_to_watt(radio.cca_threshold_dbm)), 10.0 ** (radio.snr_threshold_db / 10.0),
               decode_threshold_w(radio), radio.aifs, radio.slot, int(radio.cw_min), radio.error_model == "nist",
               radio.pathloss == "two-ray", float(dbm_to_watt(radio.tx_power_dbm)), radio.wavelength,
               float(radio.alpha), float(radio.epsilon_r), float(radio.antenna_height),
               np.asarray(radio.m_from, dtype=float), np.asarray(radio.m_bands, dtype=float))


def new_state(n: int, capacity: int, log_capacity: int) -> State:
    """An idle medium of ``n`` stations with room for ``capacity`` frames alive at once
    (waiting, queued or on the air) and ``log_capacity`` receptions (at least n)."""
    C, L = capacity, max(log_capacity, n)
    return State(
        busy=np.zeros(n, np.int64), idle_since=np.zeros(n), backoff=np.full(n, -1, np.int64),
        access=np.full(n, np.inf), transmitting=np.zeros(n, np.bool_), receiving=np.zeros(n, np.bool_),
        rx_frame=np.full(n, -1, np.int64), queued=np.full(n, -1, np.int64), busy_from=np.zeros(n),
        busy_time=np.zeros(n),
        f_sender=np.zeros(C, np.int64), f_tag=np.zeros(C, np.int64), f_t_gen=np.zeros(C), f_size=np.zeros(C, np.int64),
        f_start=np.zeros(C), f_end=np.zeros(C), f_power=np.zeros((C, n)), f_distance=np.zeros((C, n)),
        f_sensed=np.zeros((C, n), np.bool_), f_locked=np.zeros((C, n), np.bool_),
        free=np.arange(C - 1, -1, -1, dtype=np.int64), n_free=np.array([C], np.int64),
        heap_t=np.zeros(C), heap_seq=np.zeros(C, np.int64), heap_frame=np.zeros(C, np.int64),
        n_heap=np.zeros(1, np.int64), seq=np.zeros(1, np.int64), air=np.zeros(n, np.int64),
        n_air=np.zeros(1, np.int64),
        log_sender=np.zeros(L, np.int64), log_tag=np.zeros(L, np.int64), log_t_gen=np.zeros(L),
        log_receiver=np.zeros(L, np.int64), log_ok=np.zeros(L, np.bool_), log_t_rx=np.zeros(L),
        n_log=np.zeros(1, np.int64),
        total=np.zeros(n), cuts=np.zeros(2 * n + 2), interference=np.zeros(n), sinr=np.zeros(n),
        success=np.zeros(n), worst=np.zeros(n), receivers=np.zeros(n, np.int64), dropped=np.zeros(1, np.int64))


# ---------------------------------------------------------------------- input
@jitable(inline=True)
def submit(m, sender, t, size, tag, x, y):
    """A frame of ``size`` bytes (MAC overhead included) handed to ``sender``'s MAC at t,
    the stations at (x, y) (n,) [m] at that instant; TABLE_FULL (and nothing done) when
    the frame table has no free slot."""
    if m.n_free[0] == 0:
        return TABLE_FULL
    m.n_free[0] -= 1
    f = m.free[m.n_free[0]]
    m.f_sender[f], m.f_tag[f], m.f_t_gen[f], m.f_size[f] = sender, tag, t, size
    for r in range(x.size):
        m.f_distance[f, r] = math.hypot(x[r] - x[sender], y[r] - y[sender])
    _heap_push(m, t, m.seq[0], f)
    m.seq[0] += 1
    return DONE


# ---------------------------------------------------------------------- the event loop
@jitable
def run_until(m, phy, rng, until):
    """Process every event before ``until`` [s]: DONE, or LOG_FULL with the events up to
    the next frame's end processed (empty the log and call again)."""
    n = m.busy.size
    while True:
        t_end, first = np.inf, -1
        for q in range(m.n_air[0]):
            end = m.f_end[m.air[q]]
            if end < t_end:  # the first of the frames ending soonest, in the order they started
                t_end, first = end, q
        t_access = np.inf
        for s in range(n):
            t_access = min(t_access, m.access[s])
        t_ready = m.heap_t[0] if m.n_heap[0] > 0 else np.inf
        t = min(t_end, t_access, t_ready)
        if t >= until:
            return DONE
        if t_end <= t:
            if m.log_sender.size - m.n_log[0] < n:
                return LOG_FULL
            _end(m, phy, rng, first, t)
        elif t_access <= t:
            _access(m, phy, rng, t)
        else:
            _arrive(m, phy, rng, _heap_pop(m), t)


@jitable(inline=True)
def _arrive(m, phy, rng, f, t):
    s = m.f_sender[f]
    if m.queued[s] >= 0:  # replaced before it was sent: dropped
        m.dropped[0] += 1
        _release(m, m.queued[s])
    m.queued[s] = f
    if m.backoff[s] >= 0 or m.transmitting[s]:
        return  # the pending backoff (or the post-backoff after this transmission) sends it
    if m.busy[s] > 0:
        m.backoff[s] = below(rng, phy.cw + 1)
    else:
        m.access[s] = max(t, m.idle_since[s]) + phy.aifs


@jitable(inline=True)
def _access(m, phy, rng, t):
    """Every station whose access is due (within TIE of t): those with a frame transmit
    it together, the others end their post-backoff."""
    n = m.busy.size
    first_new = m.n_air[0]
    for s in range(n):
        if m.access[s] <= t + TIE:
            if m.queued[s] >= 0:
                _start(m, phy, rng, s, t)
            else:
                m.backoff[s] = -1
                m.access[s] = np.inf
    if m.n_air[0] == first_new:
        return
    # Every frame on the air, at every station, the new ones included.
    for r in range(n):
        m.total[r] = 0.0
    for q in range(m.n_air[0]):
        f = m.air[q]
        for r in range(n):
            m.total[r] = m.f_power[f, r] if q == 0 else m.total[r] + m.f_power[f, r]
    for q in range(first_new, m.n_air[0]):
        f = m.air[q]
        for r in range(n):
            p = m.f_power[f, r]
            lock = (not m.receiving[r] and not m.transmitting[r] and p >= phy.sensitivity
                    and p >= phy.snr_min * (phy.noise + (m.total[r] - p)))
            m.f_locked[f, r] = lock
            if lock:
                m.receiving[r] = True
                m.rx_frame[r] = f
            m.f_sensed[f, r] = lock or p >= phy.cca
        m.f_sensed[f, m.f_sender[f]] = True  # its own transmission
        _busier(m, phy, rng, f, t)


@jitable(inline=True)
def _start(m, phy, rng, s, t):
    """Station s puts its queued frame on the air at t, with its faded power at every station."""
    f = m.queued[s]
    m.queued[s] = -1
    m.backoff[s], m.access[s] = -1, np.inf
    m.transmitting[s] = True
    if m.receiving[s]:  # a station that transmits loses what it was receiving
        m.f_locked[m.rx_frame[s], s] = False
        m.receiving[s], m.rx_frame[s] = False, -1
    m.f_start[f], m.f_end[f] = t, t + airtime(m.f_size[f])
    for r in range(m.busy.size):
        d = m.f_distance[f, r]
        m.f_power[f, r] = faded_power(phy.m_from, phy.m_bands, mean_power_at(phy, d), d, rng)
        m.f_locked[f, r] = False
    m.f_power[f, s] = 0.0
    m.air[m.n_air[0]] = f
    m.n_air[0] += 1


@jitable(inline=True)
def _busier(m, phy, rng, f, t):
    """The stations frame f keeps busy sense one more frame from t: the idle ones freeze
    their backoff; those waiting for AIFS with a frame draw one."""
    for s in range(m.busy.size):
        if not m.f_sensed[f, s]:
            continue
        starting = m.busy[s] == 0
        m.busy[s] += 1
        if not starting:
            continue
        m.busy_from[s] = t
        if not m.access[s] > t + TIE:  # it transmits at t as well: it cannot have sensed this frame
            continue
        if m.backoff[s] >= 0 and m.access[s] < np.inf:  # counting down: the whole slots idle so far
            slots = np.floor(max(t - (m.idle_since[s] + phy.aifs), 0.0) / phy.slot)
            m.backoff[s] = max(m.backoff[s] - np.int64(slots), 0)
        elif m.backoff[s] < 0 and m.queued[s] >= 0:  # waiting for AIFS: the medium turned busy
            m.backoff[s] = below(rng, phy.cw + 1)
        m.access[s] = np.inf


@jitable(inline=True)
def _end(m, phy, rng, q, t):
    """The q-th frame on the air ends at t: its receptions are logged, the stations it kept
    busy may turn idle and resume their countdown."""
    f = m.air[q]
    for p in range(q, m.n_air[0] - 1):
        m.air[p] = m.air[p + 1]
    m.n_air[0] -= 1
    n = m.busy.size
    receivers = 0
    for r in range(n):
        if m.f_locked[f, r]:
            m.receiving[r] = False
            m.receivers[receivers] = r
            receivers += 1
    s = m.f_sender[f]
    m.transmitting[s] = False
    m.backoff[s] = below(rng, phy.cw + 1)  # post-backoff
    if receivers:
        _decode(m, phy, rng, f, receivers)
        for i in range(receivers):
            r = m.receivers[i]
            e = m.n_log[0]
            m.log_sender[e], m.log_tag[e], m.log_t_gen[e] = s, m.f_tag[f], m.f_t_gen[f]
            m.log_receiver[e], m.log_ok[e] = r, m.success[i] > 0.5
            m.log_t_rx[e] = t + m.f_distance[f, r] / SPEED_OF_LIGHT
            m.n_log[0] = e + 1
    for r in range(n):
        if not m.f_sensed[f, r]:
            continue
        m.busy[r] -= 1
        if m.busy[r] == 0:
            m.idle_since[r] = t
            m.busy_time[r] += t - m.busy_from[r]
            if m.backoff[r] >= 0:
                m.access[r] = t + phy.aifs + m.backoff[r] * phy.slot
            elif m.queued[r] >= 0:
                m.access[r] = t + phy.aifs
    _release(m, f)


@jitable(inline=True)
def _decode(m, phy, rng, f, receivers):
    """Which of the first ``receivers`` of m.receivers decode frame f: success[i] 1 or 0.

    The SINR over the frame is cut at every start of a frame still on the air (each of
    them ends after f): the intervals of constant interference."""
    start, end = m.f_start[f], m.f_end[f]
    cuts = 0
    m.cuts[cuts], m.cuts[cuts + 1] = start, end
    cuts += 2
    for q in range(m.n_air[0]):
        g = m.air[q]
        for x in (m.f_start[g], m.f_end[g]):
            if start < x < end:
                m.cuts[cuts] = x
                cuts += 1
    cuts = _sort_unique(m.cuts, cuts)
    header_start = start + PREAMBLE
    header_end = start + PREAMBLE + SIGNAL
    for i in range(receivers):
        m.success[i], m.worst[i] = 1.0, np.inf
    for c in range(cuts - 1):
        a, b = m.cuts[c], m.cuts[c + 1]
        h = max(0.0, min(b, header_end) - max(a, header_start))
        data = max(0.0, b - max(a, header_end))
        for i in range(receivers):
            r = m.receivers[i]
            interference = 0.0
            for q in range(m.n_air[0]):
                g = m.air[q]
                if m.f_start[g] < b and m.f_end[g] > a:
                    interference += m.f_power[g, r]
            sinr = m.f_power[f, r] / (phy.noise + interference)
            m.worst[i] = min(m.worst[i], sinr)
            if phy.nist:
                if h > 0:
                    m.success[i] *= chunk_success_at(sinr, h * HEADER_RATE, True)
                if data > 0:
                    m.success[i] *= chunk_success_at(sinr, data * DATA_BITS_PER_SYMBOL / SYMBOL, False)
    for i in range(receivers):
        if phy.nist:
            ok = rng.random() < m.success[i]
        else:
            ok = m.worst[i] >= phy.snr_min and m.f_power[f, m.receivers[i]] >= phy.decode_floor
        m.success[i] = 1.0 if ok else 0.0


# ---------------------------------------------------------------------- tables
@jitable(inline=True)
def _release(m, f):
    m.free[m.n_free[0]] = f
    m.n_free[0] += 1


@jitable(inline=True)
def _sort_unique(values, n):
    """values[:n] sorted ascending without repeats (insertion sort: a handful of cuts);
    returns how many remain."""
    for i in range(1, n):
        x = values[i]
        j = i - 1
        while j >= 0 and values[j] > x:
            values[j + 1] = values[j]
            j -= 1
        values[j + 1] = x
    kept = min(n, 1)
    for i in range(1, n):
        if values[i] != values[kept - 1]:
            values[kept] = values[i]
            kept += 1
    return kept


@jitable(inline=True)
def _before(m, i, j):
    """Heap entry i goes before entry j: earlier time, then earlier submission."""
    if m.heap_t[i] != m.heap_t[j]:  # (statements, not one expression: see core/jitable.py)
        return m.heap_t[i] < m.heap_t[j]
    return m.heap_seq[i] < m.heap_seq[j]


@jitable(inline=True)
def _swap(m, i, j):
    m.heap_t[i], m.heap_t[j] = m.heap_t[j], m.heap_t[i]
    m.heap_seq[i], m.heap_seq[j] = m.heap_seq[j], m.heap_seq[i]
    m.heap_frame[i], m.heap_frame[j] = m.heap_frame[j], m.heap_frame[i]


@jitable(inline=True)
def _heap_push(m, t, seq, f):
    i = m.n_heap[0]
    m.heap_t[i], m.heap_seq[i], m.heap_frame[i] = t, seq, f
    m.n_heap[0] = i + 1
    while i > 0:
        parent = (i - 1) // 2
        if not _before(m, i, parent):
            break
        _swap(m, i, parent)
        i = parent


@jitable(inline=True)
def _heap_pop(m):
    """The frame of the earliest hand-off, removed from the heap."""
    f = m.heap_frame[0]
    last = m.n_heap[0] - 1
    m.n_heap[0] = last
    if last > 0:
        _swap(m, 0, last)
        i = 0
        while True:
            child = 2 * i + 1
            if child >= last:
                break
            if child + 1 < last and _before(m, child + 1, child):
                child += 1
            if not _before(m, child, i):
                break
            _swap(m, i, child)
            i = child
    return f
