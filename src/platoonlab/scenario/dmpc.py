"""Build the DMPC platoon controller (``controller.type = "dmpc"``) from a scenario.

Refused here, naming the field, before anything runs: a missing solver (the [mpc] extra),
a period off the step grid, a topology without the leader's link to every follower
(Assumption 3), a spacing policy other than constant distance (the paper's d_0), time
constants not above T (eq. 10), bounds that exclude the leader's reference, a terminal
radius larger than Lemma 1 allows.
"""

from __future__ import annotations

import importlib.util

import numpy as np

from ..attacks.channel import DelayInjection
from ..attacks.payload import Falsification, Replay
from ..control.dmpc.controller import DmpcController, DmpcParams, neighbour_links
from ..control.dmpc.model import DmpcVehicle
from ..control.dmpc.problem import Bounds
from ..control.dmpc.terminal import largest_epsilon, terminal_ingredients
from ..control.dmpc.trajectories import LeaderPlan
from ..core.errors import InputError
from ..core.timegrid import TimeGrid, to_steps
from ..network.beacons import BeaconConfig
from ..network.topology import Links
from ..vehicles.dynamics import VehicleParams, make_integrator
from . import schema as S

SOLVER_MODULES = {"fast": ("daqp", "clarabel"), "cvxpy": ("cvxpy", "clarabel")}


def check_solver(solver: str) -> None:
    missing = [name for name in SOLVER_MODULES[solver] if importlib.util.find_spec(name) is None]
    if missing:
        from ..core.extras import install_command

        raise InputError(f"the {solver} DMPC solver needs {', '.join(missing)}: {install_command('mpc')}",
                         field="controller.solver")


def _matrix(w) -> np.ndarray:
    return np.diag(np.asarray(w, float)) if isinstance(w, list) else float(w) * np.eye(3)


def _lag_field(sc: S.Scenario, i: int) -> str:
    return f"platoon.lag[{i}]" if isinstance(sc.platoon.lag, list) else "platoon.lag"


def _check_horizon(N: int) -> None:
    """Refuse, before any matrix is made, a horizon whose prediction matrices cannot fit in
    memory: at least one dense (N + 1) x 3 x N float64 block (what horizon = 1e6 failed to
    allocate: 21.8 TiB). (A horizon longer than the run is allowed: the leader's plan holds
    its reference's last value.)"""
    from ..core.resources import available_memory, gib

    need = 24 * (N + 1) * N
    memory = available_memory()
    if memory is not None and need > memory:
        raise InputError(f"a horizon of {N} periods needs ~{gib(need)} of prediction matrices, {gib(memory)} "
                         "is available", field="controller.horizon")


def build_dmpc(spec: S.DmpcSpec, sc: S.Scenario, links: Links, vehicles: VehicleParams, grid: TimeGrid,
               v_ref: np.ndarray, a_ref: np.ndarray, leader_gain: float, network, attacks: list,
               integrator: str) -> DmpcController:
    check_solver(spec.solver)
    dt, n = grid.dt, links.n
    every = to_steps(spec.period, dt, "controller.period", allow_zero=False)
    T, N = every * dt, spec.horizon
    _check_horizon(N)
    if not isinstance(sc.spacing, S.ConstantDistance):
        raise InputError("the DMPC keeps the paper's constant distance d_0: use constant-distance",
                         field="spacing" if sc.spacing is None else "spacing.type")
    offset = np.concatenate([[0.0], np.cumsum(vehicles.length[:-1] + sc.spacing.distance)])  # p_0 - p_i,des
    lacking = [i for i in range(1, n) if not np.any((links.receiver == i) & (links.sender == 0))]
    if lacking:
        raise InputError(f"the DMPC needs the leader's plan at every follower (Assumption 3): vehicle(s) "
                         f"{', '.join(map(str, lacking))} lack the link i <- 0", field="topology")
    for i, lag in enumerate(vehicles.lag):
        if lag <= T:
            raise InputError(f"varsigma {lag:g} s must exceed T = {T:g} s (1 - T/varsigma of eq. (10) would not "
                             "be positive)", field=_lag_field(sc, i))
    Q, M, Nw, R = _matrix(spec.weights.Q), _matrix(spec.weights.M), _matrix(spec.weights.N), float(spec.weights.R)
    models = [DmpcVehicle(float(lag)).discrete(T) for lag in vehicles.lag]
    terms = [terminal_ingredients(A, B, Q, np.array([[R]])) for A, B in models]
    bounds = [Bounds(u=(float(lo), float(hi)), v=tuple(spec.speed), a=tuple(spec.accel), jerk=tuple(spec.jerk))
              for lo, hi in zip(vehicles.u_min, vehicles.u_max)]
    largest = _largest_eps(spec, vehicles, models, terms, v_ref, a_ref, T)
    eps = _eps(spec, largest, n)

    def make_problem(i: int, radius: float):
        from ..control.dmpc.fast import FastFollowerProblem
        from ..control.dmpc.problem import FollowerProblem

        nb = neighbour_links(links, i)
        weights = [float(links.weight[e]) for e in nb]
        offsets = [np.array([offset[links.sender[e]] - offset[i], 0.0, 0.0]) for e in nb]  # d_ij
        Problem = FastFollowerProblem if spec.solver == "fast" else FollowerProblem
        problem = Problem(*models[i], terms[i].P, T, N, Q, R, M, Nw, weights, offsets, bounds[i], radius,
                          spec.jerk_per_step)
        problem.warm_start = False  # a run must not depend on what the solver saw before
        return problem

    leader_only = VehicleParams(vehicles.lag[:1], vehicles.length[:1], vehicles.u_min[:1], vehicles.u_max[:1])
    # The leader plans with its own integrator; under the nonlinear model with feedback
    # linearization it plans with the lag model (8) that the linearization produces (exact
    # for its exact mass, and 80 times cheaper than the RK4 substeps).
    planner = "zoh" if integrator == "rk4" else integrator
    plan = LeaderPlan(make_integrator(planner, leader_only, dt), v_ref, a_ref, leader_gain, every, N + 1)
    payload = [a for a in attacks if isinstance(a, (Falsification, Replay))]
    replays = tuple((tuple(a.targets), a.schedule, int(round(a.lag / dt))) for a in payload if isinstance(a, Replay))
    depth = _oldest_arrival(network, attacks, dt) + every + max([r[2] for r in replays], default=0) + 2
    params = DmpcParams(
        links=links, dt=dt, every=every, horizon=N, varsigma=np.asarray(vehicles.lag, float),
        A=np.stack([A for A, _ in models]), B=np.stack([B[:, 0] for _, B in models]),
        K=np.stack([t.K[0] for t in terms]), P=np.stack([t.P for t in terms]), eps=eps, offset=offset,
        Q=Q, R=R, M=M, Nw=Nw, leader_plan=plan, depth=depth, replays=replays, payload_attacks=bool(payload))
    controller = DmpcController(params, make_problem, spec.solver)
    controller.spec = spec
    controller.eps_largest = largest
    return controller


