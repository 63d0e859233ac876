"""The twin check: the deployed scenario simulated again with the information it measured.

Every receiver logged, at each step k and for each incoming link e, the generation step
g[k, e] of the freshest beacon it used. The twin is the same Model with the prescribed-
delay network (network/prescribed.py) and one trace law per link, tau_e(k dt) =
(k - g[k, e]) dt: the engine then reads the sender's state and the receiver's own state
at step g[k, e] from its history (an exact read: tau is a whole number of steps), which is
what the deployed vehicle used. What remains between the two is what the deployment did
differently from the engine: steps a vehicle skipped (held command), a radar read from
beacons instead of the true state, a vehicle that died, a plant that is not the model (a
robot), a DMPC round that waited in one process and not in the others (the engine's
rounds wait for every follower). The figure is the RMS over
steps and followers of the difference of the bumper gaps, gap_deploy - gap_twin [m],
over the followers whose process ran the whole run. With the attacker's forgeries, a second
twin keeps the scenario's falsification or replay (the engine's, on the beacons the
receivers used): its difference from the deployed run is what the forgeries did otherwise
than the simulated attack.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..attacks.payload import Falsification, Replay
from ..core.model import PrescribedConfig
from ..core.rng import RunKey
from ..engine import simulate
from ..network.prescribed import TraceDelay


def twin_model(model, gen_steps: np.ndarray, attacks: bool = False):
    """The model with each link's delay the measured age in steps; gen_steps (K+1, E).
    attacks: keep the scenario's payload attacks (the engine's falsification or replay of the
    beacons the receivers used: what the attacker process's forgeries should have done)."""
    K1, E = gen_steps.shape
    time = np.arange(K1) * model.grid.dt
    laws = [TraceDelay(time=time, delay=(np.arange(K1) - gen_steps[:, e]) * model.grid.dt) for e in range(E)]
    kept = [a for a in model.attacks if isinstance(a, (Falsification, Replay))] if attacks else []
    return dataclasses.replace(model, network=PrescribedConfig(laws=laws), attacks=kept)


def twin_check(model, gen_steps: np.ndarray, deployed_states: np.ndarray, whole: np.ndarray, seed: int = 0,
               attacks: bool = False) -> dict:
    """deployed_states (K+1, N, 4) every step; whole (N,) bool: the process ran every step.

    Returns the RMS and max |gap difference| [m] and the twin's states (K+1, N, 4)."""
    twin = simulate(twin_model(model, gen_steps, attacks), [RunKey(seed, 0)])
    if twin.states.shape[0] != deployed_states.shape[0]:
        raise ValueError("the twin check needs every step recorded (simulation.record_period = dt)")
    length = model.vehicles.length
    gap = lambda s: s[:, :-1, 0] - length[:-1] - s[:, 1:, 0]  # noqa: E731 - (K+1, N-1)
    ours, theirs = gap(deployed_states), gap(twin.states[:, 0])
    pairs = whole[:-1] & whole[1:]
    diff = (ours - theirs)[:, pairs]
    return {"rms_gap_difference": float(np.sqrt(np.mean(diff ** 2))) if diff.size else None,
            "max_gap_difference": float(np.max(np.abs(diff))) if diff.size else None,
            "followers_compared": [int(v) + 1 for v in np.flatnonzero(pairs)],
            "engine": twin.engine, "states": twin.states[:, 0]}
