"""The DMPC of Yan et al. 2020 as a platoon controller on the one engine (docs/dmpc.md).

Every period T (``every`` simulation steps; the command is held in between), Algorithm 1:

* at an optimization instant k (the waiting mechanism of :mod:`.waiting` decides when),
  follower i outside its terminal set Omega_i(eps_i) solves Problem 1 (21)-(22) from its
  measured state with the assumed trajectories (23), publishes x*_i(.|k) and applies
  u*_i(k + p | k) for p = 0..n_k (line 5; mode "solved", then "stored"); inside, it applies
  the terminal law u_i = K_i x~_i + u_i,des (line 8; mode "terminal") and publishes its
  terminal-law prediction;
* a failed solve (Problem 1 infeasible: Assumption 5 fails, or a solver failure) falls back
  to Problem 1 without (21f) ("relaxed"), else the previous plan's remaining inputs
  ("shifted"), else the terminal law ("terminal law").

Information (DESIGN §3): the trajectories travel on the beacon network. The controller
keeps the log of the trajectories every vehicle published at each control instant; on a
link whose freshest beacon was generated at step g the receiver holds the sender's
trajectory as of g (the newest made before g). A payload attack reaches it: the
trajectory moves by what the attack did to the beacon's state fields (received minus true
state at g: a falsified position shifts every position of the trajectory), and a replayed
beacon carries the trajectory of the replayed instant. The desired trajectory is the
leader's plan (Assumption 3), rolled forward from the leader's freshest beacon by
:class:`.trajectories.LeaderPlan`; u_des by (16).

Assumed trajectories are re-anchored at every optimization instant: x^a_j(.|k) is the newer
of the trajectory received from j and the receiver's previous x^a_j, shifted to k and
continued by j's terminal law (23). A link without new information (stale) is thus shifted
once more, as the paper prescribes.

The state is replaced, never changed in place, so a step is a pure function of its inputs;
the solvers start afresh at every solve, so a run does not depend on the others in the
batch. Wall times and solver outcomes are kept on the controller object as diagnostics,
outside the results.
"""

from __future__ import annotations

import time
import warnings
from collections import Counter
from dataclasses import dataclass

import numpy as np

from ...core.kernels import kernel
from ...network.topology import Links
from .problem import objective
from .trajectories import LeaderPlan, desired_input, rollout, shifted
from .waiting import fresh_links, generation_steps, ready_followers

SOLVED, TERMINAL, SHIFTED, FALLBACK_LAW, STORED, RELAXED = range(6)
MODE_NAMES = {SOLVED: "solved", TERMINAL: "terminal", SHIFTED: "shifted plan", FALLBACK_LAW: "terminal law (fallback)",
              STORED: "stored plan", RELAXED: "relaxed (no terminal constraint)"}
RELAXED_EPS = float("inf")  # Problem 1 without the terminal constraint (21f)

VEHICLE_RECORDS = (
    "dmpc_mode",  # MODE_NAMES code of the command applied at this step
    "dmpc_cost",  # J*_i(k) of (22) where follower i solved Problem 1 at this step
    "dmpc_n_k",  # at an optimization instant: n_k of the round that just ended [periods T]
    "dmpc_n_i_k",  # ... and n^i_k, follower i's own wait (the first n with all its links fresh)
    "dmpc_solves",  # cumulative: Problem 1 solves (attempts)
    "dmpc_relaxed",  # cumulative fallbacks of each kind
    "dmpc_shifted",
    "dmpc_terminal_law",
    "dmpc_stale",  # cumulative: links of follower i without the round's information at an instant
    "dmpc_rounds",  # cumulative: optimization instants (the same for every follower)
    "dmpc_cost_increases",  # cumulative: instants where sum_i J*_i rose (Theorem 2; every follower)
)


