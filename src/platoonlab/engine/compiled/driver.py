"""Runs a :class:`~platoonlab.core.model.Model` on the compiled tick.

Python prepares arrays (vehicles, links, controller, attacks) once, then for each block
of steps draws the block's random numbers (:mod:`.plan`) and lets the kernel advance
every run through the block, runs spread over the cores in threads (the kernels release
the GIL; runs are independent, so the thread count cannot change a number).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

import numpy as np

from ...attacks import split_attacks
from ...attacks.actuator import actuator_offsets
from ...attacks.channel import ChannelAttacks
from ...attacks.payload import PayloadAttacks
from ...control import adaptive_kernels as adaptive
from ...control import envelope_kernels as envelope
from ...control import plexe_kernels as plexe
from ...control import resilient_kernels as resilient
from ...control.sensors import Radar
from ...core.arrays import link_ends, owned
from ...core.collisions import collision_events, drain, empty_collisions
from ...core.jit import separately_cached
from ...core.model import Model, SimResult
from ...core.rng import RunKey
from ...network.beacons import BeaconConfig
from ...network.prescribed import PrescribedDelays
from ...vehicles import plant_kernels as plant
from . import laws, records
from .loop import Recording, run_block
from ...network.beacon_kernels import View, delivery_arrays
from .network import FrameRun, Prescribed, SidelinkRun
from .plan import BeaconPlan, block_length, radar_draws, walk_draws


SLICES_PER_THREAD = 8  # of a batch's runs, for each block


def cores() -> int:
    """The threads a batch is spread over: ``PLATOONLAB_THREADS`` when set (a campaign's
    workers run one unit per core and set it to 1), else the cores this process may use."""
    preset = os.environ.get("PLATOONLAB_THREADS", "")
    if preset.isdigit() and int(preset) > 0:
        return int(preset)
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def over_runs(work: Callable[[int, int], None], n_runs: int, threads: int, pool) -> None:
    """work(first, last) over every run: in one call without a pool, else in several
    slices per thread, taken in turn by whichever thread is free, so that a core that
    runs slower (another job, a busy hypervisor: this VM's second vCPU intermittently
    runs at ~60 %) does not hold the whole batch back."""
    if pool is None:
        work(0, n_runs)
        return
    slices = min(n_runs, threads * SLICES_PER_THREAD)
    bounds = np.linspace(0, n_runs, slices + 1).astype(int)
    for done in [pool.submit(work, a, b) for a, b in zip(bounds[:-1], bounds[1:])]:
        done.result()


class CompiledRun:
    """The arrays of one simulation on the compiled tick, for every run of ``keys``."""

    def __init__(self, model: Model, keys: list[RunKey], threads: int | None = None):
        grid, veh, links = model.grid, model.vehicles, model.links
        self.model, self.keys = model, keys
        B, N, E, K, dt = len(keys), veh.n, links.size, grid.n_steps, grid.dt
        self.n_runs, self.n_steps, self.dt = B, K, dt
        self.threads = max(1, min(threads or cores(), B))
        self.ends = link_ends(links)
        initial = np.zeros((B, N, 4))
        initial[..., :3] = model.initial.T

        payload, channel, actuator = split_attacks(model.attacks)
        payload_attacks = PayloadAttacks(payload, links.sender, keys, dt) if payload else None
        self.beacon_plan = self.delays = None
        if isinstance(model.network, BeaconConfig):
            channel_attacks = ChannelAttacks(channel, links.receiver, keys, dt, K) if channel else None
            self.beacon_plan = BeaconPlan(model.network, links, keys, dt, channel_attacks)
            replay = 0 if payload_attacks is None else payload_attacks.max_lag_steps
            depth = self.beacon_plan.max_delay + 1 + replay
            period = self.beacon_plan.period
        else:  # channel attacks act on beacons only, as in the reference
            self.delays = PrescribedDelays(model.network.laws, links, keys, dt, K, payload_attacks)
            depth, period = self.delays.history_depth, 1
        self.history = owned(np.repeat(initial[:, None], depth, axis=1))
        changed = np.zeros((B, 2 * E), np.uint64)  # link indices unsigned: see network.View
        changed[:, :E] = np.arange(E)  # every copy is new at the start
        self.view = View(owned(initial[:, links.sender]), owned(initial[:, links.receiver]), np.zeros((B, E)),
                         changed, np.full((B, 1), E, np.int64))

        controller = model.controller
        self.tick = run_block  # a component's law gets a specialization cached apart
        self.adaptive = self.resilient = self.plexe = self.law = None
        self.radar = None
        if type(controller) is adaptive.AdaptiveSync:
            self.adaptive = adaptive.pack(controller, B)
        elif type(controller) in resilient.KINDS:
            self.resilient = resilient.pack(controller, B)
        elif type(controller) in plexe.KINDS:
            self.plexe = plexe.pack(controller, B, veh.length, model.radar_noise)
            self.radar = Radar(veh.length, keys, model.radar_noise)
        elif hasattr(controller, "kernel_data"):  # a controller component (components/controller.py)
            self.law = self._law(controller, B, model)
            cls = type(controller)
            self.tick = separately_cached(run_block, f"{cls.__module__}.{cls.__qualname__}")
            if controller.needs_radar:
                self.radar = Radar(veh.length, keys, model.radar_noise)
        else:
            raise TypeError(f"no compiled kernel for {type(controller).__name__}: run it on the numpy engine")
        # Disturbance as u_eff = u + T w, plus the spoofing offsets (as the reference forms them).
        lag_w = model.disturbance * veh.lag if model.disturbance.any() else np.zeros((1, N))
        if actuator:
            lag_w = lag_w + actuator_offsets(actuator, grid.time, N)
        self.plant, self.zoh, self.lag = plant.pack(model, lag_w)
        self.envelope = envelope.pack(model.envelope)

        noisy_radar = self.radar is not None and self.radar.noise is not None
        walks = 0 if self.delays is None else self.delays.walk.shape[1]
        radio = self.beacon_plan is not None and self.beacon_plan.radio is not None
        bytes_per_step = (E * (12 if radio else 4) / period) + (16 * (N - 1) if noisy_radar else 0) + 8 * walks
        self.block = block_length(B, period, bytes_per_step, K)
        attacks = payload_attacks or PayloadAttacks([], links.sender, keys, dt)  # none: empty arrays
        plan = self.beacon_plan
        self.noise = attacks.noise(attacks.noise_bound(self.block) if plan is None else
                                   attacks.noise_bound(self.block, plan.period, plan.max_delay))
        self.payload = attacks.packed(self.noise)

        self.u = np.zeros((B, N))
        self.collisions = empty_collisions(B, veh.length)
        self.events: list[tuple[int, int, int, float]] = []
        R = grid.record_steps.size
        self.record_names = tuple(getattr(controller, "link_records", ()))
        # Run first: each run writes its own contiguous block, row after row. Laid out time
        # first, every record of a run lands on pages of its own (5 per record), and on a
        # batch the page walks cost more than the tick (3 ms a run for 1000 runs here).
        # The buffers come from the records pool: a loop of simulations does not touch
        # fresh memory for every run.
        self.vehicle_names = tuple(getattr(controller, "vehicle_records", ()))
        link_records = records.empty((B, R, len(self.record_names), E))
        self.recording = Recording(every=int(grid.record_every), states=records.empty((B, R, N, 4)),
                                   age=records.empty((B, R, E)), link_records=link_records,
                                   link_flat=link_records.reshape(B, R, -1),
                                   vehicle_records=records.empty((B, R, len(self.vehicle_names), N)))
        self.next_step = np.zeros(B, np.int64)
        # Arrivals wait at the history slot of their arrival step (delays < history depth).
        beacons = self.beacon_plan is not None
        # Arrivals, freshest generation steps and (802.11p) the beacons sent and delivered per
        # link with the distances they were sent over.
        self.delivery = delivery_arrays(B, E, depth) if beacons else None
        # The frame level (802.11p) or the event level (C-V2X sidelink): the numpy engine's
        # medium arrays, one FrameRun or SidelinkRun per run (each has its own numpy
        # Generator, so the kernel takes one run per call).
        self.medium = self.frame_runs = None
        if self.beacon_plan is not None and self.beacon_plan.frame:
            config = model.network
            if config.radio.level == "event":
                from ...network.cv2x.platoon import PlatoonSidelink

                self.medium = medium = PlatoonSidelink(config.radio, config.phase_steps, config.period_steps, links,
                                                       keys, dt, N, K, *self.delivery.counts)
                self.frame_runs = [SidelinkRun(medium.states[b], medium.params, medium.rngs[b], medium.platoon,
                                               medium.runs[b], np.zeros(1, np.int64)) for b in range(B)]
            else:
                from ...network.radio.frame import PlatoonMedium

                self.medium = medium = PlatoonMedium(config.radio, config.phase_steps, config.period_steps, links,
                                                     keys, dt, N, K, *self.delivery.counts)
                self.frame_runs = [FrameRun(medium.states[b], medium.phy, medium.rngs[b], medium.platoon,
                                            medium.runs[b], np.zeros(1, np.int64)) for b in range(B)]

    # ------------------------------------------------------------------ set-up helpers
    @staticmethod
    def _law(controller, n_runs: int, model: Model) -> laws.Law:
        """A controller component's arrays (engine/compiled/laws.py), its kernels registered."""
        laws.register(type(controller))
        constants, state = controller.kernel_data(n_runs)
        reads = controller.link_reads
        context = laws.LawContext(**controller.kernel_context(), needs_radar=bool(controller.needs_radar),
                                  reads_own="own_state" in reads, reads_age="age" in reads)
        N = model.vehicles.n
        noise = model.radar_noise
        noisy = controller.needs_radar and noise is not None and noise.active
        return laws.Law(constants, state, context, np.full((n_runs, N), np.inf), np.zeros((n_runs, N)),
                        np.zeros((n_runs, 0, N - 1)), np.zeros((n_runs, 0, N - 1)),
                        float(noise.gap_std) if noisy else 0.0, float(noise.speed_std) if noisy else 0.0,
                        context.length)

    # ------------------------------------------------------------------ the loop
    def run(self, progress: Callable[[int], None] | None = None) -> SimResult:
        pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        try:
            for k0 in range(0, self.n_steps + 1, self.block):
                k1 = min(k0 + self.block, self.n_steps + 1)
                self._advance(k0, k1, self._block_inputs(k0, k1, pool), pool)
                if progress is not None:
                    progress(k1 - 1)
        finally:
            if pool is not None:
                pool.shutdown()
        return self._result()

    def _block_inputs(self, k0: int, k1: int, pool=None) -> tuple:
        beacons = prescribed = plexe_block = law_block = None
        if self.beacon_plan is not None:
            plan = self.beacon_plan
            decisions, uniforms = plan.decisions(k0, k1, lambda work: self._over_runs(work, pool))
            beacons = plan.beacons(k0, k1, decisions, uniforms, self.delivery)
        else:
            d = self.delays
            walk_column = np.full(self.model.links.size, -1, np.int64)
            walk_column[d.walk_edges] = np.arange(d.walk_edges.size)
            table = owned(d.table[:1]) if d.constant else d.table  # one row: constant in time
            prescribed = Prescribed(-1 if d.shift is None else int(d.shift), table, walk_column, d.walk,
                                    owned(d.walk_step), owned(d.walk_bound), walk_draws(d, k0, k1, self.n_runs))
        if self.radar is not None:
            gap_noise, speed_noise = radar_draws(self.radar, k0, k1, self.n_runs, self.model.vehicles.n - 1)
            if self.plexe is not None:
                plexe_block = self.plexe._replace(gap_noise=gap_noise, speed_noise=speed_noise)
            else:
                law_block = self.law._replace(gap_noise=gap_noise, speed_noise=speed_noise)
        elif self.law is not None:
            law_block = self.law
        self.noise.top_up()
        return beacons, prescribed, plexe_block, law_block

    def _advance(self, k0: int, k1: int, inputs: tuple, pool) -> None:
        beacons, prescribed, plexe_block, law_block = inputs

        tick = self.tick

        def work(first: int, last: int) -> None:
            for a, b, medium in self._calls(first, last):
                tick(a, b, k0, k1, self.n_steps, self.dt, self.next_step, self.history, self.ends, self.view,
                     beacons, prescribed, self.payload, self.adaptive, self.resilient, plexe_block, law_block,
                     self.plant, self.zoh, self.lag, self.envelope, self.u, self.collisions, self.recording, medium)

        while True:
            self._over_runs(work, pool)
            self._collect_collisions()
            if np.all(self.next_step >= k1):
                return

    def _calls(self, first: int, last: int) -> list:
        """(first, last, medium) of each kernel call for runs [first, last): all at once,
        or one run at a time with its medium at the frame level."""
        if self.frame_runs is None:
            return [(first, last, None)]
        return [(b, b + 1, self.frame_runs[b]) for b in range(first, last)]

    def _over_runs(self, work: Callable[[int, int], None], pool) -> None:
        over_runs(work, self.n_runs, self.threads, pool)

    def _collect_collisions(self) -> None:
        drain(self.collisions, self.events)

    def _result(self) -> SimResult:
        grid = self.model.grid
        events = collision_events(self.events, self.dt)
        rec = self.recording
        # The result's axes are (time, run, ...): views of the run-first recording.
        return SimResult(time=grid.record_steps * self.dt, states=rec.states.transpose(1, 0, 2, 3),
                         age=rec.age.transpose(1, 0, 2),
                         link_records={name: rec.link_records[:, :, q].transpose(1, 0, 2)
                                       for q, name in enumerate(self.record_names)},
                         vehicle_records={name: rec.vehicle_records[:, :, q].transpose(1, 0, 2)
                                          for q, name in enumerate(self.vehicle_names)},
                         min_gap=self.collisions.min_gap, collisions=events, model=self.model, engine="compiled",
                         radio=self._radio_stats())

    def _radio_stats(self):
        plan = self.beacon_plan
        if plan is None or plan.radio is None:
            return None
        from ...network.radio.frame import check

        if self.medium is not None:
            for run in self.frame_runs:
                check(int(run.fault[0]))
        observed = (self.n_steps + 1) * self.dt * self.n_runs * self.model.vehicles.n
        return plan.radio_stats(self.delivery, observed, self.medium)


def simulate(model: Model, keys: list[RunKey], progress: Callable[[int], None] | None = None,
             threads: int | None = None) -> SimResult:
    return CompiledRun(model, keys, threads).run(progress)

