"""The beacon mode of the information model for the loops that step every run together
(the numpy loop, the junction crossing): the compiled tick's own plan and delivery, run
over the runs at each step.

The channel's decisions come block by block from :class:`~.compiled.plan.BeaconPlan`
(the reference's random streams, in their order); the medium of the 802.11p frame level
or of the sidelink's event level decides each step's beacons from the vehicles' positions
(its arrivals straight into ``pending``); :func:`~platoonlab.network.beacon_kernels.deliver_runs`
delivers them into the view (freshest beacon per link, payload attacks on the copies).
The vehicles stand on one road unless ``coordinates`` maps their positions to points (the
junction's roads): the analytical radio then decides over the distances between those.
"""

from __future__ import annotations

import numpy as np

from ..attacks.payload import PayloadAttacks
from ..core.arrays import link_ends
from ..core.history import POS, StateHistory
from ..core.rng import RunKey
from ..network.beacon_kernels import View, deliver_runs, delivery_arrays
from ..network.beacons import BeaconConfig
from ..network.topology import Links
from ..network.view import BeaconView
from .compiled.plan import BeaconPlan, block_length


class BeaconNetwork:
    def __init__(self, config: BeaconConfig, links: Links, keys: list[RunKey], dt: float, initial: np.ndarray,
                 n_steps: int, payload_attacks: PayloadAttacks | None = None, channel_attacks=None, coordinates=None):
        """initial: (B, N, F) state at step 0, which every receiver knows at start.

        payload_attacks / channel_attacks: :mod:`platoonlab.attacks` applied to the copies
        received / to the channel's decisions. ``coordinates``: positions (B, N) [m] ->
        points (B, N, 2) [m] where the vehicles are not on one line."""
        B, N, E = len(keys), initial.shape[1], links.size
        self.links, self.dt, self.n_steps, self.n_runs, self.n_vehicles = links, dt, n_steps, B, N
        self.plan = plan = BeaconPlan(config, links, keys, dt, channel_attacks)
        replay = 0 if payload_attacks is None else payload_attacks.max_lag_steps
        self.history_depth = depth = plan.max_delay + 1 + replay
        self.ends = link_ends(links)
        self.coordinates = coordinates if plan.radio is not None else None
        self.delivery = delivery_arrays(B, E, depth, distances=self.coordinates is not None)
        fields_first = np.moveaxis(initial, -1, 0)
        self.view = BeaconView(fields_first[:, :, links.sender].copy(), fields_first[:, :, links.receiver].copy(),
                               self.delivery.fresh, dt)
        self._scratch = View(None, None, np.zeros((B, 1)), np.zeros((B, 1), np.uint64), np.zeros((B, 1), np.int64))
        self.medium = self._medium(config, links, keys, dt, N, n_steps) if plan.frame else None
        if self.medium is not None and coordinates is not None:
            raise ValueError(f"the {plan.radio.level} level needs vehicles on one road (no coordinates)")
        attacks = payload_attacks or PayloadAttacks([], links.sender, keys, dt)
        self.block = block_length(B, plan.period, E * (12 if plan.radio is not None else 4) / plan.period, n_steps)
        self.noise = attacks.noise(attacks.noise_bound(self.block, plan.period, plan.max_delay))
        self.payload = attacks.packed(self.noise)
        self._beacons, self._k0, self._k1 = None, 0, 0

    def _medium(self, config: BeaconConfig, links: Links, keys: list[RunKey], dt: float, n: int, n_steps: int):
        """The medium that decides each beacon as it is sent (frame level or sidelink event level)."""
        radio = config.radio
        if radio.level == "event":  # the C-V2X sidelink's event level (network/cv2x/platoon.py)
            from ..network.cv2x.platoon import PlatoonSidelink as Medium
        else:
            from ..network.radio.frame import PlatoonMedium as Medium
        return Medium(radio, config.phase_steps, config.period_steps, links, keys, dt, n, n_steps,
                      *self.delivery.counts)

    def _plan_block(self, k0: int) -> None:
        plan = self.plan
        self._k0, self._k1 = k0, min(k0 + self.block, self.n_steps + 1)
        decisions, uniforms = plan.decisions(self._k0, self._k1)
        self._beacons = plan.beacons(self._k0, self._k1, decisions, uniforms, self.delivery)
        if self.noise.attacks:
            self.noise.top_up()

    def step(self, k: int, history: StateHistory) -> BeaconView:
        """The view at step k (the beacons of step k are sent, those arriving at k delivered)."""
        if k >= self._k1:
            self._plan_block(k)
        position = history.slot(k)[..., POS]
        if self.medium is not None:
            self.medium.step(k, position, self.delivery.pending)  # its arrivals straight into pending
        elif self.coordinates is not None:
            xy = self.coordinates(position)
            sender, receiver = self.links.sender, self.links.receiver
            self.delivery.distance[...] = np.hypot(*np.moveaxis(xy[:, sender] - xy[:, receiver], -1, 0))
        deliver_runs(self._beacons, self.payload, self.ends, history.buffer, k, self._k0, k % self.history_depth,
                     self.dt, self.view.sender, self.view.own, self._scratch, self.medium is not None)
        self.view.step = k
        return self.view

    def radio_stats(self):
        """The channel's counts, summed over the runs (None without a radio)."""
        plan = self.plan
        if plan.radio is None:
            return None
        observed = (self.n_steps + 1) * self.dt * self.n_runs * self.n_vehicles
        return plan.radio_stats(self.delivery, observed, self.medium)

    def run_radio_stats(self) -> list | None:
        """Each run's channel counts as a batch of that run alone gives them (None without a
        radio); without a latency histogram, which the plan keeps over the batch only. The
        analytical level's: a medium's figures are the batch's."""
        plan = self.plan
        if plan.radio is None:
            return None
        if self.medium is not None:
            raise ValueError(f"the {plan.radio.level} level counts its channel over the batch only")
        observed = (self.n_steps + 1) * self.dt * self.n_vehicles  # one run's vehicle-seconds
        return [plan.radio_stats(self.delivery, observed, run=b) for b in range(self.n_runs)]
