"""Scalar numpy semantics for the kernels, as plain Python: core/jit.py compiles them,
core/kernels.py hands them over as they are where Numba is missing."""

from __future__ import annotations


def maximum(a, b):
    """np.maximum of two floats: nan if either is nan."""
    return a if (a >= b or a != a) else b


def minimum(a, b):
    """np.minimum of two floats: nan if either is nan."""
    return a if (a <= b or a != a) else b


def round_half_even(x):
    """np.round(x) as an integer (ties to even), for finite x."""
    low = float(int(x // 1.0))
    rest = x - low
    if rest > 0.5 or (rest == 0.5 and int(low) % 2 != 0):
        return int(low) + 1
    return int(low)
