"""Sensing-based semi-persistent scheduling, LTE-V2X Mode 4 (3GPP TS 36.213 14.1.1.6; docs/network.md,
"C-V2X event level").

A vehicle transmits every RRI in its reserved resource (one subframe of the RRI, one subchannel) for a
reselection counter C ~ U{5..15} (for a 100 ms RRI; TS 36.321 5.14.1.1) transmissions; when C reaches 0
it keeps the resource with probability ``keep_probability`` (a new counter) or selects a new one in the
selection window of the next RRI (every subframe x subchannel, N resources), from what it sensed in the
sensing window (1000 ms; the reservations it excludes are those that reach into the selection window:
heard in the last max(RRI, 100 ms), TS 36.213 14.1.1.6 step 6):

- Step 2: exclude the resources of the subframes it did not monitor (those it transmitted in: its
  current resource's subframe; half-duplex) and those where it decoded a reservation (an SCI received
  above the sensing threshold) whose RSRP exceeds the threshold; while fewer than 20 % of N remain,
  raise the threshold by 3 dB and exclude again;
- Step 3: rank the remaining ones by their S-RSSI averaged over the sensing window, and pick one
  uniformly among the 0.2 N lowest.
"""

from __future__ import annotations

import numpy as np

from .params import SidelinkMode4

MAX_RAISES = 40  # 120 dB: every reservation is below the threshold by then


def select(radio: SidelinkMode4, rsrp: np.ndarray, fresh: np.ndarray, rssi: np.ndarray, current: np.ndarray,
           rng: np.random.Generator) -> np.ndarray:
    """New resources (M,) of M reselecting vehicles, indices subframe * S + subchannel in [0, N).

    rsrp (M, N) [dBm]: the strongest reservation each decoded on each resource; fresh (M, N): whether
    that reservation was sensed within the window; rssi (M, N) [mW]: S-RSSI averaged over the window;
    current (M,): each one's resource (its subframe was not monitored)."""
    m, n = rsrp.shape
    needed = int(np.ceil(radio.min_candidates * n))
    reserved = np.where(fresh, rsrp, -np.inf)
    subframe = np.arange(n) // radio.subchannels
    reserved[subframe[None, :] == (current // radio.subchannels)[:, None]] = np.inf  # unmonitored
    threshold = np.full((m, 1), radio.sensing_dbm)
    for _ in range(MAX_RAISES):  # Step 2 with the threshold raised while < 20 % remain
        available = reserved <= threshold
        short = available.sum(axis=1) < needed
        if not short.any():
            break
        threshold[short] += radio.threshold_step_db
    # Step 3: the `needed` lowest-RSSI available resources, one of them at random.
    score = np.where(available, rssi, np.inf)
    lowest = np.argpartition(score, needed - 1, axis=1)[:, :needed]
    pick = rng.integers(0, needed, size=m)
    return lowest[np.arange(m), pick]


def new_counters(radio: SidelinkMode4, rng: np.random.Generator, size) -> np.ndarray:
    low, high = radio.reselection
    return rng.integers(low, high + 1, size=size)
