"""What the kernels are given: C-ordered, writable copies.

A read-only array (np.broadcast_to, a frozen view) is a distinct Numba type, and the
code compiled for it ran 4x slower here; a copy also keeps the kernels from writing into
the model's arrays.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np


def owned(x, dtype=float) -> np.ndarray:
    return np.array(x, dtype=dtype, order="C", copy=True)


#: Each link's two ends, as the kernels read them: (E,) int64 each.
LinkEnds = namedtuple("LinkEnds", "sender receiver")


def link_ends(links) -> LinkEnds:
    """The LinkEnds of a network.topology.Links."""
    return LinkEnds(owned(links.sender, np.int64), owned(links.receiver, np.int64))
