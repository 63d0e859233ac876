"""The analytical model of LTE-V2X Mode 4 (Gonzalez-Martin, Sepulcre, Molina-Masegosa, Gozalvez, IEEE
TVT 2019, arXiv 1807.06508; equation numbers are the paper's; docs/network.md, "C-V2X analytical model").

A packet sent over distance d is lost to the first of four errors (eq. 6):

    PDR(d) = 1 - dHD - dSEN(d) - dPRO(d) - dCOL(d)
    dHD = lambda / 1000 (lambda x slot)                    the receiver sends in the same slot      (7)
    dSEN = (1 - dHD) Q_sen(d),   Q_sen(d) = 1/2 (1 - erf((P_t - PL(d) - P_sen) / (sigma sqrt 2)))    (10)
    dPRO = (1 - dHD)(1 - Q_sen) E[BLER(SNR)]     over the power above P_sen, no interference        (13)
    dCOL = (1 - dHD)(1 - Q_sen)(1 - p_pro) [a COL2 + (1 - a) COL3]                                   (21)
    COL = 1 - prod_i (1 - p_sim(i) p_int(i))     over interferers 1 / beta apart                    (14, 15)
    p_int = (E[BLER(SINR_i)] - p_pro) / (1 - p_pro)                                                 (17, 18)
    p_sim = p_s Cc(d_ti) / Nc^2,  p_s = 1 - (1 - 1/lambda) PSR(d_ti)                          (23, 24, 31)

with PSR(d) = 1 - Q_sen(d) (11), N = S 1000 / lambda resources (the selection window's: NR's (N-3)),
Nc = 0.2 N candidates (28), the resources a vehicle excludes Ne = S_psr/2 + sum_{k=1}^{S_psr/2}
max(1 - k / (N - S_psr/2), 0), S_psr = beta sum PSR
(29), those two vehicles d apart both exclude Ce(d) = R(d)/R(0) (beta Ne R(0) / S_psr - Ne^2/N) + Ne^2/N,
R the autocorrelation of PSR (30), Ca = N - 2 Ne + Ce (27), Cc = Ca (Nc / Na)^2 (26), the channel busy
ratio CBR = Ne / N (34), Step 3 repeated with the sensing threshold raised until Na >= Nc (32, 33), and
a = 0 below CBR 0.2, 2 CBR - 0.4 up to 0.7, 1 beyond (22).

The expectations over shadowing are sums on a 0.1 dB grid (the paper's step): the received power
truncated at P_sen and renormalized; the interference I ~ N(P_t - PL(d_i), sigma) in dB, plus noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..radio.analytical import PdrTable
from .bler import bler
from .params import SidelinkMode4
from .propagation import mean_rx_dbm

STEP_DB = 0.1  # the power grid [dB]
REACH = 1500  # interferers and PSR up to this distance [m] (the paper's)
INTERFERER_REACH = 1000.0  # [m]
TABLE_STEP = 2.0  # [m] the engine's table


@dataclass(frozen=True)
class Errors:
    """The model at distances d (D,): each error's probability and the PDR (eq. 6)."""

    distance: np.ndarray
    hd: np.ndarray
    sen: np.ndarray
    pro: np.ndarray
    col: np.ndarray
    cbr: float

    @property
    def pdr(self) -> np.ndarray:
        return 1.0 - self.hd - self.sen - self.pro - self.col


def sensed(radio: SidelinkMode4, d, threshold_dbm=None) -> np.ndarray:
    """PSR(d) (eq. 11): P(a packet from d [m] is received above the threshold)."""
    from scipy.special import erf  # here, not at import (scipy.special: ~0.2 s CPU)

    threshold = radio.sensing_dbm if threshold_dbm is None else threshold_dbm
    return 0.5 * (1.0 + erf((mean_rx_dbm(radio, d) - threshold) / (radio.shadowing_db * np.sqrt(2.0))))


def _power_grid(radio: SidelinkMode4, d: np.ndarray):
    """Received power levels [dBm] from P_sen up, and their truncated normal weights (D, P)."""
    top = float(mean_rx_dbm(radio, 0.0)) + 8.0 * radio.shadowing_db
    levels = np.arange(radio.sensing_dbm, top, STEP_DB)
    mean = mean_rx_dbm(radio, d)[:, None]
    w = np.exp(-0.5 * ((levels[None, :] - mean) / radio.shadowing_db) ** 2)
    total = w.sum(axis=1, keepdims=True)
    return levels, np.divide(w, total, out=np.zeros_like(w), where=total > 0)


def _excluded(n: float, s_psr: float) -> float:
    """Ne (eq. 29 / 33)."""
    half = s_psr / 2.0
    k = np.arange(1, int(np.floor(half)) + 1)
    return float(half + np.maximum(1.0 - k / (n - half), 0.0).sum())


