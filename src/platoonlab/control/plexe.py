"""The PLEXE controllers of SUMO's car-following model "CC" (MSCFModel_CC), as data.

Equations and default parameters are those of SUMO's CC model (PLEXE); every gain is a
per-vehicle array (heterogeneous platoons), any topology can feed the controllers that
use several neighbours, and a link whose information is older than ``max_age`` makes the
controller fall back (to ACC on the radar, to holding its last command, or gracefully to
ACC through a time-gap ramp: ``Fallback``, docs/plexe.md "Graceful degradation").

Notation for follower i: v, a its speed and actual acceleration, u_prev its last applied
command; gap and v_ahead = v + rel_speed from the radar (no network delay); v_p, a_p and
v_l, a_l the predecessor's and the leader's speed and acceleration from their beacons
(``use_controller_acceleration``: their commanded instead of actual acceleration), dt the
step.

- CC (Rajamani eq. 5.5, no integral term): u_cc = clip(-k_p (v - v_des), -ccDecel, ccAccel)
- ACC (Rajamani eq. 6.18, 2 m standstill distance):
      u_acc = -(1/h) (v - v_ahead + lambda (-gap + h v + 2))
  and the ACC mode applies u_cc when gap > 250 m (radar range) or u_cc < u_acc, else u_acc.
- CACC (Rajamani eq. 7.39, PATH): eps = s - gap, eps' = v - v_p,
      u = alpha1 a_p + alpha2 a_l + alpha3 eps' + alpha4 (v - v_l) + alpha5 eps
      alpha1 = 1 - C1, alpha2 = C1, alpha3 = -(2 xi - C1 (xi + sqrt(xi^2 - 1))) omega_n,
      alpha4 = -(xi + sqrt(xi^2 - 1)) omega_n C1, alpha5 = -omega_n^2
- PLOEG (Ploeg et al. 2011; SUMO integrates the controller's u' over one step):
      u = u_prev + (dt/h) (-u_prev + k_p (gap - (2 + h v)) + k_d (v_ahead - v - h a) + a_p)
- FLATBED: u = -k_a a + k_v (v_p - v) + k_p (gap - d - h (v - v_l))
- CONSENSUS (Santini et al., IEEE TVT 2017): see :class:`Consensus`; any topology.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.history import ACC, CTL, POS, SPD
from ..network.topology import Links
from ..network.view import LinkView
from .sensors import Sensors

RADAR_RANGE = 250.0  # [m] beyond it ACC drives on cruise control (SUMO CC model)
STANDSTILL = 2.0  # [m] ACC's and PLOEG's standstill distance, fixed in SUMO's CC model


@dataclass(frozen=True)
class Fallback:
    """What to do when a link's information is older than ``max_age`` [s].

    kind: "none" (use it anyway), "acc" (the ACC law on the radar, with the controller's
    ACC parameters), "hold" (keep the last applied command), "acc-ramp" (graceful
    degradation, docs/plexe.md "Graceful degradation"): ACC on a time gap h that starts at
    the current gap's and grows at ``rate`` [s/s] up to acc_headway; when the links are
    fresh again, the law's command capped by ACC on an h that shrinks at ``rejoin_rate``
    [s/s] down to the law's own time gap, then the law alone.
    """

    kind: str = "none"
    max_age: float = np.inf
    rate: float = 0.1
    rejoin_rate: float = 0.05


RAMP_MIN_HEADWAY = 0.1  # [s] smallest ramp time gap: ACC's 1/h gain with a 0.5 s lag stays damped
RAMP_MIN_SPEED = 0.1  # [m/s] the current gap's time gap (gap - s0) / v needs v > 0
# [m/s^2] the stale ramp adds the predecessor's radar-measured deceleration beyond this
# (its own opening transients stay below; tuned on cacc-degradation-braking, 100 seeds:
# deadband 0 -> min gap 0.03 m, 1 -> 0.52 m, 2 -> one collision run; benchmarks/README.md)
RAMP_BRAKE_DEADBAND = 1.0


def _per_link_index(links: Links, sender_of: np.ndarray) -> np.ndarray:
    """For each vehicle i, the index of link i <- sender_of[i] (-1 if absent)."""
    index = np.full(links.n, -1, dtype=np.int64)
    for e, (i, j) in enumerate(zip(links.receiver, links.sender)):
        if sender_of[i] == j:
            index[i] = e
    return index


class _PlexeBase:
    linear = True
    needs_radar = True
    #: Links the controller reads, for each vehicle: "leader" (i <- 0), "front" (i <- i-1).
    uses: tuple[str, ...] = ()

    def __init__(self, links: Links, params: dict[str, np.ndarray], dt: float, fallback: Fallback = Fallback()):
        self.links = links
        self.p = params
        self.dt = dt
        self.fallback = fallback
        n = links.n
        self.leader_link = _per_link_index(links, np.zeros(n, dtype=np.int64))
        self.front_link = _per_link_index(links, np.arange(n) - 1)
        self._leader_gather = np.maximum(self.leader_link, 0)
        self._front_gather = np.maximum(self.front_link, 0)
        use_ctl = np.asarray(params.get("use_controller_acceleration", True), dtype=bool)
        self._accel_field = CTL if use_ctl.all() else (ACC if not use_ctl.any() else None)
        for role in self.uses:
            index = self.leader_link if role == "leader" else self.front_link
            missing = np.flatnonzero(index[1:] < 0) + 1
            if missing.size:
                raise ValueError(f"{self.name} needs the {role} link for vehicle(s) "
                                 f"{', '.join(map(str, missing))}; the topology lacks it")
        if fallback.kind != "none" and not self.uses:
            self.fallback = Fallback()  # nothing received, nothing to fall back from
        if self.fallback.kind != "none":
            self.linear = False

    def init(self, n_runs: int):
        """acc-ramp: (2, B, N) the ramp's time gap h [s] (0 while the law drives alone) and the
        radar's relative speed of the previous step [m/s] (NaN before the first)."""
        if self.fallback.kind == "acc-ramp":
            state = np.zeros((2, n_runs, self.links.n))
            state[1] = np.nan
            return state
        return None

    def _received(self, view: LinkView, role: str) -> np.ndarray:
        """(F, B, N) fields of the leader's or the predecessor's freshest beacon per follower.

        Vehicles without that link (only the leader: the others are checked at
        construction) get link 0's data; the engine overwrites the leader's command."""
        index = self._leader_gather if role == "leader" else self._front_gather
        return view.sender[:, :, index]

    def _accel(self, received: np.ndarray) -> np.ndarray:
        """A neighbour's commanded or actual acceleration (B, N), per follower's setting."""
        if self._accel_field is not None:
            return received[self._accel_field]
        return np.where(self.p["use_controller_acceleration"], received[CTL], received[ACC])

    def _age(self, view: LinkView) -> np.ndarray:
        """(B, N) age of the oldest link the controller reads per follower."""
        age = np.zeros((view.sender.shape[1], self.links.n))
        for role in self.uses:
            index = self.leader_link if role == "leader" else self.front_link
            link_age = np.asarray(view.age)[:, np.maximum(index, 0)]
            age = np.maximum(age, np.where(index < 0, 0.0, link_age))
        return age

    def acc_law(self, sensors: Sensors, h: np.ndarray | None = None, h_gain: np.ndarray | None = None) -> np.ndarray:
        """Rajamani eq. 6.18 on the radar, with ACC's cruise-control override; time gap
        ``h`` [s] (B, N), by default acc_headway, and ``h_gain`` in its 1/h gain (default h)."""
        p = self.p
        v = sensors.own[..., SPD]
        v_ahead = v + sensors.rel_speed
        h = p["acc_headway"] if h is None else h
        h_gain = h if h_gain is None else h_gain
        gap = sensors.gap
        with np.errstate(invalid="ignore"):
            u_acc = -1.0 / h_gain * (v - v_ahead + p["acc_lambda"] * (-gap + h * v + STANDSTILL))
        u_cc = np.clip(-p["cc_kp"] * (v - p["cc_desired_speed"]), -p["cc_decel"], p["cc_accel"])
        return np.where((gap > RADAR_RANGE) | (u_cc < u_acc), u_cc, u_acc)

    def law_headway(self, speed: np.ndarray) -> np.ndarray:
        """(B, N) the law's time gap at ``speed``: (desired gap - s0) / v, the ramp's end on rejoin."""
        desired = np.zeros_like(speed)
        desired[:, 1:] = self.desired_gap(speed[:, 1:])
        return (desired - STANDSTILL) / np.maximum(speed, RAMP_MIN_SPEED)

    def ramp(self, u: np.ndarray, stale: np.ndarray, sensors: Sensors, state: np.ndarray):
        """acc-ramp (docs/plexe.md "Graceful degradation"): the command and the next time gap h.

        Stale: h starts (if 0) at the current gap's time gap, grows by rate dt up to
        acc_headway, and ACC drives on it, with the 1/h gain of the current gap's time gap
        (tight while close) plus the predecessor's braking (beyond RAMP_BRAKE_DEADBAND)
        as the radar measures it. Fresh with h > 0: h shrinks by rejoin_rate dt and the
        law's command is capped by ACC on h; once h is down to the law's own time gap and
        the cap does not bind, h returns to 0."""
        f, dt = self.fallback, self.dt
        h, rel_prev = state
        v = sensors.own[..., SPD]
        h_acc = self.p["acc_headway"]
        # The predecessor's acceleration from the radar: own acceleration + d(rel speed)/dt.
        a_ahead = sensors.own[..., ACC] + np.where(np.isnan(rel_prev), 0.0, (sensors.rel_speed - rel_prev) / dt)
        with np.errstate(invalid="ignore"):  # the leader's gap is inf
            h_gap = np.clip((sensors.gap - STANDSTILL) / np.maximum(v, RAMP_MIN_SPEED), RAMP_MIN_HEADWAY, h_acc)
        h = np.where(stale & (h == 0.0), h_gap, h)
        h = np.where(stale, np.minimum(h + f.rate * dt, h_acc), h)
        rejoining = ~stale & (h > 0.0)
        h = np.where(rejoining, np.maximum(h - f.rejoin_rate * dt, RAMP_MIN_HEADWAY), h)
        h_ref = np.where(h > 0.0, h, h_acc)
        ramped = self.acc_law(sensors, h_ref, np.minimum(h_ref, h_gap))
        ramped = np.where(stale, ramped + np.minimum(a_ahead + RAMP_BRAKE_DEADBAND, 0.0), ramped)
        joined = rejoining & (h <= np.maximum(self.law_headway(v), RAMP_MIN_HEADWAY)) & (ramped >= u)
        u = np.where(stale, ramped, np.where(rejoining, np.minimum(u, ramped), u))
        h = np.where(joined, 0.0, h)
        h[:, 0] = 0.0
        return u, np.stack([h, sensors.rel_speed])

    def step(self, view: LinkView, sensors: Sensors, state):
        u = self.law(view, sensors)
        if self.fallback.kind == "acc-ramp":
            u, state = self.ramp(u, self._age(view) > self.fallback.max_age, sensors, state)
        elif self.fallback.kind != "none":
            stale = self._age(view) > self.fallback.max_age
            if stale.any():
                backup = self.acc_law(sensors) if self.fallback.kind == "acc" else sensors.own[..., CTL]
                u = np.where(stale, backup, u)
        u[:, 0] = 0.0
        return u, state


