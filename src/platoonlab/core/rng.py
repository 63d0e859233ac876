"""Per-run random streams that make a batch of B runs equal B single runs.

Run ``b`` of a scenario with seed ``s`` owns ``SeedSequence(s, spawn_key=(b,))``, the
b-th child that ``SeedSequence(s).spawn(...)`` would give. Every random consumer
(a loss model, a latency model ...) draws from its own named sub-stream of each run, so
adding a consumer or changing the batch size never shifts another consumer's numbers.
Draws are buffered per run in chunks, so the hot loop makes one numpy call per draw
instead of one per run. Uniform streams are drawn by :mod:`platoonlab.core.pcg64` when
Numba is there: numpy's own numbers (PCG64 seeded by the same SeedSequence), for every
run in one compiled call, without a numpy generator object per run and consumer.
"""

from __future__ import annotations

import functools
import zlib
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RunKey:
    """Identity of one Monte Carlo replica: the scenario seed and the replica index."""

    seed: int
    index: int

    def spawn_key(self, consumer: str) -> tuple[int, int]:
        return self.index, consumer_tag(consumer)

    def sequence(self, consumer: str) -> np.random.SeedSequence:
        return np.random.SeedSequence(self.seed, spawn_key=self.spawn_key(consumer))


@functools.lru_cache(maxsize=4096)
def consumer_tag(consumer: str) -> int:
    """A stable 32-bit tag per consumer name (zlib.crc32 is stable across processes),
    computed once per name: a batch asks for it once per run and stream."""
    return zlib.crc32(consumer.encode())


def run_keys(seed: int, runs: int) -> list[RunKey]:
    return [RunKey(seed, b) for b in range(runs)]


class RandomStream:
    """Random draws (uniform [0, 1) or standard normal) of shape (B, width) per call, one
    independent stream per run.

    Each run's sequence of draws is the same whatever B is: the chunk refill draws
    ``(chunk, width)`` from that run's own generator.
    """

    def __init__(self, keys: list[RunKey], consumer: str, width: int, chunk: int = 512, transform=None,
                 distribution: str = "uniform"):
        """``transform`` maps a whole (chunk, B, width) block of draws to what ``draw``
        returns (e.g. delays in steps), so elementwise work is done once per chunk.
        ``distribution``: "uniform" on [0, 1) or "normal" (standard)."""
        self._normal = distribution == "normal"
        self._states = None if self._normal else _compiled_states(keys, consumer)
        if self._states is None:
            self._gens = [np.random.Generator(np.random.PCG64(k.sequence(consumer))) for k in keys]
        self._width = width
        self._chunk = chunk
        self._uniforms = np.empty((chunk, len(keys), width))
        self._transform = transform
        self._buffer = self._uniforms
        self._next = chunk

    def draw_many(self, count: int) -> np.ndarray:
        """The next ``count`` draws at once, shape (count, B, width): the same values
        ``count`` calls of :meth:`draw` would return, in an array of their own (the chunk
        buffer is refilled in place, so a view of it would change under the caller)."""
        parts = []
        while count > 0:
            if self._next == self._chunk:
                self._refill()
            take = min(count, self._chunk - self._next)
            parts.append(self._buffer[self._next:self._next + take].copy())
            self._next += take
            count -= take
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def _refill(self) -> None:
        if self._states is not None:
            _fill_uniforms(self._states, self._uniforms)
        else:
            self._fill_from_generators()
        if self._transform is not None:
            self._buffer = self._transform(self._uniforms)
        self._next = 0

    def _fill_from_generators(self) -> None:
        for b, gen in enumerate(self._gens):
            shape = (self._chunk, self._width)
            self._uniforms[:, b, :] = gen.standard_normal(shape) if self._normal else gen.random(shape)

    def draw(self) -> np.ndarray:
        """Next (B, width) block (uniforms, or their transform)."""
        if self._next == self._chunk:
            self._refill()
        out = self._buffer[self._next]
        self._next += 1
        return out


_fill_uniforms = None


def _compiled_states(keys: list[RunKey], consumer: str):
    """(B, 4) PCG64 states of the uniform streams of ``consumer``, or None without Numba
    (the numpy generators then draw the same numbers)."""
    global _fill_uniforms
    if _fill_uniforms is None:
        try:
            from .signals import signals_deferred

            with signals_deferred():
                from .pcg64 import fill_uniforms
        except ImportError:
            return None
        _fill_uniforms = fill_uniforms
    return stream_states(keys, [consumer])[0]


def stream_states(keys: list[RunKey], consumers: list[str]) -> np.ndarray:
    """(C, B, 4) PCG64 states of each consumer's stream in every run: the state of
    ``PCG64(key.sequence(consumer))``, for :mod:`platoonlab.core.pcg64`'s compiled draws."""
    from .pcg64 import pcg64_states

    states = pcg64_states([k.seed for _ in consumers for k in keys], [k.spawn_key(c) for c in consumers for k in keys])
    return states.reshape(len(consumers), len(keys), 4)
