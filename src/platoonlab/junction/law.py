"""The junction's per-vehicle controller and vehicle model, written once: the crossing
simulation (junction/crossing.py, over runs x vehicles) and a deployed vehicle's process
(deploy/junction_vehicle.py, one run, its own row) call the same functions.

Finite-time law (seed, "Cooperative driving control strategy at traffic junction"; the
exponents and the gains' scaling: junction/crossing.py's docstring), on the beacons of the
other members (x_j, v_j as received) and the virtual leader's target x_L - D_i:

    u_i = - sum_{j member} [k_p sig(x_i - x_j - (D_j - D_i))^a_x + k_v sig(v_i - v_j)^a_v]
          - k_p sig(x_i - (x_L - D_i))^a_x - k_v sig(v_i - v*)^a_v

Outside the platoon: u_i = k_c (v_des - v_i). Vehicle: v' = u (acceleration command
clipped to [a_min, a_max]), v clipped to [0, v_max], trapezoidal position.
"""

from __future__ import annotations

import numpy as np


def sig(z: np.ndarray, a: float) -> np.ndarray:
    """sig(z)^a = sign(z) |z|^a."""
    return np.sign(z) * np.abs(z) ** a


def exponents(gains) -> tuple[float, float]:
    """(a_x, a_v): "homogeneous" (alpha, 2 alpha/(1 + alpha)) or "seed" (swapped)."""
    other = 2 * gains.alpha / (1 + gains.alpha)
    return (other, gains.alpha) if gains.exponents == "seed" else (gains.alpha, other)


def cruise_command(gains, v_des: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u = k_c (v_des - v): a vehicle outside the virtual platoon tracks its own speed."""
    return gains.k_c * (v_des - v)


def virtual_platoon_command(gains, exps: tuple[float, float], x: np.ndarray, v: np.ndarray, xj: np.ndarray,
                            vj: np.ndarray, slot_gap: np.ndarray, both: np.ndarray, receiver: np.ndarray,
                            target: np.ndarray, compensation: np.ndarray | None = None) -> np.ndarray:
    """The finite-time law's command of every row of x (B, n) [m/s^2] (the caller keeps the
    members' rows). Per link e = i <- j (receiver[e] = i): xj, vj (B, E) j's beacon,
    slot_gap (B, E) = D_j - D_i, both (B, E) whether the link counts; target (B, n) the
    virtual leader's x_L - D_i; compensation (B, E) subtracted from the position error
    (the detector's tau_ij v*, junction/crossing.py), or None."""
    exp_pos, exp_vel = exps
    e_pos = x[:, receiver] - xj - slot_gap
    if compensation is not None:
        e_pos = e_pos - compensation
    e_vel = v[:, receiver] - vj
    terms = np.where(both, gains.k_p * sig(e_pos, exp_pos) + gains.k_v * sig(e_vel, exp_vel), 0.0)
    consensus = receiver_sums(terms, receiver, x.shape[1])
    lead = gains.k_p * sig(x - target, exp_pos) + gains.k_v * sig(v - gains.crossing_speed, exp_vel)
    return -(consensus + lead)


def receiver_sums(values: np.ndarray, receiver: np.ndarray, n: int) -> np.ndarray:
    """(B, n): per row, the sum of values (B, E) over the links of each receiver, added in
    link order from 0.0 (np.add.at's order, so its rounding, at a fraction of its cost)."""
    rows = values.shape[0]
    index = (np.arange(rows)[:, None] * n + receiver).ravel()
    return np.bincount(index, weights=values.ravel(), minlength=rows * n).reshape(rows, n)


def advance(x: np.ndarray, v: np.ndarray, u: np.ndarray, dt: float, v_max: np.ndarray):
    """One step dt under the (saturated) command u: (x_new, v_new)."""
    v_new = np.clip(v + u * dt, 0.0, v_max)
    x_new = x + 0.5 * (v + v_new) * dt
    return x_new, v_new


def member_of(rank: np.ndarray, x: np.ndarray, length: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """In the virtual platoon: a rank, and not yet cleared the CA (rear out of it)."""
    return (rank >= 0) & (x - length <= inside)
