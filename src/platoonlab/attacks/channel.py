"""Channel attacks: beacons that never arrive, or arrive late.

- DoS (seed: "vehicle 3 gets only 70 % of the exchanged information"): every beacon
  addressed to a target is dropped with probability 1 - ``delivery`` while on.
- Burst (seed: "all the packets ... with a loss rate that randomly varies between 40 %
  and 60 %"): every link loses beacons with probability p(t), redrawn uniformly in
  [low, high] every ``hold`` seconds per run (a rate that varies, not per beacon: a rate
  redrawn per beacon would just be Bernoulli(mean)).
- Delay injection: beacons to the targets are held ``extra`` seconds more.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.rng import RandomStream, RunKey
from .schedule import Schedule


@dataclass(frozen=True)
class DenialOfService:
    targets: tuple[int, ...]  # receivers
    schedule: Schedule
    delivery: float  # fraction of beacons that still arrive [-]


@dataclass(frozen=True)
class Burst:
    schedule: Schedule
    low: float = 0.4
    high: float = 0.6
    hold: float = 1.0  # [s] how long a drawn loss rate lasts


@dataclass(frozen=True)
class DelayInjection:
    targets: tuple[int, ...]  # receivers
    schedule: Schedule
    extra: float  # [s]


class ChannelAttacks:
    """Modifies (delivered, delay) of a group of links for the beacons of given steps."""

    def __init__(self, attacks: list, receivers: np.ndarray, keys: list[RunKey], dt: float, n_steps: int):
        self.attacks = attacks
        self.receivers = receivers
        self.dt = dt
        self.keys = keys
        self._streams: dict = {}
        self._burst_rates = {}
        for a, attack in enumerate(attacks):
            if isinstance(attack, Burst):
                # One rate per run and hold window, drawn up front (small: duration / hold).
                windows = int(np.ceil(n_steps * dt / attack.hold)) + 1
                rates = np.empty((len(keys), windows))
                for b, key in enumerate(keys):
                    gen = np.random.Generator(np.random.PCG64(key.sequence(f"burst{a}/rate")))
                    rates[b] = gen.uniform(attack.low, attack.high, windows)
                self._burst_rates[a] = rates
        # Injections add up where they overlap, each rounded up to whole steps.
        self.extra_steps = sum(int(np.ceil(x.extra / dt - 1e-9)) for x in attacks if isinstance(x, DelayInjection))

    def _stream(self, a: int, group: str, width: int) -> RandomStream:
        key = (a, group)
        if key not in self._streams:
            self._streams[key] = RandomStream(self.keys, f"attack{a}/{group}", width)
        return self._streams[key]

    def apply(self, delivered: np.ndarray, delay: np.ndarray, gen: np.ndarray, edges: np.ndarray, group: str):
        """delivered, delay: (n, B, W) for the beacons generated at steps ``gen`` (n,) on ``edges`` (W,)."""
        t_gen = gen * self.dt
        receivers = self.receivers[edges]
        for a, attack in enumerate(self.attacks):
            on = attack.schedule.active(t_gen)  # (n,)
            if isinstance(attack, Burst):
                u = self._stream(a, group, edges.size).draw_many(gen.size)  # (n, B, W)
                window = np.minimum((t_gen / attack.hold).astype(int), self._burst_rates[a].shape[1] - 1)
                rate = self._burst_rates[a][:, window].T  # (n, B)
                lost = (u < rate[:, :, None]) & on[:, None, None]
            elif isinstance(attack, DenialOfService):
                u = self._stream(a, group, edges.size).draw_many(gen.size)
                targeted = np.isin(receivers, attack.targets)[None, None, :]
                lost = (u >= attack.delivery) & on[:, None, None] & targeted
            else:
                targeted = np.isin(receivers, attack.targets)[None, None, :]
                extra = int(np.ceil(attack.extra / self.dt - 1e-9))
                delay = delay + np.where(on[:, None, None] & targeted, extra, 0)
                continue
            delivered = delivered & ~lost
        return delivered, delay
