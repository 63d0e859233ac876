"""Prescribed-delay mode: tau_ij(t) given as a function, states read from history.

This is the setting of the seed's theorems (Theorem 1: bounded time-varying delays
tau_ij(t) <= tau*): the receiver sees r_j(t - tau_ij(t)) and its own r_i(t - tau_ij(t)),
linearly interpolated between grid points (exact when tau is a multiple of dt, so a
constant delay is an exact time shift). Before t = 0 the initial state holds.

Delay laws per link:
- constant tau;
- sinusoid tau(t) = mean + amplitude sin(omega t + phase) (mean +- amplitude within [0, tau*]);
- sawtooth tau(t) = low + (t mod (high - low)): the age of sampled-and-held data;
- random walk: tau(t + dt) = clip(tau(t) + step * (2U - 1), 0, bound), per run;
- trace: tau(t) interpolated from samples;
- stop-and-wait: samples that wait for each other. Sample r is taken ``interval`` after
  sample r - 1 was delivered (t = 0 counts as the delivery of the initial state) and
  arrives ``latency[r]`` later (the list repeats). On the step grid (a delay is usable from
  step ceil(L / dt), as a beacon's): s_r = d_{r-1} + ceil(interval / dt),
  d_r = s_r + ceil(latency[r] / dt), d_{-1} = 0, and tau = (k - s_r) dt from step d_r on
  (tau = k dt before d_0). With interval = T this is the delay sequence (34) of Yan et al.
  2020 read as the delay of successive DMPC rounds (docs/dmpc.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.history import StateHistory
from ..core.rng import RunKey, RandomStream
from .delay_kernels import read_delayed
from .topology import Links
from .view import LinkView


@dataclass(frozen=True)
class ConstantDelay:
    value: float  # [s]

    @property
    def bound(self) -> float:
        return self.value


@dataclass(frozen=True)
class SinusoidDelay:
    mean: float  # [s]
    amplitude: float  # [s]
    omega: float = 1.0  # [rad/s]
    phase: float = 0.0  # [rad]

    @property
    def bound(self) -> float:
        return self.mean + abs(self.amplitude)


@dataclass(frozen=True)
class SawtoothDelay:
    """The age of sampled-and-held information: refreshed every high - low seconds with
    latency low, it rises at 1 s/s from low to high (rate bound d = 1)."""

    low: float  # [s]
    high: float  # [s]

    @property
    def bound(self) -> float:
        return self.high


@dataclass(frozen=True)
class RandomWalkDelay:
    initial: float  # [s]
    step: float  # largest change per time step [s]
    bound: float  # tau* [s]


@dataclass(frozen=True)
class TraceDelay:
    time: np.ndarray
    delay: np.ndarray

    @property
    def bound(self) -> float:
        return float(np.max(self.delay))


@dataclass(frozen=True)
class StopAndWaitDelay:
    latency: tuple[float, ...]  # [s] of successive samples, cyclic
    interval: float  # from a delivery to the next sample [s]

    @property
    def bound(self) -> float:
        """An upper bound of tau [s] (the grid rounds each term up by less than dt)."""
        return 2 * max(self.latency) + self.interval

    def table(self, n_points: int, dt: float) -> np.ndarray:
        """tau (n_points,) [s] on the grid k dt."""
        up = lambda x: int(np.ceil(x / dt - 1e-9))  # noqa: E731 - robust to 1.3 / 0.1 = 13.000000000000002
        steps = np.arange(n_points)
        sample = np.zeros(n_points, dtype=np.int64)  # generation step of the information at each step
        delivered, r = 0, 0
        while delivered < n_points:
            taken = delivered + up(self.interval)
            arrives = taken + up(self.latency[r % len(self.latency)])
            sample[arrives:] = taken
            delivered, r = arrives, r + 1
        return (steps - sample) * dt


class PrescribedDelays:
    """Prescribed-delay mode of the information model: one delay law per link."""

    def __init__(self, laws: list, links: Links, keys: list[RunKey], dt: float, n_steps: int, payload_attacks=None):
        self.links = links
        self.dt = dt
        self.n_runs = len(keys)
        time = np.arange(n_steps + 1) * dt
        # Deterministic laws are tabulated on the grid, shape (K+1, E); constant delays on
        # every link as one row broadcast over the grid (``constant``: a 1000-vehicle platoon's
        # table would be 160 MB, filled column by column).
        self.walk_edges = np.array([e for e, law in enumerate(laws) if isinstance(law, RandomWalkDelay)], dtype=int)
        self.constant = all(isinstance(law, ConstantDelay) for law in laws)
        if self.constant:
            row = np.array([law.value for law in laws], dtype=float)
            self.table = np.broadcast_to(row, (n_steps + 1, links.size))
        else:
            self.table = np.zeros((n_steps + 1, links.size))
        for e, law in enumerate(laws if not self.constant else ()):
            if isinstance(law, ConstantDelay):
                self.table[:, e] = law.value
            elif isinstance(law, SinusoidDelay):
                self.table[:, e] = np.maximum(law.mean + law.amplitude * np.sin(law.omega * time + law.phase), 0.0)
            elif isinstance(law, SawtoothDelay):  # (+1e-12: a refresh instant k dt = m period is a refresh)
                self.table[:, e] = law.low + np.mod(time + 1e-12, law.high - law.low)
            elif isinstance(law, TraceDelay):
                self.table[:, e] = np.interp(time, law.time, law.delay)
            elif isinstance(law, StopAndWaitDelay):
                self.table[:, e] = law.table(n_steps + 1, dt)
        walks = [laws[e] for e in self.walk_edges]
        self.walk = np.array([[w.initial for w in walks]] * self.n_runs, dtype=float).reshape(self.n_runs, -1)
        self.walk_step = np.array([w.step for w in walks])
        self.walk_bound = np.array([w.bound for w in walks])
        self.walk_draws = RandomStream(keys, "prescribed/random-walk", len(walks)) if walks else None
        bound = max([float(np.max(self.table[:1] if self.constant else self.table, initial=0.0))]
                    + [w.bound for w in walks])
        self.payload_attacks = payload_attacks
        replay = 0 if payload_attacks is None else payload_attacks.max_lag_steps
        self.history_depth = int(np.ceil(bound / dt)) + 2 + replay
        self._sender_index = np.ascontiguousarray(links.sender, dtype=np.int64)
        self._receiver_index = np.ascontiguousarray(links.receiver, dtype=np.int64)
        self._has_walk = bool(walks)
        # Fast path: one constant delay, a whole number of steps, on every link (e.g. the
        # undelayed "auto-fed" information of SUMO's PLEXE): a plain copy from history.
        values = {law.value for law in laws if isinstance(law, ConstantDelay)}
        shift = next(iter(values)) / dt if len(values) == 1 and len(laws) == links.size else None
        self.shift = None
        if shift is not None and all(isinstance(law, ConstantDelay) for law in laws) and abs(shift - round(shift)) < 1e-9:
            self.shift = int(round(shift))
            self._age = np.full((self.n_runs, links.size), self.shift * dt)

    def delays(self, k: int) -> np.ndarray:
        """tau (B, E) [s] at step k (advances the random walks once per step)."""
        tau = np.broadcast_to(self.table[k], (self.n_runs, self.links.size))
        if self._has_walk:
            if k > 0:
                u = self.walk_draws.draw()
                self.walk = np.clip(self.walk + self.walk_step * (2 * u - 1), 0.0, self.walk_bound)
            tau = tau.copy()
            tau[:, self.walk_edges] = self.walk
        return tau

    def step(self, k: int, history: StateHistory) -> LinkView:
        view = self._undisturbed(k, history)
        if self.payload_attacks is not None:
            gen = k - np.asarray(view.age) / self.dt  # generation step of each copy, (B, E)
            flat = view.sender.reshape(view.sender.shape[0], -1)  # (F, B*E), a view
            assert np.shares_memory(flat, view.sender)
            runs = np.repeat(np.arange(self.n_runs), self.links.size)
            edges = np.tile(np.arange(self.links.size), self.n_runs)
            self.payload_attacks.apply(flat, gen.ravel(), runs, edges, history)
        return view

    def _undisturbed(self, k: int, history: StateHistory) -> LinkView:
        if self.shift is not None:
            past = history.slot(max(k - self.shift, 0)).transpose(2, 0, 1)  # (F, B, N), a view
            # C-ordered copies: step() corrupts the sender copy through a flat reshape, which
            # must be a view of it (on the transposed gather it was a copy, and attacks were lost).
            return LinkView(sender=np.ascontiguousarray(past[:, :, self.links.sender]),
                            own=np.ascontiguousarray(past[:, :, self.links.receiver]), age=self._age)
        tau = np.ascontiguousarray(self.delays(k), dtype=np.float64)
        F = history.buffer.shape[-1]
        sender, own = np.empty((F,) + tau.shape), np.empty((F,) + tau.shape)
        read_delayed(history.buffer, k, tau, self.dt, self._sender_index, self._receiver_index, sender, own)
        return LinkView(sender=sender, own=own, age=tau)
