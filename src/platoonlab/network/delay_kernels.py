"""The prescribed-delay read, written once for both engines (docs/engine.md).

A receiver's copy at step k with delay tau_ij(k) is the history linearly interpolated at
the fractional step k - tau / dt (network/prescribed.py): between the steps ``lo`` and
``hi = min(lo + 1, k)`` with weight ``frac`` on ``hi``; before step 0 the initial state.
The compiled tick calls :func:`delayed_point` per run and link (engine/compiled/network.py);
the numpy engine reads every run and link of a step through :func:`read_delayed`.
"""

from __future__ import annotations

import numpy as np

from ..core.kernels import kernel

# A delay that is a whole number of steps computed in floating point (1.3 / 0.1 =
# 13.000000000000002) still reads exactly that step.
ROUND_OFF = 1e-9


@kernel
def delayed_point(k, tau, dt):
    """(lo, hi, frac): the steps around k - tau / dt and the weight of ``hi``; frac is 0
    before step 0, where the initial state holds."""
    back = k - tau / dt
    low = np.floor(back + ROUND_OFF)
    frac = back - low
    lo = int(low)
    hi = min(lo + 1, k)
    if lo < 0:
        frac = 0.0
    return lo, hi, frac


@kernel
def read_delayed(buffer, k, tau, dt, sender, receiver, out_sender, out_own):
    """Every run b and link e at step k: the sender's and the receiver's states at
    k - tau[b, e] / dt, interpolated in the ring ``buffer`` (depth, B, N, F), into
    out_sender / out_own (F, B, E)."""
    depth, n_runs, _, fields = buffer.shape
    for b in range(n_runs):
        for e in range(sender.size):
            lo, hi, frac = delayed_point(k, tau[b, e], dt)
            s_lo, s_hi = max(lo, 0) % depth, max(hi, 0) % depth
            j, i = sender[e], receiver[e]
            for f in range(fields):
                a, c = buffer[s_lo, b, j, f], buffer[s_hi, b, j, f]
                out_sender[f, b, e] = a + frac * (c - a)
                a, c = buffer[s_lo, b, i, f], buffer[s_hi, b, i, f]
                out_own[f, b, e] = a + frac * (c - a)
