"""The kernel decorators of :mod:`.jit` for the laws written once (control/*_kernels.py),
or, without Numba, the same functions as plain Python: the numpy engine then runs the
laws' code uncompiled (slow, the same numbers)."""

from __future__ import annotations

try:
    from .jit import kernel, maximum, minimum, part
except ImportError:  # no Numba
    def kernel(fn):
        return fn

    part = kernel

    def maximum(a, b):
        """np.maximum of two floats: nan if either is nan."""
        return a if (a >= b or a != a) else b

    def minimum(a, b):
        """np.minimum of two floats: nan if either is nan."""
        return a if (a <= b or a != a) else b

__all__ = ["kernel", "maximum", "minimum", "part"]

