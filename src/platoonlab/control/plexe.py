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

The laws are written once, as the scalar kernels of :mod:`.plexe_kernels`; the classes
here hold each law's coefficients and parameters, and their ``step`` (the numpy engine's
protocol) runs those kernels over every run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.arrays import link_ends
from ..core.jitable import FirstTypes, kernel_module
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
        self._ends = link_ends(links)  # CONSENSUS sums over every link
        self._packed: dict[int, tuple] = {}  # the kernels' arrays (plexe_kernels.pack), per run count

    def init(self, n_runs: int) -> "RampState | None":
        """acc-ramp: the ramp's time gap h [s] (0 while the law drives alone) and the radar's
        relative speed of the previous step [m/s] (NaN before the first), (B, N) each."""
        if self.fallback.kind == "acc-ramp":
            return RampState(h=np.zeros((n_runs, self.links.n)), rel_prev=np.full((n_runs, self.links.n), np.nan))
        return None

    def step(self, view: LinkView, sensors: Sensors, state: "RampState | None"):
        """The kernels' command (plexe_kernels.command) for every run, on copies: the view,
        the sensors and ``state`` are left as they were."""
        plexe_kernels = kernel_module("platoonlab.control.plexe_kernels")
        n_runs = sensors.own.shape[0]
        packed = self._packed.get(n_runs)
        if packed is None:
            packed = self._packed[n_runs] = plexe_kernels.pack(self, n_runs, np.zeros(self.links.n), None)
            self._command = FirstTypes(plexe_kernels.command_runs)
        np.copyto(packed.gap, sensors.gap)
        np.copyto(packed.rel_speed, sensors.rel_speed)
        if state is not None:
            np.copyto(packed.ramp_h, state.h)
            np.copyto(packed.ramp_rel, state.rel_prev)
        u = np.zeros((n_runs, self.links.n))
        age = np.ascontiguousarray(np.broadcast_to(view.age, (n_runs, self.links.size)), dtype=float)
        self._command(packed, self._ends, np.ascontiguousarray(view.sender.transpose(1, 2, 0)), age,
                      np.ascontiguousarray(sensors.own, dtype=float), u)
        if state is not None:
            state = RampState(h=packed.ramp_h.copy(), rel_prev=packed.ramp_rel.copy())
        return u, state


@dataclass
class RampState:
    """The acc-ramp fallback's state (docs/plexe.md "Graceful degradation"), (B, N) each."""

    h: np.ndarray  # [s] the ramp's time gap, 0 while the law drives alone
    rel_prev: np.ndarray  # [m/s] the radar's relative speed of the previous step (NaN: none yet)


class Acc(_PlexeBase):
    """ACC: radar only (no beacons)."""

    name = "acc"
    linear = False  # the cruise-control override is a min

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


class Ploeg(_PlexeBase):
    """PLOEG: constant time-headway CACC, the predecessor's acceleration from its beacon."""

    name = "ploeg"
    uses = ("front",)

    def desired_gap(self, speed: np.ndarray) -> np.ndarray:
        return STANDSTILL + self.p["ploeg_h"][1:] * speed


class Flatbed(_PlexeBase):
    """FLATBED: predecessor and leader speeds from beacons, radar gap."""

    name = "flatbed"
    uses = ("leader", "front")

    def desired_gap(self, speed: np.ndarray) -> np.ndarray:
        """Steady state (every speed equal): gap = d."""
        return np.broadcast_to(self.p["flatbed_d"][1:], speed.shape)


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
