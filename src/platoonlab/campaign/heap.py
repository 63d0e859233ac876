"""Keep freed memory inside a campaign's own processes, from one unit to the next.

A unit of 100 runs recorded every step allocates ~0.7 GB, frees it and allocates the same
again for the next unit. glibc serves such sizes with mmap and gives them back to the
system on free, so every unit pays the first touch of fresh pages again (page faults and
zeroing; on a virtual machine that backs memory lazily, 2-5 s per GB). With mmap off and
no trimming, freed blocks stay in the process's heap and the next unit reuses them: its
peak stays that of one unit in flight.

Only for processes platoonlab starts (the ``sweep`` command and its pool workers): a
library should not change the allocator of a program that imports it.
"""

from __future__ import annotations

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD = -1  # glibc's mallopt parameters (malloc.h)
_M_MMAP_MAX = -4
_KEEP = 2**31 - 1  # the largest threshold mallopt accepts (an int): ~2 GB of free heap kept


def keep_freed_memory() -> bool:
    """Tell glibc's malloc to serve every size from the heap and keep what is freed.
    Returns whether it took effect (False elsewhere than glibc)."""
    name = ctypes.util.find_library("c")
    if not name:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    return bool(mallopt(_M_MMAP_MAX, 0)) and bool(mallopt(_M_TRIM_THRESHOLD, _KEEP))
