"""Record buffers reused from one simulation to the next within a process.

A run's records are its largest arrays (8 vehicles recorded every step: 7.4 MB; a batch
of 1000 runs recorded every 0.1 s: 670 MB), written once by the kernel and handed to the
caller inside the :class:`~platoonlab.core.model.SimResult`. Fresh memory costs its first
touch: glibc maps blocks above its mmap threshold (at most 32 MB) afresh at each allocation
and gives them back to the system when they are freed, so every batch paid page faults and
zeroing for its records again; on this VM, memory the host took back meanwhile costs
~6 s/GB to touch again (free page reporting; benchmarks/README.md). Measured: a batch of
1000 runs recorded every 0.1 s, 2.1 s -> 1.4 s; one run of 1000 vehicles, 0.22 -> 0.21 s.

So :func:`empty` keeps every buffer it makes, and hands one out again, to a request of the
same size, once nothing but the pool refers to it: the caller has dropped every array of
the result it was part of (each view holds a reference to its buffer). What the pool keeps
that nobody uses is capped at ``PLATOONLAB_RECORD_POOL_MB`` megabytes (default 1024; 0
turns the pool off), the least recently used dropped first; :func:`clear` drops it all.
"""

from __future__ import annotations

import math
import os
import sys
import threading

import numpy as np

_DEFAULT_MB = 1024
_lock = threading.Lock()
_buffers: list[np.ndarray] = []  # uint8 arrays owning their memory; least recently used first


def _cap_bytes() -> int:
    value = os.environ.get("PLATOONLAB_RECORD_POOL_MB", "")
    try:
        return int(float(value) * 2**20) if value.strip() else _DEFAULT_MB * 2**20
    except ValueError:
        return _DEFAULT_MB * 2**20


def _unused(i: int) -> bool:
    """Whether nothing but the pool's list refers to buffer i (getrefcount counts its own
    argument: 2)."""
    return sys.getrefcount(_buffers[i]) == 2


def empty(shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
    """An uninitialized C-ordered array, as ``np.empty``, on a buffer used before when one
    of its size is free."""
    dtype = np.dtype(dtype)
    nbytes = math.prod(shape) * dtype.itemsize
    cap = _cap_bytes()
    if cap <= 0 or nbytes == 0:
        return np.empty(shape, dtype)
    with _lock:
        reused = next((i for i in range(len(_buffers)) if _buffers[i].size == nbytes and _unused(i)), None)
        found = np.empty(nbytes, np.uint8) if reused is None else _buffers.pop(reused)
        _buffers.append(found)
        _trim(cap)
        return found.view(dtype).reshape(shape)


def _trim(cap: int) -> None:
    """Drop the least recently used unused buffers beyond ``cap`` bytes of them."""
    idle = [i for i in range(len(_buffers)) if _unused(i)]
    excess = sum(_buffers[i].size for i in idle) - cap
    dropped = set()
    for i in idle:
        if excess <= 0:
            break
        excess -= _buffers[i].size
        dropped.add(i)
    _buffers[:] = [b for i, b in enumerate(_buffers) if i not in dropped]


def clear() -> None:
    """Drop every buffer the pool keeps (those in use stay with their arrays)."""
    with _lock:
        _buffers.clear()


def kept_bytes() -> int:
    """Bytes of the buffers the pool holds, used or not."""
    with _lock:
        return sum(b.size for b in _buffers)