def errors(radio: SidelinkMode4, d) -> Errors:
    """The four error probabilities at distances d [m]."""
    d = np.atleast_1d(np.asarray(d, dtype=float))
    lam, beta = radio.rate, radio.density
    n = float(radio.resources)
    nc = radio.min_candidates * n
    hd = np.full(d.shape, radio.half_duplex)  # (7): lambda x slot
    sen = 1.0 - sensed(radio, d)  # (10)
    levels, weight = _power_grid(radio, d)
    p_pro = (weight * bler(radio.bler_curve, levels - radio.noise_dbm)[None, :]).sum(axis=1)  # (13)

    # Interferers 1 / beta apart on both sides of the receiver (its own place excluded).
    reach = round(INTERFERER_REACH * beta) / beta
    x = np.arange(-reach, reach + 0.5 / beta, 1.0 / beta)
    x = x[np.abs(x) > 1e-6]
    # E[BLER(SINR)] for each interferer (D, I): interference levels on a grid, I + N per level.
    i_levels = np.arange(-200.0, float(mean_rx_dbm(radio, 0.0)) + 8 * radio.shadowing_db, STEP_DB)
    i_mean = mean_rx_dbm(radio, x)[:, None]
    g = np.exp(-0.5 * ((i_levels[None, :] - i_mean) / radio.shadowing_db) ** 2)
    g /= g.sum(axis=1, keepdims=True)
    noise = 10.0 ** (radio.noise_dbm / 10.0)
    i_plus_n = 10.0 * np.log10(10.0 ** (i_levels / 10.0) + noise)
    fail = bler(radio.bler_curve, levels[None, :] - i_plus_n[:, None])  # (I levels, P levels)
    h = g @ fail  # (I, P): P(fail | received level) against each interferer
    p_sinr = weight @ h.T  # (17)
    with np.errstate(invalid="ignore", divide="ignore"):
        p_int = np.where(p_pro[:, None] < 1.0, (p_sinr - p_pro[:, None]) / (1.0 - p_pro[:, None]), 0.0)  # (18)
    p_int = np.clip(p_int, 0.0, 1.0)

    # Shared resources (26)-(30) on a 1 m grid of PSR from -REACH to REACH.
    grid = np.arange(-REACH, REACH + 1.0)
    psr = sensed(radio, grid)
    s_psr = beta * psr.sum()  # (29.1)
    r = np.correlate(psr, psr, mode="full")[grid.size - 1:]  # R(lag), lag = 0, 1, ... m  (30.2)
    d_ti = np.abs(x[None, :] + d[:, None])  # interferer to transmitter (D, I)
    lag = np.minimum(np.rint(d_ti).astype(np.int64), r.size - 1)

    def collision(ne: float, na: float, threshold: float) -> np.ndarray:
        ce = (r / r[0]) * (beta * ne * r[0] / s_psr - ne * ne / n) + ne * ne / n  # (30)
        cc = (n - 2.0 * ne + ce) * (nc / na) ** 2  # (27), (26)
        p_s = 1.0 - (1.0 - 1.0 / lam) * sensed(radio, d_ti, threshold)  # (24)
        p_sim = p_s * cc[lag] / (nc * nc)  # (23), (31)
        return 1.0 - np.prod(1.0 - p_sim * p_int, axis=1)  # (14), (15)

    ne2 = _excluded(n, s_psr)
    cbr = ne2 / n  # (34)
    col2 = collision(ne2, n - ne2, radio.sensing_dbm)
    a = 0.0 if cbr < 0.2 else (1.0 if cbr > 0.7 else 2.0 * cbr - 0.4)  # (22)
    col3 = np.zeros_like(col2)
    if a < 1.0:  # Step 3: the threshold raised in 0.1 dB steps until Nc resources remain (32), (33)
        threshold, na = radio.sensing_dbm - STEP_DB, 0.0
        while na < nc:
            threshold += STEP_DB
            ne3 = _excluded(n, 2.0 * beta * sensed(radio, grid, threshold).sum())
            na = n - ne3
        col3 = collision(ne3, na, threshold)
    ok = (1.0 - hd) * (1.0 - sen) * (1.0 - p_pro)
    return Errors(d, hd, sen * (1.0 - hd), p_pro * (1.0 - hd) * (1.0 - sen),
                  ok * (a * col2 + (1.0 - a) * col3), cbr)  # (6.1)-(6.5), (21)


@dataclass(frozen=True)
class ErrorTables:
    """PDR(d) for the engines (a PdrTable, interpolated as the 802.11p table is) and each error's share."""

    pdr: PdrTable
    errors: Errors


@lru_cache(maxsize=16)
def tables(radio: SidelinkMode4) -> ErrorTables:
    d = np.arange(0.0, 2 * REACH + TABLE_STEP, TABLE_STEP)
    e = errors(radio, d)
    values = np.clip(e.pdr, 0.0, 1.0)
    values[-1] = 0.0
    return ErrorTables(PdrTable(np.ascontiguousarray(values), 1.0 / TABLE_STEP), e)


def error_shares(radio: SidelinkMode4, d: float) -> dict:
    """The four errors' shares of the losses at distance d [m] (the analytical level's split)."""
    e = tables(radio).errors
    parts = {name: float(np.interp(d, e.distance, getattr(e, name))) for name in ("hd", "sen", "pro", "col")}
    total = sum(parts.values())
    return {k: (v / total if total > 0 else 0.0) for k, v in parts.items()}


# The access delay of the analytical level: a packet waits for its reserved slot, k slots after its
# generation, k uniform over [1, P] (the beacon's phase is independent of the resource the SPS picked),
# and takes the slot itself:  L = (k + 1) slot  (LTE: 1 ms subframes; NR: 1 / 2^mu ms).           (C-3)
def access_latency(radio: SidelinkMode4, u) -> np.ndarray:
    k = 1.0 + np.floor(np.asarray(u) * radio.rri_slots)
    return (k + 1.0) * radio.slot


def max_latency(radio: SidelinkMode4) -> float:
    """[s] (C-3)'s longest; at the event level a beacon waits less than an RRI for its slot (a
    newer one replaces it), plus the slot and a slot of margin."""
    return (radio.rri_slots + (1.0 if radio.level == "analytical" else 2.0)) * radio.slot
