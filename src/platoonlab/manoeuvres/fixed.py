"""The fixed platoon a manoeuvre set-up starts from, as a Model for the fixed engines:
the cross-check (tests/manoeuvres/test_fixed_platoon.py) and the speed reference
(benchmarks/manoeuvres.py) of the manoeuvre loop."""

from __future__ import annotations

import numpy as np

from ..control.plexe import Cacc
from ..core.model import Model
from ..core.timegrid import TimeGrid
from ..network.topology import Links, adjacency
from ..vehicles.dynamics import VehicleParams
from .loop import beacon_config, full_graph
from .setup import Setup

# The rows every PLEXE law's compiled kernel packs (control/plexe_kernels.py PARAM); CACC
# without a fall-back reads none but its own.
_UNUSED = ("cc_kp", "cc_accel", "cc_decel", "cc_desired_speed", "acc_headway", "acc_lambda", "ploeg_h", "ploeg_kp",
           "ploeg_kd", "flatbed_ka", "flatbed_kv", "flatbed_kp", "flatbed_h", "flatbed_d", "consensus_b")


def fixed_model(setup: Setup, engine: str = "compiled", graph: str = "lpf") -> Model:
    """Every vehicle of ``setup`` as one L-P-F CACC platoon in one lane, the same beacons
    (period, phases, loss, latency) and vehicles; no manoeuvre. ``graph``: the beacons of
    the L-P-F links only ("lpf"), or of every link, as the manoeuvre loop delivers them
    ("full"; the CACC still reads its predecessor's and leader's: a speed reference)."""
    if graph not in ("lpf", "full"):
        raise ValueError(f"graph must be 'lpf' or 'full', not {graph!r}")
    n = setup.n
    links = full_graph(n)[0] if graph == "full" else Links.from_adjacency(adjacency("lpf", n))
    laws = setup.laws
    params = {name: np.full(n, float(getattr(laws, name))) for name in ("spacing", "c1", "xi", "omega_n")}
    params.update({name: np.ones(n) for name in _UNUSED})
    params["use_controller_acceleration"] = np.ones(n, bool)
    grid = TimeGrid(dt=setup.dt, n_steps=setup.n_steps, record_every=setup.record_every)
    initial = np.stack([setup.position, setup.speed, np.zeros(n)])
    return Model(grid=grid, vehicles=VehicleParams(setup.lag, setup.length, setup.u_min, setup.u_max),
                 integrator="zoh", initial=initial, leader_speed=setup.leader_speed, leader_accel=setup.leader_accel,
                 leader_gain=setup.leader_gain, disturbance=np.zeros((setup.n_steps + 1, n)), links=links,
                 network=beacon_config(setup, links.size), controller=Cacc(links, params, setup.dt),
                 desired_gap=lambda v: np.full(v.shape, laws.spacing), engine=engine)
