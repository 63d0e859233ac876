"""Predicted trajectories of the DMPC (Yan et al. 2020, eqs. 9-10, 16, 23), vectorized over
pairs (run, vehicle) or (run, link).

Every trajectory is sampled at the optimization period T: column p is the time k + p T.
Rollouts use the model (9)-(10), x(p+1) = A x(p) + B u(p), elementwise per pair so that every
pair is computed alike, whatever the batch (a batch of runs equals the same runs one by one,
bit for bit). Where no input is given (NaN) the
terminal law of Lemma 1 applies, u = K (x - x_des) + u_des.

The recursions run compiled (core/jit kernels: a DMPC round rolls ~20 periods for a handful
of pairs, where numpy spent its time in the calls, not the arithmetic), one pair at a time
with the numpy expressions' operations in their order: the same numbers, bit for bit.
"""

from __future__ import annotations

import numpy as np

from ...core.kernels import kernel, maximum, minimum
from ...vehicles.dynamics import ForwardEuler


def desired_input(varsigma: np.ndarray, leader_varsigma: float, a0: np.ndarray, u0: np.ndarray) -> np.ndarray:
    """Eq. (16): u_des,i = (1 - varsigma_i / varsigma_0) a_0 + (varsigma_i / varsigma_0) u_0.

    varsigma: (M,) followers' time constants; a0, u0: (M, L) the leader's plan."""
    ratio = (varsigma / leader_varsigma)[:, None]
    return (1.0 - ratio) * a0 + ratio * u0


def rollout(T: float, keep: np.ndarray, gain: np.ndarray, K: np.ndarray, x0: np.ndarray, u: np.ndarray,
            x_des: np.ndarray, u_des: np.ndarray) -> np.ndarray:
    """States (M, 3, L+1) from x0 (M, 3) under inputs u (M, L), NaN = terminal law.

    keep = 1 - T/varsigma and gain = T/varsigma (M,) of (10), K (M, 3) per pair; x_des (M, 3, >= L)
    and u_des (M, >= L) are the desired trajectory at the same sample times."""
    M, L = u.shape
    out = np.empty((M, 3, L + 1))
    _rollout(float(T), _f64(keep), _f64(gain), _f64(K), _f64(x0), _f64(u), _f64(x_des), _f64(u_des), out)
    return out


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


@kernel
def _terminal_law(K, m, p_, v_, a_, xd0, xd1, xd2, ud):
    """Lemma 1's u = K (x - x_des) + u_des, summed as the numpy expression does."""
    return ((K[m, 0] * (p_ - xd0) + K[m, 1] * (v_ - xd1)) + K[m, 2] * (a_ - xd2)) + ud


@kernel
def _rollout(T, keep, gain, K, x0, u, x_des, u_des, out):
    M, L = u.shape
    for m in range(M):
        p_, v_, a_ = x0[m, 0], x0[m, 1], x0[m, 2]
        out[m, 0, 0], out[m, 1, 0], out[m, 2, 0] = p_, v_, a_
        for t in range(L):
            ut = u[m, t]
            if ut != ut:  # NaN: the terminal law
                ut = _terminal_law(K, m, p_, v_, a_, x_des[m, 0, t], x_des[m, 1, t], x_des[m, 2, t], u_des[m, t])
            # One period of (9)-(10): the rows of A_i, B_i without their zeros.
            p_, v_, a_ = p_ + T * v_, v_ + T * a_, keep[m] * a_ + gain[m] * ut
            out[m, 0, t + 1], out[m, 1, t + 1], out[m, 2, t + 1] = p_, v_, a_


def shifted(traj: np.ndarray, q: np.ndarray, T: float, keep: np.ndarray, gain: np.ndarray, K: np.ndarray,
            x_des: np.ndarray, u_des: np.ndarray) -> np.ndarray:
    """The assumed trajectory (23) at the current instant k from one made q periods earlier.

    traj (M, 3, N+1) made at k - q T (q >= 0); the result x^a(k + p | k), p = 0..N, is
    traj from column q on, continued for the last q periods by the owner's terminal law
    (keep, gain, K of the vehicle that made it), with x_des (M, 3, >= N+1) and u_des
    (M, >= N+1) sampled at k + p T. So x^a(k | k) = x*(k | k - qT), as printed in (23).
    Information older than the horizon (q > N: delays beyond Assumption 4, e.g. an injected
    delay) is continued from traj's last sample for all of its q periods, of which the last
    N + 1 are kept; the law's desired states before k, not sampled, are those at k."""
    out = np.empty(traj.shape)
    _shift(float(T), _f64(keep), _f64(gain), _f64(K), _f64(traj), np.ascontiguousarray(q, dtype=np.int64),
           _f64(x_des), _f64(u_des), out)
    return out


