"""The manoeuvre loop: the closed-loop tick on a road with lanes, with membership that
changes during the run (docs/manoeuvres.md), for every run of a batch.

Per step k: messages of step k into the ring -> beacons over the full graph -> messages
delivered, formation versions adopted -> supervisor -> lane changes -> laws selected per
vehicle -> leader command, saturation -> collisions -> record -> integrator: the compiled
tick of tick.py. Python here makes the arrays, draws the channel's decisions block by
block (as the fixed platoon's compiled engine draws them: engine/compiled/plan.BeaconPlan)
and spreads the runs over the cores as that engine does (engine/compiled/driver.over_runs).

A plant outside the tick (SUMO, manoeuvres/sumo.py) moves the vehicles of one run: the
tick then runs one step per call, and between calls the plant is told the lane changes
the tick started and the laws' commands, and its motion replaces the tick's in the
history slot of the next step (:class:`Mover`).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..attacks.schedule import Schedule, schedule_window
from ..core.arrays import link_ends, owned
from ..core.history import CTL, POS, SPD
from ..core.rng import RunKey
from ..network.beacons import BeaconConfig
from ..network.channel import LinkChannelParams
from ..network.topology import Links
from ..vehicles.dynamics import ZeroOrderHold
from . import laws
from . import messages as msg
from . import protocol, tick
from .membership import FormationTable
from .setup import Setup
FORGED_TYPE = {"fake-join-request": msg.REQUEST, "fake-gap-ready": msg.GAP_READY, "replayed-accept": msg.ACCEPT}


@dataclass
class ManoeuvreResult:
    """Recorded every ``setup.record_every`` steps (R instants), runs B, vehicles N."""

    time: np.ndarray  # (R,) [s]
    states: np.ndarray  # (R, B, N, 4) r, v, a, u
    y: np.ndarray  # (R, B, N) lateral position [m]
    phase: np.ndarray  # (R, B, N) supervisor phase (protocol.PHASES)
    pred: np.ndarray  # (R, B, N) predecessor each vehicle knows
    lead: np.ndarray  # (R, B, N) leader each vehicle knows
    min_gap: np.ndarray  # (B,) smallest bumper gap between laterally overlapping vehicles [m]
    collisions: np.ndarray  # (B,) onsets of contact
    done: np.ndarray  # (B, Q) step each manoeuvre completed, -1 if not
    aborted: np.ndarray  # (B, Q) step each manoeuvre aborted, -1 if not
    sent: np.ndarray  # (B, N) beacons sent carrying a manoeuvre message
    setup: Setup
    rejected: np.ndarray | None = None  # (B,) manoeuvre messages the protocol's checks refused
    first_rejected: np.ndarray | None = None  # (B,) the step of the first, -1 if none
    # The detector of forged manoeuvre messages (detection.py), on with the checks:
    alarms: np.ndarray | None = None  # (B,) messages whose residual exceeded its threshold
    false_alarms: np.ndarray | None = None  # (B,) of those, the ones no attack forged
    first_detected: np.ndarray | None = None  # (B,) the step of the first alarm on a forged message, -1 if none
    discarded: np.ndarray | None = None  # (B,) messages discarded as from an isolated identity
    accused: np.ndarray | None = None  # (B, N) each vehicle's set M at the end, a bit per identity

    @property
    def isolated(self) -> np.ndarray:
        """(B, N, N) bool: [b, i, j] vehicle i isolates identity j at the run's end."""
        from .detection import BITS

        n = self.accused.shape[1]
        j = np.arange(n)
        return ((self.accused[:, :, None] >> np.minimum(j, BITS - 1)) & 1 == 1) & (j < BITS)


def full_graph(n: int) -> tuple[Links, np.ndarray]:
    """Every link i <- j (i != j), and the table link[i, j] of their indices (-1 on the diagonal)."""
    links = Links.from_adjacency(np.ones((n, n)) - np.eye(n))
    table = np.full((n, n), -1, np.int64)
    table[links.receiver, links.sender] = np.arange(links.size)
    return links, table


def beacon_config(setup: Setup, n_links: int) -> BeaconConfig:
    period = int(round(setup.beacon_period / setup.dt))
    phase = (np.arange(setup.n) * period) // setup.n  # staggered senders
    q, lat = np.full(n_links, setup.loss), np.full(n_links, setup.latency)
    channel = LinkChannelParams(p=np.zeros(n_links), r=np.ones(n_links), loss_good=q, loss_bad=q.copy(),
                                latency_low=lat, latency_high=lat.copy())
    return BeaconConfig(period_steps=period, phase_steps=phase, channel=channel)