def _largest_eps(spec: S.DmpcSpec, vehicles: VehicleParams, models, terms, v_ref, a_ref, T: float):
    """Lemma 1: per follower, the largest eps_i with Omega_i(eps_i) inside the constraints (17)
    along the leader's reference (x_des = [., v_0, a_0], u_des by (16) with u_0 = a_0; for a
    leader that changes speed, the range of its profile: an approximation, exact for a
    constant speed)."""
    v_lo, v_hi = spec.speed
    if not (v_lo < v_ref.min() and v_ref.max() < v_hi):
        raise InputError(f"the leader's reference speed [{v_ref.min():g}, {v_ref.max():g}] m/s must lie inside "
                         f"the speed bounds {list(spec.speed)}", field="controller.speed")
    # The leader's jerk through its lag: |a_0'| = |u_0 - a_0| / varsigma_0 <= spread(a_ref) / varsigma_0
    # (its command follows a_ref; a step of a_ref is smoothed by the lag, eq. 8).
    spread = float(a_ref.max() - a_ref.min()) / float(vehicles.lag[0])
    leader_jerk = np.array([-spread, spread])
    for name, (lo, hi), ref in (("controller.accel", spec.accel, a_ref),
                                ("controller.jerk", spec.jerk, leader_jerk * (T if spec.jerk_per_step else 1.0))):
        if not (lo < ref.min() and ref.max() < hi):
            raise InputError("needs lower < the leader's reference < upper (the desired trajectory must be "
                             "admissible)", field=name)
    per_second = 1.0 / T if spec.jerk_per_step else 1.0  # largest_epsilon bounds (a(k+1) - a(k)) / T
    out = [np.nan]
    for i in range(1, vehicles.n):
        if not (vehicles.u_min[i] < a_ref.min() and a_ref.max() < vehicles.u_max[i]):
            raise InputError("the desired input u_des (16) must lie inside [u_min, u_max]", field="platoon.u_min")
        A, B = models[i]
        err = {"speed": (v_lo - v_ref.min(), v_hi - v_ref.max()),
               "accel": (spec.accel[0] - a_ref.min(), spec.accel[1] - a_ref.max()),
               "input": (vehicles.u_min[i] - a_ref.min(), vehicles.u_max[i] - a_ref.max()),
               "jerk": ((spec.jerk[0] * per_second - leader_jerk.min()), (spec.jerk[1] * per_second - leader_jerk.max()))}
        out.append(largest_epsilon(terms[i], A, B, T, err))
    return np.array(out)


def _eps(spec: S.DmpcSpec, largest: np.ndarray, n: int) -> np.ndarray:
    if spec.eps == "auto":
        return largest.copy()
    given = [float(spec.eps)] * (n - 1) if not isinstance(spec.eps, list) else [float(e) for e in spec.eps]
    if len(given) != n - 1:
        raise InputError(f"needs {n - 1} values (one per follower), got {len(given)}", field="controller.eps")
    for i, (e, top) in enumerate(zip(given, largest[1:])):
        if e > top * (1 + 1e-12):
            field = "controller.eps" if not isinstance(spec.eps, list) else f"controller.eps[{i}]"
            raise InputError(f"{e:g} exceeds the largest radius {top:.4g} for follower {i + 1} (Lemma 1: the "
                             "terminal set must lie inside the constraints)", field=field)
    return np.array([np.nan] + given)


def _oldest_arrival(network, attacks: list, dt: float) -> int:
    """Steps: how old a beacon may be when it arrives (the network's delay buffer)."""
    if isinstance(network, BeaconConfig):
        extra = max([a.extra for a in attacks if isinstance(a, DelayInjection)], default=0.0)
        return int(np.ceil((network.channel.max_latency + extra) / dt - 1e-9)) + 1
    bound = max([getattr(law, "bound", 0.0) for law in network.laws], default=0.0)
    return int(np.ceil(bound / dt)) + 2
