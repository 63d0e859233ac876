"""The PLEXE controllers of SUMO's CC model, written once (:mod:`platoonlab.control.plexe`
has the equations and builds their coefficients): the radar, ACC (Rajamani eq. 6.18)
with its cruise-control override, CACC (Rajamani eq. 7.39), PLOEG, FLATBED, CONSENSUS
(Santini et al. 2017), and the fallback on stale links.

Scalar Numba code for one run: the compiled tick inlines :func:`radar` and
:func:`command` (engine/compiled/loop.py), and the numpy engine's controllers call the
same :func:`command` over their (B, ...) arrays through :func:`command_runs`, as the
predictive detector does (docs/engine.md, "Written once"). The numbers the laws gave as
numpy statements are the golden numbers of tests/golden: every line keeps the operand
order of the statement it was written from.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from . import plexe as reference
from ..core.arrays import owned
from ..core.history import ACC, CTL, POS, SPD
from ..core.kernels import kernel, maximum, minimum, part

ACC_LAW, CACC, PLOEG, FLATBED, CONSENSUS = range(5)
KINDS = {reference.Acc: ACC_LAW, reference.Cacc: CACC, reference.Ploeg: PLOEG, reference.Flatbed: FLATBED,
         reference.Consensus: CONSENSUS}
FALLBACK_NONE, FALLBACK_ACC, FALLBACK_HOLD, FALLBACK_RAMP = range(4)
_FALLBACKS = {"none": FALLBACK_NONE, "acc": FALLBACK_ACC, "hold": FALLBACK_HOLD, "acc-ramp": FALLBACK_RAMP}

# p: (P, N) per-vehicle parameters, rows named by PARAM; alpha: (5, N) CACC gains;
# per link (E,): consensus kl, sign, d_h, d_c; per vehicle (N,): links read (-1: none), degree.
# Where a law reads a link's copy, *_rows (2, N) or (2, E), uint64: row 0 the row of the
# copy in the view (the link, 0 for none), row 1 in history (the link's sender; see command).
Plexe = namedtuple("Plexe", [
    "kind", "p", "accel_field", "leader_link", "front_link", "uses_leader", "uses_front",
    "fallback", "max_age", "alpha", "kl", "sign", "d_h", "d_c", "degree", "sums",
    "gap", "rel_speed", "gap_noise", "speed_noise", "gap_std", "speed_std", "length", "dt",
    "front_rows", "leader_rows", "reference_rows", "link_rows", "rate", "rejoin_rate", "ramp_h", "ramp_rel"])
# acc-ramp: rate, rejoin_rate [s/s]; ramp_h, ramp_rel (B, N) its state (plexe._PlexeBase.init).
# Radar(gap, rel_speed) (B, N) scratch; gap_noise / speed_noise (B, L, N-1) standard
# normals of the block (empty without radar noise).

PARAM = ("cc_kp", "cc_accel", "cc_decel", "cc_desired_speed", "acc_headway", "acc_lambda", "spacing",
         "ploeg_h", "ploeg_kp", "ploeg_kd", "flatbed_ka", "flatbed_kv", "flatbed_kp", "flatbed_h", "flatbed_d",
         "consensus_b")
(CC_KP, CC_ACCEL, CC_DECEL, CC_DESIRED_SPEED, ACC_HEADWAY, ACC_LAMBDA, SPACING, PLOEG_H, PLOEG_KP, PLOEG_KD,
 FLATBED_KA, FLATBED_KV, FLATBED_KP, FLATBED_H, FLATBED_D, CONSENSUS_B) = range(len(PARAM))

RADAR_RANGE, STANDSTILL = reference.RADAR_RANGE, reference.STANDSTILL
RAMP_MIN_HEADWAY, RAMP_MIN_SPEED = reference.RAMP_MIN_HEADWAY, reference.RAMP_MIN_SPEED
RAMP_BRAKE_DEADBAND = reference.RAMP_BRAKE_DEADBAND


def pack(controller, n_runs: int, length: np.ndarray, radar_noise) -> Plexe:
    links = controller.links
    N, E = links.n, links.size
    p = owned(np.stack([np.broadcast_to(np.asarray(controller.p[name]), (N,))
                                       for name in PARAM]))
    use_ctl = np.broadcast_to(np.asarray(controller.p["use_controller_acceleration"], dtype=bool), (N,))
    kind = KINDS[type(controller)]
    zeros_e, zeros_n = np.zeros(E), np.zeros(N)
    alpha = np.stack([np.broadcast_to(a, (N,)) for a in controller.alpha]) if kind == CACC else np.zeros((5, N))
    consensus = kind == CONSENSUS
    noisy = radar_noise is not None and radar_noise.active

    def rows(link):  # the copy's row in the view, and in history (a platoon without links reads none)
        link = np.maximum(np.asarray(link, np.int64), 0)
        return owned(np.stack([link, links.sender[link] if E else link]), np.uint64)
    return Plexe(
        kind=kind, p=p, accel_field=np.where(use_ctl, CTL, ACC).astype(np.int64),
        leader_link=owned(controller.leader_link, np.int64),
        front_link=owned(controller.front_link, np.int64),
        uses_leader="leader" in controller.uses, uses_front="front" in controller.uses,
        fallback=_FALLBACKS[controller.fallback.kind], max_age=float(controller.fallback.max_age),
        alpha=owned(alpha),
        kl=owned(controller.kl if consensus else zeros_e),
        sign=owned(controller.sign if consensus else zeros_e),
        d_h=owned(controller.d_h if consensus else zeros_e),
        d_c=owned(controller.d_c if consensus else zeros_e),
        degree=owned(controller.degree if consensus else zeros_n),
        sums=np.zeros((n_runs, N)), gap=np.full((n_runs, N), np.inf), rel_speed=np.zeros((n_runs, N)),
        gap_noise=np.zeros((n_runs, 0, N - 1)), speed_noise=np.zeros((n_runs, 0, N - 1)),
        gap_std=float(radar_noise.gap_std) if noisy else 0.0,
        speed_std=float(radar_noise.speed_std) if noisy else 0.0,
        length=owned(length), dt=float(controller.dt),
        front_rows=rows(controller.front_link), leader_rows=rows(controller.leader_link),
        reference_rows=rows(controller.reference_link if consensus else np.zeros(N, np.int64)), link_rows=rows(np.arange(E)),
        rate=float(controller.fallback.rate), rejoin_rate=float(controller.fallback.rejoin_rate),
        ramp_h=np.zeros((n_runs, N)), ramp_rel=np.full((n_runs, N), np.nan))


@kernel
def of_run(c, b):
    return Plexe(c.kind, c.p, c.accel_field, c.leader_link, c.front_link, c.uses_leader, c.uses_front, c.fallback,
                 c.max_age, c.alpha, c.kl, c.sign, c.d_h, c.d_c, c.degree, c.sums[b], c.gap[b],
                 c.rel_speed[b], c.gap_noise[b], c.speed_noise[b], c.gap_std, c.speed_std, c.length, c.dt,
                 c.front_rows, c.leader_rows, c.reference_rows, c.link_rows, c.rate, c.rejoin_rate, c.ramp_h[b],
                 c.ramp_rel[b])


@part
def radar(c, state, step_in_block):
    """Sensors: bumper gap and relative speed to the vehicle ahead, plus noise."""
    radar_into(c.gap, c.rel_speed, c.length, state, c.gap_noise, c.speed_noise, step_in_block, c.gap_std,
               c.speed_std)


@part
def radar_into(gap, rel_speed, length, state, gap_noise, speed_noise, row, gap_std, speed_std):
    """The radar of control/sensors.py, written once: vehicle i's bumper gap
    r_{i-1} - r_i - L_{i-1} and relative speed v_{i-1} - v_i, plus the noise draws of
    ``row`` (none when the draws are empty), into gap / rel_speed (N,), the leader's left."""
    noisy = gap_noise.shape[0] > 0
    for i in range(1, state.shape[0]):
        g = state[i - 1, POS] - state[i, POS]
        g = g - length[i - 1]
        rel = state[i - 1, SPD] - state[i, SPD]
        if noisy:
            g = g + gap_std * gap_noise[row, i - 1]
            rel = rel + speed_std * speed_noise[row, i - 1]
        gap[i] = g
        rel_speed[i] = rel


