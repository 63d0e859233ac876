"""Resilient consensus with collaborative detection (Petrillo 2018 seed, "Resilient
Cooperative Control Strategy" and Algorithm 1; Petrillo, Pescapé, Santini, Computer
Communications 122, 2018).

For follower i, neighbours j (alpha_ij > 0), the leader's speed v0 (from its beacon),
information ages tau_ij(t) and the spacing policy s_ij:

    d_ij(t)     = r_i(t) - r_j(t - tau_ij(t)) - s_ij
    gamma_ij(t) = d_ij(t) - tau_ij(t) v0          (the information age compensated)
    u_i(t)      = -b (v_i(t) - v0) - (1/Delta_i) sum_{j not in M_i} k_ij alpha_ij gamma_ij(t)

Algorithm 1 (collaborative detection), at every step: the belief
d_bar_i = (1/Delta_i) sum_j alpha_ij gamma_ij, and every follower j (the leader is
trusted) with eps_ij = |d_bar_i - gamma_ij| > delta is added to M_i; from then on its
information is discarded (``mitigation``; off: flags are recorded, nothing discarded).

The law and Algorithm 1 are written once, as the scalar kernels of
:mod:`.resilient_kernels`; the class here holds the settings, and its ``step`` (the
numpy engine's protocol) runs those kernels over every run.

Choices where the seed is silent (documented):
- Delta_i and the belief run over the links not yet in M_i (a discarded neighbour stops
  corrupting the belief and the normalization keeps the consensus gain);
- the seed flags every j of one pass against the same belief (``sequential = false``).
  With many neighbours one liar shifts the belief and honest neighbours cross delta in
  the same pass; ``sequential = true`` (beyond the seed) flags the worst neighbour,
  recomputes the belief and repeats;
- optional re-admission (beyond the seed): a flagged j whose eps stays below
  ``readmit_below`` for ``readmit_after`` seconds is trusted again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.arrays import LinkEnds, link_ends
from ..core.history import FIELDS, POS, SPD
from ..core.jitable import FirstTypes, kernel_module
from ..network.topology import Links
from ..network.view import LinkView


@dataclass
class DetectionState:
    flagged: np.ndarray  # (B, E) j in M_i
    first_flag: np.ndarray  # (B, E) time of the first flag [s] (nan: never)
    epsilon: np.ndarray  # (B, E) |d_bar_i - gamma_ij| of the last step [m]
    calm: np.ndarray  # (B, E) time eps has stayed below readmit_below [s]


@dataclass(frozen=True)
class DetectionParams:
    """Algorithm 1's settings (see the module docstring)."""

    delta: float  # threshold on eps [m]
    mitigation: bool  # discard the information of flagged senders
    sequential: bool  # flag the worst neighbour first, then recompute the belief
    readmit_below: float | None  # [m] re-admit below this eps ... (None: never)
    readmit_after: float  # ... held for this long [s]
    dt: float  # step [s]


def _kernels():
    """control/resilient_kernels.py, the law's and Algorithm 1's one statement (imports Numba if present)."""
    return kernel_module("platoonlab.control.resilient_kernels")


def collaborative_detection(gamma: np.ndarray, weight: np.ndarray, can_flag: np.ndarray, receiver: np.ndarray,
                            n_receivers: int, state: DetectionState, t: float,
                            params: DetectionParams) -> DetectionState:
    """One step of Algorithm 1 for every receiver at once (the kernels' ``_algorithm_1``).

    gamma: (B, E) the delay-compensated spacing error each receiver reads on each link [m];
    weight: (E,) or (B, E) a_ij (0: the link takes no part); can_flag: (E,) or (B, E) links
    that may be flagged (the leader's may not); receiver: (E,) of n_receivers.
    Returns the new flags, first-flag times, eps [m] and re-admission clocks (``state`` is kept).
    """
    B, E = gamma.shape
    new = DetectionState(*(np.array(x, copy=True, order="C") for x in (
        state.flagged, state.first_flag, state.epsilon, state.calm)))
    kernels = _kernels()
    arrays = kernels.detection_arrays(new, np.ascontiguousarray(gamma, dtype=float), n_receivers, params)
    ends = LinkEnds(np.zeros(E, np.int64), np.ascontiguousarray(receiver, np.int64))
    kernels.detection_runs(arrays, ends, np.ascontiguousarray(np.broadcast_to(weight, (B, E)), dtype=float),
                           np.ascontiguousarray(np.broadcast_to(can_flag, (B, E)), dtype=np.bool_), t)
    return new


