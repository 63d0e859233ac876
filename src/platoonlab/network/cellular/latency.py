"""End-to-end latency and delivery of a beacon relayed by the base station (docs/network.md,
"Cellular Uu").

    L = W_sr + D_grant + K2 + TTI + R_ul T_harq  +  C + Q  +  W_dl + TTI + R_dl T_harq        (U-1)

W_sr ~ U[0, T_sr) the wait for the next scheduling-request opportunity; D_grant the base station's
answer; K2 grant to PUSCH; R_ul, R_dl the retransmissions of the uplink and downlink transport
blocks (each transmission fails with probability BLER, independently; at most n transmissions):
P(R = r | delivered) = BLER^r (1 - BLER) / (1 - BLER^n), r = 0..n-1; C the core's fixed latency;
Q the sojourn of an M/M/1 queue, exponential of mean s / (1 - rho) (the load-dependent part);
W_dl ~ U[0, TTI) the wait for the next downlink slot. A beacon is delivered when both links do:

    PDR = (1 - BLER_ul^n) (1 - BLER_dl^n)                                                   (U-2)

The law is kept as its quantile function on 2001 levels (the engines draw one uniform per beacon and
read it there, linearly interpolated), computed from 400 000 draws of (U-1) with a fixed seed; with
a measured ``trace`` the quantiles are the trace's (its empirical law), the PDR still (U-2).
The Q tail is cut at its 1 - 1e-4 quantile (max latency finite for the delay buffers).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..radio.analytical import PdrTable
from .params import CellularUu

LEVELS = 2001
SAMPLES = 400_000
SEED = 20261224


def retransmissions(bler: float, n: int, u: np.ndarray) -> np.ndarray:
    """R given delivery, by inversion of its truncated geometric law from uniforms u."""
    if bler <= 0.0:
        return np.zeros(u.shape)
    cdf = np.cumsum([bler ** r * (1 - bler) for r in range(n)]) / (1 - bler ** n)
    return np.searchsorted(cdf, u, side="right").astype(float)


def samples(radio: CellularUu, size: int, rng: np.random.Generator) -> np.ndarray:
    """Draws of (U-1) [s]."""
    u = rng.random((6, size))
    queue_mean = radio.service / (1.0 - radio.load)
    q = np.minimum(-queue_mean * np.log1p(-u[3]), queue_mean * np.log(1e4))
    return (u[0] * radio.sr_period + radio.grant_delay + radio.k2 + radio.tti
            + retransmissions(radio.bler, radio.max_transmissions, u[1]) * radio.harq_rtt
            + radio.core_latency + q
            + u[4] * radio.tti + radio.tti + retransmissions(radio.dl_bler, radio.max_transmissions, u[2])
            * radio.harq_rtt)


@dataclass(frozen=True)
class Law:
    quantiles: np.ndarray  # (LEVELS,) [s] at levels 0, 1/(LEVELS-1), ..., 1
    pdr: float


@lru_cache(maxsize=16)
def law(radio: CellularUu) -> Law:
    levels = np.linspace(0.0, 1.0, LEVELS)
    if radio.trace:
        values = np.asarray(radio.trace, dtype=float)
    else:
        values = samples(radio, SAMPLES, np.random.Generator(np.random.PCG64(SEED)))
    pdr = (1.0 - radio.bler ** radio.max_transmissions) * (1.0 - radio.dl_bler ** radio.max_transmissions)
    return Law(np.ascontiguousarray(np.quantile(values, levels)), float(pdr))


# The radio/analytical.py hooks (the analytical path of both engines):
def pdr_table(radio: CellularUu) -> PdrTable:
    """PDR against distance: (U-2) at every distance (the base station's coverage is assumed)."""
    return PdrTable(np.full(2, law(radio).pdr), 1e-6)


def busy_ratio(radio: CellularUu) -> float:
    return float(radio.load)


def access_latency(radio: CellularUu, u) -> np.ndarray:
    q = law(radio).quantiles
    return np.interp(np.asarray(u, dtype=float), np.linspace(0.0, 1.0, q.size), q)


def max_latency(radio: CellularUu) -> float:
    return float(law(radio).quantiles[-1])