@kernel
def _shift(T, keep, gain, K, traj, q, x_des, u_des, out):
    """shifted, one pair at a time: columns q.. of traj, then the terminal law's
    continuation from traj's last column for q periods, the law acting at period t on the
    desired sample clip(N - q + t, 0, N); of the continuation the last N + 1 are kept."""
    M, _, n1 = traj.shape
    N = n1 - 1
    for m in range(M):
        qm = q[m]
        for c in range(n1):
            src = min(qm + c, N)
            out[m, 0, c], out[m, 1, c], out[m, 2, c] = traj[m, 0, src], traj[m, 1, src], traj[m, 2, src]
        p_, v_, a_ = traj[m, 0, N], traj[m, 1, N], traj[m, 2, N]
        for t in range(qm):
            col = min(max(N - qm + t, 0), N)
            law = _terminal_law(K, m, p_, v_, a_, x_des[m, 0, col], x_des[m, 1, col], x_des[m, 2, col], u_des[m, col])
            p_, v_, a_ = p_ + T * v_, v_ + T * a_, keep[m] * a_ + gain[m] * law
            if t >= qm - N - 1:
                c = N - qm + t + 1
                out[m, 0, c], out[m, 1, c], out[m, 2, c] = p_, v_, a_


class LeaderPlan:
    """The leader's planned trajectory (Assumption 3, Remark 5): its state at the generation
    time of a received beacon, moved forward by the leader's own integrator under its
    known command law u_0 = a_ref + k_v (v_ref - v_0) (docs/model.md), sampled every T.

    ``integrator`` is the leader's (B = pairs, N = 1) integrator; the reference arrays are
    on the simulation grid and held at their last value beyond the run."""

    def __init__(self, integrator, v_ref: np.ndarray, a_ref: np.ndarray, gain: float, every: int, samples: int):
        self.integrator = integrator
        self.v_ref, self.a_ref, self.gain = v_ref, a_ref, gain
        self.feed = a_ref + gain * v_ref  # as the engine forms the leader's command
        self.every, self.samples = every, samples

    def _ref(self, array: np.ndarray, steps: np.ndarray) -> np.ndarray:
        return array[np.minimum(steps, array.size - 1)]

    def sample(self, start: np.ndarray, gen: np.ndarray, k: int):
        """x_0 (M, 3, S) and u_0 (M, S) at k + p T, p = 0..S-1, from states (M, 3) at steps gen (M,) <= k."""
        if type(self.integrator) is ForwardEuler:  # compiled: rolling a plan costs less than finding its twins
            return self._sample(start, gen, k)
        # Followers that got the same leader beacon share its plan: roll each distinct one once.
        keys = np.concatenate([gen[:, None].astype(float), start], axis=1)
        unique, inverse = np.unique(keys, axis=0, return_inverse=True)
        if unique.shape[0] < keys.shape[0]:
            xs, us = self._sample(unique[:, 1:], unique[:, 0].astype(np.int64), k)
            inverse = inverse.ravel()
            return xs[inverse], us[inverse]
        return self._sample(start, gen, k)

    def _sample(self, start: np.ndarray, gen: np.ndarray, k: int):
        M, S, m = start.shape[0], self.samples, self.every
        last = k + (S - 1) * m
        if type(self.integrator) is ForwardEuler:  # the paper's plant (9)-(10): compiled
            xs, us = np.empty((M, 3, S)), np.empty((M, S))
            euler = self.integrator
            _sample_euler(_f64(start), gen.astype(np.int64), int(k), int(m), int(last), _f64(self.feed),
                          float(self.gain), float(euler.dt), float(euler.keep[0]), float(euler.gain[0]),
                          float(euler.u_min[0]), float(euler.u_max[0]), xs, us)
            return xs, us
        x = np.zeros((M, 1, 4))
        x[:, 0, :3] = start
        xs = np.empty((M, 3, S))
        us = np.empty((M, S))
        first_common = int(gen.max())  # from here on every plan moves
        for s in range(int(gen.min()), last + 1):
            # The command of step s, saturated as the leader's actuator does it.
            u = (self._ref(self.feed, np.array([s])) - self.gain * x[:, :, 1])
            u = self.integrator.command(x, u)
            if s >= k and (s - k) % m == 0:
                p = (s - k) // m
                xs[:, :, p] = x[:, 0, :3]
                us[:, p] = u[:, 0]
            if s == last:
                break
            x[:, 0, 3] = u[:, 0]
            nxt = self.integrator.step(x)
            if s >= first_common:
                x[:, :, :3] = nxt
            else:
                live = gen <= s
                x[live, :, :3] = nxt[live]
        return xs, us


@kernel
def _sample_euler(start, gen, k, m, last, feed, k_v, dt, keep, gain, u_min, u_max, xs, us):
    """LeaderPlan._sample under ForwardEuler, one plan at a time: plan j starts at step
    gen[j] from start[j] and moves every step; the saturated command and Euler's step are
    the integrator's own expressions (vehicles/dynamics.py)."""
    top = feed.size - 1
    for j in range(start.shape[0]):
        r, v, a = start[j, 0], start[j, 1], start[j, 2]
        for s in range(gen[j], last + 1):
            u = feed[min(s, top)] - k_v * v
            u = minimum(maximum(u, u_min), u_max)
            if s >= k and (s - k) % m == 0:
                p = (s - k) // m
                xs[j, 0, p], xs[j, 1, p], xs[j, 2, p] = r, v, a
                us[j, p] = u
            if s == last:
                break
            r, v, a = r + dt * v, v + dt * a, keep * a + gain * u