@kernel
def radar_runs(gap, rel_speed, length, states, gap_noise, speed_noise, gap_std, speed_std):
    """radar_into for every run b of states (B, N, 4), with run b's draws gap_noise[b],
    speed_noise[b] (B, N - 1), or none where they are empty (0, 0): the numpy engine's radar."""
    noisy = gap_noise.shape[0] > 0
    for b in range(states.shape[0]):
        row = b if noisy else 0
        radar_into(gap[b], rel_speed[b], length, states[b], gap_noise, speed_noise, row, gap_std, speed_std)


@part
def acc_law(c, state, i):
    return acc_law_at(c, state, i, c.p[ACC_HEADWAY, i], c.p[ACC_HEADWAY, i])


# The three PLEXE formulas on plain numbers, written once: the laws below and the
# manoeuvre tick (manoeuvres/tick.py) call them.

@part
def cruise_value(v, v_des, kp, decel, accel):
    """Cruise control, Rajamani eq. 5.5 without its integral term, saturated to
    [-ccDecel, ccAccel]: clip(-k_p (v - v_des), -decel, accel) (docs/plexe.md)."""
    return minimum(maximum(-kp * (v - v_des), -decel), accel)


@part
def acc_value(v, v_ahead, gap, h, h_gain, lam, u_cc):
    """ACC, Rajamani eq. 6.18 with SUMO's 2 m standstill, on time gap h with h_gain in its
    1/h gain, and its cruise override: the cruise command u_cc where the radar sees nothing
    (gap beyond its range) or where u_cc is the smaller (docs/plexe.md)."""
    u_acc = -1.0 / h_gain * (v - v_ahead + lam * (-gap + h * v + STANDSTILL))
    return u_cc if (gap > RADAR_RANGE or u_cc < u_acc) else u_acc


