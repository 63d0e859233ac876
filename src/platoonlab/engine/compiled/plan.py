"""Everything random, drawn by numpy before each block of steps, as the reference draws it.

The compiled kernels get arrays of decisions and draws; the draws come from the numpy
engine's own objects (``LinkChannel`` per beacon group, ``ChannelAttacks``, the random
walk's and the radar's ``RandomStream``, the falsification generators), called in the same
order per consumer. A stream's numbers do not depend on how many are drawn at once, so
blocks of any length give the reference's numbers.
"""

from __future__ import annotations

import functools

import numpy as np

from ...core.rng import RunKey
from ...network.beacon_kernels import Beacons, Delivery
from ...network.beacons import BeaconConfig, channel_groups, max_delay_steps
from ...network.radio import draws as radio_draws
from ...network.radio.analytical import pdr_table
from ...network.topology import Links
from . import records
from ...core.arrays import owned
from ...core.jitable import numba_available

BLOCK_BYTES = 32 * 2**20  # per-block planning memory, all runs together
BLOCK_STEPS = 2**15  # at most, so that a long run reports progress between blocks


def block_length(n_runs: int, period: int, bytes_per_step: float, n_steps: int) -> int:
    """Steps per block: a multiple of ``period`` (blocks start on beacon instants of
    phase 0) within BLOCK_BYTES and BLOCK_STEPS, at most the whole run."""
    per_run_step = max(bytes_per_step, 1.0)
    steps = min(int(BLOCK_BYTES / (n_runs * per_run_step)), BLOCK_STEPS)
    whole = -(-(n_steps + 1) // period) * period
    return min(max(period, steps // period * period), whole)


class BeaconPlan:
    """The channel's decisions for the beacons of a block, per link and run."""

    def __init__(self, config: BeaconConfig, links: Links, keys: list[RunKey], dt: float, channel_attacks=None):
        self.period = config.period_steps
        self.phase = owned(config.phase_steps[links.sender] % self.period, np.int64)
        # The links of each phase, in link order: phase_links[phase_start[p]:phase_start[p + 1]].
        self.phase_links = owned(np.argsort(self.phase, kind="stable"), np.uint64)  # see network.View
        self.phase_start = owned(np.searchsorted(self.phase[self.phase_links], np.arange(self.period + 1)), np.int64)
        self.radio = config.radio
        # 802.11p at the frame level and the C-V2X sidelink's event level: the medium decides
        # each beacon as the tick runs (network/radio/frame.py, network/cv2x/platoon.py:
        # platoon_step), no link sends through the plan.
        self.frame = self.radio is not None and self.radio.level in ("frame", "event")
        if self.frame:
            self.phase_links = np.zeros(0, np.uint64)
            self.phase_start = np.zeros(self.period + 1, np.int64)
        # The common channel is drawn by one kernel per block (draws.py), any other (and
        # any, without Numba) by the reference's LinkChannel objects, group by group.
        self.direct = None
        compiled = numba_available()
        if compiled:
            from .draws import DirectDraws, direct
        if compiled and self.radio is None and channel_attacks is None and direct(config.channel):
            self.direct = DirectDraws(config.channel, self.phase, keys, dt)
            self.groups = []
            self.pdr = np.zeros(0)
            self.pdr_inv_step = 0.0
        elif self.frame:
            self.groups = []
            self.pdr = np.zeros(0)
            self.pdr_inv_step = 0.0
        elif self.radio is not None:  # 802.11p, analytical level: uniforms here, PDR(d) in the kernel
            n_vehicles = config.phase_steps.size
            self.groups = radio_draws.groups(self.radio, config.phase_steps, self.period, links, keys, dt, n_vehicles)
            self.pdr = owned(pdr_table(self.radio).values)
            self.pdr_inv_step = pdr_table(self.radio).inv_step
            self.latency_hist = np.zeros((n_vehicles, radio_draws.latency_bins(self.radio)), np.int64)
            self.rho = self.groups[0][1].rho if self.groups else 0.0
        else:
            self.groups = channel_groups(config, links, keys, dt)
            if compiled:
                from .channel import gilbert_elliott as compiled_chain

                for _, channel in self.groups:
                    channel.chain = compiled_chain
            self.pdr = np.zeros(0)
            self.pdr_inv_step = 0.0
        self.channel_attacks = channel_attacks
        self.max_delay = max_delay_steps(config, dt, channel_attacks)
        self.dt = dt
        self.shape = (len(keys), links.size)
        self._out = np.empty((0, 0, 0), np.int32)  # the decisions' buffer, kept from block to block

    def beacons(self, k0: int, k1: int, decisions: np.ndarray, uniforms: np.ndarray, delivery: Delivery) -> Beacons:
        """What beacon_view reads for the block [k0, k1): its decisions (from ``decisions``)
        and the delivery's arrays."""
        d = delivery
        return Beacons(self.phase_start, self.phase_links, *self.sending(k0, k1), decisions, d.pending, d.queue,
                       d.queue_count, d.fresh, uniforms, self.pdr, self.pdr_inv_step, d.sent, d.delivered,
                       d.distance_sum, d.distance)

    def radio_stats(self, delivery: Delivery, observed: float, medium=None, run: int | None = None):
        """What the radio did over the batch (network/radio/stats.of_beacons): ``observed``
        vehicle-seconds, the counts of ``delivery``, the medium's own figures where it has one;
        with ``run``, that run's counts alone, without the latency histogram (kept over the
        batch only)."""
        from ...network.radio.stats import of_beacons

        counts = delivery.counts if run is None else tuple(count[run:run + 1] for count in delivery.counts)
        latency = getattr(self, "latency_hist", None) if run is None else None
        return of_beacons(self.radio.level, *counts, observed, latency, getattr(self, "rho", 0.0), medium)

    def sending(self, k0: int, k1: int) -> tuple[np.ndarray, np.ndarray]:
        """Per step of [k0, k1): the phase whose links send, and the index of their beacon
        within the block (so the kernel needs no division per step)."""
        return _sending(k1 - k0, self.period)

    def decisions(self, k0: int, k1: int, over_runs=None) -> tuple[np.ndarray, np.ndarray]:
        """(B, M, E) int32: delay [steps] of the j-th beacon of each link generated in
        [k0, k1) (at k0 + phase + j period), -1 where lost or not sent; and, for 802.11p,
        (B, M, E) the fading uniforms the kernel compares with PDR(d) (else (B, 0, 0)). The
        direct draws go through ``over_runs(work)``, which calls work(first, last) over
        slices of the runs (the driver's threads), when it is given."""
        assert k0 % self.period == 0
        n_runs, n_links = self.shape
        if self.frame:
            return np.zeros((n_runs, 0, n_links), np.int32), np.empty((n_runs, 0, 0))
        shape = (n_runs, -(-(k1 - k0) // self.period), n_links)
        if self.direct is not None:
            if self._out.shape != shape:
                self._out = records.empty(shape, np.int32)
            def fill(first: int, last: int) -> None:
                self.direct.fill(k0, k1, self.period, self._out, first, last)

            # Every beacon sent in the block is written; rows a link does not send in are never read.
            if over_runs is None:
                fill(0, n_runs)
            else:
                over_runs(fill)
            return self._out, np.empty((n_runs, 0, 0))
        out = np.full(shape, -1, dtype=np.int32)
        # Rows a link does not send in are never read: left as they come.
        uniforms = np.empty(out.shape if self.radio is not None else (n_runs, 0, 0))
        for phase, channel in self.groups:
            gen = np.arange(k0 + (phase - k0) % self.period, k1, self.period)
            if gen.size == 0:
                continue
            if self.radio is not None:
                u, latency, delay = channel.transmit(gen.size)
                radio_draws.add_latencies(self.latency_hist, channel.senders, latency)
                uniforms[:, :gen.size, channel.edges] = u.transpose(1, 0, 2)
                delivered = np.ones(delay.shape, dtype=bool)
            else:
                delivered, delay = channel.transmit(gen * self.dt)
            if self.channel_attacks is not None:
                delivered, delay = self.channel_attacks.apply(delivered, delay, gen, channel.edges, f"phase{phase}")
            if self.radio is not None and self.channel_attacks is None:  # nothing lost before the fading
                out[:, :gen.size, channel.edges] = delay.transpose(1, 0, 2)
            else:
                out[:, :gen.size, channel.edges] = np.where(delivered, delay, -1).transpose(1, 0, 2)
        return out, uniforms


@functools.lru_cache(maxsize=16)
def _sending(n_steps: int, period: int) -> tuple[np.ndarray, np.ndarray]:
    """BeaconPlan.sending for a block of ``n_steps``: made once per length and period (the
    kernels only read it; runs and blocks share it)."""
    index, phase = np.divmod(np.arange(n_steps, dtype=np.int64), period)
    return phase, index


def walk_draws(delays, k0: int, k1: int, n_runs: int) -> np.ndarray:
    """(B, k1 - k0, W) uniforms of the random-walk delays; row k - k0 moves the walk at step
    k >= 1 (the reference draws once per step from step 1)."""
    width = delays.walk.shape[1]
    out = np.zeros((n_runs, k1 - k0, width))
    if delays.walk_draws is not None and delays.shift is None:
        first = max(k0, 1)
        if k1 > first:
            out[:, first - k0:] = delays.walk_draws.draw_many(k1 - first).transpose(1, 0, 2)
    return out


def radar_draws(radar, k0: int, k1: int, n_runs: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """(B, k1 - k0, N-1) standard normals of the radar's gap and speed noise (one per step)."""
    if radar.noise is None:
        return np.zeros((n_runs, 0, width)), np.zeros((n_runs, 0, width))
    return tuple(owned(stream.draw_many(k1 - k0).transpose(1, 0, 2)) for stream in (radar.gap_draws, radar.speed_draws))
