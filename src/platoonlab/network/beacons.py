"""Beaconing over lossy, delayed links: the receiver keeps the freshest delivered beacon.

Sender j broadcasts every ``period`` with phase ``phase_j`` (both whole steps): at those
steps each outgoing link's channel decides loss and delay. Deliveries wait in a
per-link calendar of ``depth`` future slots; at each step the beacons that arrive
replace the link's current information if they are fresher (an older beacon arriving
late is dropped, as a receiver keeping the freshest beacon would).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.history import StateHistory
from ..core.rng import RunKey
from .channel import LinkChannel, LinkChannelParams
from .topology import Links
from .view import BeaconView, LinkView


@dataclass(frozen=True)
class BeaconConfig:
    period_steps: int
    phase_steps: np.ndarray  # (N,) per-sender offset in steps, 0 <= phase < period
    channel: LinkChannelParams


class BeaconNetwork:
    """Beacon mode of the information model."""

    def __init__(self, config: BeaconConfig, links: Links, keys: list[RunKey], dt: float, initial: np.ndarray):
        """initial: (B, N, F) state at step 0, which every receiver knows at start."""
        self.links = links
        self.dt = dt
        self.period = config.period_steps
        n_runs = len(keys)
        max_delay = int(np.ceil(config.channel.max_latency / dt - 1e-9))
        self.depth = max_delay + 1
        self.history_depth = max_delay + 1
        phase_of_link = config.phase_steps[links.sender] % self.period
        self.groups: dict[int, LinkChannel] = {}
        for phase in np.unique(phase_of_link):
            edges = np.flatnonzero(phase_of_link == phase)
            self.groups[int(phase)] = LinkChannel(config.channel, edges, keys, dt, name=f"beacon/phase{phase}")
        self.pending = np.full((self.depth, n_runs, links.size), -1, dtype=np.int64)
        self.fresh = np.zeros((n_runs, links.size), dtype=np.int64)  # platoon engaged at t = 0
        self._ends = np.stack([links.sender, links.receiver])
        self.view = BeaconView(initial[:, links.sender].copy(), initial[:, links.receiver].copy(), self.fresh, dt)

    def step(self, k: int, history: StateHistory) -> LinkView:
        """Transmit the beacons of step k, deliver what arrives at k, return the view."""
        group = self.groups.get(k % self.period)
        if group is not None:
            delivered, delay = group.transmit(k * self.dt)
            runs, cols = np.nonzero(delivered)
            edges = group.edges[cols]
            slots = (k + delay[runs, cols]) % self.depth
            # k is newer than anything already waiting in a slot: no max needed.
            self.pending[slots, runs, edges] = k
        slot = k % self.depth
        arrived = self.pending[slot]
        newer = arrived > self.fresh
        if newer.any():
            runs, edges = np.nonzero(newer)
            gen = arrived[runs, edges]
            self.fresh[runs, edges] = gen
            # Sender's and receiver's states at generation time, in one gather (2, M, F).
            both = history.buffer[gen % history.depth, runs, self._ends[:, edges]]
            self.view.sender[runs, edges] = both[0]
            self.view.own[runs, edges] = both[1]
        arrived.fill(-1)
        self.view.step = k
        return self.view