class Acc(_PlexeBase):
    """ACC: radar only (no beacons)."""

    name = "acc"
    linear = False  # the cruise-control override is a min

    def law(self, view, sensors):
        return self.acc_law(sensors)

    def desired_gap(self, speed: np.ndarray) -> np.ndarray:
        return STANDSTILL + self.p["acc_headway"][1:] * speed


class Cacc(_PlexeBase):
    """CACC (PATH): predecessor and leader beacons, radar gap."""

    name = "cacc"
    uses = ("leader", "front")

    def __init__(self, links, params, dt, fallback=Fallback()):
        super().__init__(links, params, dt, fallback)
        c1, xi, wn = params["c1"], params["xi"], params["omega_n"]
        root = np.sqrt(xi * xi - 1.0)
        self.alpha = (1.0 - c1, c1, -(2.0 * xi - c1 * (xi + root)) * wn, -(xi + root) * wn * c1, -wn * wn)

    def desired_gap(self, speed: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.p["spacing"][1:], speed.shape)

    def law(self, view, sensors):
        front, leader = self._received(view, "front"), self._received(view, "leader")
        v = sensors.own[..., SPD]
        a1, a2, a3, a4, a5 = self.alpha
        eps = self.p["spacing"] - sensors.gap
        eps_dot = v - front[SPD]
        return a1 * self._accel(front) + a2 * self._accel(leader) + a3 * eps_dot + a4 * (v - leader[SPD]) + a5 * eps


