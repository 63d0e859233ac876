"""The analytical level: each beacon on each link is delivered with probability PDR(d),
d the sender-receiver distance at generation time, and arrives after airtime plus an
access delay (docs/network.md, "Analytical level").

PDR(d), threshold error model (a frame decodes when its power clears the sensitivity and
its SNR the threshold; no interference at this level):

    T = max(P_sens, N + SNR_thr)   (in dBm),   PDR(d) = Q(m(d), m(d) T / Pbar(d))   (A-1)

NIST error model: the preamble is detected as above, then SIGNAL and data decode with
the chunk probability S(snr) of :mod:`.phy`, averaged over the Gamma power,

    PDR(d) = integral_T^inf S(p / N) f_Gamma(p; m, Pbar / m) dp               (A-2)

Both engines read PDR(d) from one table on a uniform distance grid (0.25 m; 1 m for
(A-2)), linearly interpolated by the same few IEEE operations, so their decisions are the
same bit for bit; at the nodes the table is (A-1) or (A-2) itself (beyond the last node,
where PDR < 1e-12, it is 0).

Access delay: a beacon that finds the medium idle goes after AIFS (as ns-3 3.44 does);
one that finds it busy (probability rho, the channel busy ratio: every transmitter's
airtime per second) waits for the end of the frame on air (uniform over its airtime),
AIFS, and a backoff of K ~ U{0..CW_min} slots (IEEE 802.11-2016 10.3.4.3):

    L = airtime + AIFS + B (U airtime + K slot),  B ~ Bernoulli(rho), U ~ U[0, 1)  (A-3)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .fading import exceed_probability
from .params import Radio80211p
from .pathloss import dbm_to_watt, mean_power
from .phy import airtime, frame_success

TABLE_STEP = {"threshold": 0.25, "nist": 1.0}  # [m]
PDR_FLOOR = 1e-12
MAX_DISTANCE = 100_000.0  # [m]


def decode_threshold_w(radio: Radio80211p) -> float:
    """T of (A-1) [W]: the sensitivity, or the noise plus the SNR threshold if higher."""
    return float(max(dbm_to_watt(radio.sensitivity_dbm), dbm_to_watt(radio.noise_dbm + radio.snr_threshold_db)))


def pdr_exact(radio: Radio80211p, d) -> np.ndarray:
    """(A-1) or (A-2) evaluated directly at distances d [m] (no table)."""
    d = np.atleast_1d(np.asarray(d, dtype=float))
    mean = mean_power(radio, d)
    threshold = decode_threshold_w(radio)
    if radio.error_model == "threshold":
        return exceed_probability(radio, mean, threshold, d)
    # on a grid of powers 0.01 dB apart from T up to where S(snr) = 1 within 1e-12:
    # sum over cells of S(cell middle) P(power in cell), plus S(top) P(power above top).
    noise = float(dbm_to_watt(radio.noise_dbm))
    levels = threshold * 10.0 ** (np.arange(0.0, 40.0, 0.01) / 10.0)
    s_mid = frame_success(np.sqrt(levels[:-1] * levels[1:]) / noise, radio.beacon_bytes + radio.mac_overhead_bytes)
    top = int(np.argmax(s_mid >= 1.0 - 1e-12)) if (s_mid >= 1.0 - 1e-12).any() else s_mid.size - 1
    levels, s_mid = levels[: top + 2], s_mid[: top + 1]
    survive = exceed_probability(radio, mean[:, None], levels[None, :], d[:, None])  # (D, P)
    return (s_mid * (survive[:, :-1] - survive[:, 1:])).sum(axis=1) + s_mid[-1] * survive[:, -1]


@dataclass(frozen=True)
class PdrTable:
    values: np.ndarray  # (T,) PDR at d = i * step
    inv_step: float  # [1/m]

    def at(self, d: np.ndarray) -> np.ndarray:
        """Linear interpolation, in the operations of the compiled twin (engine/compiled/network.py)."""
        x = np.asarray(d, dtype=float) * self.inv_step
        last = self.values.size - 1
        inside = x < last  # False for nan too
        low = np.floor(np.where(inside, x, 0.0))
        i = low.astype(np.int64)
        frac = np.where(inside, x, 0.0) - low
        a, b = self.values[i], self.values[np.minimum(i + 1, last)]
        return np.where(inside, a + frac * (b - a), 0.0)


def _sidelink(radio) -> bool:
    """A C-V2X sidelink at its analytical level reads this module's functions too: they hand it to
    network/cv2x/analytical.py (its PDR(d) table, busy ratio and access delay)."""
    return getattr(radio, "kind", "80211p") == "cv2x"


def _cellular(radio):
    """The 4G/5G Uu channel's law (network/cellular/latency.py) when ``radio`` is one, else None."""
    if getattr(radio, "kind", "80211p") != "cellular-uu":
        return None
    from ..cellular import latency

    return latency