@part
def cacc_value(alpha, front_acc, leader_acc, front_speed, leader_speed, v, spacing, gap):
    """CACC, Rajamani eq. 7.39: alpha = (alpha1, ..., alpha5) (plexe.Cacc), the accelerations
    and speeds of the vehicle ahead and of the leader, the radar's gap to a spacing."""
    eps = spacing - gap
    eps_dot = v - front_speed
    return (alpha[0] * front_acc + alpha[1] * leader_acc
            + alpha[2] * eps_dot + alpha[3] * (v - leader_speed) + alpha[4] * eps)


@part
def acc_law_at(c, state, i, h, h_gain):
    """ACC on time gap h with h_gain in its 1/h gain (plexe._PlexeBase.acc_law)."""
    p = c.p
    v = state[i, SPD]
    u_cc = cruise_value(v, p[CC_DESIRED_SPEED, i], p[CC_KP, i], p[CC_DECEL, i], p[CC_ACCEL, i])
    return acc_value(v, v + c.rel_speed[i], c.gap[i], h, h_gain, p[ACC_LAMBDA, i], u_cc)


@part
def _law(c, snd, side, state, i):
    p = c.p
    kind = c.kind
    if kind == ACC_LAW:
        return acc_law(c, state, i)
    v = state[i, SPD]
    # a neighbour's commanded or actual acceleration: snd[row, accel_field[i]]
    front, leader = c.front_rows[side, i], c.leader_rows[side, i]
    if kind == CACC:
        al = c.alpha
        return cacc_value((al[0, i], al[1, i], al[2, i], al[3, i], al[4, i]), snd[front, c.accel_field[i]],
                          snd[leader, c.accel_field[i]], snd[front, SPD], snd[leader, SPD], v, p[SPACING, i],
                          c.gap[i])
    if kind == PLOEG:
        a, u_prev = state[i, ACC], state[i, CTL]
        v_ahead = v + c.rel_speed[i]
        h = p[PLOEG_H, i]
        du = (1.0 / h) * (-u_prev + p[PLOEG_KP, i] * (c.gap[i] - (STANDSTILL + h * v))
                          + p[PLOEG_KD, i] * (v_ahead - v - h * a) + snd[front, c.accel_field[i]])
        return u_prev + du * c.dt
    # FLATBED
    a = state[i, ACC]
    return (-p[FLATBED_KA, i] * a + p[FLATBED_KV, i] * (snd[front, SPD] - v)
            + p[FLATBED_KP, i] * (c.gap[i] - p[FLATBED_D, i] - p[FLATBED_H, i] * (v - snd[leader, SPD])))


@part
def _consensus(c, ends, view, snd, side, state, u):
    """CONSENSUS over every link of the topology (plexe.Consensus.law)."""
    dt = c.dt
    c.sums[:] = 0.0
    for e in range(ends.receiver.size):
        i = ends.receiver[e]
        v0 = snd[c.reference_rows[side, i], SPD]
        j = c.link_rows[side, e]
        predicted_j = snd[j, POS] + (view.age[e] + dt) * snd[j, SPD]
        predicted_i = state[i, POS] + state[i, SPD] * dt
        desired = c.d_h[e] * v0 + c.d_c[e]
        actual = c.sign[e] * abs(predicted_i - predicted_j)
        c.sums[i] += c.kl[e] * (desired + actual)
    for i in range(1, u.size):
        ref = snd[c.reference_rows[side, i], SPD]
        u[i] = (-c.p[CONSENSUS_B, i] * (state[i, SPD] - ref) - c.sums[i] / c.degree[i]) * 1e-3


