"""Beacons over an 802.11p channel in the numpy engine (the reference).

Unlike the stochastic channel, delivery depends on where the vehicles are when a beacon
is generated, so nothing is planned ahead: at step k the links whose senders beacon now
are decided from the distances at k (analytical level: uniform < PDR(d); frame level:
the medium of :mod:`.medium`, one step at a time by :func:`.frame.platoon_step`, which the
compiled tick calls as well), their arrivals wait in ``pending`` at the arrival step's
history slot, and the view takes the freshest beacon delivered by k. The compiled
kernel (engine/compiled/network.py, ``beacon_view``) makes the same decisions from the same
numbers, one run at a time.
"""

from __future__ import annotations

import numpy as np

from ...core.history import POS, StateHistory
from ..beacons import BeaconNetwork, max_delay_steps
from ..view import BeaconView
from . import draws
from .analytical import pdr_table
from .stats import RadioStats, pdr_of_runs


class RadioBeaconNetwork(BeaconNetwork):
    def __init__(self, config, links, keys, dt, initial, n_steps, payload_attacks=None, channel_attacks=None,
                 coordinates=None):
        radio = config.radio
        self.coordinates = coordinates
        self.radio, self.links, self.dt, self.n_steps = radio, links, dt, n_steps
        self.period = config.period_steps
        self.payload_attacks, self.channel_attacks = payload_attacks, channel_attacks
        self.max_delay = max_delay_steps(config, dt, channel_attacks)
        replay = 0 if payload_attacks is None else payload_attacks.max_lag_steps
        self.history_depth = self.max_delay + 1 + replay
        B, E, N = len(keys), links.size, initial.shape[1]
        self.pending = np.full((B, E, self.history_depth), -1, dtype=np.int64)
        self._fresh = np.zeros((B, E), dtype=np.int64)
        self._ends = np.stack([links.sender, links.receiver])
        fields_first = np.moveaxis(initial, -1, 0)
        self.view = BeaconView(fields_first[:, :, links.sender].copy(), fields_first[:, :, links.receiver].copy(),
                               self._fresh, dt)
        self.stats = RadioStats(radio.level, np.zeros((B, E), np.int64), np.zeros((B, E), np.int64),
                                np.zeros((B, E)))
        self.n_vehicles = N
        if radio.level == "analytical":
            self.table = pdr_table(radio)
            self.groups = dict(draws.groups(radio, config.phase_steps, self.period, links, keys, dt, N))
            self.stats.latency_hist = np.zeros((N, draws.latency_bins(radio)), np.int64)
            self.medium = None
        elif coordinates is not None:  # the medium's stations stand on one line
            raise ValueError(f"the {radio.level} level needs vehicles on one road (no coordinates)")
        elif radio.level == "event":  # the C-V2X sidelink's event level (network/cv2x/platoon.py)
            from ..cv2x.platoon import PlatoonSidelink

            self.groups = {}
            self.medium = PlatoonSidelink(radio, config.phase_steps, self.period, links, keys, dt, N, n_steps,
                                          self.stats.sent, self.stats.delivered, self.stats.distance_sum)
        else:
            from .frame import PlatoonMedium

            self.groups = {}
            self.medium = PlatoonMedium(radio, config.phase_steps, self.period, links, keys, dt, N, n_steps,
                                        self.stats.sent, self.stats.delivered, self.stats.distance_sum)

    def _send(self, k: int, position: np.ndarray) -> None:
        """Decide the beacons generated at step k and queue their arrivals."""
        if self.medium is not None:
            self.medium.step(k, position, self.pending)  # its arrivals straight into pending
        else:
            phase = k % self.period
            group = self.groups.get(phase)
            if group is None:
                return
            u, latency, delay = group.transmit(1)
            edges = group.edges
            delivered = np.ones(delay.shape, dtype=bool)
            if self.channel_attacks is not None:
                delivered, delay = self.channel_attacks.apply(delivered, delay, np.array([k]), edges, f"phase{phase}")
            distance = self._distances(position, edges)
            ok = delivered[0] & (u[0] < self.table.at(distance))
            self.stats.sent[:, edges] += 1
            self.stats.distance_sum[:, edges] += distance
            self.stats.delivered[:, edges] += ok
            draws.add_latencies(self.stats.latency_hist, group.senders, latency)
            runs, cols = np.nonzero(ok)
            self.pending[runs, edges[cols], (k + delay[0][runs, cols]) % self.history_depth] = k

    def _distances(self, position: np.ndarray, edges: np.ndarray) -> np.ndarray:
        """(B, len(edges)) [m] between each link's sender and receiver at ``position`` (B, N)."""
        sender, receiver = self.links.sender[edges], self.links.receiver[edges]
        if self.coordinates is None:
            return np.abs(position[:, sender] - position[:, receiver])
        xy = self.coordinates(position)
        return np.hypot(*np.moveaxis(xy[:, sender] - xy[:, receiver], -1, 0))

    def step(self, k: int, history: StateHistory) -> BeaconView:
        self._send(k, history.slot(k)[..., POS])
        slot = k % self.history_depth
        arrived = self.pending[:, :, slot].copy()
        self.pending[:, :, slot] = -1
        runs, edges = np.nonzero(arrived > self._fresh)
        if runs.size:
            gen = arrived[runs, edges]
            self._fresh[runs, edges] = gen
            both = history.buffer[gen % history.depth, runs, self._ends[:, edges]]
            if self.payload_attacks is not None:
                self.payload_attacks.apply(both[0].T, gen, runs, edges, history)
            self.view.sender[:, runs, edges] = both[0].T
            self.view.own[:, runs, edges] = both[1].T
        self.view.gen_step = self._fresh
        self.view.step = k
        return self.view

    def radio_stats(self) -> RadioStats:
        """The channel's counts, summed over the runs."""
        s = self.stats
        duration = (self.n_steps + 1) * self.dt * s.sent.shape[0] * self.n_vehicles
        if self.medium is None:
            busy = self.groups[next(iter(self.groups))].rho * duration if self.groups else 0.0
            observed = duration
            samples = []
        else:
            busy, observed = self.medium.busy_time(), duration
            samples = self.medium.latency_samples()
        errors = self.medium.error_counts() if hasattr(self.medium, "error_counts") else None
        return RadioStats(s.level, s.sent.sum(0), s.delivered.sum(0), s.distance_sum.sum(0), s.latency_hist,
                          samples, busy, observed, errors, pdr_of_runs(s.sent, s.delivered))
