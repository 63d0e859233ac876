"""The kernel decorators of :mod:`.jit` for the laws written once (control/*_kernels.py),
or, without Numba, the same functions as plain Python: the numpy engine then runs the
laws' code uncompiled (slow, the same numbers)."""

from __future__ import annotations

try:
    from .jit import kernel, maximum, minimum, part, round_half_even
except ImportError:  # no Numba
    from .scalar import maximum, minimum, round_half_even

    def kernel(fn):
        return fn

    part = kernel

__all__ = ["kernel", "maximum", "minimum", "part", "round_half_even"]
