"""What the 802.11p channel did, per link, for metrics.json ``network.links``.

Counts are summed over runs (and over chunks of runs: :meth:`RadioStats.merge`). Latency
quantiles: at the frame level over the delivered beacons of each link; at the analytical
level over the sender's transmitted beacons (there the access delay (A-3) does not depend
on the fading that decides delivery, so both have the same law), from a histogram of
1 us bins.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LATENCY_BIN = 1e-6  # [s]


@dataclass
class RadioStats:
    level: str
    sent: np.ndarray  # (E,) beacons sent on each link
    delivered: np.ndarray  # (E,)
    distance_sum: np.ndarray  # (E,) [m], over sent beacons
    latency_hist: np.ndarray | None = None  # (N, H) analytical: per sender, 1 us bins from 0
    latency_samples: list = field(default_factory=list)  # frame: per link, arrays of delivered latencies [s]
    busy_time: float = 0.0  # [s] summed over vehicles and runs
    observed_time: float = 0.0  # [s] likewise
    errors: np.ndarray | None = None  # (E, 5) C-V2X event level: lost to hd, sen, pro, col, never sent
    run_pdr: np.ndarray | None = None  # (B,) each run's beacons delivered / sent over every link (runs in order)

    def merge(self, other: "RadioStats") -> "RadioStats":
        hist = None if self.latency_hist is None else self.latency_hist + other.latency_hist
        samples = [np.concatenate([a, b]) for a, b in zip(self.latency_samples, other.latency_samples)]
        return RadioStats(self.level, self.sent + other.sent, self.delivered + other.delivered,
                          self.distance_sum + other.distance_sum, hist, samples,
                          self.busy_time + other.busy_time, self.observed_time + other.observed_time,
                          None if self.errors is None else self.errors + other.errors,
                          None if self.run_pdr is None else np.concatenate([self.run_pdr, other.run_pdr]))

    def links(self, receiver: np.ndarray, sender: np.ndarray) -> dict:
        """metrics.json ``network``: one entry per link and the channel busy ratio."""
        out = []
        for e in range(self.sent.size):
            sent = int(self.sent[e])
            if self.latency_hist is not None:
                p50, p99 = _hist_quantiles(self.latency_hist[sender[e]], (0.5, 0.99))
            else:
                lat = self.latency_samples[e]
                p50, p99 = (float(np.quantile(lat, q)) if lat.size else None for q in (0.5, 0.99))
            out.append({"receiver": int(receiver[e]), "sender": int(sender[e]), "beacons": sent,
                        "distance_mean": float(self.distance_sum[e] / sent) if sent else None,
                        "pdr": float(self.delivered[e] / sent) if sent else None,
                        "latency_p50": p50, "latency_p99": p99})
        busy = self.busy_time / self.observed_time if self.observed_time > 0 else None
        return {"channel": "80211p", "level": self.level, "busy_ratio": busy, "links": out}


def pdr_of_runs(sent: np.ndarray, delivered: np.ndarray) -> np.ndarray:
    """(B,) from per-run, per-link counts (B, E): delivered / sent over the run's links (NaN: none sent)."""
    total = sent.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, delivered.sum(axis=1) / np.maximum(total, 1), np.nan)


def _hist_quantiles(hist: np.ndarray, qs) -> tuple:
    total = hist.sum()
    if total == 0:
        return tuple(None for _ in qs)
    cum = np.cumsum(hist)
    return tuple(float((np.searchsorted(cum, q * total) + 0.5) * LATENCY_BIN) for q in qs)


def of_beacons(level: str, sent: np.ndarray, delivered: np.ndarray, distance_sum: np.ndarray, observed: float,
               latency_hist: np.ndarray | None = None, rho: float = 0.0, medium=None) -> RadioStats:
    """What the channel did over a batch, from its per-run counts (B, E): a medium's
    (frame level, sidelink event level) own latencies, busy time and error types, or the
    analytical level's latency histogram and busy ratio rho, over ``observed`` vehicle-seconds."""
    run_pdr = pdr_of_runs(sent, delivered)
    if medium is not None:
        errors = medium.error_counts() if hasattr(medium, "error_counts") else None
        return RadioStats(level, sent.sum(0), delivered.sum(0), distance_sum.sum(0), None, medium.latency_samples(),
                          medium.busy_time(), observed, errors, run_pdr=run_pdr)
    return RadioStats("analytical", sent.sum(0), delivered.sum(0), distance_sum.sum(0), latency_hist, [],
                      rho * observed, observed, run_pdr=run_pdr)
