"""The one way kernels are compiled, and the scalar numpy semantics they rely on.

- ``cache=True``: machine code is kept in ``__pycache__`` next to these sources, so only
  the first process on a machine compiles (see :func:`_drop_stale_cache`).
- ``nogil=True``: the runs of a batch go to threads.
- ``error_model="numpy"``: x / 0 gives inf or nan as in numpy instead of raising.
- No fastmath: every operation rounds as IEEE-754 (and numpy) does, with no
  reassociation and no fused multiply-adds.
- ``_nrt=False``: no reference counting. The kernels allocate nothing (every array is
  made and kept alive by the Python driver for the length of the call), and the atomic
  increments that Numba otherwise emits for every array handed to a part of the tick
  cost more than the tick's arithmetic (measured: 4-7x the run time).
- ``part``: a piece of the tick, inlined into the loop at Numba's IR level; as a call
  each would receive every array of its tuples as separate arguments, every step.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba

_HERE = Path(__file__).resolve().parent
_PACKAGE = _HERE.parents[1]
# Modules whose code or constants the kernels compile in: Numba's cache checks only the
# file of each function itself, not what it calls or the globals it froze.
_RADIO = _PACKAGE / "network" / "radio"
_SOURCES = sorted(_HERE.glob("*.py")) + [_PACKAGE / "core" / "history.py", _PACKAGE / "control" / "plexe.py",
                                          _PACKAGE / "vehicles" / "dynamics.py",
                                          _PACKAGE / "vehicles" / "standstill.py", _PACKAGE / "core" / "jitable.py",
                                          *(_RADIO / f"{name}.py" for name in ("frame", "medium", "phy", "pathloss",
                                                                               "fading"))]
# Folders whose cached kernels those sources reach: the tick's, and the frame level's
# entry points (core/jitable.compiled, cached beside network/radio/frame.py and medium.py).
_KERNEL_DIRS = (_HERE, _RADIO)


def _cache_dirs() -> list[Path]:
    """Where Numba keeps this package's machine code: ``__pycache__`` beside the sources,
    or their folders under ``NUMBA_CACHE_DIR`` when that is set."""
    if numba.config.CACHE_DIR:
        from numba.core.caching import UserProvidedCacheLocator

        return [Path(numba.config.CACHE_DIR) / UserProvidedCacheLocator.get_suitable_cache_subpath(str(d / "x.py"))
                for d in _KERNEL_DIRS]
    return [d / "__pycache__" for d in _KERNEL_DIRS]


def _drop_stale_cache() -> None:
    """Delete this package's cached machine code when any source above changed."""
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in _SOURCES if p.is_file())).hexdigest()
    for cache in _cache_dirs():
        stamp = cache / "kernel-sources.sha256"
        try:
            if stamp.is_file() and stamp.read_text() == digest:
                continue
            for old in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                old.unlink(missing_ok=True)
            cache.mkdir(parents=True, exist_ok=True)
            stamp.write_text(digest)
        except OSError:  # a read-only install: its sources do not change either
            pass


_drop_stale_cache()

kernel = numba.njit(cache=True, nogil=True, error_model="numpy", _nrt=False)
part = numba.njit(cache=True, nogil=True, error_model="numpy", _nrt=False, inline="always")


@kernel
def maximum(a, b):
    """np.maximum of two floats: nan if either is nan."""
    return a if (a >= b or a != a) else b


@kernel
def minimum(a, b):
    """np.minimum of two floats: nan if either is nan."""
    return a if (a <= b or a != a) else b


@kernel
def round_half_even(x):
    """np.round(x) as an integer (ties to even), for finite x."""
    low = float(int(x // 1.0))
    rest = x - low
    if rest > 0.5 or (rest == 0.5 and int(low) % 2 != 0):
        return int(low) + 1
    return int(low)
