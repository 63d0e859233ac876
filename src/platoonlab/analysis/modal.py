"""Identical vehicles: the closed loop split into one small loop per eigenvalue of the coupling.

When every follower has the same lag and every link the same gains (consensus protocol) or
one b and k (resilient law), and one delay sits on every link (grouping ``single``),

    x' = (I_N (x) A) x + (M (x) G) x(t - tau(t)),                                   (1)

with A the m x m vehicle block, G the m x m coupling block and M the N x N coupling matrix
(consensus, unit weights: M = -H, H the pinned Laplacian, H_ii = sum_j alpha_ij with the
leader, H_ij = -alpha_ij; see docs/certificates.md). With M = U S U^T, U orthogonal and S
block upper triangular (M itself reordered when it is triangular, the real Schur form
otherwise), and D_eps = diag(eps^b) over the diagonal blocks b of S, the change of
variables x = (U D_eps (x) I_m) xi gives

    xi' = (I_N (x) A) xi + ((D_eps^-1 S D_eps) (x) G) xi(t - tau(t)):               (2)

a cascade of the mode loops xi_k' = A xi_k + (S_kk (x) G) xi_k(t - tau) coupled only by
O(eps) terms, whatever tau(t) is (one delay on every link, so the transformation
commutes with it). Hence det(sI - A_0 - A_d e^{-s tau}) = prod_k det(sI - A - S_kk G e^{-s tau})
exactly, repeated eigenvalues and Jordan blocks included (P-F and L-P-F have them), and a
functional that is block-diagonal in xi certifies (2), hence (1), as soon as its LMIs hold
for the full (2): the independent check is made there, not per mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import schur

from .closed_loop import ClosedLoop, DelayTerm


@dataclass(frozen=True)
class ModalForm:
    A: np.ndarray  # (m, m) vehicle block
    G: np.ndarray  # (m, m) coupling block of the delayed term
    M: np.ndarray  # (N, N) coupling matrix: A_d = M (x) G
    U: np.ndarray  # (N, N) orthogonal, M = U S U^T
    S: np.ndarray  # (N, N) block upper triangular
    blocks: tuple[tuple[int, ...], ...]  # index sets of the diagonal blocks of S (1 or 2 wide)
    method: str  # "triangular", "symmetric" or "real schur"

    @property
    def m(self) -> int:
        return int(self.A.shape[0])

    def eigenvalue(self, block: tuple[int, ...]) -> complex:
        """The eigenvalue mu of M of a diagonal block (the one with Im >= 0 for a 2 x 2 block)."""
        values = np.linalg.eigvals(self.S[np.ix_(block, block)])
        return complex(values[np.argmax(values.imag)])

    def distinct(self, rtol: float = 1e-9) -> list[list[tuple[int, ...]]]:
        """Diagonal blocks grouped by equal S_kk (to rtol: eigh returns a repeated eigenvalue
        to rounding); one LMI and one margin per group, the first block representing it. The
        full check (2) is made with every block's own S_kk."""
        groups: list[list[tuple[int, ...]]] = []
        for b in self.blocks:
            sub = self.S[np.ix_(b, b)]
            for g in groups:
                ref = self.S[np.ix_(g[0], g[0])]
                if len(g[0]) == len(b) and np.allclose(ref, sub, rtol=0, atol=rtol * (1 + np.abs(ref).max())):
                    g.append(b)
                    break
            else:
                groups.append([b])
        return groups

    def mode_loop(self, block: tuple[int, ...]) -> ClosedLoop:
        """xi_k' = (I (x) A) xi_k + (S_kk (x) G) xi_k(t - tau): 3 states (real mu) or 6 (a pair)."""
        k = len(block)
        Ad = np.kron(self.S[np.ix_(block, block)], self.G)
        return ClosedLoop(np.kron(np.eye(k), self.A), (DelayTerm(Ad, "leader", ()),),
                          np.zeros((k * self.m, 1)), "single")

    def scaled_loop(self, eps: float) -> ClosedLoop:
        """System (2): the whole platoon in the modal coordinates, couplings scaled by eps."""
        level = np.zeros(self.S.shape[0])
        for b, idx in enumerate(self.blocks):
            level[list(idx)] = b
        scale = np.power(eps, level[None, :] - level[:, None], where=np.triu(np.ones_like(self.S)) > 0,
                         out=np.zeros_like(self.S))
        S_eps = self.S * scale  # (D^-1 S D)_ij = S_ij eps^(b_j - b_i), i <= j
        N = self.S.shape[0]
        return ClosedLoop(np.kron(np.eye(N), self.A), (DelayTerm(np.kron(S_eps, self.G), "leader", ()),),
                          np.zeros((N * self.m, 1)), "single")


def _split(S: np.ndarray) -> tuple[tuple[int, ...], ...]:
    blocks, i, n = [], 0, S.shape[0]
    while i < n:
        if i + 1 < n and S[i + 1, i] != 0.0:
            blocks.append((i, i + 1))
            i += 2
        else:
            blocks.append((i,))
            i += 1
    return tuple(blocks)


def _schur(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    N = M.shape[0]
    if not np.any(np.tril(M, -1)):
        return np.eye(N), M.copy(), "triangular"
    if not np.any(np.triu(M, 1)):  # lower triangular: reversing the order makes it upper, exactly
        J = np.eye(N)[::-1]
        return J, J @ M @ J, "triangular"
    if np.array_equal(M, M.T):
        values, vectors = np.linalg.eigh(M)
        return vectors, np.diag(values), "symmetric"
    S, U = schur(M, output="real")
    return U, S, "real schur"


def modal_form(loop: ClosedLoop, m: int = 3, rtol: float = 1e-12) -> ModalForm | None:
    """The form (1) of a loop with one delay term, or None when the vehicles or gains differ."""
    if len(loop.terms) != 1 or loop.size % m:
        return None
    N = loop.size // m
    A = loop.A0[:m, :m]
    if not np.allclose(loop.A0, np.kron(np.eye(N), A), rtol=0, atol=rtol * (1 + np.abs(A).max())):
        return None
    Ad = loop.terms[0].matrix
    blocks = Ad.reshape(N, m, N, m).transpose(0, 2, 1, 3)  # (N, N, m, m)
    norms = np.linalg.norm(blocks, axis=(2, 3))
    if not norms.any():
        return None
    diagonal = [i for i in range(N) if norms[i, i] > 0]
    if diagonal:  # G = minus the first delayed self-coupling: M = -H for the consensus protocol
        G = -blocks[diagonal[0], diagonal[0]]
    else:
        i, j = np.unravel_index(np.argmax(norms), norms.shape)
        G = blocks[i, j].copy()
    M = np.einsum("ijab,ab->ij", blocks, G) / np.sum(G * G)
    if not np.allclose(blocks, M[:, :, None, None] * G, rtol=0, atol=rtol * (1 + np.abs(Ad).max())):
        return None
    M = np.where(np.abs(M) < 1e-14, 0.0, M)
    U, S, method = _schur(M)
    return ModalForm(A, G, M, U, S, _split(S), method)


def shared_modal_form(loops: list[ClosedLoop]) -> list[ModalForm] | None:
    """Modal forms of several loops (gain-box vertices) with one coupling matrix M, else None."""
    forms = [modal_form(lp) for lp in loops]
    if any(f is None for f in forms) or any(not np.array_equal(f.M, forms[0].M) for f in forms):
        return None
    first = forms[0]
    return [ModalForm(f.A, f.G, f.M, first.U, first.S, first.blocks, first.method) for f in forms]
