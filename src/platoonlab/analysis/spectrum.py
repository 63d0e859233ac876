"""Characteristic roots by collocation: a cross-check of analysis/exact_margin.py, not the margin.

x' = A_0 x + (sum_k A_k) x(t - tau), one constant delay on every term.

The rightmost roots are computed by spectral collocation of the infinitesimal generator
of the delay equation (Breda, Maset & Vermiglio, SIAM J. Sci. Comput. 27 (2005); *Stability
of Linear Delay Differential Equations*, Springer 2015): on the Chebyshev points
theta_j = tau (x_j - 1)/2, x_j = cos(pi j / M), the state phi(theta) obeys phi' = D phi for
theta < 0 and the equation itself at theta = 0:

    [ A_0   0 ... 0   A_d ]        row theta_0 = 0:   phi'(0) = A_0 phi(0) + A_d phi(-tau)
    [     (2/tau) D (x) I  ]        rows theta_1..M:   the Chebyshev derivative

whose eigenvalues converge (spectrally in M) to the characteristic roots of
det(s I - A_0 - A_d e^{-s tau}) = 0. The exact delay margin is the smallest tau at which
the rightmost root reaches the imaginary axis (bisection; stability assumed lost once).
Where roots repeat (identical vehicles on P-F or L-P-F: Jordan blocks of size up to N) a
k-fold root of the discretized operator moves by ~eps^(1/k): for the 11-follower P-F the
bisection gives 0.374 s against the exact 0.3997 s. ``certify`` therefore only evaluates
the rightmost root on both sides of the exact margin and reports M with it.
"""

from __future__ import annotations

import numpy as np

from .closed_loop import ClosedLoop

COLLOCATION_POINTS = 24  # M: Chebyshev points of the cross-check


def chebyshev_derivative(M: int) -> tuple[np.ndarray, np.ndarray]:
    """(D, x): the Chebyshev differentiation matrix on x_j = cos(pi j / M) (Trefethen, *Spectral
    Methods in MATLAB*, 2000, ch. 6)."""
    j = np.arange(M + 1)
    x = np.cos(np.pi * j / M)
    c = np.where((j == 0) | (j == M), 2.0, 1.0) * (-1.0) ** j
    dx = x[:, None] - x[None, :] + np.eye(M + 1)
    D = np.outer(c, 1 / c) / dx
    D -= np.diag(D.sum(axis=1))
    return D, x


def rightmost_real_part(loop: ClosedLoop, tau: float, M: int = COLLOCATION_POINTS) -> float:
    A_d = sum((t.matrix for t in loop.terms), np.zeros_like(loop.A0))
    if tau <= 0:
        return float(np.linalg.eigvals(loop.A0 + A_d).real.max())
    n = loop.size
    D, _ = chebyshev_derivative(M)
    G = np.kron((2.0 / tau) * D, np.eye(n))
    G[:n, :] = 0.0
    G[:n, :n] = loop.A0
    G[:n, M * n:] = A_d
    return float(np.linalg.eigvals(G).real.max())


def _generator(loop: ClosedLoop, tau: float, M: int):
    from scipy import sparse

    A_d = sum((t.matrix for t in loop.terms), np.zeros_like(loop.A0))
    n = loop.size
    D, _ = chebyshev_derivative(M)
    rows = sparse.kron(sparse.csr_matrix((2.0 / tau) * D[1:]), sparse.identity(n))
    top = sparse.hstack([sparse.csr_matrix(loop.A0), sparse.csr_matrix((n, (M - 1) * n)), sparse.csr_matrix(A_d)])
    return sparse.vstack([top, rows]).tocsc()


def roots_near(loop: ClosedLoop, tau: float, s0: complex, k: int = 6, M: int = COLLOCATION_POINTS) -> np.ndarray:
    """The k collocated characteristic roots nearest s0 (shift-invert on the sparse generator):
    the cross-check at the crossing frequency the exact method found, without the dense
    eigenvalue problem of size (M + 1) n."""
    from scipy.sparse.linalg import eigs

    G = _generator(loop, tau, M).astype(complex)
    return eigs(G, k=min(k, G.shape[0] - 2), sigma=s0, return_eigenvectors=False)


def collocation_delay_margin(loop: ClosedLoop, high: float = 5.0, resolution: float = 1e-4,
                             M: int = COLLOCATION_POINTS) -> float:
    """Largest tau in [0, high] at which the collocated rightmost root has Re < 0 (bisection)."""
    if rightmost_real_part(loop, 0.0) >= 0:
        return 0.0
    if rightmost_real_part(loop, high, M) < 0:
        return high
    low = 0.0
    while high - low > resolution:
        mid = 0.5 * (low + high)
        if rightmost_real_part(loop, mid, M) < 0:
            low = mid
        else:
            high = mid
    return low
