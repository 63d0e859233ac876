"""Laws written once for both engines: plain Python in Numba's subset (docs/engine.md,
"Written once").

A function marked :func:`jitable` stays an ordinary Python function: the numpy engine
(or a debugger) calls it as it is. When Numba imports, :func:`register` makes every
marked function callable from compiled code (``numba.extending.register_jitable``, with
the kernels' options of core/jit.py), and :func:`compiled` gives the compiled
entry point of one of them. Nothing here imports Numba until a kernel is asked for.

Random numbers come from numpy's own ``Generator`` (Numba binds its bit generator's
C functions, so a compiled draw advances the very same stream): ``rng.random()`` and
``rng.gamma(shape, scale)`` are written as in numpy; ``Generator.integers`` allocates its
result, which the kernels may not (no reference counting), so :func:`below` stands for
``rng.integers(0, n)``.
"""

from __future__ import annotations

import importlib
import warnings
from functools import cache

_MARKED: list = []
_registered = 0
_compiled: dict = {}
# As core/jit.py's ``kernel``: IEEE arithmetic as numpy's (no fastmath), x / 0
# gives inf, no reference counting, the GIL released.
OPTIONS = dict(nogil=True, error_model="numpy", _nrt=False)


def jitable(fn=None, *, inline: bool = False):
    """Mark ``fn`` (Numba's subset, no allocation) as callable from compiled code;
    ``inline``: inlined into its callers at Numba's IR level, as core/jit.py's
    ``part`` (a call passes every array of a namedtuple argument one by one: a helper
    called per station or per heap level would cost more in the call than in its work).
    An inlined function returns statements' values, not a conditional expression's
    (``a if c else b``, ``x < y or ...``): Numba's inliner loses their phi nodes
    (NumbaIRAssumptionWarning)."""
    if fn is None:
        return lambda f: jitable(f, inline=inline)
    _MARKED.append((fn, inline))
    return fn


@cache
def kernel_module(name: str):
    """The module ``name`` of a law's kernels (control/*_kernels.py ...), imported once, with
    interrupts held while Numba imports (core/signals.py)."""
    from .signals import signals_deferred

    with signals_deferred():
        return importlib.import_module(name)


def below(rng, n: int) -> int:
    """``rng.integers(0, n)`` for 0 < n < 2**32: the same number from the same stream."""
    return int(rng.integers(0, n))


def register() -> None:
    """Make every marked function (and :func:`below`) callable from Numba's nopython code."""
    global _registered
    from .signals import signals_deferred

    with signals_deferred():
        from numba.extending import overload, register_jitable
    if _registered == 0:
        overload(below, jit_options=OPTIONS, inline="always")(_below_overload)
    for fn, inline in _MARKED[_registered:]:
        register_jitable(**OPTIONS, inline="always" if inline else "never")(fn)
    _registered = len(_MARKED)


def _below_overload(rng, n):
    """numpy's ``random_bounded_uint64_fill`` for a range below 2**32: Lemire's
    multiply-and-reject on the bit generator's 32-bit outputs (``next_uint32``, which
    keeps the second half of each 64-bit word for the next call, as numpy's PCG64 does).
    tests/unit/test_jitable.py holds it to ``Generator.integers``."""
    import numpy as np
    from numba.np.random.generator_core import next_uint32

    def impl(rng, n):
        if n == 1:  # a range of one value: numpy draws nothing
            return np.int64(0)
        bits = rng.bit_generator
        rng_excl = np.uint64(n)
        m = np.uint64(next_uint32(bits)) * rng_excl
        leftover = m & np.uint64(0xFFFFFFFF)
        if leftover < rng_excl:
            threshold = (np.uint64(0xFFFFFFFF) - (rng_excl - np.uint64(1))) % rng_excl
            while leftover < threshold:
                m = np.uint64(next_uint32(bits)) * rng_excl
                leftover = m & np.uint64(0xFFFFFFFF)
        return np.int64(m >> np.uint64(32))
    return impl


_numba_missing: str | None = None
_checked = False


def numba_available() -> bool:
    """Whether Numba imports; the first failure is reported once as a warning."""
    global _checked, _numba_missing
    if not _checked:
        _checked = True
        try:
            from .signals import signals_deferred

            with signals_deferred():
                import numba  # noqa: F401
        except ImportError as exc:
            _numba_missing = str(exc)
            warnings.warn(f"numba is not available ({exc}); the numpy engine runs instead "
                          "(same numbers, slower; pip install numba)", RuntimeWarning, stacklevel=3)
    return _numba_missing is None


def compiled(fn, available: bool | None = None):
    """``fn`` compiled by Numba (cached on disk), or ``fn`` itself when Numba is missing."""
    if available is None:
        available = numba_available()
    if not available:
        return fn
    if fn not in _compiled:
        register()
        from .jit import kernel

        _compiled[fn] = kernel(fn)
    return _compiled[fn]


class FirstTypes:
    """A kernel called with arguments of the types of its first call (a numpy engine's
    controller or integrator: its arrays are made by itself, step after step), without
    Numba's typing at every call: a namedtuple of arrays is typed in Python, ~20 us per
    array, and the resilient law's 27 arrays took 0.5 ms a step, 3x the numpy statement it
    replaced. The plain arguments (arrays, numbers) are checked at every call (dtype, ndim,
    layout, writable: ~1 us an array); one that differs goes through Numba's typing again.
    The namedtuples are the caller's own, of fixed types. Without Numba: the function."""

    def __init__(self, dispatcher):
        self.dispatcher = dispatcher
        self.entry = None
        self.key = None

    def __reduce__(self):  # the entry point is this process's machine code
        return FirstTypes, (self.dispatcher,)

    @staticmethod
    def _key(args) -> tuple:
        return tuple((a.dtype, a.ndim, a.flags.c_contiguous, a.flags.writeable) if hasattr(a, "flags")
                     else type(a) for a in args if not isinstance(a, tuple))

    def __call__(self, *args):
        if self.entry is not None and self._key(args) == self.key:
            return self.entry(*args)
        result = self.dispatcher(*args)  # compiled, or loaded from the disk cache
        overloads = getattr(self.dispatcher, "overloads", None)
        if overloads is not None:
            found = overloads.get(tuple(self.dispatcher.typeof_pyval(a) for a in args))
            self.entry = None if found is None else found.entry_point
            self.key = self._key(args)
        return result
