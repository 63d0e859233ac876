"""Second methods for what cascade.py computes of a linear form (linear_form.py): what
`platoonlab certify` uses to confirm a PLEXE loop's margins independently.

- Internal stability without the delay in d_i (d1 = 0: every PLEXE law, whose beacons carry
  only other vehicles' motion): d_i = d0 is a polynomial, Hurwitz iff every entry of the first
  column of its Routh array is positive (Routh 1877; Gantmacher, The Theory of Matrices II,
  ch. XV), a test by arithmetic alone, against (3)'s numpy.roots. Then no constant delay
  destabilizes the cascade: the exact margin is infinite.
- The string margin tau_c (cascade.string_margin, on the grid-free test (4)): |G_i(jw)| =
  |n_i / d_i| evaluated directly on a dense logarithmic grid (the quasi-polynomial at each
  point, not (4)'s P, Q, R and their enclosures), must stay <= 1 at 0.95 tau_c and exceed 1
  at 1.05 tau_c: the crossing seen by a frequency sweep.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import Polynomial

from .cascade import STRING_FIRST
from .linear_form import LinearForm

SWEEP = np.concatenate([[0.0], np.logspace(-4, 3, 40000)])  # [rad/s]
TOLERANCE = 1e-9  # |G| <= 1 + TOLERANCE counts as <= 1 (cascade.py's tol: |G(0)| = 1 is common)


def routh_hurwitz(p: Polynomial) -> bool:
    """All roots of p in Re s < 0, by the Routh array's first column (strictly positive)."""
    c = p.trim(tol=0.0).coef[::-1].astype(float)  # highest power first
    if c.size < 2:
        return c.size == 1 and c[0] != 0.0
    c = c / c[0]
    if np.any(c <= 0.0):  # a necessary condition, and the array needs no zero pivot
        return False
    rows = [c[0::2].copy(), c[1::2].copy()]
    for _ in range(c.size - 2):
        upper, lower = rows[-2], rows[-1]
        if lower[0] <= 0.0:
            return False
        lower_pad = np.concatenate([lower, np.zeros(upper.size - lower.size + 1)])
        new = (lower_pad[0] * upper[1:] - upper[0] * lower_pad[1:upper.size]) / lower_pad[0]
        rows.append(new if new.size else np.zeros(1))
    return bool(all(r[0] > 0.0 for r in rows[:c.size]))


def internal_stability(form: LinearForm) -> dict:
    """Routh-Hurwitz on every distinct follower's d_i when it has no delayed term (None otherwise)."""
    per = []
    for group in form.distinct_followers():
        d0, d1, _, _ = form.polynomials(group[0])
        delayed = bool(np.any(d1.coef))
        per.append({"followers": group, "delayed_own_terms": delayed,
                    "hurwitz": None if delayed else routh_hurwitz(d0)})
    applies = not any(g["delayed_own_terms"] for g in per)
    return {"method": "Routh-Hurwitz on d_i (no delayed own term)", "applies": applies,
            "stable_at_every_delay": bool(applies and all(g["hurwitz"] for g in per)), "per_follower": per}


def sweep_peak(form: LinearForm, tau: float, omega: np.ndarray = SWEEP) -> tuple[float, float]:
    """(max over followers i >= 2 and the grid of |G_i(jw)|, its frequency [rad/s]) at the delay tau."""
    s = 1j * omega
    z = np.exp(-s * tau)
    best, where = 0.0, float("nan")
    for group in form.distinct_followers(STRING_FIRST):
        d0, d1, n0, n1 = form.polynomials(group[0], tau)
        g = np.abs((n0(s) + z * n1(s)) / (d0(s) + z * d1(s)))
        k = int(np.argmax(g))
        if g[k] > best:
            best, where = float(g[k]), float(omega[k])
    return best, where


def confirm_string_margin(form: LinearForm, tau_c: float, cap: float) -> dict:
    """The frequency sweep's crossing around tau_c: <= 1 at 0.95 tau_c, > 1 at 1.05 tau_c (when
    tau_c is below the search's cap; at the cap only the first)."""
    below, above = 0.95 * tau_c, 1.05 * tau_c
    peak_below, w_below = sweep_peak(form, below)
    out = {"method": f"|n_i/d_i| on {SWEEP.size} frequencies in [1e-4, 1e3] rad/s", "below": below,
           "peak_below": peak_below, "frequency_below": w_below, "holds_below": peak_below <= 1.0 + TOLERANCE}
    if tau_c >= cap * (1 - 1e-3):
        out.update({"above": None, "at_cap": True, "confirmed": out["holds_below"]})
        return out
    peak_above, w_above = sweep_peak(form, above)
    out.update({"above": above, "peak_above": peak_above, "frequency_above": w_above, "at_cap": False,
                "exceeds_above": peak_above > 1.0 + TOLERANCE})
    out["confirmed"] = bool(out["holds_below"] and out["exceeds_above"])
    return out
