"""Safety envelope: a stage after any controller that caps each follower's command so that
it can always stop behind its predecessor (docs/safety.md, "Safety envelope").

Follower i (speed v, actual acceleration a, lag tau_i, deceleration limit b_i = -u_min_i)
behind predecessor p = i - 1 (v_p, a_p, lag tau_p, worst-case deceleration b_p), bumper gap g.
With the first-order lag tau a' = u - a, a vehicle commanding -b from (v, a) has

    a(t) = -b + (a + b) e^{-t/tau}
    x(t) = x_inf(t) + (a + b) tau^2 e^{-t/tau},
    x_inf(t) = (v + (a + b) tau) t - b t^2 / 2 - (a + b) tau^2           (docs eq. S1)

and, as a >= -b and the stop comes no earlier than v / b, its stopping distance D lies in

    D_inf - c^2 / (2 b)  <=  D  <=  D_inf + c tau,                         (docs eq. S2)
    D_inf = (v + (a + b) tau)^2 / (2 b) - (a + b) tau^2,   c = (a + b) tau e^{-v / (b tau)}.

The envelope's margin (docs eq. S3) is what is left when both brake as hard as they can from
now on, the follower reacting one step later (v dt) and stopping ``standstill`` short:

    m = g - standstill - v dt - D_upper(v, a, tau_i, b_i) + D_lower(v_p, a_p, tau_p, b_p)

and the command is capped (docs eq. S4): u_i <= max(-b_i + k m, -b_i). At m >= 0 a full
brake from now keeps the gap >= standstill whatever the predecessor does within b_p; the cap
reaches -b_i before m reaches 0. Nominal following (m large) is left untouched.

The envelope reads the true gap and the predecessor's speed and acceleration (an ideal
on-board radar, no noise and no network): its guarantee does not depend on beacons.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.history import ACC, POS, SPD

TINY = 1e-300  # [m/s] keeps v / (b tau) defined at tau = 0


@dataclass(frozen=True)
class Envelope:
    """Per-vehicle arrays (N,), index 0 = leader (whose command the envelope leaves alone)."""

    standstill: float  # [m] gap kept at the stop
    gain: float  # k [1/s^2]: how far (in margin) ahead of m = 0 the cap starts
    lag: np.ndarray  # tau_i [s]
    decel: np.ndarray  # b_i = -u_min_i [m/s^2], the follower's own limit
    ahead_decel: np.ndarray  # b_p of the vehicle ahead of i (entry i), worst case [m/s^2]
    length: np.ndarray  # [m]
    dt: float  # [s]

    def margin(self, state: np.ndarray) -> np.ndarray:
        """(B, N-1) margin m of every follower [m] (docs eq. S3)."""
        r, v, a = state[..., POS], state[..., SPD], state[..., ACC]
        gap = r[:, :-1] - r[:, 1:] - self.length[:-1]
        own = stopping_upper(v[:, 1:], a[:, 1:], self.lag[1:], self.decel[1:])
        ahead = stopping_lower(v[:, :-1], a[:, :-1], self.lag[:-1], self.ahead_decel[1:])
        return gap - self.standstill - v[:, 1:] * self.dt - own + ahead

    def apply(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The (B, N) commands ``u`` capped (docs eq. S4), a new array: a law may keep ``u``."""
        b = self.decel[1:]
        cap = np.maximum(-b + self.gain * self.margin(state), -b)
        capped = u.copy()
        np.minimum(capped[:, 1:], cap, out=capped[:, 1:])
        return capped


def _stop_terms(v, a, lag, b):
    """D_inf and c of docs eq. S2 (a clipped to >= -b: the lag cannot brake harder)."""
    v = np.maximum(v, 0.0)
    excess = np.maximum(a, -b) + b
    reach = v + excess * lag
    decay = np.exp(-v / np.maximum(b * lag, TINY))  # lag 0: c = 0
    return reach * reach / (2.0 * b) - excess * lag * lag, excess * lag * decay


def stopping_upper(v, a, lag, b):
    """Largest stopping distance [m] of a vehicle (v, a) commanding -b through the lag (eq. S2)."""
    d_inf, c = _stop_terms(v, a, lag, b)
    return d_inf + c * lag


def stopping_lower(v, a, lag, b):
    """Smallest stopping distance [m] of a vehicle (v, a) that brakes at most b through the lag (eq. S2)."""
    d_inf, c = _stop_terms(v, a, lag, b)
    return np.maximum(d_inf - c * c / (2.0 * b), 0.0)
