"""Kernel of the safety envelope (:mod:`platoonlab.control.envelope`, docs/safety.md): the
cap on every follower's command, the same operations in the same order as the reference.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ...control import envelope as reference
from ...core.history import ACC, POS, SPD
from ...core.jit import maximum, minimum, part
from ._arrays import owned

# standstill [m], gain [1/s^2], dt [s]; lag, decel, ahead_decel, length (N,) as in Envelope.
Envelope = namedtuple("Envelope", "standstill gain lag decel ahead_decel length dt")
TINY = reference.TINY


def pack(envelope) -> Envelope | None:
    if envelope is None:
        return None
    return Envelope(float(envelope.standstill), float(envelope.gain), owned(envelope.lag), owned(envelope.decel),
                    owned(envelope.ahead_decel), owned(envelope.length), float(envelope.dt))


@part
def _stop_terms(v, a, lag, b):
    v = maximum(v, 0.0)
    excess = maximum(a, -b) + b
    reach = v + excess * lag
    decay = np.exp(-v / maximum(b * lag, TINY))
    return reach * reach / (2.0 * b) - excess * lag * lag, excess * lag * decay


@part
def apply(c, state, u):
    """Cap u[1:] of one run (envelope.Envelope.apply)."""
    for i in range(1, u.size):
        gap = state[i - 1, POS] - state[i, POS]
        gap = gap - c.length[i - 1]
        b = c.decel[i]
        d_own, c_own = _stop_terms(state[i, SPD], state[i, ACC], c.lag[i], b)
        own = d_own + c_own * c.lag[i]
        b_ahead = c.ahead_decel[i]
        d_ahead, c_ahead = _stop_terms(state[i - 1, SPD], state[i - 1, ACC], c.lag[i - 1], b_ahead)
        ahead = maximum(d_ahead - c_ahead * c_ahead / (2.0 * b_ahead), 0.0)
        margin = gap - c.standstill - state[i, SPD] * c.dt - own + ahead
        cap = maximum(-b + c.gain * margin, -b)
        u[i] = minimum(u[i], cap)
