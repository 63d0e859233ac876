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

Written once, as the scalar kernels of :mod:`.envelope_kernels`, which both engines run.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..core.jitable import FirstTypes, kernel_module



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
        out = np.zeros((state.shape[0], state.shape[1] - 1))
        self._kernels[2](self._kernels[0], np.ascontiguousarray(state, dtype=float), out)
        return out

    def apply(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The (B, N) commands ``u`` capped (docs eq. S4), a new array: a law may keep ``u``."""
        capped = np.array(u, dtype=float, order="C", copy=True)
        self._kernels[1](self._kernels[0], np.ascontiguousarray(state, dtype=float), capped)
        return capped

    @cached_property
    def _kernels(self) -> tuple:
        """(the kernels' arrays, apply_runs, margin_runs), made once."""
        kernels = _kernels()
        return kernels.pack(self), FirstTypes(kernels.apply_runs), FirstTypes(kernels.margin_runs)


def _kernels():
    """control/envelope_kernels.py, the envelope's one statement (imports Numba if present)."""
    return kernel_module("platoonlab.control.envelope_kernels")


def stopping_upper(v: float, a: float, lag: float, b: float) -> float:
    """Largest stopping distance [m] of a vehicle (v, a) commanding -b through the lag (eq. S2)."""
    return float(_kernels().stopping_upper(float(v), float(a), float(lag), float(b)))


def stopping_lower(v: float, a: float, lag: float, b: float) -> float:
    """Smallest stopping distance [m] of a vehicle (v, a) that brakes at most b through the lag (eq. S2)."""
    return float(_kernels().stopping_lower(float(v), float(a), float(lag), float(b)))
