"""The event level of the sidelink in the platoon loop (numpy engine, the subframe compiled:
kernel.py; docs/network.md, "C-V2X event level").

One :class:`~.event.Sidelink` per run (its own random stream: a batch of runs equals the runs one by
one), whose stations are the platoon's vehicles and background traffic: vehicles 1 / beta apart over
+-``BACKGROUND_REACH`` around the platoon's centre, moving with it, always with a packet to send (the
density the analytical level assumes). Each step of dt covers dt / slot slots (LTE's 1 ms subframes,
NR's 1 / 2^mu ms). A vehicle whose
phase comes generates a beacon (the state of step k) at t_k; it waits in its one-packet queue for the
vehicle's reserved subframe (a newer beacon replaces one not yet sent: counted ``unsent``, as those
still queued when the run ends); a beacon
sent in subframe t is received at the end of it, (t + 1) ms, and arrives at step
k + ceil(((t + 1) ms - t_k) / dt) into ``pending``.
"""

from __future__ import annotations

import numpy as np

from .event import OK, Sidelink
from .params import SidelinkMode4

RNG_STREAM = "beacon/cv2x-event"
BACKGROUND_REACH = 1000.0  # [m] each side of the platoon's centre
ERRORS = ("hd", "sen", "pro", "col", "unsent")


class PlatoonSidelink:
    def __init__(self, radio: SidelinkMode4, phase_steps, period: int, links, keys, dt: float, n_vehicles: int,
                 n_steps: int, sent: np.ndarray, delivered: np.ndarray, distance_sum: np.ndarray):
        """``sent``, ``delivered``, ``distance_sum`` (B, E): the engine's counts, which this adds to."""
        N, B, E = n_vehicles, len(keys), links.size
        self.radio, self.N, self.dt, self.period = radio, N, dt, int(period)
        self.slot = radio.slot
        self.per_step = int(round(dt / self.slot))
        self.phase = np.asarray(phase_steps, np.int64) % self.period
        self.link_of = np.full((N, N), -1, np.int64)  # [receiver, sender] -> link
        self.link_of[links.receiver, links.sender] = np.arange(E)
        self.links = links
        count = int(round(2 * BACKGROUND_REACH * radio.density))
        self.offsets = -BACKGROUND_REACH + (np.arange(count) + 0.5) * (2 * BACKGROUND_REACH / max(count, 1))
        V = N + count
        self.sidelinks = [Sidelink(radio, V, np.random.Generator(np.random.PCG64(key.sequence(RNG_STREAM))))
                          for key in keys]
        self.sent, self.delivered, self.distance_sum = sent, delivered, distance_sum
        self.gen = np.full((B, N), -1, np.int64)  # the queued beacon's step, -1 none
        self.active = np.ones((B, V), bool)
        self.active[:, :N] = False
        self.errors = np.zeros((B, E, len(ERRORS)), np.int64)
        self.samples = [[[] for _ in range(E)] for _ in range(B)]
        self.n_steps = n_steps

    def step(self, k: int, position: np.ndarray, pending: np.ndarray) -> None:
        """Step k of every run: positions (B, N) [m], arrivals into ``pending`` (B, E, depth)."""
        depth = pending.shape[2]
        senders = np.flatnonzero(self.phase == k % self.period)
        links = self.link_of[:, senders]  # (N, s)
        rx, col = np.nonzero(links >= 0)
        edges, tx = links[rx, col], senders[col]
        for b, link in enumerate(self.sidelinks):
            x = np.concatenate([position[b], position[b].mean() + self.offsets])
            replaced = self.gen[b, senders] >= 0  # a beacon never sent, replaced by the new one
            lost = edges[replaced[col]]
            np.add.at(self.errors[b, :, 4], lost, 1)
            self.gen[b, senders] = k
            self.active[b, senders] = True
            np.add.at(self.sent[b], edges, 1)
            np.add.at(self.distance_sum[b], edges, np.abs(position[b, tx] - position[b, rx]))
            for t in range(k * self.per_step, (k + 1) * self.per_step):
                out = link.subframe(t, x, self.active[b])
                if out is None:
                    continue
                tx_v, outcome = out
                for q in np.flatnonzero(tx_v < self.N):
                    j = tx_v[q]
                    g = self.gen[b, j]
                    self.gen[b, j] = -1
                    self.active[b, j] = False
                    receivers = np.flatnonzero(self.link_of[:, j] >= 0)
                    e = self.link_of[receivers, j]
                    result = outcome[q, receivers]
                    good = result == OK
                    np.add.at(self.errors[b], (e[~good], result[~good].astype(np.int64) - 1), 1)
                    if not good.any():
                        continue
                    latency = (t + 1) * self.slot - g * self.dt
                    arrival = g + int(np.ceil(latency / self.dt - 1e-9))
                    for edge in e[good]:
                        self.delivered[b, edge] += 1
                        self.samples[b][edge].append(latency)
                        slot = arrival % depth
                        if pending[b, edge, slot] < g:
                            pending[b, edge, slot] = g

    def busy_time(self) -> float:
        """[s]: each run's busy ratio (event.Sidelink.busy_ratio) x its vehicles' observed time."""
        per_run = (self.n_steps + 1) * self.dt * self.N
        return float(sum(link.busy_ratio for link in self.sidelinks) * per_run)

    def latency_samples(self) -> list:
        return [np.asarray([x for run in self.samples for x in run[e]]) for e in range(self.links.size)]

    def error_counts(self) -> np.ndarray:
        """(E, 5): beacons lost to half-duplex, sensing, propagation, collision, and never sent (replaced,
        or still queued when the run ended)."""
        out = self.errors.sum(axis=0)
        queued = self.gen >= 0  # (B, N)
        for e in range(self.links.size):
            out[e, 4] += int(queued[:, self.links.sender[e]].sum())
        return out
