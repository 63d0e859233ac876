"""numpy's uniform draws, many generators at once: ``Generator(PCG64(SeedSequence(...))).random``
for thousands of (run, consumer) streams in one compiled call.

Creating one numpy generator costs ~45 us of Python (the SeedSequence hash, the PCG64
object, the Generator around it): a batch of 1000 runs with seven beacon groups paid
0.3 s for them before a single step ran. Here the same numbers come from arrays:

- :func:`pcg64_states` hashes the entropy of every stream in uint32 arithmetic, as
  :class:`numpy.random.SeedSequence` does (M. O'Neill's seed_seq hash:
  pool of 4 words, hashmix constants 0x43b0d7e5 / 0x931e8875, mix constants 0xca01f9dd /
  0x4973f715, output constants 0x8b51f9dd / 0x58f38ded), and seeds PCG64 from the 4
  uint64 words it gives (``pcg_setseq_128_srandom_r``: state = 0, inc = 2 * seq + 1,
  step, state += seed, step);
- :func:`fill_uniforms` advances each 128-bit LCG (multiplier
  0x2360ED051FC65DA44385DF649FCCF645) and takes the XSL-RR output, as numpy's PCG64
  does, then ``(x >> 11) * 2**-53`` as ``Generator.random`` does.

Both are checked against numpy itself (tests/unit/test_pcg64.py). Numba compiles the
draws; without it :class:`~platoonlab.core.rng.RandomStream` keeps numpy's generators.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from .jit import kernel, part

_MASK32 = 0xFFFFFFFF
_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_POOL = 4
_MULT_HI, _MULT_LO = 0x2360ED051FC65DA4, 0x4385DF649FCCF645
_U64 = np.uint64


def _words(value: int) -> list[int]:
    """A non-negative int as little-endian uint32 words (0 is one word), as SeedSequence reads it."""
    if value < 0:
        raise ValueError("seeds and spawn keys must be non-negative")
    out = [value & _MASK32]
    value >>= 32
    while value:
        out.append(value & _MASK32)
        value >>= 32
    return out


def _entropy(seed: int, spawn_key: tuple[int, ...]) -> list[int]:
    """SeedSequence's assembled entropy: the seed's words, zero-padded to the pool size
    when there is a spawn key, then the spawn key's words."""
    run = _words(seed)
    spawn = [w for v in spawn_key for w in _words(v)]
    if spawn and len(run) < _POOL:
        run = run + [0] * (_POOL - len(run))
    return run + spawn


def pcg64_states(seeds: list[int], spawn_keys: list[tuple[int, ...]]) -> np.ndarray:
    """(K, 4) uint64 [state_hi, state_lo, inc_hi, inc_lo] of
    ``PCG64(SeedSequence(seeds[k], spawn_key=spawn_keys[k]))`` for every k."""
    words = _one_word_entropy(seeds, spawn_keys)
    if words is None:
        entropy = [_entropy(s, key) for s, key in zip(seeds, spawn_keys)]
        width = max((len(e) for e in entropy), default=0)
        words = np.zeros((len(entropy), width), np.uint64)
        lengths = np.empty(len(entropy), np.int64)
        for k, e in enumerate(entropy):
            words[k, :len(e)] = e
            lengths[k] = len(e)
    else:
        lengths = np.full(len(words), words.shape[1], np.int64)
    out = np.empty((len(words), 4), _U64)
    _seed_kernel(words, lengths, np.empty(_POOL, _U64), np.empty(8, _U64), out)
    return out


def _one_word_entropy(seeds: list[int], spawn_keys: list[tuple[int, ...]]) -> np.ndarray | None:
    """The entropy of :func:`_entropy` for every stream at once, when each seed and each
    spawn-key value is one uint32 word and the keys are of one length (a batch's
    streams: 14 000 of them for 1000 runs took 60 ms one by one); else None."""
    try:
        seed = np.array(seeds, dtype=np.int64)
        key = np.array(spawn_keys, dtype=np.int64)
    except (OverflowError, ValueError):  # a huge int, or keys of different lengths
        return None
    if seed.ndim != 1 or key.ndim != 2 or len(key) != len(seed) or seed.size == 0:
        return None
    if seed.min() < 0 or seed.max() > _MASK32 or (key.size and (key.min() < 0 or key.max() > _MASK32)):
        return None
    width = _POOL + key.shape[1] if key.shape[1] else 1  # the seed zero-padded to the pool before a key
    words = np.zeros((len(seed), width), np.uint64)
    words[:, 0] = seed
    words[:, width - key.shape[1]:] = key
    return words


@intrinsic
def _mul_hi(typingctx, a, b):
    """High 64 bits of the 128-bit product of two uint64: LLVM's i128 multiply, one
    instruction (``mul``/``mulx``) instead of four 32-bit products and their carries
    (1e6 uniforms: 2.5 ms instead of 4.0 ms)."""
    if a != types.uint64 or b != types.uint64:
        return None

    def codegen(context, builder, signature, args):
        wide = ir.IntType(128)
        product = builder.mul(builder.zext(args[0], wide), builder.zext(args[1], wide))
        return builder.trunc(builder.lshr(product, ir.Constant(wide, 64)), ir.IntType(64))
    return types.uint64(types.uint64, types.uint64), codegen