class Ploeg(_PlexeBase):
    """PLOEG: constant time-headway CACC, the predecessor's acceleration from its beacon."""

    name = "ploeg"
    uses = ("front",)

    def law(self, view, sensors):
        p = self.p
        front = self._received(view, "front")
        own = sensors.own
        v, a, u_prev = own[..., SPD], own[..., ACC], own[..., CTL]
        v_ahead = v + sensors.rel_speed
        h = p["ploeg_h"]
        with np.errstate(invalid="ignore"):  # the leader's gap is inf
            du = (1.0 / h) * (-u_prev + p["ploeg_kp"] * (sensors.gap - (STANDSTILL + h * v))
                              + p["ploeg_kd"] * (v_ahead - v - h * a) + self._accel(front))
        return u_prev + du * self.dt

    def desired_gap(self, speed: np.ndarray) -> np.ndarray:
        return STANDSTILL + self.p["ploeg_h"][1:] * speed


class Flatbed(_PlexeBase):
    """FLATBED: predecessor and leader speeds from beacons, radar gap."""

    name = "flatbed"
    uses = ("leader", "front")

    def desired_gap(self, speed: np.ndarray) -> np.ndarray:
        """Steady state (every speed equal): gap = d."""
        return np.broadcast_to(self.p["flatbed_d"][1:], speed.shape)

    def law(self, view, sensors):
        p = self.p
        front, leader = self._received(view, "front"), self._received(view, "leader")
        own = sensors.own
        v, a = own[..., SPD], own[..., ACC]
        with np.errstate(invalid="ignore"):
            return (-p["flatbed_ka"] * a + p["flatbed_kv"] * (front[SPD] - v)
                    + p["flatbed_kp"] * (sensors.gap - p["flatbed_d"] - p["flatbed_h"] * (v - leader[SPD])))


