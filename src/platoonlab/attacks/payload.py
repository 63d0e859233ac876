"""Payload attacks: what a targeted sender's beacons claim (seed: "Message Falsification").

Falsification adds to one field of every beacon a target generates while the attack is
on: ``offset`` (seed: +5 m on the position of vehicle 4 from t > 70 s), plus
``ramp`` x (t_gen - start) (a slowly drifting lie), plus Gaussian noise of ``noise_std``
(drawn per delivered copy: each receiver gets its own corrupted copy). Replay sends, in
place of the current state, the target's state ``lag`` seconds before t_gen.

Attacks act on the received copy only: the sender's own state and its own controller are
untouched, and copies generated outside the schedule are untouched. What they do to a
copy is written once, in :mod:`.payload_kernels`, for both engines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.history import FIELDS, StateHistory
from ..core.rng import RunKey
from .payload_kernels import FALSIFICATION, REPLAY, FalsificationNoise, Payload, corrupt_copies
from .schedule import Schedule, schedule_window

# Normals pre-drawn per run and noisy attack for the numpy loop, in copies of every link:
# a step delivers at most one copy per link, so a refill is due every NOISE_STEPS steps.
NOISE_STEPS = 64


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
    """Every payload attack of a run's batch, over the links of ``senders`` (E,)."""

    def __init__(self, attacks: list, senders: np.ndarray, keys: list[RunKey], dt: float):
        self.attacks = attacks
        self.dt = dt
        self.senders = senders  # (E,) sender of each link
        self.n_runs = len(keys)
        self.noise_generators = {}  # attack index -> one generator per run
        for a, attack in enumerate(attacks):
            if isinstance(attack, Falsification) and attack.noise_std > 0:
                self.noise_generators[a] = [np.random.Generator(np.random.PCG64(k.sequence(f"falsification{a}")))
                                            for k in keys]
        self.max_lag_steps = max([int(np.ceil(x.lag / dt)) for x in attacks if isinstance(x, Replay)], default=0)
        self._noise = self._packed = None  # the numpy loop's, made at its first copy

    def noise(self, bound: int) -> FalsificationNoise:
        """Buffers of ``bound`` normals per run and noisy attack, drawn from this batch's generators."""
        return FalsificationNoise(self.noise_generators, self.n_runs, bound)

    def packed(self, noise: FalsificationNoise) -> Payload:
        """The attacks as the kernels read them, their normals taken from ``noise``."""
        A = len(self.attacks)
        kind = np.zeros(A, np.int64)
        targeted = np.zeros((A, self.senders.size), np.bool_)
        window = np.zeros((A, 4))
        field, lag, slot = (np.zeros(A, np.int64) for _ in range(3))
        offset, ramp, noise_std = np.zeros(A), np.zeros(A), np.zeros(A)
        for a, attack in enumerate(self.attacks):
            window[a] = schedule_window(attack.schedule)
            targeted[a] = np.isin(self.senders, attack.targets)
            slot[a] = noise.slot_of(a)
            if isinstance(attack, Falsification):
                kind[a] = FALSIFICATION
                field[a] = FIELDS.index(attack.field)
                offset[a], ramp[a], noise_std[a] = attack.offset, attack.ramp, attack.noise_std
            else:
                kind[a] = REPLAY
                lag[a] = int(round(attack.lag / self.dt))
        return Payload(kind, targeted, window, field, offset, ramp, noise_std, lag, slot, noise.buffer, noise.next)

    def apply(self, fields: np.ndarray, gen_steps: np.ndarray, runs: np.ndarray, edges: np.ndarray,
              history: StateHistory) -> np.ndarray:
        """Corrupt ``fields`` (F, M) in place: at most one copy per link and run, of link
        ``edges`` in ``runs`` generated at ``gen_steps`` (ordered by run, then link)."""
        if self._packed is None:
            self._noise = self.noise(NOISE_STEPS * self.senders.size if self.noise_generators else 0)
            self._packed = self.packed(self._noise)
        if self.noise_generators and self._noise.left() < self.senders.size:
            self._noise.top_up()
        # Generation steps as floats, as the compiled tick hands them (one specialization).
        corrupt_copies(self._packed, history.buffer, self.senders, fields, np.asarray(gen_steps, np.float64),
                       np.ascontiguousarray(runs, dtype=np.int64), np.ascontiguousarray(edges, dtype=np.int64),
                       self.dt)
        return fields
