"""The deployed junction's twin: the same scenario simulated again with the information the
vehicles measured (docs/deploy.md, "The junction").

At each step k every vehicle i logged, per incoming link, the generation step g[k, e] of
the freshest beacon it held, and the version of the coordinator's order it held. The twin
steps every vehicle's controller (junction/agent.py, the law of junction/law.py) on
exactly that: the sender's state at step g[k, e] from the twin's own history, and the
order of that version (as the coordinator logged it), then moves each vehicle as the
crossing simulation does. A vehicle whose process died keeps its last generation steps and
order in the twin; the others read it at the steps they held. What remains between the
deployed run and its twin is what the deployment did that the model does not: steps a
vehicle skipped (its held command), a vehicle that died (the twin still moves it). The
figure is the RMS over steps and vehicles of x_deploy - x_twin [m] (position along the
route), over the vehicles whose process ran the whole run.
"""

from __future__ import annotations

import numpy as np

from ..junction.agent import JunctionSetup, Membership, RoutePlant, VirtualPlatoonAgent


def hold_last(values: np.ndarray, missing) -> np.ndarray:
    """Each column's missing entries (after a process died) replaced by its last logged value."""
    out = values.copy()
    for col in range(out.shape[1]):
        for k in range(1, out.shape[0]):
            if out[k, col] == missing:
                out[k, col] = out[k - 1, col]
    return out


def replay(setup: JunctionSetup, gen: np.ndarray, versions: np.ndarray, orders: dict[int, Membership]) -> np.ndarray:
    """The twin's states (K+1, n, 4) [x, v, a, u_k]; gen (K+1, E) generation steps used
    (-1: not logged), versions (K+1, n) the order's version used (-1: none)."""
    n, K = setup.n, setup.n_steps
    gen = np.maximum(hold_last(gen, -1), 0)
    versions = hold_last(versions, -2)  # -2: not logged; -1: logged, no order yet
    agents = [VirtualPlatoonAgent(setup, i) for i in range(n)]
    plants = [RoutePlant(setup, i) for i in range(n)]
    states = np.empty((K + 1, n, 4))
    known = np.empty((n, 4))
    for k in range(K + 1):
        for i in range(n):
            states[k, i] = plants[i].state
        for i, agent in enumerate(agents):
            g = gen[k, agent.in_links]
            known[agent.senders] = states[g, agent.senders]
            u = agent.command(k, states[k, i], known, orders.get(int(versions[k, i])))
            states[k, i, 3] = u
        if k < K:
            for i in range(n):
                plants[i].advance(states[k, i, 3])
    return states


def twin_check(setup: JunctionSetup, gen: np.ndarray, versions: np.ndarray, orders: dict[int, Membership],
               deployed: np.ndarray, whole: np.ndarray) -> dict:
    """deployed (K+1, n, 4) the logged states; whole (n,) bool: the process ran every step."""
    twin = replay(setup, gen, versions, orders)
    diff = (deployed[..., 0] - twin[..., 0])[:, whole]
    return {"rms_position_difference": float(np.sqrt(np.mean(diff ** 2))) if diff.size else None,
            "max_position_difference": float(np.max(np.abs(diff))) if diff.size else None,
            "vehicles_compared": [int(v) for v in np.flatnonzero(whole)], "states": twin}