@dataclass(frozen=True)
class DmpcParams:
    """Everything the controller needs, as arrays (built by platoonlab.scenario.dmpc)."""

    links: Links
    dt: float  # simulation step [s]
    every: int  # T = every * dt
    horizon: int  # N [periods T]
    varsigma: np.ndarray  # (n,) engine time constants [s]
    A: np.ndarray  # (n, 3, 3) eq. (10) with period T
    B: np.ndarray  # (n, 3)
    K: np.ndarray  # (n, 3) terminal gains (Lemma 1)
    P: np.ndarray  # (n, 3, 3) eq. (20)
    eps: np.ndarray  # (n,) terminal radii (leader: nan)
    offset: np.ndarray  # (n,) desired p_0 - p_i [m]
    Q: np.ndarray
    R: float
    M: np.ndarray
    Nw: np.ndarray
    leader_plan: LeaderPlan

    @property
    def T(self) -> float:
        return float(self.A[0, 0, 1])  # the period as it sits in (10)

    @property
    def keep(self) -> np.ndarray:
        return self.A[:, 2, 2]  # 1 - T/varsigma_i

    @property
    def gain(self) -> np.ndarray:
        return self.B[:, 2]  # T/varsigma_i
    depth: int  # steps: the oldest generation step a control instant may need, plus margin
    replays: tuple = ()  # (targets, schedule, lag steps) of replay attacks
    payload_attacks: bool = False  # any falsification or replay: received trajectories may be moved


@dataclass(frozen=True)
class Entry:
    """The trajectories every vehicle published at one control instant."""

    instant: int  # control instant c (step c * every); -1: before the first
    traj: np.ndarray  # (B, n, 3, N+1)
    made: np.ndarray  # (B, n) step at which each was computed (-1: the initial ones)


@dataclass
class DmpcState:
    step: int
    u: np.ndarray  # (B, n) command held until the next control instant
    mode: np.ndarray  # (B, n)
    round_step: np.ndarray  # (B,) step of the current round's optimization instant (-1: none yet)
    ready_at: np.ndarray  # (B, n) step at which follower i's links were all fresh (-1: not yet)
    plan_u: np.ndarray  # (B, n, N) u*(k_r + p | k_r) being applied (nan: terminal law)
    leader_x: np.ndarray  # (B, n, 3, S) follower i's leader plan from the round's instant
    leader_u: np.ndarray  # (B, n, S)
    published: np.ndarray  # (B, n, 3, N+1) own last trajectory
    made: np.ndarray  # (B, n)
    held: np.ndarray  # (B, E, 3, N+1) received trajectory on each link
    held_made: np.ndarray  # (B, E)
    held_gen: np.ndarray  # (B, E) generation step it came with
    assumed: np.ndarray  # (B, E, 3, N+1) x^a_j(.|k_r) of the current round
    assumed_info: np.ndarray  # (B, E) step at which the information behind it was made
    last_cost: np.ndarray  # (B, n) J*_i at the previous optimization instant (nan: no solve)
    counts: np.ndarray  # (6, B, n) cumulative solves, relaxed, shifted, terminal law, stale, rounds
    cost_increases: np.ndarray  # (B,)
    now: np.ndarray  # (3, B, n) this step's cost, n_k, n_i_k (nan elsewhere)
    log: tuple = ()  # Entry per control instant, the most recent last
    truth: tuple = ()  # (B, n, 3) true states of the last steps (with payload attacks only)


