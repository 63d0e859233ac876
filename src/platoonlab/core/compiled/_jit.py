"""The one way kernels are compiled, and the scalar numpy semantics they rely on.

``cache=True``: compiled machine code is kept next to the sources (``__pycache__``), so
only the first process on a machine pays for compilation. ``nogil=True``: runs of a
batch go to threads. ``error_model="numpy"``: x / 0 gives inf or nan as in numpy
instead of raising. No fastmath: every operation rounds as IEEE-754 (and as numpy) does,
with no reassociation and no fused multiply-adds.
"""

from __future__ import annotations

import numba

kernel = numba.njit(cache=True, nogil=True, error_model="numpy")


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
