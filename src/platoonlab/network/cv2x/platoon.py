"""The event level of the sidelink in the platoon loop, written once for both engines (docs/network.md,
"C-V2X event level"; docs/engine.md, "Written once").

:func:`platoon_step` is one step of one run: the numpy engine calls it compiled, run by run, from
:class:`PlatoonSidelink`; the compiled tick calls the same entry point from its loop
(engine/compiled/network.py, ``medium_step``). Each run has its own numpy Generator (stream
``beacon/cv2x-event``: a batch of runs equals the runs one by one), drawn from by the subframe kernel
(kernel.py) in its documented order; nothing else here draws.

The stations are the platoon's vehicles and background traffic: vehicles 1 / beta apart over
+-``BACKGROUND_REACH`` around the platoon's centre (the vehicles' mean position, summed in vehicle
order), moving with it, always with a packet to send (the density the analytical level assumes).
Each step of dt covers dt / slot slots (LTE's 1 ms subframes, NR's 1 / 2^mu ms). A vehicle whose
phase comes generates a beacon (the state of step k) at t_k; it waits in its one-packet queue for the
vehicle's reserved subframe (a newer beacon replaces one not yet sent: counted ``unsent``, as those
still queued when the run ends); a beacon sent in slot t is received at the end of it,
(t + 1) slot, and arrives at step k + ceil(((t + 1) slot - t_k) / dt) into ``pending``.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ...core.jitable import FirstTypes, compiled, jitable
from . import kernel
from .kernel import OK, subframe
from .params import SidelinkMode4

RNG_STREAM = "beacon/cv2x-event"
BACKGROUND_REACH = 1000.0  # [m] each side of the platoon's centre
ERRORS = ("hd", "sen", "pro", "col", "unsent")
UNSENT = 4  # ERRORS' column of the beacons never sent

# What every run shares: the vehicles' beacon phases (N,) and period [steps], the link of each
# (receiver, sender) pair of vehicles (-1: none), slots per step, the slot and the step [s], the
# background stations' offsets from the platoon's centre (Q,) [m].
Platoon = namedtuple("Platoon", "phase period link_of per_step slot dt offsets")
# One run's own: the stations' positions (N + Q,) [m] (rewritten every step), the queued beacon's
# generation step per vehicle (-1: none), who has a packet (N + Q,), the channel's counts per link
# (E,), the lost beacons per link and error (E, 5), and the latency samples
# sample_link/step/latency[:n_samples[0]] (the link, the step of the reception, [s]).
Run = namedtuple("Run", "x gen active sent delivered distance_sum errors sample_link sample_step sample_latency "
                        "n_samples")


@jitable
def platoon_step(m, p, rng, pl, run, k, position, pending):
    """Step k of one run's sidelink: the vehicles whose phase comes queue their beacon (the state of
    step k, at ``position`` (N,) [m]), then the step's slots run (kernel.subframe); each beacon
    received on a link arrives at k_gen + ceil(latency / dt) into ``pending`` (E, depth) at that
    step's slot (the newest generation wins). ``m``: the run's kernel.State, ``p``: kernel.Params."""
    n_vehicles = position.size
    phase = k % pl.period
    for j in range(n_vehicles):
        if pl.phase[j] != phase:
            continue
        replaced = run.gen[j] >= 0  # a beacon never sent, replaced by the new one
        for r in range(n_vehicles):
            e = pl.link_of[r, j]
            if e >= 0:
                if replaced:
                    run.errors[e, UNSENT] += 1
                run.sent[e] += 1
                run.distance_sum[e] += abs(position[j] - position[r])
        run.gen[j] = k
        run.active[j] = True
    centre = 0.0
    for j in range(n_vehicles):
        centre += position[j]
        run.x[j] = position[j]
    centre = centre / n_vehicles
    for i in range(pl.offsets.size):
        run.x[n_vehicles + i] = centre + pl.offsets[i]
    depth = pending.shape[1]
    for t in range(k * pl.per_step, (k + 1) * pl.per_step):
        subframe(m, p, rng, t, run.x, run.active, True)
        for q in range(m.n_tx[0]):
            j = m.tx[q]
            if j >= n_vehicles:  # background traffic
                continue
            g = run.gen[j]
            run.gen[j] = -1
            run.active[j] = False
            latency = (t + 1) * pl.slot - g * pl.dt
            arrival = g + np.int64(np.ceil(latency / pl.dt - 1e-9))
            slot = arrival % depth
            for r in range(n_vehicles):
                e = pl.link_of[r, j]
                if e < 0:
                    continue
                outcome = m.outcome[q, r]
                if outcome != OK:
                    run.errors[e, outcome - 1] += 1
                    continue
                run.delivered[e] += 1
                s = run.n_samples[0]
                run.sample_link[s], run.sample_step[s], run.sample_latency[s] = e, k, latency
                run.n_samples[0] = s + 1
                if pending[e, slot] < g:
                    pending[e, slot] = g


class PlatoonSidelink:
    """The event level's arrays for every run of a platoon, and the numpy engine's loop over runs."""

    def __init__(self, radio: SidelinkMode4, phase_steps, period: int, links, keys, dt: float, n_vehicles: int,
                 n_steps: int, sent: np.ndarray, delivered: np.ndarray, distance_sum: np.ndarray):
        """``sent``, ``delivered``, ``distance_sum`` (B, E): the engine's counts, which this adds to."""
        N, B, E = n_vehicles, len(keys), links.size
        self.radio, self.N, self.dt, self.links, self.n_steps = radio, N, dt, links, n_steps
        link_of = np.full((N, N), -1, np.int64)  # [receiver, sender] -> link
        link_of[links.receiver, links.sender] = np.arange(E)
        count = int(round(2 * BACKGROUND_REACH * radio.density))
        offsets = -BACKGROUND_REACH + (np.arange(count) + 0.5) * (2 * BACKGROUND_REACH / max(count, 1))
        self.platoon = Platoon(np.asarray(phase_steps, np.int64) % int(period), int(period), link_of,
                               int(round(dt / radio.slot)), float(radio.slot), float(dt), offsets)
        self.params = kernel.params_of(radio, 0.0)
        V = N + count
        samples = E * (-(-(n_steps + 1) // int(period)) + 1)  # at most one per beacon sent
        self.rngs, self.states, self.runs = [], [], []
        for b, key in enumerate(keys):
            rng = np.random.Generator(np.random.PCG64(key.sequence(RNG_STREAM)))
            self.rngs.append(rng)
            self.states.append(kernel.new_state(self.params, V, rng))
            active = np.ones(V, np.bool_)
            active[:N] = False
            self.runs.append(Run(np.zeros(V), np.full(N, -1, np.int64), active, sent[b], delivered[b],
                                 distance_sum[b], np.zeros((E, len(ERRORS)), np.int64), np.zeros(samples, np.int64),
                                 np.zeros(samples, np.int64), np.zeros(samples), np.zeros(1, np.int64)))
        self._step = None

    def step(self, k: int, position: np.ndarray, pending: np.ndarray) -> None:
        """The numpy engine's step k: every run's sidelink (positions (B, N) [m], pending (B, E, depth))."""
        if self._step is None:  # typed once: its namedtuples hold ~40 arrays (core/jitable.FirstTypes)
            self._step = FirstTypes(compiled(platoon_step))
        for b in range(len(self.runs)):
            self._step(self.states[b], self.params, self.rngs[b], self.platoon, self.runs[b], k,
                       np.ascontiguousarray(position[b]), pending[b])

    def busy_time(self) -> float:
        """[s]: each run's busy ratio (subchannels whose S-RSSI exceeded P_sen, per listening station
        and slot measured) x its vehicles' observed time."""
        per_run = (self.n_steps + 1) * self.dt * self.N
        ratios = [float(m.busy[0]) / int(m.observed[0]) if int(m.observed[0]) else 0.0 for m in self.states]
        return float(sum(ratios) * per_run)

    def latency_samples(self) -> list:
        """Per link, the delivered beacons' latencies [s], run after run."""
        out = []
        for e in range(self.links.size):
            out.append(np.concatenate([run.sample_latency[:run.n_samples[0]][run.sample_link[:run.n_samples[0]] == e]
                                       for run in self.runs]))
        return out

    def error_counts(self) -> np.ndarray:
        """(E, 5): beacons lost to half-duplex, sensing, propagation, collision, and never sent (replaced,
        or still queued when the run ended)."""
        out = sum(run.errors for run in self.runs).copy()
        for run in self.runs:
            queued = run.gen >= 0  # (N,)
            out[:, UNSENT] += queued[self.links.sender]
        return out
