"""Exact delay margins: one constant delay tau on every link.

The margin is the smallest tau > 0 at which a root of

    det(s I - A_0 - A_d e^{-s tau}) = 0                                                (1)

reaches the imaginary axis (the loop is stable at tau = 0; for tau below the first crossing
every root stays in Re s < 0, roots moving continuously with tau for a retarded equation).

Identical vehicles (analysis/modal.py): (1) factors into one equation per eigenvalue mu of
the coupling matrix M. With G of rank one (the consensus protocol: G = B k^T, one link's
gains), det(sI - A - mu z G) = a(s) - mu z q(s), a = det(sI - A), q = a - det(sI - A - G),
z = e^{-s tau}; for the consensus protocol with unit weights this is
s^2 (T s + 1) + lambda p(s) e^{-s tau} (times 1/T), lambda = -mu an eigenvalue of the pinned
Laplacian, p = rho + beta s + gamma s^2. A root at s = j w needs |a(jw)| = |mu| |q(jw)|:

    a(jw) a(-jw) - |mu|^2 q(jw) q(-jw) = 0,                                           (2)

a real polynomial in w, solved exactly (numpy.roots). At each real root w != 0,
e^{-j w tau} = a(jw) / (mu q(jw)) gives tau = -arg(.)/w modulo 2 pi/|w|, the smallest
positive one counts; the margin is the smallest over roots and eigenvalues (w < 0 counts
too when mu is complex).

Other loops (vehicles or gains differ): with A_d = U_r Sigma_r V_r^T of rank r, a root at
s = j w with |z| = 1 exists iff 1/z is an eigenvalue of K(w) = Sigma_r V_r^T (jwI - A_0)^-1 U_r,
i.e. K(w) has an eigenvalue of modulus 1. The number of eigenvalues with |kappa| > 1 is
counted on a frequency grid up to ||A_0|| + ||A_d|| (beyond it |kappa| < 1); where it
changes, the crossing frequency is located by bisection and tau follows from arg(kappa).
Two eigenvalues crossing the unit circle in opposite directions between grid points would
leave the count unchanged, so the answer is checked by counting the roots in Re s > 0 by
the argument principle (:func:`unstable_root_count`): none just below the margin, some
just above; otherwise the grid is refined.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .closed_loop import ClosedLoop
from .modal import ModalForm, modal_form

TWO_PI = 2.0 * np.pi


@dataclass
class Margin:
    value: float  # [s]; inf: stable for every constant delay; 0: unstable without delay
    method: str
    frequency: float = float("nan")  # crossing frequency [rad/s] at the margin
    details: dict = field(default_factory=dict)

    def summary(self) -> dict:
        return {"value": self.value, "method": self.method, "crossing_frequency": self.frequency, **self.details}


def _delay_at(z: complex, w: float) -> float:
    """Smallest tau > 0 with e^{-j w tau} = z (|z| = 1)."""
    period = TWO_PI / abs(w)
    tau = (-np.angle(z) / w) % period
    return float(tau if tau > 1e-12 * period else tau + period)


def _poly_jw(c: np.ndarray) -> np.ndarray:
    """Coefficients (highest first) in w of c(j w) for a polynomial c(s)."""
    k = np.arange(len(c) - 1, -1, -1)
    return c * (1j ** k)


def _poly_mjw(c: np.ndarray) -> np.ndarray:
    k = np.arange(len(c) - 1, -1, -1)
    return c * ((-1j) ** k)


def scalar_mode_margin(A: np.ndarray, G: np.ndarray, mu: complex) -> Margin:
    """Exact margin of det(sI - A - mu G e^{-s tau}) = 0 for a rank-one G, from (2)."""
    a = np.real(np.poly(A))
    q = a - np.real(np.poly(A + G))  # det(sI - A - t G) = a(s) - t q(s) (G of rank one)
    free = np.polysub(a, mu * q) if mu != 0 else a.astype(complex)
    if np.max(np.roots(np.trim_zeros(free, "f")).real, initial=-np.inf) >= 0:
        return Margin(0.0, "closed form", details={"mu": _c(mu), "note": "unstable without delay"})
    if mu == 0 or not np.any(q):
        return Margin(np.inf, "closed form", details={"mu": _c(mu), "note": "no delayed coupling"})
    poly = np.real(np.polysub(np.polymul(_poly_jw(a), _poly_mjw(a)),
                              abs(mu) ** 2 * np.polymul(_poly_jw(q), _poly_mjw(q))))
    poly = np.trim_zeros(poly, "f")
    best, best_w = np.inf, float("nan")
    for root in np.roots(poly) if poly.size > 1 else []:
        if abs(root.imag) > 1e-7 * (1 + abs(root)) or abs(root.real) < 1e-12:
            continue
        w = float(root.real)
        z = np.polyval(a, 1j * w) / (mu * np.polyval(q, 1j * w))
        tau = _delay_at(z / abs(z), w)
        if tau < best:
            best, best_w = tau, abs(w)
    return Margin(best, "closed form", best_w, {"mu": _c(mu)})


def _c(mu: complex):
    mu = complex(mu)
    return mu.real if mu.imag == 0 else [mu.real, mu.imag]


def modal_margin(form: ModalForm) -> Margin:
    """Exact margin of an identical-vehicle loop: the smallest over the eigenvalues of M."""
    rank_one = np.linalg.matrix_rank(form.G) == 1
    modes = []
    for group in form.distinct():
        block = group[0]
        mu = form.eigenvalue(block)
        if rank_one:
            mine = scalar_mode_margin(form.A, form.G, mu)
        else:
            mine = crossing_margin(form.mode_loop(block))
            mine.details["mu"] = _c(mu)
        mine.details["multiplicity"] = len(group)
        modes.append(mine)
    worst = min(modes, key=lambda m: m.value)
    groups = form.distinct()
    binding = groups[modes.index(worst)][0]
    ok, seen = _root_count_check(form.mode_loop(binding), worst.value)  # per mode: simple roots, well posed
    worst.details["root_count_check"] = seen
    method = "per-eigenvalue crossing, closed form (2)" if rank_one else "per-eigenvalue crossing search"
    return Margin(worst.value, method, worst.frequency,
                  {"decomposition": form.method, "modes": [m.summary() for m in modes],
                   "root_count_check": seen, "root_count_check_passed": bool(ok)})


def _reduced(loop: ClosedLoop):
    A0 = loop.A0
    Ad = sum((t.matrix for t in loop.terms), np.zeros_like(A0))
    U, sig, Vt = np.linalg.svd(Ad)
    r = int(np.sum(sig > 1e-12 * max(sig.max(initial=0.0), 1e-300)))
    return A0, Ad, U[:, :r], sig[:r, None] * Vt[:r]


def _kappas(A0, Ur, SVt, w: float) -> np.ndarray:
    n = A0.shape[0]
    X = np.linalg.solve(1j * w * np.eye(n) - A0, Ur)
    return np.linalg.eigvals(SVt @ X)


def crossing_margin(loop: ClosedLoop, points: int = 1500, check: bool = True) -> Margin:
    """Exact margin of (1) for any loop: crossing search on K(w) and a root-count check."""
    A0, Ad, Ur, SVt = _reduced(loop)
    if np.linalg.eigvals(A0 + Ad).real.max() >= 0:
        return Margin(0.0, "crossing search", details={"note": "unstable without delay"})
    if Ur.shape[1] == 0:
        return Margin(np.inf, "crossing search", details={"note": "no delayed coupling"})
    top = np.linalg.norm(A0, 2) + np.linalg.norm(Ad, 2)
    for attempt in range(2):
        grid = np.logspace(-4, np.log10(top) + 1e-9, points * 4 ** attempt)

        def outside(w):
            return int(np.sum(np.abs(_kappas(A0, Ur, SVt, w)) > 1.0))

        counts = [outside(w) for w in grid]
        best, best_w = np.inf, float("nan")
        for lo, hi, c_lo, c_hi in zip(grid[:-1], grid[1:], counts[:-1], counts[1:]):
            if c_lo == c_hi:
                continue
            for _ in range(60):  # the count changes where some |kappa| crosses 1
                mid = 0.5 * (lo + hi)
                if outside(mid) == c_lo:
                    lo = mid
                else:
                    hi = mid
            w = 0.5 * (lo + hi)
            kappa = _kappas(A0, Ur, SVt, w)
            k = kappa[np.argmin(np.abs(np.abs(kappa) - 1.0))]
            tau = _delay_at(1.0 / k / abs(1.0 / k), w)
            if tau < best:
                best, best_w = tau, w
        result = Margin(best, "crossing search", best_w, {"grid_points": len(grid)})
        if not check:
            return result
        ok, counts_seen = _root_count_check(loop, best)
        result.details["root_count_check"] = counts_seen
        if ok:
            result.details["root_count_check_passed"] = True
            return result
    result.details["root_count_check_passed"] = False
    return result


def _root_count_check(loop: ClosedLoop, tau: float) -> tuple[bool, dict]:
    below = [f * tau for f in (0.5, 0.99)] if np.isfinite(tau) else [0.5, 1.0, 2.0]
    seen = {f"{t:.6g}": unstable_root_count(loop, t) for t in below}
    ok = all(v == 0 for v in seen.values())
    if np.isfinite(tau):
        above = 1.01 * tau
        seen[f"{above:.6g}"] = unstable_root_count(loop, above)
        ok &= seen[f"{above:.6g}"] > 0
    return ok, seen


def unstable_root_count(loop: ClosedLoop, tau: float, c: float = 1.0) -> int:
    """Number of roots of (1) in Re s > 0, by the argument principle.

    g(s) = det(sI - A_0 - A_d e^{-s tau}) / (s + c)^n has no pole in Re s >= 0 and tends to 1
    as |s| -> inf there (a retarded equation), so the roots in the right half-plane number
    -(1/pi) times the change of arg g(jw) for w from 0 to inf (conjugate symmetry). The
    phase is followed on a grid refined until no step exceeds pi/8.
    """
    A0 = loop.A0
    Ad = sum((t.matrix for t in loop.terms), np.zeros_like(A0))
    n = A0.shape[0]
    eye = np.eye(n)
    top = 1e3 * (np.linalg.norm(A0, 2) + np.linalg.norm(Ad, 2) + c)

    def phase(w: np.ndarray) -> np.ndarray:
        s = 1j * w
        mats = s[:, None, None] * eye - A0 - Ad * np.exp(-s * tau)[:, None, None]
        sign, _ = np.linalg.slogdet(mats)
        return np.angle(sign) - n * np.angle(s + c)

    w = np.concatenate([[0.0], np.logspace(-4, np.log10(top), 3000)])
    p = phase(w)
    for _ in range(12):
        step = np.angle(np.exp(1j * np.diff(p)))
        bad = np.nonzero(np.abs(step) > np.pi / 8)[0]
        if bad.size == 0:
            break
        mids = 0.5 * (w[bad] + w[bad + 1])
        w = np.insert(w, bad + 1, mids)
        p = np.insert(p, bad + 1, phase(mids))
    total = float(np.sum(np.angle(np.exp(1j * np.diff(p)))))
    return int(round(-total / np.pi))


def exact_delay_margin(loop: ClosedLoop) -> Margin:
    """The exact margin of one constant delay on every link: per eigenvalue when the vehicles
    are identical (closed form), the crossing search with its root-count check otherwise."""
    if len(loop.terms) > 1:  # the same constant delay on every term: one delay term
        from .closed_loop import DelayTerm

        Ad = sum((t.matrix for t in loop.terms), np.zeros_like(loop.A0))
        loop = ClosedLoop(loop.A0, (DelayTerm(Ad, "leader", ()),), loop.E, "single")
    form = modal_form(loop) if loop.terms else None
    if form is not None:
        return modal_margin(form)
    return crossing_margin(loop)


def sampled_data_margin(loop: ClosedLoop, high: float = 4.0, step: float = 0.005, tol: float = 1e-5) -> Margin:
    """Largest h with x held from x(kh) stable: the delay tau(t) = t mod h (the age of data
    sampled and held every h) makes x((k+1)h) = (e^{A_0 h} + int_0^h e^{A_0 s} ds A_d) x(kh);
    stable while its spectral radius is below 1. The first loss on a scan, then bisection."""
    from scipy.linalg import expm

    A0 = loop.A0
    Ad = sum((t.matrix for t in loop.terms), np.zeros_like(A0))
    n = A0.shape[0]
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n], big[:n, n:] = A0, Ad

    def stable(h):
        E = expm(big * h)
        return np.abs(np.linalg.eigvals(E[:n, :n] + E[:n, n:])).max() < 1.0

    if np.linalg.eigvals(A0 + Ad).real.max() >= 0:
        return Margin(0.0, "sampled-data spectral radius", details={"note": "unstable without delay"})
    low = 0.0
    h = step
    while h <= high:
        if not stable(h):
            break
        low, h = h, h + step
    else:
        return Margin(high, "sampled-data spectral radius",
                      details={"at_least": True, "note": f"stable up to the scan's end {high} s: a lower bound"})
    hi = h
    while hi - low > tol:
        mid = 0.5 * (low + hi)
        low, hi = (mid, hi) if stable(mid) else (low, mid)
    return Margin(low, "sampled-data spectral radius", details={"scan_step": step})