class Consensus(_PlexeBase):
    """CONSENSUS (Santini et al., IEEE TVT 2017) as SUMO's CC model computes it.

    For follower i with neighbours j (L_ij = alpha_ij > 0), deg_i = sum_j L_ij, the
    reference speed v_0 (the leader's, from its beacon; without a leader link, the
    predecessor's), positions predicted to the end of the step (own: x_i + v_i dt;
    neighbour: x_j + (age_ij + dt) v_j) and the desired distances

        d_ij = +sum_{k=j..i-1} (h_k v_0 + L_k + s0)   for j ahead (j < i),
        d_ij = -sum_{k=i..j-1} (h_k v_0 + L_k + s0)   for j behind,

    (L_k the vehicle lengths, s0 = 15 m in SUMO), the command is

        u_i = [ -b_i (v_i - v_0)
                - (1/deg_i) sum_j K_ij L_ij d_ij
                - (1/deg_i) sum_j K_ij L_ij sgn(j - i) |P_i - P_j| ] / 1000

    with SUMO's gains in its units: b = 1800, h = 0.8 s, K = 460 (vehicle 1 <- leader),
    80 (others <- leader), 860 (between followers). The steady gap is s0 + h_{i-1} v_0.
    """

    name = "consensus"
    uses = ()
    linear = False  # |P_i - P_j|
    SCALE = 1e-3  # SUMO divides the consensus sum by 1000 (its gains carry the factor)

    def __init__(self, links, params, dt, fallback=Fallback()):
        super().__init__(links, params, dt, fallback)
        rec, snd = links.receiver, links.sender
        self.k = np.where(snd == 0, np.where(rec == 1, params["consensus_k_first"][rec],
                                             params["consensus_k_leader"][rec]),
                          params["consensus_k_neighbour"][rec])
        self.kl = self.k * links.weight
        self.degree = np.bincount(rec, weights=links.weight, minlength=links.n)
        self.sign = np.sign(snd - rec).astype(float)
        # Offsets of d_ij: sum over the vehicles between, of (h_k, L_k + s0).
        h, length, s0 = params["consensus_h"], params["vehicle_length"], params["consensus_standstill"]
        lo, hi = np.minimum(rec, snd), np.maximum(rec, snd)
        cum_h = np.concatenate([[0.0], np.cumsum(h)])
        cum_c = np.concatenate([[0.0], np.cumsum(length + s0)])
        toward = np.where(snd < rec, 1.0, -1.0)
        self.d_h = toward * (cum_h[hi] - cum_h[lo])  # (E,) coefficient of v_0
        self.d_c = toward * (cum_c[hi] - cum_c[lo])  # (E,) constant part [m]
        has_leader = self.leader_link >= 0
        self.reference_link = np.where(has_leader, self.leader_link, self.front_link)

    def desired_gap(self, speed: np.ndarray) -> np.ndarray:
        """Steady state (all at the leader's speed): s0 + h_{i-1} v."""
        return self.p["consensus_standstill"][1:] + self.p["consensus_h"][:-1] * speed

    def law(self, view, sensors):
        p = self.p
        rec = self.links.receiver
        own = sensors.own
        v, x = own[..., SPD], own[..., POS]
        ref = view.sender[SPD][:, np.maximum(self.reference_link, 0)]  # (B, N) v_0 as each follower knows it
        v0_link = ref[:, rec]  # (B, E)
        age = np.asarray(view.age)
        predicted_j = view.sender[POS] + (age + self.dt) * view.sender[SPD]
        predicted_i = (x + v * self.dt)[:, rec]
        desired = self.d_h * v0_link + self.d_c
        actual = self.sign * np.abs(predicted_i - predicted_j)
        per_link = self.kl * (desired + actual)
        sums = self.links.receiver_sum(per_link)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = (-p["consensus_b"] * (v - ref) - sums / self.degree) * self.SCALE
        return u