@part
def _oldest(c, view, i):
    """Age of the oldest link the controller reads for follower i (0 for missing links)."""
    oldest = 0.0
    if c.uses_leader:
        oldest = maximum(oldest, view.age[c.leader_link[i]] if c.leader_link[i] >= 0 else 0.0)
    if c.uses_front:
        oldest = maximum(oldest, view.age[c.front_link[i]] if c.front_link[i] >= 0 else 0.0)
    return oldest


@part
def _law_headway(c, v, i):
    """The law's time gap at speed v: (desired gap - s0) / v (plexe._PlexeBase.law_headway)."""
    kind = c.kind
    if kind == CACC:
        desired = c.p[SPACING, i]
    elif kind == PLOEG:
        desired = STANDSTILL + c.p[PLOEG_H, i] * v
    else:  # FLATBED (ACC and CONSENSUS read no link: no fallback)
        desired = c.p[FLATBED_D, i]
    return (desired - STANDSTILL) / maximum(v, RAMP_MIN_SPEED)


@part
def _ramp(c, state, i, u, stale):
    """acc-ramp for follower i (plexe._PlexeBase.ramp, the same operations in order)."""
    h, rel_prev, rel = c.ramp_h[i], c.ramp_rel[i], c.rel_speed[i]
    v = state[i, SPD]
    h_acc = c.p[ACC_HEADWAY, i]
    a_ahead = state[i, ACC] + (0.0 if np.isnan(rel_prev) else (rel - rel_prev) / c.dt)
    h_gap = minimum(maximum((c.gap[i] - STANDSTILL) / maximum(v, RAMP_MIN_SPEED), RAMP_MIN_HEADWAY), h_acc)
    if stale and h == 0.0:
        h = h_gap
    if stale:
        h = minimum(h + c.rate * c.dt, h_acc)
    rejoining = not stale and h > 0.0
    if rejoining:
        h = maximum(h - c.rejoin_rate * c.dt, RAMP_MIN_HEADWAY)
    h_ref = h if h > 0.0 else h_acc
    ramped = acc_law_at(c, state, i, h_ref, minimum(h_ref, h_gap))
    if stale:
        ramped = ramped + minimum(a_ahead + RAMP_BRAKE_DEADBAND, 0.0)
    joined = rejoining and h <= maximum(_law_headway(c, v, i), RAMP_MIN_HEADWAY) and ramped >= u
    if stale:
        u = ramped
    elif rejoining:
        u = minimum(u, ramped)
    c.ramp_h[i] = 0.0 if joined else h
    c.ramp_rel[i] = rel
    return u


@part
def command(c, ends, view, snd, direct, state, u):
    """u of every follower of one run (the leader's row 0, set by the engine afterwards).
    The links' copies are read from ``snd``: the view's (one row per link), or, when
    ``direct``, the history's row of the step every link's copy would have been taken
    from (one row per vehicle: prescribed constant delays without payload attacks, whose
    copies were a step's states copied link by link, a tenth of a CACC platoon's tick)."""
    u[0] = 0.0
    side = np.uint64(1) if direct else np.uint64(0)  # the row of *_rows to read
    if c.kind == CONSENSUS:
        _consensus(c, ends, view, snd, side, state, u)
        return
    for i in range(1, u.size):
        value = _law(c, snd, side, state, i)
        if c.fallback == FALLBACK_RAMP:
            value = _ramp(c, state, i, value, _oldest(c, view, i) > c.max_age)
        elif c.fallback != FALLBACK_NONE and _oldest(c, view, i) > c.max_age:
            value = acc_law(c, state, i) if c.fallback == FALLBACK_ACC else state[i, CTL]
        u[i] = value


# What command reads of the view besides the copies: each link's age (E,).
_Ages = namedtuple("_Ages", "age")


@kernel
def command_runs(c, ends, sender, age, state, u):
    """command for every run b of the numpy engine: sender (B, E, 4) the links' copies,
    age (B, E) [s], state (B, N, 4), and c.gap, c.rel_speed (B, N) the radar's, as filled
    by the caller; u (B, N) written."""
    for b in range(u.shape[0]):
        command(of_run(c, b), ends, _Ages(age[b]), sender[b], False, state[b], u[b])
