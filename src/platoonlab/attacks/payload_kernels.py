"""The one statement of the payload attacks (attacks/payload.py) and of their schedule:
kernels that both engines call, the compiled tick on one run's view, the numpy loop on the
copies it delivers (``corrupt_copies``).

Attacks act on one received copy at a time, in their order, each on the result of the
last: falsification adds offset + ramp (t_gen - start) + noise_std z to one field, z the
attack's next pre-drawn normal of the run (:class:`FalsificationNoise`); replay puts in
its place the sender's state ``lag`` steps before the copy's generation step.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..core.kernels import kernel, round_half_even
from .schedule import attack_active

FALSIFICATION, REPLAY = 0, 1

# One row per attack (kind FALSIFICATION or REPLAY); window = (start, stop, period or 0,
# duration); targeted[a, e]: link e's sender is one of attack a's targets; noise[b, slot, :]
# pre-drawn normals consumed from noise_next[b, slot] (noise_slot[a] < 0: no noise).
Payload = namedtuple("Payload", "kind targeted window field offset ramp noise_std lag_steps noise_slot noise noise_next")


@kernel
def payload_of_run(payload, b):
    """The attacks with run b's noise buffers."""
    return Payload(payload.kind, payload.targeted, payload.window, payload.field, payload.offset, payload.ramp,
                   payload.noise_std, payload.lag_steps, payload.noise_slot, payload.noise[b], payload.noise_next[b])


@kernel
def corrupt_copy(payload, sender_history, copy, e, gen, t_gen):
    """Every attack on one copy ``copy`` (F,) of link e, generated at step ``gen`` (a float
    where delays are prescribed) at t_gen [s]; ``sender_history`` (depth, F) is the ring
    of the link's sender in this run (slot = step % depth), ``payload`` one run's."""
    depth = sender_history.shape[0]
    for a in range(payload.kind.size):
        if not payload.targeted[a, e] or not attack_active(t_gen, payload.window, a):
            continue
        if payload.kind[a] == REPLAY:
            past = max(round_half_even(gen) - payload.lag_steps[a], 0) % depth
            for f in range(copy.size):
                copy[f] = sender_history[past, f]
            continue
        change = payload.offset[a] + payload.ramp[a] * (t_gen - payload.window[a, 0])
        slot = payload.noise_slot[a]
        if slot >= 0:
            draw = payload.noise[slot, payload.noise_next[slot]]
            payload.noise_next[slot] += 1
            change = change + payload.noise_std[a] * draw
        copy[payload.field[a]] += change


@kernel
def corrupt_copies(payload, buffer, senders, fields, gen_steps, runs, edges, dt):
    """corrupt_copy for the numpy loop's copies: fields (F, M) of link edges[m] in run
    runs[m] generated at gen_steps[m]; buffer the (depth, B, N, F) history, senders (E,)."""
    for m in range(runs.size):
        b, e = runs[m], edges[m]
        corrupt_copy(payload_of_run(payload, b), buffer[:, b, senders[e]], fields[:, m], e, gen_steps[m],
                     gen_steps[m] * dt)


class FalsificationNoise:
    """Pre-drawn normals of the noisy falsifications, per attack slot and run.

    Each run draws one normal per corrupted copy, in the order its copies are corrupted,
    from its own generator (``generators[a][b]``, attacks/payload.py). ``top_up`` fills
    each run's buffer to ``bound`` (the unread ones first); the kernels consume them in
    order from ``next``, so the numbers do not depend on when the buffer was filled.
    """

    def __init__(self, generators: dict, n_runs: int, bound: int):
        self.attacks = sorted(generators)
        self.generators = [generators[a] for a in self.attacks]
        self.bound = bound
        self.buffer = np.zeros((n_runs, len(self.attacks), bound if self.attacks else 0))  # (B, S, bound)
        self.next = np.zeros((n_runs, len(self.attacks)), np.int64)
        self.filled = np.zeros((n_runs, len(self.attacks)), np.int64)

    def slot_of(self, attack: int) -> int:
        return self.attacks.index(attack) if attack in self.attacks else -1

    def left(self) -> int:
        """The fewest normals any run has left unread in any slot."""
        return int((self.filled - self.next).min()) if self.attacks else 0

    def top_up(self) -> None:
        for s, generators in enumerate(self.generators):
            for b, gen in enumerate(generators):
                start, stop = self.next[b, s], self.filled[b, s]
                left = stop - start
                self.buffer[b, s, :left] = self.buffer[b, s, start:stop]
                need = self.bound - left
                if need > 0:
                    self.buffer[b, s, left:self.bound] = gen.standard_normal(need)
                self.filled[b, s] = max(left, self.bound)
                self.next[b, s] = 0
