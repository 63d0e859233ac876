"""The beacon channel's decisions drawn in one compiled call per block, for the common
channel: independent (Bernoulli) or no losses, constant or uniform latency, no latency
trace, no 802.11p, no channel attack.

The numbers are those of the numpy engine's ``LinkChannel`` (network/channel.py), which
draws, per beacon group (links whose senders share a phase) and run, two streams of
numpy's PCG64 uniforms, ``beacon/phase<p>/loss`` and ``beacon/phase<p>/latency``, one
(beacons, links) row per beacon, and maps them elementwise:

    delivered = u_loss >= loss_good
    delay     = ceil((low + (high - low) * u_latency) / dt - 1e-9)   [steps]

Here the same streams (:mod:`platoonlab.core.pcg64`) are drawn in that order and mapped
with the same operations, straight into the kernel's (B, M, E) layout, without a
``LinkChannel`` and its chunk buffers per group. Any other channel keeps the reference's
objects (:class:`~platoonlab.engine.compiled.plan.BeaconPlan`).
"""

from __future__ import annotations

import numpy as np

from ...core.pcg64 import draw
from ...core.rng import RunKey, stream_states
from ...network.beacons import group_name
from ...network.channel import LinkChannelParams
from ...core.arrays import owned
from ...core.jit import kernel


def direct(params: LinkChannelParams) -> bool:
    """Whether this channel's decisions can be drawn here: no Gilbert-Elliott chain, no
    latency trace, no loss component (LinkChannel calls it)."""
    return not params.traces and not params.markov(slice(None)) and params.loss_model is None


class DirectDraws:
    """Per beacon group g: its links group_links[group_start[g]:group_start[g + 1]] and the
    PCG64 states (G, B, 4) of its loss and latency streams, for every run."""

    def __init__(self, params: LinkChannelParams, phase_of_link: np.ndarray, keys: list[RunKey], dt: float):
        counts = np.bincount(phase_of_link)  # np.unique, at a tenth of its cost for a few links
        phases = np.flatnonzero(counts)
        sizes = counts[phases]
        self.group_phase = owned(phases, np.int64)
        self.group_start = owned(np.concatenate([[0], np.cumsum(sizes)]), np.int64)
        # in link order per group; unsigned, as link indices in the tick (network.View)
        self.group_links = owned(np.argsort(phase_of_link, kind="stable"), np.uint64)
        self.low, self.high = owned(params.latency_low), owned(params.latency_high)
        self.loss = owned(params.loss_good)
        # A group draws a stream when any of its links needs it, as LinkChannel decides for its group.
        first = self.group_start[:-1]
        self.lossy = owned(np.logical_or.reduceat(params.lossy_links()[self.group_links], first), np.bool_)
        self.random_latency = owned(np.logical_or.reduceat(params.random_latency_links()[self.group_links], first),
                                    np.bool_)
        self.dt = float(dt)
        self.loss_states = self._states(keys, phases, "loss", self.lossy)
        self.latency_states = self._states(keys, phases, "latency", self.random_latency)

    @staticmethod
    def _states(keys: list[RunKey], phases: np.ndarray, stream: str, drawn: np.ndarray) -> np.ndarray:
        """(G, B, 4) states of each group's ``stream``; zeros where no group draws it (never read)."""
        if not drawn.any():
            return np.zeros((phases.size, len(keys), 4), np.uint64)
        return stream_states(keys, [f"{group_name(p)}/{stream}" for p in phases])

    def fill(self, k0: int, k1: int, period: int, out: np.ndarray, first_run: int, last_run: int) -> None:
        """out[first_run:last_run] (of (B, M, E)): delay [steps] of each link's j-th beacon
        generated in [k0, k1), or -1 if lost. Each run's streams are its own, so slices of
        runs may be filled by different threads."""
        _fill(first_run, last_run, k0, k1, period, self.group_phase, self.group_start, self.group_links, self.lossy,
              self.random_latency, self.loss, self.low, self.high, self.dt, self.loss_states, self.latency_states,
              out)


@kernel
def _fill(first_run, last_run, k0, k1, period, group_phase, group_start, group_links, lossy, random_latency, loss,
          low, high, dt, loss_states, latency_states, out):
    """Group by group, run by run (runs [first_run, last_run)), beacon by beacon, link by
    link (each stream's own order, as LinkChannel draws its (beacons, links) rows): the loss
    draw, the latency draw, and the delay in steps, or -1 if lost."""
    for g in range(group_phase.size):
        first = k0 + (group_phase[g] - k0) % period
        count = 0 if first >= k1 else (k1 - 1 - first) // period + 1
        loss_g, latency_g = loss_states[g], latency_states[g]  # (B, 4) each
        for b in range(first_run, last_run):
            # Each stream's state in registers for the whole block.
            l_hi, l_lo, l_inc_hi, l_inc_lo = loss_g[b, 0], loss_g[b, 1], loss_g[b, 2], loss_g[b, 3]
            t_hi, t_lo, t_inc_hi, t_inc_lo = latency_g[b, 0], latency_g[b, 1], latency_g[b, 2], latency_g[b, 3]
            for j in range(count):
                for p in range(group_start[g], group_start[g + 1]):
                    e = group_links[p]
                    delivered = True
                    if lossy[g]:
                        l_hi, l_lo, u = draw(l_hi, l_lo, l_inc_hi, l_inc_lo)
                        delivered = u >= loss[e]
                    if random_latency[g]:
                        t_hi, t_lo, u = draw(t_hi, t_lo, t_inc_hi, t_inc_lo)
                        latency = low[e] + (high[e] - low[e]) * u
                    else:
                        latency = low[e]
                    out[b, j, e] = int(np.ceil(latency / dt - 1e-9)) if delivered else -1
            loss_g[b, 0], loss_g[b, 1] = l_hi, l_lo
            latency_g[b, 0], latency_g[b, 1] = t_hi, t_lo
