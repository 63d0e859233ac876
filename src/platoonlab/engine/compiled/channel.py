"""Compiled twin of :func:`platoonlab.network.channel.gilbert_elliott`: the sequential
Gilbert-Elliott chains, beacon by beacon, with the reference's comparisons (the outcome
is boolean, so the two agree exactly)."""

from __future__ import annotations

import numpy as np

from ...core.jit import kernel


@kernel
def _chain(bad, states, lossy, p, r, loss_good, loss_bad, delivered):
    n, n_runs, width = lossy.shape
    for i in range(n):
        for b in range(n_runs):
            for w in range(width):
                now_bad = (states[i, b, w] >= r[w]) if bad[b, w] else (states[i, b, w] < p[w])
                bad[b, w] = now_bad
                delivered[i, b, w] = lossy[i, b, w] >= (loss_bad[w] if now_bad else loss_good[w])


def gilbert_elliott(bad, states, lossy, p, r, loss_good, loss_bad):
    delivered = np.empty(lossy.shape, dtype=np.bool_)
    _chain(bad, np.ascontiguousarray(states), np.ascontiguousarray(lossy), np.ascontiguousarray(p, dtype=float),
           np.ascontiguousarray(r, dtype=float), np.ascontiguousarray(loss_good, dtype=float),
           np.ascontiguousarray(loss_bad, dtype=float), delivered)
    return delivered