def _formations(setup: Setup, n_runs: int) -> tick.Formations:
    n = setup.n
    table = FormationTable(n_runs, setup.pred0, setup.lead0, 1 + 2 * len(setup.manoeuvres))
    version = np.zeros((n_runs, n), np.int64)
    pred, lead = table.rows(version)
    return tick.Formations(table.pred, table.lead, version, owned(pred, np.int64), owned(lead, np.int64),
                           owned(lead, np.int64), np.zeros((n_runs, n), np.bool_), np.zeros((n_runs, n)),
                           np.full((n_runs, n), setup.laws.split_headway))


def _lanes(setup: Setup, n_runs: int) -> tick.Lanes:
    shape = (n_runs, setup.n)
    y = owned(np.broadcast_to(setup.lane * setup.road.lane_width, shape))
    return tick.Lanes(y, owned(np.broadcast_to(setup.lane, shape), np.int64), np.zeros(shape, np.int64), y.copy(),
                      np.zeros(shape), np.zeros(shape, np.bool_), np.zeros(shape, np.bool_), np.zeros(shape, np.bool_))


def _drive(setup: Setup, n_runs: int, table: np.ndarray) -> tick.Drive:
    shape = (n_runs, setup.n)
    middle = np.isin(np.arange(setup.n), [m.vehicle for m in setup.manoeuvres if m.kind == "join-middle"])
    return tick.Drive(table, owned(setup.length), owned(np.broadcast_to(setup.cruise, shape)),
                      np.full(shape, -1, np.int64), np.zeros(shape, np.int64), np.full(shape, -1, np.int64),
                      np.full(shape, -1, np.int64), owned(middle, np.bool_), np.full(shape, np.inf),
                      np.zeros(shape), np.full(shape, -1, np.int64), np.full(shape, np.inf), np.full(shape, np.inf))


def _messages(setup: Setup, config: BeaconConfig, depth: int, n_runs: int) -> tick.Messages:
    n, forged = setup.n, setup.attacks
    return tick.Messages(
        msg.empty_ring(depth, n_runs, n), owned(protocol.CARRIES, np.int64),
        owned(config.phase_steps % config.period_steps, np.int64), owned([a.sender for a in forged], np.int64),
        owned([a.to for a in forged], np.int64),
        owned([FORGED_TYPE[a.kind] for a in forged], np.int64), owned([a.nonce for a in forged], np.int64),
        owned([schedule_window(Schedule(a.start, a.stop)) for a in forged]).reshape(-1, 4),
        np.zeros((n_runs, n, n), np.int64), np.zeros((n_runs, n, n), np.int64), np.zeros((n_runs, n), np.int64),
        np.zeros((n_runs, n), np.int64), np.zeros((n_runs, n, n), np.int64))


def _params(setup: Setup) -> tick.Params:
    p, road = setup.laws, setup.road
    return tick.Params(laws.cacc_gains(p), float(p.spacing), float(p.join_distance), float(p.approach_spacing),
                       float(p.approach_extra_speed), float(p.acc_headway), float(p.split_headway),
                       float(p.split_ramp), float(p.acc_lambda), float(p.cc_kp), float(p.cc_decel), float(p.cc_accel),
                       float(road.lane_width), float(road.vehicle_width), float(road.change_duration),
                       float(road.safe_standstill), float(road.safe_time_gap), protocol.J_APPROACH,
                       protocol.J_IN_POSITION, protocol.X_LEFT)


class Mover(Protocol):
    """What moves the vehicles of one run instead of the tick's integrator (the SUMO plant)."""

    integrator: object  # a vehicles/dynamics integrator: the command path the tick applies and records
    y: np.ndarray  # (N,) the lateral positions the plant has at the current step [m]

    def steer(self, change: np.ndarray, target: np.ndarray) -> None:
        """After a step: the lane changes (N,) lanes.NO_CHANGE ... FINISHED, towards ``target``."""

    def step(self, u: np.ndarray) -> np.ndarray:
        """One step under the laws' commands u (N,) [m/s^2]: the next (N, 3) r, v, a."""


