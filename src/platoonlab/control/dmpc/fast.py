"""Fast solver of the DMPC follower problem of Yan et al. 2020, Problem 1 (21)-(22).

Same problem as :class:`~platoonlab.control.dmpc.problem.FollowerProblem` (the cvxpy
reference, which the tests compare against), solved in three stages:

1. **Condensed QP** (eqs. (21b), (22), (21e)). The dynamics (21b) are eliminated,
   x = Phi x(0) + Gamma u, with x(0) = x_i(k). The cost (22) is then
   0.5 u^T H u + f^T u + const with the Hessian

       H = 2 (Gamma^T W Gamma + R I),
       W = blkdiag_p(Q + M + sum_j a_ij N, ..., P)  (p = 0..N-1, then the terminal P),

   computed once in ``__init__``; the linear term f is affine in the data
   (x(0), x_des, u_des, x^a_i, x^a_j, the offsets d_ij), f = F z + f_0, with F and f_0
   precomputed, so a solve costs one (N x |z|) product. The constraints (21e) -- bounds on
   u, on v and a at p = 1..N, and on a(p) - a(p-1) (the jerk bound, times T unless per
   step) -- become C u in [l - C_x x(0), h - C_x x(0)] with C, C_x fixed. The QP is solved
   by DAQP (dual active set) through one persistent ``daqp.Model`` per follower: each
   solve only updates f and the bounds, and DAQP starts from the previous active set
   (warm start).

2. **Terminal set (21f), exactly.** If the QP solution already satisfies
   ||x(N) - x_des(N)||_P <= eps (often: the terminal cost of (22) pulls x(N) there), it
   is the solution of Problem 1. Otherwise the constraint is active at the optimum and,
   Problem 1 being a convex QCQP with a single quadratic constraint and Slater's
   condition holding, by the KKT conditions its solution is the minimizer of the QP whose
   terminal weight is (1 + mu) P, for the multiplier mu > 0 at which
   ||x(N) - x_des(N)||_P = eps. The map mu -> ||e_N(mu)||_P is continuous and
   nonincreasing. For a fixed active set of the linear constraints, raising the weight is
   a rank-3 change of the KKT matrix, so (Woodbury) y = L^T e_N moves as
   y(mu + d) = (I + 2 d T_mu)^-1 y(mu) with a 3 x 3 matrix T_mu obtained from the
   precomputed H^-1 and the active rows; the scalar equation ||y(mu + d)|| = eps is solved
   by Newton on 1/||y|| - 1/eps (as for the trust-region secular equation). The QP is then
   re-solved at the new mu (a second persistent DAQP model, which takes H + mu H_P); if the
   active set did not change, ||e_N||_P = eps and this is the solution, else the step is
   repeated from there. A bracket on mu (secant / bisection steps) safeguards the
   iteration. Stopping rule: | ||e_N||_P - eps | <= ``terminal_rtol`` eps.

3. **Fallback: SOCP with Clarabel.** If that iteration does not converge, or no mu up to
   ``mu_max`` reaches the terminal set (the terminal set may not be reachable within the
   linear constraints), the problem is solved as an SOCP by Clarabel's direct API (the
   condensed QP with the second-order cone ||L^T e_N|| <= eps, L = chol(P)), built once
   on first use; later calls update only q and b. Clarabel's status decides
   infeasibility.

After each ``solve`` the attributes ``solver`` ("daqp", "daqp+mu" or "clarabel"),
``status`` ("optimal", "infeasible" or a solver failure), ``iterations`` (QP iterations
summed over the stages, or Clarabel's), ``solve_time`` (wall time of the call [s]),
``mu`` (the terminal multiplier, 0 if inactive) and ``terminal_active`` describe it;
``counts`` accumulates the outcomes; ``tolerances`` records the settings used.
On an infeasible or failed solve ``solve`` returns None (the caller falls back).
``warm_start = False`` sets DAQP up afresh at every solve (no dependence on earlier solves).
"""

from __future__ import annotations

import time
from collections import Counter

import numpy as np

from .problem import Bounds

_DAQP_INF = 1e30
_DAQP_STATUS = {1: "optimal", 2: "optimal", -1: "infeasible", -2: "cycling", -3: "unbounded",
                -4: "iteration_limit", -5: "nonconvex", -6: "overdetermined_start"}


class FastFollowerProblem:
    """Drop-in replacement of ``FollowerProblem`` (same constructor and ``solve``)."""

    terminal_rtol = 1e-9  # relative accuracy of ||e_N||_P = eps when the terminal set is active
    # False: every solve starts DAQP afresh, so its result depends on its data only (the
    # platoon controller's runs must not depend on which problems a solver saw before).
    warm_start = True
    mu_max = 1e8
    max_secant = 40

    def __init__(self, A, B, P, T: float, N: int, Q, R: float, M, Nw, weights: list[float], offsets: list,
                 bounds: Bounds, eps: float, jerk_per_step: bool = False):
        import daqp

        A, B, P = np.asarray(A, float), np.asarray(B, float).reshape(3, 1), np.asarray(P, float)
        Q, M, Nw = np.asarray(Q, float), np.asarray(M, float), np.asarray(Nw, float)
        self.N, self.eps, self.P = N, float(eps), P
        n1 = N + 1
        # Prediction x(p) = A^p x0 + sum_{q<p} A^(p-1-q) B u(q), stored component-major:
        # row c * (N+1) + p of Phi/Gamma is component c of x(p) (so X.reshape(3, N+1) is x).
        phi = np.zeros((n1, 3, 3))
        gam = np.zeros((n1, 3, N))
        phi[0] = np.eye(3)
        for p in range(N):
            phi[p + 1] = A @ phi[p]
            gam[p + 1] = A @ gam[p]
            gam[p + 1, :, p] = B[:, 0]
        Phi = phi.transpose(1, 0, 2).reshape(3 * n1, 3)
        Gamma = gam.transpose(1, 0, 2).reshape(3 * n1, N)
        self._Phi, self._Gamma = Phi, Gamma
        stage = np.diag(np.r_[np.ones(N), 0.0])  # p = 0..N-1 (p = 0 is a constant)
        last = np.zeros((n1, n1))
        last[N, N] = 1.0
        WQ, WM, WN, WP = np.kron(Q, stage), np.kron(M, stage), np.kron(Nw, stage), np.kron(P, last)
        wsum = float(np.sum(weights))
        W = WQ + WM + wsum * WN + WP
        GtW = Gamma.T @ W
        self.H = 2.0 * (GtW @ Gamma + R * np.eye(N))
        self.H = (self.H + self.H.T) / 2
        # f = F z + f0, z = [x0, x_des, u_des, x_own, x_nb_1, ...] (each (3, N+1) ravelled C-order).
        blocks = [2.0 * GtW @ Phi, -2.0 * Gamma.T @ (WQ + WP), -2.0 * R * np.eye(N), -2.0 * Gamma.T @ WM]
        GtWN = -2.0 * Gamma.T @ WN
        f0 = np.zeros(N)
        for w, d in zip(weights, offsets):
            blocks.append(w * GtWN)
            f0 += w * GtWN @ np.repeat(np.asarray(d, float), n1)  # d_ij at every p (component-major)
        self._F = np.ascontiguousarray(np.hstack(blocks))
        self._f0 = f0
        self._n_nb = len(weights)
        # Linear constraints (21e): v(p), a(p) for p = 1..N and a(p) - a(p-1).
        iv = 1 * n1 + np.arange(1, n1)
        ia = 2 * n1 + np.arange(1, n1)
        C = np.vstack([Gamma[iv], Gamma[ia], Gamma[ia] - Gamma[ia - 1]])
        Cx = np.vstack([Phi[iv], Phi[ia], Phi[ia] - Phi[ia - 1]])
        js = 1.0 if jerk_per_step else T
        ones = np.ones(N)
        hi = np.r_[bounds.u[1] * ones, bounds.v[1] * ones, bounds.a[1] * ones, bounds.jerk[1] * js * ones]
        lo = np.r_[bounds.u[0] * ones, bounds.v[0] * ones, bounds.a[0] * ones, bounds.jerk[0] * js * ones]
        self._C = np.ascontiguousarray(C)
        self._Cx = np.vstack([np.zeros((N, 3)), Cx])  # simple bounds on u first (DAQP convention)
        self._hi, self._lo = np.clip(hi, -_DAQP_INF, _DAQP_INF), np.clip(lo, -_DAQP_INF, _DAQP_INF)
        # Terminal error e_N = G u + Phi_N x0 - x_des(N).
        iN = np.arange(3) * n1 + N
        self._G, self._PhiN = np.ascontiguousarray(Gamma[iN]), np.ascontiguousarray(Phi[iN])
        self._GtP2 = 2.0 * self._G.T @ P  # d f / d mu = GtP2 @ c
        self._Hp = 2.0 * self._G.T @ P @ self._G  # d H / d mu
        self.L = np.linalg.cholesky(P)
        self._GtL = self._G.T @ self.L
        self._Aall = np.vstack([np.eye(N), self._C])  # rows of DAQP's constraints (bounds first)
        Hinv = np.linalg.inv(self.H)
        Y0 = Hinv @ self._Aall.T
        self._Gm = self._Aall @ Y0  # A H^-1 A^T
        self._Z0 = self._GtL.T @ Y0  # L^T G H^-1 A^T
        self._T00 = self._GtL.T @ Hinv @ self._GtL  # L^T G H^-1 G^T L
        self._T00_eig = np.linalg.eigh(self._T00)  # most multiplier steps have no active row: reused

        self._daqp = daqp
        # Two persistent DAQP models: "qp" keeps H, "mu" takes H + mu H_P. None: (re)set up next.
        self._models = {"qp": None, "mu": None}
        self._clarabel = None  # SOCP fallback, built on first use
        self.tolerances = {"daqp": dict(daqp.Model().settings), "terminal_rtol": self.terminal_rtol,
                           "mu_max": self.mu_max, "clarabel": None}
        self.solver = None
        self.status = None
        self.iterations = 0
        self.solve_time = float("nan")
        self.mu = 0.0
        self.terminal_active = False
        self.counts: Counter = Counter()

    def _daqp_solve(self, which, H, f, bu, bl):
        """One solve on a persistent model: update the data (warm start from the previous
        active set), or set the model up afresh (first use, or after a failed update: DAQP
        rejects an update whose bounds it finds infeasible and would keep the old solution)."""
        model = self._models[which] if self.warm_start else None
        if model is not None:
            flag = model.update(f=f, bupper=bu, blower=bl) if H is None else model.update(H=H, f=f, bupper=bu,
                                                                                          blower=bl)
            if flag < 0:
                model = None
        if model is None:
            model = self._daqp.Model()
            flag, _ = model.setup(self.H if H is None else H, f, self._C, bu, bl)
            if flag < 0:
                self._models[which] = None
                return None, flag, {"iterations": 0}
            self._models[which] = model
        u, _, flag, info = model.solve()
        return u, flag, info

    # -- the three stages ---------------------------------------------------------------
    def _terminal_radius(self, u, c):
        e = self._G @ u + c
        return float(np.sqrt(e @ self.P @ e)), e

    def _secular_step(self, mu, lam, y):
        """Exact multiplier change for the current active set (None if degenerate).

        With the active rows A_S held as equalities, raising the terminal weight by d mu
        gives y(d mu) = (I + 2 d mu T_mu)^-1 y, y = L^T e_N, T_mu = L^T G K_mu^-1 G^T L and
        K_mu the KKT matrix [[H + mu H_P, A_S^T], [A_S, 0]] (Woodbury: the weight is a
        rank-3 change), and T_mu = T_0 (I + 2 mu T_0)^-1 with T_0 from the precomputed
        H^-1 (Schur complement on the active rows). Solve ||y(d mu)|| = eps for d mu by
        Newton on 1/||y|| - 1/eps in the eigenbasis of T_0 (concave, increasing: no overshoot).
        """
        act = np.flatnonzero(lam)
        if act.size >= self.N:
            return None
        if act.size:
            Zs = self._Z0[:, act]
            try:
                T0 = self._T00 - Zs @ np.linalg.solve(self._Gm[np.ix_(act, act)], Zs.T)
            except np.linalg.LinAlgError:
                return None
            w, V = np.linalg.eigh(T0)
        else:
            w, V = self._T00_eig
        w = np.maximum(w, 0.0)
        w = w / (1.0 + 2.0 * mu * w)
        z2 = (V.T @ y) ** 2
        w0, w1, w2 = (float(v) for v in w)
        q0, q1, q2 = (float(v) for v in z2)
        inv_eps = 1.0 / self.eps
        lower = -0.5 / w2 if w2 > 0 else -np.inf  # keep 1 + 2 d w_i > 0
        d = 0.0
        for _ in range(30):
            a0, a1, a2 = 1.0 + 2 * d * w0, 1.0 + 2 * d * w1, 1.0 + 2 * d * w2
            ssum = q0 / (a0 * a0) + q1 / (a1 * a1) + q2 / (a2 * a2)
            h = ssum ** -0.5 - inv_eps
            dh = 2.0 * ssum ** -1.5 * (w0 * q0 / a0 ** 3 + w1 * q1 / a1 ** 3 + w2 * q2 / a2 ** 3)
            if dh <= 0:
                return None
            step = h / dh
            d_new = d - step
            if d_new <= lower:
                d_new = 0.5 * (d + lower)
            if abs(d_new - d) <= 1e-13 * max(1.0, abs(d)):
                return d_new
            if d_new > self.mu_max:
                return None  # ||y|| stays above eps for this active set
            d = d_new
        return d

    def _solve_mu(self, f, bu, bl, c, u, r, lam):
        """The multiplier mu of the terminal constraint; returns (u, mu, iterations) or None.

        Each iteration proposes the exact mu for the current active set (``_secular_step``)
        and re-solves the QP there; a bracket [mu_lo, mu_hi] with r(mu_lo) > eps >= r(mu_hi)
        safeguards it (secant/bisection steps when the proposal leaves the bracket).
        """
        eps = self.eps
        fp = self._GtP2 @ c
        mu = 0.0
        mu_lo, psi_lo = 0.0, 1.0 / r - 1.0 / eps
        mu_hi = psi_hi = None
        its = 0
        for _ in range(self.max_secant):
            y = self.L.T @ (self._G @ u + c)
            d = self._secular_step(mu, lam, y)
            nxt = np.nan if d is None else mu + d
            if not (np.isfinite(nxt) and mu_lo < nxt and (mu_hi is None or nxt < mu_hi)):
                if mu_hi is None:
                    nxt = 10.0 * max(mu_lo, 1.0)
                else:
                    nxt = mu_lo - psi_lo * (mu_hi - mu_lo) / (psi_hi - psi_lo)
                    if not mu_lo < nxt < mu_hi:
                        nxt = 0.5 * (mu_lo + mu_hi)
            mu = min(nxt, self.mu_max)
            u, flag, info = self._daqp_solve("mu", self.H + mu * self._Hp, f + mu * fp, bu, bl)
            its += info["iterations"]
            if flag < 1:
                return None
            lam = info["lam"]
            r, _ = self._terminal_radius(u, c)
            if abs(r - eps) <= self.terminal_rtol * eps:
                return u, mu, its
            psi = 1.0 / r - 1.0 / eps
            if psi < 0:
                mu_lo, psi_lo = mu, psi
                if mu >= self.mu_max:
                    return None  # the terminal set looks unreachable: let the SOCP decide
            else:
                mu_hi, psi_hi = mu, psi
        return None

    def _solve_socp(self, f, bu, bl, c):
        import clarabel
        import scipy.sparse as sp

        N = self.N
        ident = np.eye(N)
        Cfull = np.vstack([ident, self._C])
        fin_hi, fin_lo = bu < _DAQP_INF, bl > -_DAQP_INF
        b = np.r_[bu[fin_hi], -bl[fin_lo], self.eps, self.L.T @ c]
        if self._clarabel is None:
            Amat = np.vstack([Cfull[fin_hi], -Cfull[fin_lo], np.zeros((1, N)), -self.L.T @ self._G])
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            cones = [clarabel.NonnegativeConeT(int(fin_hi.sum() + fin_lo.sum())), clarabel.SecondOrderConeT(4)]
            solver = clarabel.DefaultSolver(sp.triu(sp.csc_matrix(self.H)).tocsc(), f.copy(),
                                            sp.csc_matrix(Amat), b, cones, settings)
            self._clarabel = solver
            self.tolerances["clarabel"] = {"tol_gap_abs": settings.tol_gap_abs, "tol_gap_rel": settings.tol_gap_rel,
                                           "tol_feas": settings.tol_feas}
        else:
            self._clarabel.update(q=f, b=b)
        sol = self._clarabel.solve()
        status = str(sol.status)
        return (np.asarray(sol.x) if status in ("Solved", "AlmostSolved") else None), status, sol.iterations

    # -- public ---------------------------------------------------------------------------
    def solve(self, x0, x_des, u_des, x_own, x_neighbours, solver: str | None = None):
        """Return (u (N,), x (3, N+1)) or None if the solve failed (infeasible, error).

        ``solver`` is accepted for signature compatibility with ``FollowerProblem`` and ignored.
        """
        start = time.perf_counter()
        x0 = np.asarray(x0, float)
        x_des = np.asarray(x_des, float)
        parts = [x0, x_des.ravel(), np.asarray(u_des, float).ravel(), np.asarray(x_own, float).ravel()]
        parts += [np.asarray(v, float).ravel() for v in x_neighbours]
        f = self._F @ np.concatenate(parts) + self._f0
        shift = self._Cx @ x0
        bu, bl = self._hi - shift, self._lo - shift
        u, flag, info = self._daqp_solve("qp", None, f, bu, bl)
        self.iterations = info["iterations"]
        self.mu, self.terminal_active = 0.0, False
        self.solver = "daqp"
        if flag < 1:
            return self._finish(start, _DAQP_STATUS.get(flag, f"daqp_{flag}"), None)
        c = self._PhiN @ x0 - x_des[:, self.N]
        r, _ = self._terminal_radius(u, c)
        if r > self.eps * (1.0 + self.terminal_rtol):
            self.terminal_active = True
            out = self._solve_mu(f, bu, bl, c, u, r, info["lam"])
            if out is not None:
                u, self.mu, its = out
                self.iterations += its
                self.solver = "daqp+mu"
            else:
                self.solver = "clarabel"
                u, status, its = self._solve_socp(f, bu, bl, c)
                self.iterations += its
                if u is None:
                    return self._finish(start, "infeasible" if "Infeasible" in status else status, None)
        x = (self._Phi @ x0 + self._Gamma @ u).reshape(3, self.N + 1)
        return self._finish(start, "optimal", (u, x))

    def _finish(self, start, status, result):
        self.status = status
        self.counts[(self.solver, status)] += 1
        self.solve_time = time.perf_counter() - start
        return result
