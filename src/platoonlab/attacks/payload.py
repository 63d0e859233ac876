"""Payload attacks: what a targeted sender's beacons claim (seed: "Message Falsification").

Falsification adds to one field of every beacon a target generates while the attack is
on: ``offset`` (seed: +5 m on the position of vehicle 4 from t > 70 s), plus
``ramp`` x (t_gen - start) (a slowly drifting lie), plus Gaussian noise of ``noise_std``
(drawn per delivered copy: each receiver gets its own corrupted copy). Replay sends, in
place of the current state, the target's state ``lag`` seconds before t_gen.

Attacks act on the received copy only: the sender's own state and its own controller are
untouched, and copies generated outside the schedule are untouched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.history import FIELDS, StateHistory
from ..core.rng import RunKey
from .schedule import Schedule


@dataclass(frozen=True)
class Falsification:
    targets: tuple[int, ...]
    schedule: Schedule
    field: str = "position"
    offset: float = 0.0
    ramp: float = 0.0  # [unit/s]
    noise_std: float = 0.0


@dataclass(frozen=True)
class Replay:
    targets: tuple[int, ...]
    schedule: Schedule
    lag: float  # [s]


class PayloadAttacks:
    """Applies every payload attack to received copies (F, M) generated at given steps."""

    def __init__(self, attacks: list, senders: np.ndarray, keys: list[RunKey], dt: float):
        self.attacks = attacks
        self.dt = dt
        self.senders = senders  # (E,) sender of each link
        self.noise_generators = {}  # attack index -> one generator per run
        for a, attack in enumerate(attacks):
            if isinstance(attack, Falsification) and attack.noise_std > 0:
                self.noise_generators[a] = [np.random.Generator(np.random.PCG64(k.sequence(f"falsification{a}")))
                                            for k in keys]
        self.max_lag_steps = max([int(np.ceil(x.lag / dt)) for x in attacks if isinstance(x, Replay)], default=0)

    def apply(self, fields: np.ndarray, gen_steps: np.ndarray, runs: np.ndarray, edges: np.ndarray,
              history: StateHistory) -> np.ndarray:
        """Corrupt ``fields`` (F, M): copies of link ``edges`` in ``runs`` generated at ``gen_steps``."""
        senders = self.senders[edges]
        t_gen = gen_steps * self.dt
        for a, attack in enumerate(self.attacks):
            hit = np.isin(senders, attack.targets) & attack.schedule.active(t_gen)
            if not hit.any():
                continue
            if isinstance(attack, Replay):
                lag = int(round(attack.lag / self.dt))
                past = np.maximum(np.round(gen_steps[hit]).astype(np.int64) - lag, 0)
                old = history.buffer[past % history.depth, runs[hit], senders[hit]]
                fields[:, hit] = old.T
                continue
            f = FIELDS.index(attack.field)
            change = attack.offset + attack.ramp * (t_gen[hit] - attack.schedule.start)
            if a in self.noise_generators:
                draws = np.array([self.noise_generators[a][b].standard_normal() for b in runs[hit]])
                change = change + attack.noise_std * draws
            fields[f, hit] += change
        return fields