class DmpcController:
    name = "dmpc"
    linear = False
    needs_radar = False
    link_records = ()
    vehicle_records = VEHICLE_RECORDS

    def __init__(self, params: DmpcParams, make_problem, solver: str):
        """make_problem(i, eps): Problem 1 of follower i with terminal radius eps (inf: the
        relaxed problem, built on first need), its neighbours in :func:`neighbour_links` order."""
        self.p = params
        self.make_problem = make_problem
        self.relaxed: dict = {}
        self.solver = solver
        # A deployed vehicle's process (deploy/vehicle.py) solves its own Problem 1 only;
        # the other followers' rows, which it throws away, take the terminal law. None: all.
        self.solve_only: int | None = None
        self.solve_times: list[float] = []  # diagnostics: wall time of every solve [s]
        self.outcomes: Counter = Counter()  # (solver, status) -> count
        links = params.links
        n = links.n
        self.receiver_matrix = np.zeros((links.size, n))
        self.receiver_matrix[np.arange(links.size), links.receiver] = 1.0
        self.from_leader = links.sender == 0
        self.leader_link = np.full(n, -1)
        self.leader_link[links.receiver[self.from_leader]] = np.flatnonzero(self.from_leader)
        self.neighbour_links = {i: neighbour_links(links, i) for i in range(1, n)}
        # Each neighbour's desired offset (p_j - p_i, 0, 0) and weight in (22), per follower.
        self.neighbour_terms = {i: ([np.array([params.offset[links.sender[e]] - params.offset[i], 0.0, 0.0])
                                     for e in self.neighbour_links[i]],
                                    [float(links.weight[e]) for e in self.neighbour_links[i]])
                                for i in range(1, n)}
        self.problems = {i: make_problem(i, float(params.eps[i])) for i in range(1, n)}
        self.follower_links = np.flatnonzero(~self.from_leader)
        self._terminal_constants = (_f64(params.offset), _f64(params.varsigma), _f64(params.K))  # of _apply
        # The leader's plan covers the horizon (the paper's leader sends 2N, Remark 5; only N
        # periods ahead of an optimization instant are ever read).
        self.samples = params.leader_plan.samples
        assert self.samples >= params.horizon + 1

    # -- protocol -------------------------------------------------------------------------
    def init(self, n_runs: int) -> DmpcState:
        p, n, E, N = self.p, self.p.links.n, self.p.links.size, self.p.horizon
        nan = lambda *shape: np.full(shape, np.nan)  # noqa: E731
        return DmpcState(
            step=0, u=np.zeros((n_runs, n)), mode=nan(n_runs, n), round_step=np.full(n_runs, -1, np.int64),
            ready_at=np.full((n_runs, n), -1, np.int64), plan_u=nan(n_runs, n, N),
            leader_x=nan(n_runs, n, 3, self.samples), leader_u=nan(n_runs, n, self.samples),
            published=nan(n_runs, n, 3, N + 1), made=np.zeros((n_runs, n), np.int64),
            held=nan(n_runs, E, 3, N + 1), held_made=np.zeros((n_runs, E), np.int64),
            held_gen=np.full((n_runs, E), -1, np.int64), assumed=nan(n_runs, E, 3, N + 1),
            assumed_info=np.zeros((n_runs, E), np.int64), last_cost=nan(n_runs, n),
            counts=np.zeros((6, n_runs, n)), cost_increases=np.zeros(n_runs), now=nan(3, n_runs, n))

    def vehicle_values(self, state: DmpcState) -> np.ndarray:
        """(len(vehicle_records), B, n); the leader's column is nan."""
        out = np.empty((len(VEHICLE_RECORDS),) + state.u.shape)
        out[0] = state.mode
        out[1:4] = state.now
        out[4:10] = state.counts
        out[10] = state.cost_increases[:, None]
        out[:, :, 0] = np.nan
        return out

    def extra_metrics(self, result) -> dict:
        from ...analysis.dmpc_metrics import dmpc_metrics

        return dmpc_metrics(result, result.model)

    def step(self, view, sensors, state: DmpcState):
        p = self.p
        k = state.step
        own = sensors.own
        truth = state.truth
        if p.payload_attacks:
            truth = (truth + (np.array(own[..., :3]),))[-(p.depth + 2):]
        if k % p.every:
            return state.u.copy(), _evolve(state, step=k + 1, truth=truth, now=_nan_like(state.now))
        gen = generation_steps(view, k, p.dt)
        s = _evolve(state, step=k + 1, truth=truth, now=_nan_like(state.now))
        if k == 0:
            s = self._start(view, own, gen, s)
        s = self._receive(view, gen, s)
        due = self._due_runs(k, gen, s)
        if due.any():
            s = self._round(k, view, own, gen, np.flatnonzero(due), s)
        s = self._apply(k, own, due, s)
        log = (s.log + (Entry(k // p.every, s.published, s.made),))[-(p.depth // p.every + 3):]
        s = _evolve(s, log=log)
        return s.u.copy(), s

    # -- deployed: one vehicle's process, trajectories over the wire (deploy/vehicle.py) ---
    def beacon_trajectory(self, state: DmpcState, vehicle: int, k: int) -> tuple[int, np.ndarray]:
        """(made, x (3, N+1)) that ``vehicle``'s beacon of step k carries (run 0): its
        trajectory as of instant (k - 1) // every, the newest made before k, which is what
        :meth:`_receive` reads from the log for a beacon generated at k."""
        instant = (k - 1) // self.p.every
        entry = state.log[instant - state.log[0].instant]
        return int(entry.made[0, vehicle]), entry.traj[0, vehicle]

    def with_received(self, state: DmpcState, edge: int, gen: int, made: int, traj: np.ndarray) -> DmpcState:
        """The state with link ``edge`` holding the trajectory received with its freshest
        beacon (generation step gen), where the engine's :meth:`_receive` takes the sender's
        from the log every vehicle shares; its generation step marked as held, :meth:`_receive`
        leaves that link alone."""
        held, held_made, held_gen = state.held.copy(), state.held_made.copy(), state.held_gen.copy()
        held[0, edge], held_made[0, edge], held_gen[0, edge] = traj, made, gen
        return _evolve(state, held=held, held_made=held_made, held_gen=held_gen)

    # -- the parts of a control instant ---------------------------------------------------
    def _leader_plans(self, view, gen, runs: np.ndarray, k: int):
        """Each follower's leader plan (x (R, n, 3, S), u (R, n, S)) from its freshest leader beacon."""
        n = self.p.links.n
        followers = np.arange(1, n)
        edges = self.leader_link[followers]
        rr, ee = np.repeat(runs, followers.size), np.tile(edges, runs.size)
        start = view.sender[:3, rr, ee].T
        x, u = self.p.leader_plan.sample(start, gen[rr, ee], k)
        X = np.full((runs.size, n, 3, self.samples), np.nan)
        U = np.full((runs.size, n, self.samples), np.nan)
        X[:, 1:] = x.reshape(runs.size, followers.size, 3, self.samples)
        U[:, 1:] = u.reshape(runs.size, followers.size, self.samples)
        return X, U

    def _desired(self, leader_x, leader_u, owner: np.ndarray):
        """x_des (M, 3, S) and u_des (M, S) of vehicles ``owner`` from leader plans (M, 3, S), (M, S)."""
        x_des = leader_x.copy()
        x_des[:, 0] -= self.p.offset[owner][:, None]
        u_des = desired_input(self.p.varsigma[owner], self.p.varsigma[0], leader_x[:, 2], leader_u)
        return x_des, u_des

    def _start(self, view, own, gen, s: DmpcState) -> DmpcState:
        """Before the first instant every follower is assumed to follow its terminal law
        from its initial state (Assumption 5): the trajectories of log instant -1."""
        p, n, N = self.p, self.p.links.n, self.p.horizon
        runs = np.arange(own.shape[0])
        lx, lu = self._leader_plans(view, gen, runs, 0)
        owner = np.tile(np.arange(1, n), runs.size)
        x_des, u_des = self._desired(lx[:, 1:].reshape(-1, 3, self.samples), lu[:, 1:].reshape(-1, self.samples), owner)
        x0 = own[:, 1:, :3].reshape(-1, 3)
        traj = rollout(p.T, p.keep[owner], p.gain[owner], p.K[owner], x0, np.full((owner.size, N), np.nan), x_des, u_des)
        published = s.published.copy()
        published[:, 1:] = traj.reshape(runs.size, n - 1, 3, N + 1)
        # Made "at step -1": older than anything computed at step 0, anchored at step 0.
        made = np.full_like(s.made, -1)
        assumed = published[:, p.links.sender]
        return _evolve(s, published=published, made=made, leader_x=lx, leader_u=lu, assumed=assumed,
                       assumed_info=np.full_like(s.assumed_info, -1), log=(Entry(-1, published, made),))

    def _receive(self, view, gen, s: DmpcState) -> DmpcState:
        """On links whose freshest beacon changed: hold the sender's trajectory as of its generation step."""
        p = self.p
        changed = gen != s.held_gen
        changed[:, self.from_leader] = False
        if not changed.any():
            return s
        runs, edges = np.nonzero(changed)
        senders = p.links.sender[edges]
        g = gen[runs, edges].copy()
        for targets, schedule, lag in p.replays:  # a replayed beacon carries the replayed instant's trajectory
            hit = np.isin(senders, targets) & schedule.active(g * p.dt)
            g[hit] = np.maximum(g[hit] - lag, 0)
        instant = (g - 1) // p.every
        first = s.log[0].instant
        if (instant < first).any():
            raise RuntimeError("a delivered beacon is older than the DMPC's trajectory log (depth too small)")
        held, held_made, held_gen = s.held.copy(), s.held_made.copy(), s.held_gen.copy()
        for c in np.unique(instant):
            pick = instant == c
            entry = s.log[c - first]
            held[runs[pick], edges[pick]] = entry.traj[runs[pick], senders[pick]]
            held_made[runs[pick], edges[pick]] = entry.made[runs[pick], senders[pick]]
        if p.payload_attacks:
            # What the attack did to the beacon's state fields moves the whole trajectory.
            true = np.stack([s.truth[len(s.truth) - 1 - (s.step - 1 - gi)][b, j] for gi, b, j in zip(g, runs, senders)])
            delta = view.sender[:3, runs, edges].T - true
            held[runs, edges] += delta[:, :, None]
        held_gen[runs, edges] = gen[runs, edges]
        return _evolve(s, held=held, held_made=held_made, held_gen=held_gen)

    def _due_runs(self, k: int, gen, s: DmpcState) -> np.ndarray:
        """(B,) runs whose next optimization instant is k; updates ``ready_at`` in place on s's own copy."""
        p = self.p
        started = s.round_step >= 0
        fresh = fresh_links(gen, s.round_step, self.from_leader)
        ready = ready_followers(fresh, self.receiver_matrix)
        ready_at = np.where((s.ready_at < 0) & ready & started[:, None], k, s.ready_at)
        s.ready_at = ready_at  # s is this step's fresh copy
        waited_out = k - s.round_step >= p.horizon * p.every
        return ~started | ready[:, 1:].all(axis=1) | waited_out

    def _round(self, k: int, view, own, gen, runs: np.ndarray, s: DmpcState) -> DmpcState:
        p, n, N, m = self.p, self.p.links.n, self.p.horizon, self.p.every
        E = p.links.size
        s = _evolve(s, plan_u=s.plan_u.copy(), mode=s.mode.copy(), published=s.published.copy(), made=s.made.copy(),
                    assumed=s.assumed.copy(), assumed_info=s.assumed_info.copy(), counts=s.counts.copy(),
                    cost_increases=s.cost_increases.copy(), leader_x=s.leader_x.copy(), leader_u=s.leader_u.copy(),
                    last_cost=s.last_cost.copy(), now=s.now.copy(), ready_at=s.ready_at.copy(),
                    round_step=s.round_step.copy())
        previous = s.round_step[runs]
        started = previous >= 0
        # n_k, n^i_k and stale links of the round that ends here (Algorithm 1, Figure 1).
        if started.any():
            r = runs[started]
            n_k = (k - previous[started]) // m - 1
            fresh = fresh_links(gen[r], previous[started], self.from_leader)
            stale = (~fresh).astype(float) @ self.receiver_matrix
            n_i = np.where(s.ready_at[r] >= 0, (s.ready_at[r] - previous[started, None]) // m - 1, n_k[:, None])
            s.now[1, r, 1:] = n_k[:, None]
            s.now[2, r, 1:] = n_i[:, 1:]
            s.counts[4, r, 1:] += stale[:, 1:]
        lx, lu = self._leader_plans(view, gen, runs, k)
        s.leader_x[runs], s.leader_u[runs] = lx, lu
        # Assumed trajectories (23): own, and each link's newer of received / previous.
        followers = np.arange(1, n)
        rr, ii = np.repeat(runs, n - 1), np.tile(followers, runs.size)
        x_des_i, u_des_i = self._desired(s.leader_x[rr, ii], s.leader_u[rr, ii], ii)
        q = (k - np.maximum(s.made[rr, ii], 0)) // m
        own_assumed = shifted(s.published[rr, ii], q, p.T, p.keep[ii], p.gain[ii], p.K[ii], x_des_i, u_des_i)
        own_assumed = own_assumed.reshape(runs.size, n - 1, 3, N + 1)
        fl = self.follower_links
        if fl.size:
            re, ee = np.repeat(runs, fl.size), np.tile(fl, runs.size)
            use_held = s.held_made[re, ee] > s.assumed_info[re, ee]
            source = np.where(use_held[:, None, None], s.held[re, ee], s.assumed[re, ee])
            info = np.where(use_held, s.held_made[re, ee], s.assumed_info[re, ee])
            anchor = np.maximum(np.where(use_held, s.held_made[re, ee], s.round_step[re]), 0)
            sender, receiver = p.links.sender[ee], p.links.receiver[ee]
            x_des_j, u_des_j = self._desired(s.leader_x[re, receiver], s.leader_u[re, receiver], sender)
            q = (k - anchor) // m
            s.assumed[re, ee] = shifted(source, q, p.T, p.keep[sender], p.gain[sender], p.K[sender], x_des_j, u_des_j)
            s.assumed_info[re, ee] = info
        # Problem 1 per follower and run.
        plan = np.full((runs.size, n, N), np.nan)
        mode = np.full((runs.size, n), np.nan)
        cost = np.full((runs.size, n), np.nan)
        # Each pair's desired trajectory, (16): as computed above for the assumed ones.
        x_des_of = x_des_i.reshape(runs.size, n - 1, 3, -1)
        u_des_of = u_des_i.reshape(runs.size, n - 1, -1)
        for a, b in enumerate(runs):
            for i in followers:
                x = np.array(own[b, i, :3], dtype=float)
                x_des, u_des = x_des_of[a, i - 1], u_des_of[a, i - 1]
                e = x - x_des[:, 0]
                if e @ p.P[i] @ e <= p.eps[i] ** 2 or (self.solve_only is not None and i != self.solve_only):
                    mode[a, i] = TERMINAL
                    continue
                nb = [s.assumed[b, e_] for e_ in self.neighbour_links[i]]
                data = (x, x_des[:, :N + 1], u_des[:N], own_assumed[a, i - 1], nb)
                s.counts[0, b, i] += 1
                sol = self._solve(self.problems[i], data)
                if sol is not None:
                    plan[a, i], mode[a, i] = sol, SOLVED
                    continue
                if i not in self.relaxed:
                    self.relaxed[i] = self.make_problem(i, RELAXED_EPS)
                sol = self._solve(self.relaxed[i], data, " (relaxed)")
                if sol is not None:
                    plan[a, i], mode[a, i] = sol, RELAXED
                    s.counts[1, b, i] += 1
                    continue
                if started[a]:
                    rest = s.plan_u[b, i, (k - previous[a]) // m:]
                    plan[a, i, :rest.size] = rest
                if np.isfinite(plan[a, i, 0]):
                    mode[a, i] = SHIFTED
                    s.counts[2, b, i] += 1
                else:
                    mode[a, i] = FALLBACK_LAW
                    s.counts[3, b, i] += 1
        # Publish x_i(.|k): the plan's inputs, then the terminal law.
        x0 = own[rr, ii, :3]
        traj = rollout(p.T, p.keep[ii], p.gain[ii], p.K[ii], np.array(x0, dtype=float), plan[:, 1:].reshape(-1, N), x_des_i,
                       u_des_i).reshape(runs.size, n - 1, 3, N + 1)
        for a, b in enumerate(runs):
            for i in followers:
                if mode[a, i] == SOLVED:
                    x_des, u_des = x_des_of[a, i - 1], u_des_of[a, i - 1]
                    nb = [s.assumed[b, e_] for e_ in self.neighbour_links[i]]
                    offsets, weights = self.neighbour_terms[i]
                    cost[a, i] = objective(plan[a, i], traj[a, i - 1], x_des[:, :N + 1], u_des[:N + 1],
                                           own_assumed[a, i - 1], nb, p.Q, p.R, p.M, p.Nw, weights, offsets, p.P[i])
        # Theorem 2: the sum of J* over the followers that solved at both instants.
        both = np.isfinite(cost[:, 1:]) & np.isfinite(s.last_cost[runs, 1:])
        rose = np.array([both[a].any() and cost[a, 1:][both[a]].sum() > s.last_cost[b, 1:][both[a]].sum()
                         for a, b in enumerate(runs)], dtype=bool)
        s.cost_increases[runs] += rose
        s.last_cost[runs] = cost
        s.now[0, runs] = cost
        s.plan_u[runs] = plan
        s.mode[runs] = mode
        s.published[runs, 1:] = traj
        s.made[runs, 1:] = k
        s.counts[5, runs, 1:] += 1
        s.round_step[runs] = k
        s.ready_at[runs] = -1
        return s

    def _solve(self, problem, data, label: str = ""):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # cvxpy's "solution may be inaccurate" (counted in the outcomes)
            start = time.perf_counter()
            sol = problem.solve(*data)
            self.solve_times.append(time.perf_counter() - start)
        self.outcomes[(problem.solver + label, problem.status)] += 1
        return None if sol is None else np.asarray(sol[0], dtype=float)

    def _apply(self, k: int, own, due: np.ndarray, s: DmpcState) -> DmpcState:
        """The command of every follower at this control instant: the stored input
        u*(k | k_r), or the terminal law on the round's desired trajectory."""
        p = self.p
        index = (k - s.round_step) // p.every  # (B,) periods since the round's instant
        u, mode = np.empty(s.u.shape), np.empty(s.mode.shape)
        _apply_commands(index, s.plan_u, s.leader_x, s.leader_u, *self._terminal_constants,
                        np.ascontiguousarray(own, dtype=np.float64), due, s.mode, u, mode)
        return _evolve(s, u=u, mode=mode)


@kernel
def _apply_commands(index, plan_u, leader_x, leader_u, offset, varsigma, K, own, due, previous_mode, u, mode):
    """Per run b and follower i: u*(k | k_r) where the round's plan has one (mode "stored"),
    else Lemma 1's terminal law on the leader's plan shifted by the offset, with u_des by
    (16) (mode "terminal"); a follower that solved at this instant keeps its round's mode.
    The leader's column is 0 (its command is the engine's) and its mode nan. The
    expressions are those of the numpy form this replaced, in their order."""
    n_runs, n = u.shape
    horizon = plan_u.shape[2]
    for b in range(n_runs):
        j = index[b]
        for i in range(n):
            stored = plan_u[b, i, j] if horizon > 0 else np.nan
            if stored == stored:
                u[b, i], mode[b, i] = stored, STORED
            else:
                ratio = varsigma[i] / varsigma[0]
                u_des = (1.0 - ratio) * leader_x[b, i, 2, j] + ratio * leader_u[b, i, j]
                xd0 = leader_x[b, i, 0, j] - offset[i]
                u[b, i] = ((K[i, 0] * (own[b, i, 0] - xd0) + K[i, 1] * (own[b, i, 1] - leader_x[b, i, 1, j]))
                           + K[i, 2] * (own[b, i, 2] - leader_x[b, i, 2, j])) + u_des
                mode[b, i] = TERMINAL
            if due[b]:
                mode[b, i] = previous_mode[b, i]
        u[b, 0] = 0.0
        mode[b, 0] = np.nan


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def neighbour_links(links: Links, i: int) -> list[int]:
    """The links i <- j of follower i from other followers j (N_i of the paper), in link order."""
    return [int(e) for e in np.flatnonzero((links.receiver == i) & (links.sender != 0))]


def _evolve(state: DmpcState, **changes) -> DmpcState:
    """``dataclasses.replace`` without its __init__ and field checks: a state is evolved
    a few times every step, and replace cost a tenth of a DMPC run."""
    new = object.__new__(DmpcState)
    new.__dict__.update(state.__dict__, **changes)
    return new


def _nan_like(a: np.ndarray) -> np.ndarray:
    return np.full(a.shape, np.nan)
