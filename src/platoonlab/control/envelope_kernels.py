"""The safety envelope, written once (:mod:`platoonlab.control.envelope` has the equations,
docs/safety.md eqs. S1-S4): the cap on every follower's command.

Scalar Numba code for one run: the compiled tick inlines :func:`apply` after the law
(engine/compiled/loop.py), and the numpy engine's ``Envelope.apply`` runs the same
:func:`apply` over its runs through :func:`apply_runs` (docs/engine.md, "Written once").
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..core.arrays import owned
from ..core.history import ACC, POS, SPD
from ..core.kernels import kernel, maximum, minimum, part

# standstill [m], gain [1/s^2], dt [s]; lag, decel, ahead_decel, length (N,) as in envelope.Envelope.
Envelope = namedtuple("Envelope", "standstill gain lag decel ahead_decel length dt")
TINY = 1e-300  # [m/s] keeps v / (b tau) defined at tau = 0


def pack(envelope) -> Envelope | None:
    if envelope is None:
        return None
    return Envelope(float(envelope.standstill), float(envelope.gain), owned(envelope.lag), owned(envelope.decel),
                    owned(envelope.ahead_decel), owned(envelope.length), float(envelope.dt))


@part
def _stop_terms(v, a, lag, b):
    """D_inf and c of docs eq. S2 (a clipped to >= -b: the lag cannot brake harder; lag 0: c = 0)."""
    v = maximum(v, 0.0)
    excess = maximum(a, -b) + b
    reach = v + excess * lag
    decay = np.exp(-v / maximum(b * lag, TINY))
    return reach * reach / (2.0 * b) - excess * lag * lag, excess * lag * decay


@part
def stopping_upper(v, a, lag, b):
    """Largest stopping distance [m] of a vehicle (v, a) commanding -b through the lag (eq. S2)."""
    d_inf, c = _stop_terms(v, a, lag, b)
    return d_inf + c * lag


@part
def stopping_lower(v, a, lag, b):
    """Smallest stopping distance [m] of a vehicle (v, a) that brakes at most b through the lag (eq. S2)."""
    d_inf, c = _stop_terms(v, a, lag, b)
    return maximum(d_inf - c * c / (2.0 * b), 0.0)


@part
def margin(c, state, i):
    """Follower i's margin m [m] (docs eq. S3): the gap left when both brake as hard as they
    can from now on, the follower one step later, stopping ``standstill`` short."""
    gap = state[i - 1, POS] - state[i, POS]
    gap = gap - c.length[i - 1]
    own = stopping_upper(state[i, SPD], state[i, ACC], c.lag[i], c.decel[i])
    ahead = stopping_lower(state[i - 1, SPD], state[i - 1, ACC], c.lag[i - 1], c.ahead_decel[i])
    return gap - c.standstill - state[i, SPD] * c.dt - own + ahead


@part
def apply(c, state, u):
    """Cap u[1:] of one run (docs eq. S4): u_i <= max(-b_i + k m_i, -b_i)."""
    for i in range(1, u.size):
        b = c.decel[i]
        cap = maximum(-b + c.gain * margin(c, state, i), -b)
        u[i] = minimum(u[i], cap)


@kernel
def apply_runs(c, state, u):
    """apply for every run b: state (B, N, 4), u (B, N) capped in place."""
    for b in range(u.shape[0]):
        apply(c, state[b], u[b])


@kernel
def margin_runs(c, state, out):
    """out (B, N-1): every follower's margin in every run."""
    for b in range(out.shape[0]):
        for i in range(1, state.shape[1]):
            out[b, i - 1] = margin(c, state[b], i)