@lru_cache(maxsize=16)
def pdr_table(radio: Radio80211p) -> PdrTable:
    """PDR on a uniform grid up to the first distance where it stays below PDR_FLOOR."""
    if _sidelink(radio):
        from ..cv2x.analytical import tables

        return tables(radio).pdr
    if _cellular(radio) is not None:
        return _cellular(radio).pdr_table(radio)
    step = TABLE_STEP[radio.error_model]
    coarse = np.geomspace(1.0, MAX_DISTANCE, 400)
    alive = np.flatnonzero(pdr_exact(radio, coarse) >= PDR_FLOOR)
    reach = coarse[min(alive[-1] + 1, coarse.size - 1)] if alive.size else 1.0
    d = np.arange(0.0, reach + 2 * step, step)
    values = pdr_exact(radio, d)
    values[-1] = 0.0  # beyond the grid: below PDR_FLOOR
    return PdrTable(np.ascontiguousarray(values), 1.0 / step)


def frame_bytes(radio: Radio80211p) -> int:
    return radio.beacon_bytes + radio.mac_overhead_bytes


def busy_ratio(radio: Radio80211p, n_vehicles: int, period: float) -> float:
    """rho of (A-3): the airtime of every vehicle's beacons and every background frame per
    second, all within carrier-sense range (at most 1)."""
    if _sidelink(radio):  # the sidelink's CBR (its model's eq. 34)
        from ..cv2x.analytical import tables

        return float(tables(radio).errors.cbr)
    if _cellular(radio) is not None:  # the core queue's utilization
        return _cellular(radio).busy_ratio(radio)
    load = n_vehicles * airtime(frame_bytes(radio)) / period
    load += sum(bg.rate * airtime(bg.size + radio.mac_overhead_bytes) for bg in radio.background)
    return float(min(load, 1.0))


def access_latency(radio: Radio80211p, rho: float, u) -> np.ndarray:
    """(A-3) [s] from one uniform u per beacon: busy when u < rho; then v = u / rho is
    uniform on [0, 1), and so are its integer and fractional parts' sources, so
    K = floor(v (CW + 1)) and U = v (CW + 1) - K are independent draws of (A-3)."""
    if _sidelink(radio):
        from ..cv2x.analytical import access_latency as sidelink_latency

        return sidelink_latency(radio, u)
    if _cellular(radio) is not None:
        return _cellular(radio).access_latency(radio, u)
    t_air = airtime(frame_bytes(radio))
    scaled = (u / rho if rho > 0 else u) * (radio.cw_min + 1)
    k = np.floor(scaled)
    wait = (scaled - k) * t_air + k * radio.slot
    return t_air + radio.aifs + np.where(u < rho, wait, 0.0)


def max_latency(radio: Radio80211p) -> float:
    """The longest latency (A-3) can give [s]."""
    if _sidelink(radio):
        from ..cv2x.analytical import max_latency as sidelink_max

        return sidelink_max(radio)
    if _cellular(radio) is not None:
        return _cellular(radio).max_latency(radio)
    t_air = airtime(frame_bytes(radio))
    return 2 * t_air + radio.aifs + radio.cw_min * radio.slot
