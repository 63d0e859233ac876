"""The analytical level's random numbers, per group of links whose senders beacon at the
same phase, from named per-run streams (so the numpy engine, drawing a beacon at a time,
and the compiled plan, drawing a block at a time, get the same numbers).

Per beacon: one uniform per link for the fading (delivered when it is below PDR(d),
the sender-receiver distance known only when the beacon is generated), and one per
sender for the access delay (A-3), shared by the sender's links (one frame, one access).
"""

from __future__ import annotations

import numpy as np

from ...core.rng import RandomStream, RunKey
from ..beacons import group_name
from .analytical import access_latency, busy_ratio, max_latency
from .params import Radio80211p
from .stats import LATENCY_BIN


class AnalyticalGroup:
    def __init__(self, radio: Radio80211p, edges: np.ndarray, link_sender: np.ndarray, keys: list[RunKey],
                 dt: float, rho: float, name: str):
        self.radio, self.edges, self.dt, self.rho = radio, edges, dt, rho
        self.senders, self.column = np.unique(link_sender[edges], return_inverse=True)
        self._fading = RandomStream(keys, f"{name}/80211p-fading", edges.size)
        self._access = RandomStream(keys, f"{name}/80211p-access", self.senders.size)

    def transmit(self, n: int):
        """The next n beacons of the group: fading uniforms (n, B, W) per link, latency [s]
        (n, B, S) per sender, and delay [steps] (n, B, W) per link."""
        u = self._fading.draw_many(n)  # an array of its own
        latency = access_latency(self.radio, self.rho, self._access.draw_many(n))
        steps = np.ceil(latency / self.dt - 1e-9).astype(np.int32)
        return u, latency, steps[..., self.column]


def groups(radio: Radio80211p, phase_steps: np.ndarray, period_steps: int, links, keys, dt: float,
           n_vehicles: int) -> list[tuple[int, AnalyticalGroup]]:
    rho = busy_ratio(radio, n_vehicles, period_steps * dt)
    phase_of_link = phase_steps[links.sender] % period_steps
    return [(int(p), AnalyticalGroup(radio, np.flatnonzero(phase_of_link == p), links.sender, keys, dt, rho,
                                     group_name(p)))
            for p in np.unique(phase_of_link)]


def latency_bins(radio: Radio80211p) -> int:
    return int(np.ceil(max_latency(radio) / LATENCY_BIN)) + 2


def add_latencies(hist: np.ndarray, senders: np.ndarray, latency: np.ndarray) -> None:
    """Histogram (N, H) += the latencies (n, B, S) of ``senders`` (S,)."""
    width = hist.shape[1]
    bins = np.minimum((latency / LATENCY_BIN).astype(np.int64), width - 1)
    flat = (senders * width + bins).ravel()  # (sender, bin) as one index: one bincount
    hist += np.bincount(flat, minlength=hist.size).reshape(hist.shape)
