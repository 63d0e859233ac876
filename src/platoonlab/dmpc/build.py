"""From a DMPC scenario to the inputs of :func:`platoonlab.control.dmpc.simulate.simulate_dmpc`.

Everything a run would refuse is refused here (``check_dmpc``), before anything is written:
delays above the bound (N - 1) T of Assumption 4, a terminal radius larger than Lemma 1
allows, a leader speed outside the speed bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.dmpc.delays import ChannelDelays, NoDelays, SequenceDelays
from ..control.dmpc.model import DmpcVehicle
from ..control.dmpc.plant import LinearPlant, NonlinearPlant
from ..control.dmpc.problem import Bounds
from ..control.dmpc.terminal import largest_epsilon, terminal_ingredients
from ..core.errors import InputError
from ..core.rng import RunKey
from .schema import DmpcScenario


@dataclass
class DmpcSetup:
    varsigma: list[float]
    x0: list[np.ndarray]
    neighbours: dict[int, list[int]]
    weights: dict[int, list[float]]
    Q: np.ndarray
    R: float
    M: np.ndarray
    Nw: np.ndarray
    bounds: Bounds
    eps: list[float]
    eps_largest: list[float]
    steps: int
    delays: object
    plants: dict
    vehicles: list[DmpcVehicle]

    def kwargs(self, sc: DmpcScenario) -> dict:
        return dict(varsigma=self.varsigma, x0=self.x0, neighbours=self.neighbours, T=sc.T, N=sc.horizon, d0=sc.d0,
                    steps=self.steps, eps=self.eps, Q=self.Q, R=self.R, M=self.M, Nw=self.Nw, a=self.weights,
                    bounds=self.bounds, jerk_per_step=sc.bounds.jerk_per_step, solver=sc.solver,
                    delays=self.delays, plants=self.plants)


def _matrix(w) -> np.ndarray:
    return np.diag(np.asarray(w, float)) if isinstance(w, list) else float(w) * np.eye(3)


def largest_eps(sc: DmpcScenario, vehicle: DmpcVehicle, Q, R) -> float:
    """Lemma 1: the largest eps_i with Omega_i(eps_i) inside the constraints (17) around the
    leader's constant speed (x_des = [., v_0, 0], u_des = 0, eq. (16))."""
    b = sc.bounds
    A, B = vehicle.discrete(sc.T)
    term = terminal_ingredients(A, B, Q, np.array([[R]]))
    jerk_scale = 1.0 / sc.T if b.jerk_per_step else 1.0  # largest_epsilon takes (a(k+1) - a(k)) / T
    v0 = sc.leader.speed
    return largest_epsilon(term, A, B, sc.T, {"speed": (b.v[0] - v0, b.v[1] - v0), "accel": tuple(b.a),
                                              "input": tuple(b.u),
                                              "jerk": (b.jerk[0] * jerk_scale, b.jerk[1] * jerk_scale)})


def setup_of(sc: DmpcScenario) -> DmpcSetup:
    n = len(sc.vehicles)
    b = sc.bounds
    v0 = sc.leader.speed
    if not b.v[0] < v0 < b.v[1]:
        raise InputError(f"the leader's speed {v0:g} m/s must lie inside bounds.v = {b.v}", field="leader.speed")
    for name in ("u", "a"):
        lo, hi = getattr(b, name)
        if not lo < 0 < hi:
            raise InputError("needs lower < 0 < upper (the desired u_des = a_des = 0 must be admissible)",
                             field=f"bounds.{name}")
    if not b.jerk[0] < 0 < b.jerk[1]:
        raise InputError("needs lower < 0 < upper", field="bounds.jerk")
    Q, M, Nw = _matrix(sc.weights.Q), _matrix(sc.weights.M), _matrix(sc.weights.N)
    vehicles = [DmpcVehicle(sc.leader.varsigma)] + [
        DmpcVehicle(v.varsigma, mass=v.mass, area=v.area, drag=v.drag, rolling=v.rolling) for v in sc.vehicles]
    for i, v in enumerate(vehicles):
        if v.varsigma <= sc.T:
            where = "leader.varsigma" if i == 0 else f"vehicles[{i - 1}].varsigma"
            raise InputError(f"varsigma {v.varsigma:g} s must exceed T = {sc.T:g} s (1 - T/varsigma of eq. (10) "
                             "would not be positive)", field=where)
    largest = [largest_eps(sc, vehicles[i], Q, sc.weights.R) for i in range(1, n + 1)]
    if sc.eps == "auto":
        eps = largest
    else:
        eps = [float(sc.eps)] * n if not isinstance(sc.eps, list) else [float(e) for e in sc.eps]
        for i, (e, top) in enumerate(zip(eps, largest)):
            if e > top * (1 + 1e-12):
                field = "eps" if not isinstance(sc.eps, list) else f"eps[{i}]"
                raise InputError(f"{e:g} exceeds the largest radius {top:.4g} for follower {i + 1} (Lemma 1: the "
                                 "terminal set must lie inside the constraints)", field=field)
    neighbours = {i: list(nb) for i, nb in enumerate(sc.topology.neighbours, start=1)}
    a = sc.topology.a
    weights = {i: ([float(a)] * len(neighbours[i]) if not isinstance(a, list) else [float(w) for w in a[i - 1]])
               for i in neighbours}
    N, T = sc.horizon, sc.T
    d = sc.delays
    if d.type == "none":
        delays = NoDelays()
    elif d.type == "sequence":
        delays = SequenceDelays(d.values, T, N, field="delays.values")
    else:
        links = [(i, j) for i in neighbours for j in [0, *neighbours[i]]]
        seed = RunKey(sc.seed, 0).sequence("dmpc/channel")  # the seeding rule of docs/conventions.md
        delays = ChannelDelays(links, T, N, d.latency.low, d.latency.high, d.loss, seed, field="delays")
    if sc.plant.type == "linear":
        plants = {i: LinearPlant(vehicles[i], T) for i in range(1, n + 1)}
    else:
        plants = {i: NonlinearPlant(vehicles[i], T, sc.plant.mass_error, sc.plant.substeps) for i in range(1, n + 1)}
    x0 = [np.array([sc.leader.position, v0, 0.0])] + [np.array(v.state, float) for v in sc.vehicles]
    steps = int(round(sc.duration / T))
    if steps < 1:
        raise InputError("shorter than one sample T", field="duration")
    bounds = Bounds(u=tuple(b.u), v=tuple(b.v), a=tuple(b.a), jerk=tuple(b.jerk))
    return DmpcSetup([v.varsigma for v in vehicles], x0, neighbours, weights, Q, float(sc.weights.R), M, Nw, bounds,
                     eps, largest, steps, delays, plants, vehicles)


def check_dmpc(loaded) -> None:
    """Build what a run would build, raising InputError located in the scenario file."""
    try:
        setup_of(loaded.scenario)
    except InputError as exc:
        raise exc.located(source=loaded.source) from None
