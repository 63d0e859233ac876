"""Exact evaluations of a cascade (linear_form.py, eq. (2)): delay margins and string stability.

Delay margin of one follower: the smallest tau > 0 at which a root of
d0(s) + e^{-s tau} d1(s) = 0 reaches the imaginary axis (stable at tau = 0). A root at
s = j w needs |d0(jw)| = |d1(jw)|, i.e.

    |d0(jw)|^2 - |d1(jw)|^2 = 0,                                                      (3)

a real polynomial in w solved by numpy.roots; at each positive root, e^{-j w tau} =
-d0(jw) / d1(jw) gives the smallest tau (docs/certificates.md, the same equation as
analysis/exact_margin.py's (2)). The platoon's margin is the smallest over the followers.

String stability at a delay tau: sup_w |G_i(jw)| <= 1 for followers i >= 2 with G = (n0 + z n1) / (d0 + z d1),
z = e^{-j w tau}, i.e. for every w >= 0

    f(w) = |d(jw)|^2 - |n(jw)|^2 = P(w) + Q(w) cos(w tau) + R(w) sin(w tau) >= 0,        (4)

P = |d0|^2 + |d1|^2 - |n0|^2 - |n1|^2, Q + jR... from 2 Re[(d0 conj(d1) - n0 conj(n1)) e^{j w tau}]
(real polynomials in w). Decided without a frequency grid (:func:`string_certificate`):
- tau = 0: f = P + Q is a polynomial; its sign between consecutive real roots;
- beyond W, the largest root of P^2 - Q^2 - R^2 (and of P), f >= P - sqrt(Q^2 + R^2) > 0;
- on [0, W], interval by interval [a, b]: with theta = (w - a) tau >= 0,
  cos(w tau) = cos(a tau) cos theta - sin(a tau) sin theta (likewise sin), and the
  polynomial enclosures 1 - theta^2/2 <= cos theta <= 1 - theta^2/2 + theta^4/24,
  theta - theta^3/6 <= sin theta <= theta - theta^3/6 + theta^5/120 (theta >= 0), chosen by
  the sign of their polynomial factors (split at those factors' roots), give a polynomial
  L <= f with L(a) = f(a); min L >= -tol on the interval (at its ends and the real roots
  of L') proves f >= -tol there; f(w) < -tol at a point disproves; otherwise the interval
  is halved. tol = 1e-9 |d(0)|^2 (|G|^2 <= 1 + 1e-9 near w = 0, where |G(0)| = 1 is common).
What is exact: every step is a polynomial root or a polynomial evaluation; the answer is
exact up to the accuracy of numpy.roots and tol. An interval that neither proves nor
disproves after ``max_intervals`` halvings returns "undecided" (counted as not certified).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import Polynomial

from .linear_form import LinearForm

TWO_PI = 2.0 * np.pi
STRING_FIRST = 2  # string stability: the error propagation E_i / E_{i-1}, followers 2.. (linear_form.py)


def _jw(p: Polynomial) -> tuple[Polynomial, Polynomial]:
    """(Re, Im) of p(j w) as real polynomials in w."""
    c = p.coef
    k = np.arange(c.size)
    unit = 1j ** k
    return Polynomial(np.real(c * unit) + 0.0), Polynomial(np.imag(c * unit) + 0.0)


def _abs2(p: Polynomial) -> Polynomial:
    re, im = _jw(p)
    return re * re + im * im


def _cross(a: Polynomial, b: Polynomial) -> tuple[Polynomial, Polynomial]:
    """(Re, Im) of a(jw) conj(b(jw))."""
    ar, ai = _jw(a)
    br, bi = _jw(b)
    return ar * br + ai * bi, ai * br - ar * bi


def _real_roots(p: Polynomial, lo: float = 0.0, hi: float = np.inf) -> np.ndarray:
    p = p.trim(tol=0.0)
    if p.degree() < 1 or not np.any(p.coef):
        return np.array([])
    r = p.roots()
    scale = 1.0 + np.abs(r)
    r = np.real(r[np.abs(np.imag(r)) <= 1e-7 * scale])
    return np.sort(r[(r > lo) & (r < hi)])


def follower_margin(d0: Polynomial, d1: Polynomial) -> tuple[float, float]:
    """(margin [s], crossing frequency [rad/s]) of d0(s) + e^{-s tau} d1(s) from (3).
    0 when unstable at tau = 0, inf when stable for every constant delay."""
    free = (d0 + d1).trim(tol=0.0)
    if np.max(free.roots().real, initial=-np.inf) >= 0:
        return 0.0, float("nan")
    if not np.any(d1.coef):
        return float("inf"), float("nan")
    best, best_w = np.inf, float("nan")
    for w in _real_roots(_abs2(d0) - _abs2(d1)):
        if w < 1e-12:
            continue
        z = -d0(1j * w) / d1(1j * w)  # e^{-j w tau}
        tau = (-np.angle(z) / w) % (TWO_PI / w)
        tau = tau if tau > 1e-12 else tau + TWO_PI / w
        if tau < best:
            best, best_w = float(tau), float(w)
    return best, best_w


def delay_margin(form: LinearForm) -> dict:
    """The platoon's exact margin (one constant delay on every link): the smallest follower's."""
    per = []
    for group in form.distinct_followers():
        d0, d1, _, _ = form.polynomials(group[0])
        tau, w = follower_margin(d0, d1)
        per.append({"followers": group, "margin": tau, "crossing_frequency": w})
    worst = min(per, key=lambda g: g["margin"])
    return {"value": worst["margin"], "crossing_frequency": worst["crossing_frequency"], "per_follower": per}


@dataclass
class StringCheck:
    verdict: str  # "stable" (proved), "unstable" (a witness frequency), "undecided"
    witness: float = float("nan")  # [rad/s] where |G| > 1 (unstable)
    intervals: int = 0
    details: dict = field(default_factory=dict)

    @property
    def proved(self) -> bool:
        return self.verdict == "stable"


def _quasi(d0, d1, n0, n1):
    """(P, Q, R) of (4)."""
    P = _abs2(d0) + _abs2(d1) - _abs2(n0) - _abs2(n1)
    dr, di = _cross(d0, d1)
    nr, ni = _cross(n0, n1)
    cr, ci = dr - nr, di - ni  # c = d0 conj(d1) - n0 conj(n1); 2 Re(c e^{j w tau})
    return P, 2.0 * cr, -2.0 * ci


def _f(P, Q, R, tau, w):
    return P(w) + Q(w) * np.cos(w * tau) + R(w) * np.sin(w * tau)


def _min_on(p: Polynomial, a: float, b: float) -> float:
    pts = [a, b, *_real_roots(p.deriv(), a, b)] if p.degree() >= 2 else [a, b]
    return float(min(p(x) for x in pts))


_COS_LO = Polynomial([1.0, 0.0, -0.5])
_COS_HI = Polynomial([1.0, 0.0, -0.5, 0.0, 1.0 / 24])
_SIN_LO = Polynomial([0.0, 1.0, 0.0, -1.0 / 6])
_SIN_HI = Polynomial([0.0, 1.0, 0.0, -1.0 / 6, 0.0, 1.0 / 120])


def _lower_bound_pieces(P, Q, R, tau, a, b):
    """Polynomials L <= f on the pieces of [a, b] where the factors of cos theta, sin theta keep a sign."""
    ca, sa = np.cos(a * tau), np.sin(a * tau)
    A = Q * ca + R * sa  # f = P + A cos(theta) + B sin(theta), theta = (w - a) tau
    B = R * ca - Q * sa
    theta = Polynomial([-a * tau, tau])
    cuts = np.unique(np.concatenate([[a, b], _real_roots(A, a, b), _real_roots(B, a, b)]))
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        mid = 0.5 * (lo + hi)
        cos_bound = _COS_LO if A(mid) >= 0 else _COS_HI
        sin_bound = _SIN_LO if B(mid) >= 0 else _SIN_HI
        yield lo, hi, P + A * cos_bound(theta) + B * sin_bound(theta)


def string_certificate(d0, d1, n0, n1, tau: float, max_intervals: int = 4000) -> StringCheck:
    """Decide (4) for every w >= 0 (module docstring)."""
    P, Q, R = _quasi(d0, d1, n0, n1)
    tol = 1e-9 * max(abs((d0 + d1)(0.0)) ** 2, 1e-300)
    if tau == 0.0:
        f = P + Q
        cuts = np.concatenate([[0.0], _real_roots(f)])
        probes = np.concatenate([0.5 * (cuts[:-1] + cuts[1:]), [cuts[-1] + 1.0, 2.0 * cuts[-1] + 1.0]])
        values = f(probes)
        bad = np.flatnonzero(values < -tol)
        if bad.size:
            return StringCheck("unstable", float(probes[bad[0]]), 0, {"method": "polynomial (tau = 0)"})
        return StringCheck("stable", details={"method": "polynomial (tau = 0)"})
    tail = P * P - Q * Q - R * R
    if tail.trim(tol=0.0).coef[-1] <= 0 or P.trim(tol=0.0).coef[-1] <= 0:
        return StringCheck("undecided", details={"note": "no high-frequency dominance of |d|^2"})
    top = max(np.concatenate([[1e-6], _real_roots(tail), _real_roots(P)])) * 1.01 + 1e-6
    count = 0
    step = np.pi / (2.0 * tau)  # start from intervals of a quarter period of the delay
    stack = [(lo, min(lo + step, top)) for lo in np.arange(0.0, top, step)][::-1]
    while stack:
        a, b = stack.pop()
        count += 1
        if count > max_intervals:
            return StringCheck("undecided", intervals=count, details={"top": top})
        proved = True
        for lo, hi, L in _lower_bound_pieces(P, Q, R, tau, a, b):
            if _min_on(L, lo, hi) < -tol:
                proved = False
                break
        if proved:
            continue
        mid = 0.5 * (a + b)
        for w in (a, mid, b):
            if _f(P, Q, R, tau, w) < -tol:
                return StringCheck("unstable", float(w), count, {"top": top})
        stack += [(mid, b), (a, mid)]
    return StringCheck("stable", intervals=count, details={"top": top, "method": "polynomial enclosures"})


def string_check(form: LinearForm, tau: float) -> dict:
    """Every distinct follower's (4) at delay tau: proved, disproved (witness) or undecided."""
    out = []
    for group in form.distinct_followers(STRING_FIRST):
        c = string_certificate(*form.polynomials(group[0], tau), tau)
        out.append({"followers": group, "verdict": c.verdict, "witness": c.witness, "intervals": c.intervals})
    verdicts = {g["verdict"] for g in out}
    verdict = "unstable" if "unstable" in verdicts else ("undecided" if "undecided" in verdicts else "stable")
    return {"tau": tau, "verdict": verdict, "per_follower": out}


