"""Beaconing over lossy, delayed links: the receiver keeps the freshest delivered beacon.

Sender j broadcasts every ``period`` with phase ``phase_j`` (both whole steps): at those
steps each outgoing link's channel decides loss and delay. The receiver's information on
a link at step k comes from the freshest beacon delivered by then (an older beacon that
arrives late changes nothing).

Channels do not depend on the vehicles' states, so *when* each link's information
changes, and to which generation step, is planned ahead for a block of steps at a time,
vectorized over beacons, runs and links:

    arrived[k, b, e] = newest generation step of the beacons arriving at step k
    fresh[k, b, e]   = max(fresh[k-1, b, e], arrived[k, b, e])

and the loop only copies states out of the history where ``fresh`` changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.history import StateHistory
from ..core.rng import RunKey
from .channel import LinkChannel, LinkChannelParams
from .topology import Links
from .view import BeaconView

PLAN_BLOCK = 256  # steps planned at once


@dataclass(frozen=True)
class BeaconConfig:
    period_steps: int
    phase_steps: np.ndarray  # (N,) per-sender offset in steps, 0 <= phase < period
    channel: LinkChannelParams
    # An 802.11p channel (network/radio/) replaces ``channel``'s loss and latency when set.
    radio: object = None


@dataclass
class _Plan:
    start: int  # first step of the block
    fresh: np.ndarray  # (L, B, E) generation step of each link's information
    runs: np.ndarray  # (M,) run of each change, sorted by step
    edges: np.ndarray  # (M,) link of each change
    bounds: np.ndarray  # (L + 1,) changes of block step i are [bounds[i], bounds[i+1])


def group_name(phase: int) -> str:
    """The prefix of a beacon group's random streams (``<name>/loss``, ``<name>/latency`` ...)."""
    return f"beacon/phase{int(phase)}"


def channel_groups(config: BeaconConfig, links: Links, keys: list[RunKey], dt: float) -> list[tuple[int, LinkChannel]]:
    """(phase, channel) per group of links whose senders beacon at the same phase; each
    group draws from its own named random streams (``beacon/phase<p>``)."""
    phase_of_link = config.phase_steps[links.sender] % config.period_steps
    return [(int(phase), LinkChannel(config.channel, np.flatnonzero(phase_of_link == phase), keys, dt,
                                     name=group_name(phase)))
            for phase in np.unique(phase_of_link)]


def max_delay_steps(config: BeaconConfig, dt: float, channel_attacks=None) -> int:
    """The longest delay [steps] a beacon can take: the latency's, plus every delay
    injection's (each rounded up to whole steps on its own, as they are applied)."""
    if config.radio is not None:
        from .radio.frame import max_latency as frame_latency
        from .radio.analytical import max_latency

        longest = (max_latency(config.radio) if config.radio.level in ("analytical", "event")
                   else frame_latency(config.radio, config.period_steps * dt))
        steps = int(np.ceil(longest / dt - 1e-9))
    else:
        steps = int(np.ceil(config.channel.max_latency / dt - 1e-9))
    return steps + (0 if channel_attacks is None else channel_attacks.extra_steps)


class BeaconNetwork:
    """Beacon mode of the information model.

    With an 802.11p channel (``config.radio``) the beacons are decided as they are sent,
    from the vehicles' distances: ``BeaconNetwork(...)`` then makes a
    :class:`~platoonlab.network.radio.beacons.RadioBeaconNetwork`."""

    def __new__(cls, config, *args, **kwargs):
        if cls is BeaconNetwork and config.radio is not None:
            from .radio.beacons import RadioBeaconNetwork

            cls = RadioBeaconNetwork
        return super().__new__(cls)

    def __init__(self, config: BeaconConfig, links: Links, keys: list[RunKey], dt: float, initial: np.ndarray,
                 n_steps: int, payload_attacks=None, channel_attacks=None, coordinates=None):
        """initial: (B, N, F) state at step 0, which every receiver knows at start.

        payload_attacks / channel_attacks: :mod:`platoonlab.attacks` applied to the copies
        received / to the channel's decisions. ``coordinates``: positions (B, N) [m] -> points
        (B, N, 2) [m] where the vehicles are not on one line (the junction's roads); a radio
        channel then takes distances between those points (without it: |x_j - x_i|)."""
        self.links = links
        self.dt = dt
        self.period = config.period_steps
        self.n_steps = n_steps
        n_runs = len(keys)
        self.payload_attacks, self.channel_attacks = payload_attacks, channel_attacks
        self.max_delay = max_delay_steps(config, dt, channel_attacks)
        replay = 0 if payload_attacks is None else payload_attacks.max_lag_steps
        self.history_depth = self.max_delay + 1 + replay
        self.groups = channel_groups(config, links, keys, dt)
        # Arrivals scheduled past the current block, for steps [block end, block end + max_delay).
        # Generation steps as int32 (at most 5e7 steps per run): half the memory traffic.
        self._carry = np.full((self.max_delay, n_runs, links.size), -1, dtype=np.int32)
        self._fresh = np.zeros((n_runs, links.size), dtype=np.int32)  # platoon engaged at t = 0
        self._ends = np.stack([links.sender, links.receiver])
        self._plan: _Plan | None = None
        # Views are fields first, (F, B, E): each field a contiguous array for the controllers.
        fields_first = np.moveaxis(initial, -1, 0)
        self.view = BeaconView(fields_first[:, :, links.sender].copy(), fields_first[:, :, links.receiver].copy(),
                               self._fresh, dt)

    def _plan_block(self, start: int) -> _Plan:
        stop = min(start + PLAN_BLOCK, self.n_steps + 1)
        length = stop - start
        arrived = np.full((length + self.max_delay,) + self._fresh.shape, -1, dtype=np.int32)
        arrived[: self.max_delay] = self._carry
        for phase, channel in self.groups:
            first = start + (phase - start) % self.period
            gen = np.arange(first, stop, self.period)
            if gen.size == 0:
                continue
            delivered, delay = channel.transmit(gen * self.dt)
            if self.channel_attacks is not None:
                delivered, delay = self.channel_attacks.apply(delivered, delay, gen, channel.edges, f"phase{phase}")
            beacon, runs, cols = np.nonzero(delivered)
            slot = gen[beacon] + delay[beacon, runs, cols] - start
            np.maximum.at(arrived, (slot, runs, channel.edges[cols]), gen[beacon].astype(np.int32))
        self._carry = arrived[length:].copy()
        arrived[0] = np.maximum(arrived[0], self._fresh)
        fresh = np.maximum.accumulate(arrived[:length], axis=0)
        changed = np.empty(fresh.shape, dtype=bool)
        np.not_equal(fresh[0], self._fresh, out=changed[0])
        np.not_equal(fresh[1:], fresh[:-1], out=changed[1:])
        steps, runs, edges = np.nonzero(changed)
        self._fresh = fresh[-1].copy()
        return _Plan(start, fresh, runs, edges, np.searchsorted(steps, np.arange(length + 1)))

    def step(self, k: int, history: StateHistory) -> BeaconView:
        """The view at step k (the beacons of step k are sent, those arriving at k delivered)."""
        plan = self._plan
        if plan is None or k - plan.start >= plan.fresh.shape[0]:
            plan = self._plan = self._plan_block(k)
        i = k - plan.start
        lo, hi = plan.bounds[i], plan.bounds[i + 1]
        fresh = plan.fresh[i]
        if hi > lo:
            runs, edges = plan.runs[lo:hi], plan.edges[lo:hi]
            gen = fresh[runs, edges]
            # Sender's and receiver's states at generation time, in one gather (2, M, F).
            both = history.buffer[gen % history.depth, runs, self._ends[:, edges]]
            if self.payload_attacks is not None:
                self.payload_attacks.apply(both[0].T, gen, runs, edges, history)  # in place, on the copy
            self.view.sender[:, runs, edges] = both[0].T
            self.view.own[:, runs, edges] = both[1].T
        self.view.gen_step = fresh
        self.view.step = k
        return self.view