PARAMETER_DEFAULTS = {
    # name: (default, unit, meaning) — SUMO CC model defaults
    "cc_kp": (1.0, "1/s", "cruise-control speed gain"),
    "cc_accel": (1.5, "m/s^2", "cruise-control acceleration bound"),
    "cc_decel": (1.5, "m/s^2", "cruise-control deceleration bound"),
    "cc_desired_speed": (36.111, "m/s", "cruise-control set speed (130 km/h)"),
    "acc_headway": (1.5, "s", "ACC time headway h"),
    "acc_lambda": (0.1, "1/s", "ACC gain lambda"),
    "spacing": (5.0, "m", "CACC constant spacing"),
    "c1": (0.5, "-", "CACC weight of the leader C1"),
    "xi": (1.0, "-", "CACC damping ratio xi"),
    "omega_n": (0.2, "rad/s", "CACC bandwidth omega_n"),
    "ploeg_h": (0.5, "s", "PLOEG time headway h"),
    "ploeg_kp": (0.2, "1/s^2", "PLOEG gap gain k_p"),
    "ploeg_kd": (0.7, "1/s", "PLOEG speed gain k_d"),
    "flatbed_ka": (2.4, "1/s", "FLATBED acceleration gain"),
    "flatbed_kv": (0.6, "1/s", "FLATBED speed gain"),
    "flatbed_kp": (12.0, "1/s^2", "FLATBED gap gain"),
    "flatbed_h": (4.0, "s", "FLATBED headway on the speed difference to the leader"),
    "flatbed_d": (5.0, "m", "FLATBED distance"),
    "use_controller_acceleration": (1.0, "-", "1: use neighbours' commanded accelerations, 0: actual"),
    "consensus_b": (1800.0, "1/s x 1000", "CONSENSUS speed gain b"),
    "consensus_h": (0.8, "s", "CONSENSUS time headway h"),
    "consensus_k_first": (460.0, "1/s^2 x 1000", "CONSENSUS gain of vehicle 1 on the leader"),
    "consensus_k_leader": (80.0, "1/s^2 x 1000", "CONSENSUS gain of followers 2.. on the leader"),
    "consensus_k_neighbour": (860.0, "1/s^2 x 1000", "CONSENSUS gain between followers"),
    "consensus_standstill": (15.0, "m", "CONSENSUS standstill distance s0"),
}

CONTROLLERS = {"acc": Acc, "cacc": Cacc, "ploeg": Ploeg, "flatbed": Flatbed, "consensus": Consensus}