def peak_gain(form: LinearForm, tau: float, omega: np.ndarray | None = None) -> float:
    """sup_w max_i |G_i(jw)| estimated on a log grid refined around its maximum (the search's
    fast objective; the claim |G| <= 1 is decided by :func:`string_check`)."""
    omega = DEFAULT_GRID if omega is None else omega
    best = 0.0
    for group in form.distinct_followers(STRING_FIRST):
        d0, d1, n0, n1 = form.polynomials(group[0], tau)
        best = max(best, _peak(d0, d1, n0, n1, tau, omega))
    return best


DEFAULT_GRID = np.concatenate([[0.0], np.logspace(-3, 2.5, 600)])


def _gain(d0, d1, n0, n1, tau, w):
    s = 1j * w
    z = np.exp(-s * tau)
    return np.abs((n0(s) + z * n1(s)) / (d0(s) + z * d1(s)))


def _peak(d0, d1, n0, n1, tau, omega) -> float:
    g = _gain(d0, d1, n0, n1, tau, omega)
    k = int(np.argmax(g))
    lo, hi = omega[max(k - 1, 0)], omega[min(k + 1, omega.size - 1)]
    fine = np.linspace(lo, hi, 64)
    return float(max(g[k], _gain(d0, d1, n0, n1, tau, fine).max()))


def string_margin(form: LinearForm, high: float = 2.0, resolution: float = 1e-3, fast: bool = True) -> float:
    """Largest constant delay [s] (to ``resolution``, up to ``high``) at which every follower is
    string stable, by bisection (assumes string stability, once lost, is not regained as tau grows).
    fast: on the peak estimate (the search); else on the certified test (the chosen point)."""
    def ok(tau):
        if fast:
            return peak_gain(form, tau) <= 1.0 + 1e-9
        return string_check(form, tau)["verdict"] == "stable"

    if not ok(0.0):
        return 0.0
    if ok(high):
        return high
    lo, hi = 0.0, high
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo
