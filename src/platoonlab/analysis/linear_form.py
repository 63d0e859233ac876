"""The linear form of a predecessor-following law: what `platoonlab tune` analyses (docs/tune.md).

Around an equilibrium (every vehicle at the leader's constant speed, at its desired gap),
follower i's command is, in deviations (dx, dv, da) from that equilibrium,

    u_i = o_i . X_i(t) + o~_i . X_i(t - tau) + f_i . X_{i-1}(t) + f~_i . X_{i-1}(t - tau)
          + c_i u_{i-1}(t - tau) + l~_i . X_0(t - tau) + c^l_i u_0(t - tau)            (1)

with X = (dx, dv, da): o (own_now) what the vehicle measures of itself now, o~
(own_delayed) its own state at the time its neighbours' beacons were generated (the seed's
r_i(t - tau_ij)), f (front_now) what the radar measures of the predecessor now, f~
(front_delayed) and c (front_command) what the predecessor's beacon carries, delayed by
the network's tau; l~ (leader_delayed) and c^l (leader_command) the leader's beacon for
followers 2.. (vehicle 1's predecessor *is* the leader: its leader link is its front link,
and its l~, c^l are zero). With the plant T_i a' + a = u (U = s^2 (T_i s + 1) X) and
z = e^{-s tau}, polynomials in s written p(s) = p_0 + p_1 s + p_2 s^2 for a triple p,

    d_i(s, z) X_i = n_i(s, z) X_{i-1} + m_i(s, z) X_0,                               (2)
    d_i = s^2 (T_i s + 1) - o_i(s) - z o~_i(s),
    n_i = f_i(s) + z (f~_i(s) + c_i s^2 (T_{i-1} s + 1)),
    m_i = z (l~_i(s) + c^l_i s^2 (T_0 s + 1)).

A law with a first-order state of its own, h_i u' + u = (right side of (1)) (PLOEG),
multiplies the plant by (h_i s + 1): d_i = (h_i s + 1) s^2 (T_i s + 1) - o_i(s) - z o~_i(s),
``filter_lag`` h_i (zero: no state, the laws above).

A law that predicts a neighbour over its beacon's age (PLEXE's CONSENSUS: x_j + (age + dt) v_j)
has coefficients that depend on the delay itself: ``front_age`` g_i and ``leader_age`` g^l_i
are multiplied by tau, f~_i -> f~_i + tau g_i and l~_i -> l~_i + tau g^l_i in (1) and (2):

    n_i(s, z; tau) = f_i(s) + z (f~_i(s) + tau g_i(s) + c_i s^2 (T_{i-1} s + 1)),      (2a)
    m_i(s, z; tau) = z (l~_i(s) + tau g^l_i(s) + c^l_i s^2 (T_0 s + 1)).

Only beacons of other vehicles are predicted, so d_i, hence internal stability and the exact
margin (3) of analysis/cascade.py, do not depend on them; string stability and the responses
are evaluated with the coefficients at the delay asked (``polynomials(i, tau)``).

Every follower reads itself, its predecessor and the leader only, so the platoon is a
cascade: its characteristic function is prod_i d_i(s, e^{-s tau}) (internal stability:
every d_i), and G_i = n_i / d_i is the transfer from the predecessor's motion to the
follower's, the leader's held. Where followers i and i-1 obey the same law (i >= 2 in P-F,
i >= 3 in L-P-F, whose vehicle 1 has the leader link alone) it is exactly the spacing-error
propagation E_i / E_{i-1} (subtract vehicle i-1's copy of (2): the leader's terms cancel).
sup |G_i| <= 1 for every i >= 2 is the string-stability criterion of docs/tune.md; vehicle
1's error is driven by the leader alone (tracking, objectives.py, not propagation).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.polynomial import Polynomial

from ..core.errors import InputError


@dataclass(frozen=True)
class LinearForm:
    """Coefficients of (1) per vehicle, leader first (its row is ignored): (N, 3) arrays on
    (position [1/s^2], speed [1/s], acceleration [-]) and (N,) on the command [-]."""

    lag: np.ndarray  # (N,) engine lags T_i [s]
    own_now: np.ndarray
    own_delayed: np.ndarray
    front_now: np.ndarray
    front_delayed: np.ndarray
    front_command: np.ndarray
    leader_delayed: np.ndarray
    leader_command: np.ndarray
    filter_lag: np.ndarray | None = None  # (N,) h_i of a law with a state, h u' + u = (1): PLOEG
    front_age: np.ndarray | None = None  # (N, 3) g_i of (2a), times the beacon's age tau [s]: CONSENSUS
    # (N,) [s] the desired gap's speed coefficient, the spacing error's deviation being
    # d(gap) - headway_i dv_i (ACC, PLOEG: h_i; CONSENSUS: h_{i-1}); None: a constant spacing
    headway: np.ndarray | None = None
    leader_age: np.ndarray | None = None  # (N, 3) g^l_i of (2a)

    @classmethod
    def zeros(cls, lag) -> "LinearForm":
        lag = np.asarray(lag, dtype=float)
        n = lag.size
        return cls(lag, *(np.zeros((n, 3)) for _ in range(4)), np.zeros(n), np.zeros((n, 3)), np.zeros(n))

    @property
    def n(self) -> int:
        return int(self.lag.size)

    @property
    def age_dependent(self) -> bool:
        """Whether n_i, m_i depend on the delay through (2a)."""
        return any(a is not None and np.any(a) for a in (self.front_age, self.leader_age))

    def polynomials(self, i: int, tau: float = 0.0) -> tuple[Polynomial, Polynomial, Polynomial, Polynomial]:
        """(d0, d1, n0, n1) of follower i at the delay tau [s]: d_i = d0 + z d1, n_i = n0 + z n1,
        eq. (2), (2a) (tau matters only to an age-dependent form)."""
        def poly(c):
            return Polynomial(np.asarray(c, dtype=float))

        plant_i = Polynomial([0.0, 0.0, 1.0, self.lag[i]])
        if self.filter_lag is not None:
            plant_i = plant_i * Polynomial([1.0, float(self.filter_lag[i])])
        plant_front = Polynomial([0.0, 0.0, 1.0, self.lag[i - 1]])
        d0 = plant_i - poly(self.own_now[i])
        d1 = -poly(self.own_delayed[i])
        n0 = poly(self.front_now[i])
        front = np.asarray(self.front_delayed[i], dtype=float)
        if self.front_age is not None:
            front = front + tau * self.front_age[i]
        n1 = poly(front) + self.front_command[i] * plant_front
        return d0, d1, n0, n1

    def leader_polynomial(self, i: int, tau: float = 0.0) -> Polynomial:
        """m_i / z of (2), (2a) at the delay tau: the leader's beacon terms of follower i (zero for vehicle 1)."""
        plant_leader = Polynomial([0.0, 0.0, 1.0, self.lag[0]])
        leader = np.asarray(self.leader_delayed[i], dtype=float)
        if self.leader_age is not None:
            leader = leader + tau * self.leader_age[i]
        return Polynomial(leader) + self.leader_command[i] * plant_leader

    def responses(self, s: np.ndarray, tau: float) -> np.ndarray:
        """X_i / X_0 of every vehicle at the points s, (N, S) (row 0: ones), from (2) in turn."""
        z = np.exp(-s * tau)
        out = np.ones((self.n, s.size), dtype=complex)
        group_of = {i: k for k, g in enumerate(self.distinct_followers()) for i in g}
        terms: dict[int, tuple] = {}
        for i in range(1, self.n):
            k = group_of[i]
            if k not in terms:  # identical followers: their polynomials evaluated once
                d0, d1, n0, n1 = self.polynomials(i, tau)
                m = z * self.leader_polynomial(i, tau)(s) if i > 1 else np.zeros_like(s)
                terms[k] = ((n0(s) + z * n1(s)), m, 1.0 / (d0(s) + z * d1(s)))
            n, m, inv_d = terms[k]
            out[i] = (n * out[i - 1] + m) * inv_d
        return out

    def distinct_followers(self, first: int = 1) -> list[list[int]]:
        """Followers first.. grouped by identical (lag, coefficients, predecessor's lag): one
        analysis per group."""
        groups: dict[tuple, list[int]] = {}
        for i in range(first, self.n):
            key = (self.lag[i], self.lag[i - 1], self.own_now[i].tobytes(), self.own_delayed[i].tobytes(),
                   self.front_now[i].tobytes(), self.front_delayed[i].tobytes(), float(self.front_command[i]),
                   self.leader_delayed[i].tobytes(), float(self.leader_command[i]),
                   None if self.filter_lag is None else float(self.filter_lag[i]),
                   None if self.front_age is None else self.front_age[i].tobytes(),
                   None if self.leader_age is None else self.leader_age[i].tobytes())
            groups.setdefault(key, []).append(i)
        return list(groups.values())


def require_cascade(links, field: str = "topology.type") -> None:
    """(1) covers laws reading the predecessor and the leader only (P-F, L-P-F)."""
    for i, j in zip(links.receiver, links.sender):
        if i != 0 and j not in (0, i - 1):
            raise InputError(f"the linear form covers predecessor and leader links only (P-F, L-P-F); this "
                             f"topology has the link {int(i)} <- {int(j)}", field=field)


def consensus_form(links, lag, gains) -> LinearForm:
    """The seed's protocol at fixed gains (analysis/closed_loop.py, eq. (1) there): link i <- j
    adds -alpha_ij p(s) (X_i - X_j) at t - tau, p = rho + beta s + gamma s^2, both ends delayed.

    gains: (3,) for every link, or (E, 3) per link."""
    require_cascade(links)
    gains = np.broadcast_to(np.asarray(gains, dtype=float), (links.size, 3))
    form = LinearForm.zeros(lag)
    for e, (i, j, w) in enumerate(zip(links.receiver, links.sender, links.weight)):
        if i == 0:
            continue
        form.own_delayed[i] -= w * gains[e]
        if j == i - 1:
            form.front_delayed[i] += w * gains[e]
        else:  # j == 0, i >= 2
            form.leader_delayed[i] += w * gains[e]
    return form


def cacc_form(links, lag, c1, xi, omega_n, commanded) -> LinearForm:
    """PATH CACC (control/plexe.py, Rajamani eq. 7.39): u = a1 a_p + a2 a_l + a3 (v - v_p) +
    a4 (v - v_l) + a5 (s - gap), the gap from the radar (now), v_p, a_p, v_l, a_l from beacons.
    Per vehicle arrays (N,) of C1, xi, omega_n; ``commanded`` (N,) bool: a_p is the
    predecessor's command (``use_controller_acceleration``), else its actual acceleration."""
    require_cascade(links)
    c1, xi, wn = (np.broadcast_to(np.asarray(x, dtype=float), (links.n,)) for x in (c1, xi, omega_n))
    commanded = np.broadcast_to(np.asarray(commanded, dtype=bool), (links.n,))
    root = np.sqrt(xi * xi - 1.0)
    a1, a2 = 1.0 - c1, c1
    a3 = -(2.0 * xi - c1 * (xi + root)) * wn
    a4 = -(xi + root) * wn * c1
    a5 = -wn * wn
    form = LinearForm.zeros(lag)
    for i in range(1, links.n):
        form.own_now[i] = [a5[i], a3[i] + a4[i], 0.0]  # s - gap = dx_i - dx_{i-1}
        form.front_now[i] = [-a5[i], 0.0, 0.0]
        # predecessor's beacon: a1 a_p - a3 v_p; the leader's (a2 a_l - a4 v_l) is vehicle 1's front
        ahead = a1[i] + (a2[i] if i == 1 else 0.0)
        speed = -a3[i] - (a4[i] if i == 1 else 0.0)
        form.front_delayed[i] = [0.0, speed, 0.0 if commanded[i] else ahead]
        form.front_command[i] = ahead if commanded[i] else 0.0
        if i > 1:
            form.leader_delayed[i] = [0.0, -a4[i], 0.0 if commanded[i] else a2[i]]
            form.leader_command[i] = a2[i] if commanded[i] else 0.0
    return form


def flatbed_form(links, lag, ka, kv, kp, h) -> LinearForm:
    """FLATBED (control/plexe.py): u = -k_a a + k_v (v_p - v) + k_p (gap - d - h (v - v_l)),
    the gap from the radar, v_p and v_l from beacons."""
    require_cascade(links)
    ka, kv, kp, h = (np.broadcast_to(np.asarray(x, dtype=float), (links.n,)) for x in (ka, kv, kp, h))
    form = LinearForm.zeros(lag)
    for i in range(1, links.n):
        form.own_now[i] = [-kp[i], -kv[i] - kp[i] * h[i], -ka[i]]
        form.front_now[i] = [kp[i], 0.0, 0.0]
        form.front_delayed[i] = [0.0, kv[i] + (kp[i] * h[i] if i == 1 else 0.0), 0.0]
        if i > 1:
            form.leader_delayed[i] = [0.0, kp[i] * h[i], 0.0]
    return form


def acc_form(links, lag, h, lam) -> LinearForm:
    """ACC (control/plexe.py, Rajamani eq. 6.18) where the gap law applies: u = -(1/h) (v - v_p +
    lambda (-gap + h v + 2)), the gap and v_p from the radar (now: no delayed term). Not covered:
    the cruise-control override (u_cc when it is smaller, or beyond the radar's 250 m), a min."""
    h, lam = (np.broadcast_to(np.asarray(x, dtype=float), (links.n,)) for x in (h, lam))
    form = replace(LinearForm.zeros(lag), headway=np.array(h, dtype=float))
    for i in range(1, links.n):
        form.own_now[i] = [-lam[i] / h[i], -1.0 / h[i] - lam[i], 0.0]  # gap = dx_{i-1} - dx_i
        form.front_now[i] = [lam[i] / h[i], 1.0 / h[i], 0.0]
    return form


def ploeg_form(links, lag, h, kp, kd, commanded) -> LinearForm:
    """PLOEG (control/plexe.py; Ploeg et al. 2011): h u' + u = k_p (gap - 2 - h v) + k_d (v_p - v - h a)
    + a_p, the gap and v_p from the radar, a_p from the predecessor's beacon (its command when
    ``commanded``). Its state u enters as (h s + 1) on the plant (``filter_lag``). The engine
    integrates u' over each step (u_k = u_{k-1} + dt u'): the continuous law as dt -> 0."""
    require_cascade(links)
    h, kp, kd = (np.broadcast_to(np.asarray(x, dtype=float), (links.n,)) for x in (h, kp, kd))
    commanded = np.broadcast_to(np.asarray(commanded, dtype=bool), (links.n,))
    form = replace(LinearForm.zeros(lag), filter_lag=np.array(h, dtype=float), headway=np.array(h, dtype=float))
    for i in range(1, links.n):
        form.own_now[i] = [-kp[i], -kp[i] * h[i] - kd[i], -kd[i] * h[i]]
        form.front_now[i] = [kp[i], kd[i], 0.0]
        form.front_delayed[i] = [0.0, 0.0, 0.0 if commanded[i] else 1.0]
        form.front_command[i] = 1.0 if commanded[i] else 0.0
    return form


def plexe_consensus_form(links, lag, b, h, k_first, k_leader, k_neighbour, dt) -> LinearForm:
    """PLEXE's CONSENSUS (Santini et al., IEEE TVT 2017; control/plexe.py, its SUMO form):

        u_i = 1e-3 [ -b_i (v_i - v_0) - (1/deg_i) sum_j K_ij L_ij (d_ij + sgn(j - i) |P_i - P_j|) ],
        P_i = x_i + dt v_i (now),   P_j = x_j + (age_ij + dt) v_j (its beacon, age_ij old),
        d_ij = sum_{k=j..i-1} (h_k v_0 + L_k + s0),  v_0 the reference's speed (the leader's beacon,
        without a leader link the predecessor's).

    With the ordering kept, sgn(j - i) |P_i - P_j| = P_i - P_j for j ahead and behind alike, so in
    deviations at a constant delay tau (age = tau), per link i <- j (w = 1e-3 K_ij L_ij / deg_i):

        du_i = 1e-3 [ -b_i dv_i + b_i dv_0(t - tau) ] - sum_j w [ dx_i + dt dv_i - dx_j(t - tau)
               - (tau + dt) dv_j(t - tau) + (sum_{k=j..i-1} h_k) dv_0(t - tau) ],

    the tau dv_j(t - tau) term being (2a)'s g (the prediction over the beacon's age). K: k_first
    on vehicle 1's leader link, k_leader on the other leader links, k_neighbour between followers
    (SUMO's units, x 1000). Arrays (N,) per vehicle; dt [s] the controller's step."""
    require_cascade(links)
    b, h, k_first, k_leader, k_neighbour = (np.broadcast_to(np.asarray(x, dtype=float), (links.n,))
                                            for x in (b, h, k_first, k_leader, k_neighbour))
    form = replace(LinearForm.zeros(lag), front_age=np.zeros((links.n, 3)), leader_age=np.zeros((links.n, 3)),
                   headway=np.concatenate([[0.0], h[:-1]]))  # the steady gap s0 + h_{i-1} v
    degree = np.bincount(links.receiver, weights=links.weight, minlength=links.n)
    has_leader = np.zeros(links.n, dtype=bool)
    has_leader[links.receiver[links.sender == 0]] = True
    cum_h = np.concatenate([[0.0], np.cumsum(h)])
    for i in range(1, links.n):
        form.own_now[i, 1] = -1e-3 * b[i]
        reference = form.leader_delayed if (has_leader[i] and i > 1) else form.front_delayed
        reference[i, 1] += 1e-3 * b[i]
    for i, j, weight in zip(links.receiver, links.sender, links.weight):
        if i == 0:
            continue
        k = k_neighbour[i] if j != 0 else (k_first[i] if i == 1 else k_leader[i])
        w = 1e-3 * k * weight / degree[i]
        form.own_now[i] += [-w, -w * dt, 0.0]
        delayed, aged = (form.front_delayed, form.front_age) if j == i - 1 else (form.leader_delayed, form.leader_age)
        delayed[i] += [w, w * dt, 0.0]
        aged[i, 1] += w
        reference = form.leader_delayed if (has_leader[i] and i > 1) else form.front_delayed
        reference[i, 1] -= w * (cum_h[i] - cum_h[j])
    return form