if numba.config.DISABLE_JIT:  # the kernels run as Python (debugging): the same product, in Python integers
    def _mul_hi(a, b):  # noqa: F811
        return np.uint64((int(a) * int(b)) >> 64)


@part
def _step(s_hi, s_lo, inc_hi, inc_lo):
    """state * multiplier + inc (mod 2**128)."""
    m_hi, m_lo = np.uint64(_MULT_HI), np.uint64(_MULT_LO)
    hi = _mul_hi(s_lo, m_lo) + s_lo * m_hi + s_hi * m_lo
    lo = s_lo * m_lo
    new_lo = lo + inc_lo
    carry = np.uint64(1) if new_lo < lo else np.uint64(0)
    return hi + inc_hi + carry, new_lo


# SeedSequence's hash in uint32 arithmetic, held in uint64 and masked after each product.
@part
def _hashmix(value, hash_const):
    """(hashed value, next hash constant)."""
    mask = np.uint64(_MASK32)
    value = value ^ hash_const
    hash_const = (hash_const * np.uint64(_MULT_A)) & mask
    value = (value * hash_const) & mask
    return value ^ (value >> np.uint64(16)), hash_const


@part
def _mix(x, y):
    mask = np.uint64(_MASK32)
    result = ((np.uint64(_MIX_L) * x) - (np.uint64(_MIX_R) * y)) & mask
    return result ^ (result >> np.uint64(16))


@kernel
def _seed_kernel(words, lengths, pool, state, out):
    """Per stream k: the pool hashed from its entropy words[k, :lengths[k]], 8 words of
    output (4 uint64, low word first), PCG64 seeded with words 0-1 as the state, 2-3 as
    the sequence (``pool``, ``state``: scratch arrays of 4 and 8 words)."""
    mask = np.uint64(_MASK32)
    one = np.uint64(1)
    for k in range(words.shape[0]):
        n = lengths[k]
        h = np.uint64(_INIT_A)
        for i in range(_POOL):
            pool[i], h = _hashmix(words[k, i] if i < n else np.uint64(0), h)
        for src in range(_POOL):
            for dst in range(_POOL):
                if src != dst:
                    hashed, h = _hashmix(pool[src], h)
                    pool[dst] = _mix(pool[dst], hashed)
        for src in range(_POOL, n):
            for dst in range(_POOL):
                hashed, h = _hashmix(words[k, src], h)
                pool[dst] = _mix(pool[dst], hashed)
        h = np.uint64(_INIT_B)
        for i in range(8):
            value = pool[i % _POOL] ^ h
            h = (h * np.uint64(_MULT_B)) & mask
            value = (value * h) & mask
            state[i] = value ^ (value >> np.uint64(16))
        # uint64 words are (low, high) uint32 pairs; PCG64 reads each 128-bit value as (high, low).
        seed_hi, seed_lo = state[0] | (state[1] << np.uint64(32)), state[2] | (state[3] << np.uint64(32))
        seq_hi, seq_lo = state[4] | (state[5] << np.uint64(32)), state[6] | (state[7] << np.uint64(32))
        inc_hi = (seq_hi << one) | (seq_lo >> np.uint64(63))
        inc_lo = (seq_lo << one) | one
        s_hi, s_lo = _step(np.uint64(0), np.uint64(0), inc_hi, inc_lo)
        lo = s_lo + seed_lo
        carry = one if lo < s_lo else np.uint64(0)
        s_hi, s_lo = _step(s_hi + seed_hi + carry, lo, inc_hi, inc_lo)
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = s_hi, s_lo, inc_hi, inc_lo


@part
def draw(s_hi, s_lo, inc_hi, inc_lo):
    """(new state, the uniform it gives): one step of a stream held in registers."""
    s_hi, s_lo = _step(s_hi, s_lo, inc_hi, inc_lo)
    x = s_hi ^ s_lo
    rot = s_hi >> np.uint64(58)
    x = (x >> rot) | (x << ((np.uint64(64) - rot) & np.uint64(63)))
    return s_hi, s_lo, float(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@part
def _next_double(states, k):
    s_hi, s_lo, u = draw(states[k, 0], states[k, 1], states[k, 2], states[k, 3])
    states[k, 0], states[k, 1] = s_hi, s_lo
    return u


@kernel
def fill_uniforms(states, out):
    """out[i, k, w] = the next uniforms of stream k, row by row ((count, width) per stream,
    as ``Generator.random((count, width))``); ``states`` (K, 4) advances in place. Rows
    outermost: the writes go through memory in order (each stream's own order is kept)."""
    count, n_keys, width = out.shape
    for i in range(count):
        for k in range(n_keys):
            for w in range(width):
                out[i, k, w] = _next_double(states, k)