class ResilientConsensus:
    linear = False
    needs_radar = False
    link_records = ("epsilon", "flagged")
    name = "resilient-consensus"
    detector = "seed"

    def __init__(self, links: Links, d_const: np.ndarray, d_speed: np.ndarray, b: np.ndarray, k: np.ndarray,
                 dt: float, delta: float = 0.5, mitigation: bool = True, sequential: bool = False,
                 readmit_below: float | None = None, readmit_after: float = 1.0):
        """b: (N,) [1/s]; k: (E,) [1/s^2]; d_const, d_speed: spacing s_ij = d_const + d_speed v_i."""
        self.links, self.dt = links, dt
        self.d_const, self.d_speed = d_const, d_speed
        self.b, self.k = b, k
        self.params = DetectionParams(delta, mitigation, sequential, readmit_below, readmit_after, dt)
        self.delta, self.mitigation, self.sequential = delta, mitigation, sequential
        self.readmit_below, self.readmit_after = readmit_below, readmit_after
        rec, snd = links.receiver, links.sender
        leader_link = np.full(links.n, -1)
        leader_link[rec[snd == 0]] = np.flatnonzero(snd == 0)
        missing = np.flatnonzero(leader_link[1:] < 0) + 1
        if missing.size:
            raise ValueError(f"the resilient controller needs the leader's speed: vehicle(s) "
                             f"{', '.join(map(str, missing))} lack the link i <- 0")
        self.v0_link = np.maximum(leader_link, 0)[rec]  # (E,) the leader link of each link's receiver
        self.v0_vehicle = np.maximum(leader_link, 0)  # (N,)
        self.can_flag = snd != 0
        self._ends = link_ends(links)
        self._packed: dict[int, tuple] = {}  # the kernels' arrays (resilient_kernels.pack), per run count

    def init(self, n_runs: int) -> DetectionState:
        E = self.links.size
        return DetectionState(np.zeros((n_runs, E), bool), np.full((n_runs, E), np.nan), np.zeros((n_runs, E)),
                              np.zeros((n_runs, E)))

    def link_values(self, state: DetectionState) -> np.ndarray:
        return np.stack([state.epsilon, state.flagged])

    def link_fields(self) -> np.ndarray:
        """(F, E) which payload fields the controller reads on each link (analysis/detection.py
        uses it to tell an attack that changes what the controller reads from one that does
        not): the law and Algorithm 1 read positions, and the leader's speed v0 on i <- 0."""
        reads = np.zeros((len(FIELDS), self.links.size), bool)
        reads[POS] = True
        reads[SPD, self.v0_link] = True
        return reads

    def step(self, view: LinkView, sensors, state: DetectionState):
        """The kernels' command (resilient_kernels.command) for every run, on copies: the view,
        the sensors and ``state`` are left as they were."""
        kernels = _kernels()
        n_runs = sensors.own.shape[0]
        packed = self._packed.get(n_runs)
        if packed is None:
            packed = self._packed[n_runs] = kernels.pack(self, n_runs)
            self._command = FirstTypes(kernels.command_runs)
        new = type(state)(*(np.array(x, copy=True, order="C") for x in vars(state).values()))
        packed = kernels.with_state(packed, new)
        u = np.zeros((n_runs, self.links.n))
        age = np.ascontiguousarray(np.broadcast_to(view.age, (n_runs, self.links.size)), dtype=float)
        self._command(packed, self._ends, np.ascontiguousarray(np.moveaxis(view.sender, 0, -1)), age,
                      np.ascontiguousarray(sensors.own, dtype=float), float(sensors.time), u)
        return u, new