def simulate(setup: Setup, keys: list[RunKey], threads: int | None = None, plant=None) -> ManoeuvreResult:
    """Every replica in ``keys``: the manoeuvres of ``setup`` over the lossy beacon channel,
    the runs spread over ``threads`` (default: every core this process may use).

    ``plant``: None (the exact lag model, ZOH), another integrator of vehicles/dynamics.py
    whose kernels the tick runs (e.g. SUMO's vehicle update, sumo.sumo_update), or a
    :class:`Mover` of one run that moves the vehicles along and across the road."""
    from ..engine.compiled.driver import cores, over_runs
    from ..attacks.payload import PayloadAttacks
    from ..network.beacon_kernels import View, delivery_arrays
    from ..engine.compiled.plan import BeaconPlan, block_length

    setup.validate()
    n, n_runs, dt, K = setup.n, len(keys), setup.dt, setup.n_steps
    mover = plant if hasattr(plant, "steer") else None
    if mover is not None and n_runs != 1:
        raise ValueError("a plant outside the tick moves one run")
    integrator = ZeroOrderHold(setup.lag, dt, setup.u_min, setup.u_max) if plant is None else \
        (plant if mover is None else mover.integrator)
    links, table = full_graph(n)
    E = links.size
    config = beacon_config(setup, E)
    plan = BeaconPlan(config, links, keys, dt)
    depth = plan.max_delay + 1
    state0 = np.zeros((n_runs, n, 4))
    state0[..., POS], state0[..., SPD] = setup.position, setup.speed
    history = owned(np.repeat(state0[:, None], depth, axis=1))  # (B, depth, N, 4), step k in slot k % depth
    view = View(owned(state0[:, links.sender]), owned(state0[:, links.receiver]), np.zeros((n_runs, E)),
                np.zeros((n_runs, 2 * E), np.uint64), np.zeros((n_runs, 1), np.int64))
    delivery = delivery_arrays(n_runs, E, depth)
    unattacked = PayloadAttacks([], links.sender, keys, dt)  # forged messages are the tick's own (Messages)
    no_attack = unattacked.packed(unattacked.noise(0))

    machines = protocol.machines(n_runs, n, len(setup.manoeuvres))
    supervisor = protocol.plan_of(setup)
    messages = _messages(setup, config, depth, n_runs)
    formations, lane_changes, drive = _formations(setup, n_runs), _lanes(setup, n_runs), _drive(setup, n_runs, table)
    params = _params(setup)
    vehicle, zoh, lag = integrator.kernel_arrays()
    given_y, raw_u = np.zeros((n_runs, n)), np.zeros((n_runs, n))
    leader_u = owned(setup.leader_accel + setup.leader_gain * setup.leader_speed)
    every = setup.record_every
    rows = K // every + 1
    outcome = tick.Outcome(np.full(n_runs, np.inf), np.zeros(n_runs, np.int64), np.zeros((n_runs, n, n), np.bool_),
                           every, np.empty((rows, n_runs, n, 4)), np.empty((rows, n_runs, n)),
                           np.empty((rows, n_runs, n), np.int64), np.empty((rows, n_runs, n), np.int64),
                           np.empty((rows, n_runs, n), np.int64))
    u = np.zeros((n_runs, n))
    ends = link_ends(links)
    block = block_length(n_runs, plan.period, E * 4 / plan.period, K)
    threads = max(1, min(threads or cores(), n_runs))
    pool = ThreadPoolExecutor(threads) if threads > 1 else None
    try:
        for k0 in range(0, K + 1, block):
            k1 = min(k0 + block, K + 1)
            decisions, uniforms = plan.decisions(k0, k1, lambda fill: over_runs(fill, n_runs, threads, pool))
            beacons = plan.beacons(k0, k1, decisions, uniforms, delivery)

            def work(first: int, last: int, k_first: int = k0, k_end: int = k1) -> None:
                tick.advance(first, last, k0, k_first, k_end, K, dt, history, ends, view, beacons, no_attack, messages,
                             machines, supervisor, formations, lane_changes, drive, params, leader_u,
                             float(setup.leader_gain), vehicle, zoh, lag, mover is not None, given_y, raw_u, u, outcome)

            if mover is None:
                over_runs(work, n_runs, threads, pool)
            else:
                for k in range(k0, k1):  # the plant's motion into the slot of step k+1, step by step
                    given_y[0] = mover.y
                    work(0, 1, k, k + 1)
                    mover.steer(lane_changes.change[0], lane_changes.target[0])
                    if k < K:
                        history[0, (k + 1) % depth, :, :CTL] = mover.step(raw_u[0])
            faulty = np.flatnonzero(machines.fault != protocol.NO_FAULT)
            if faulty.size:
                b = int(faulty[0])
                why = "more formation versions than the table holds" if machines.fault[b] == protocol.TABLE_FULL \
                    else "an inconsistent formation committed"
                raise RuntimeError(f"run {b}: {why}")
    finally:
        if pool is not None:
            pool.shutdown()
    return ManoeuvreResult(time=np.arange(rows) * every * dt, states=outcome.states, y=outcome.y, phase=outcome.phase,
                           pred=outcome.pred, lead=outcome.lead, min_gap=outcome.min_gap,
                           collisions=outcome.collisions, done=machines.done, aborted=machines.aborted,
                           sent=machines.sent, setup=setup, rejected=machines.rejected,
                           first_rejected=machines.first_rejected, alarms=machines.alarms,
                           false_alarms=machines.false_alarms, first_detected=machines.first_detected,
                           discarded=machines.discarded, accused=machines.accused)
