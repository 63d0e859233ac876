"""platoonlab's PLEXE controllers against real SUMO (eclipse-sumo + libsumo, CC model).

Same platoon, same step, SUMO's vehicle update (``plexe-euler`` / ``plexe-ballistic``),
undelayed neighbour data (SUMO's auto-feeding = prescribed delay 0; CONSENSUS gets every
car's current state each step), the leader driven by the profile's acceleration: the
trajectories must agree at every step. CONSENSUS runs with SUMO's fixed gains and L-P-F
matrices (SUMO cannot change them).

Tolerance: both sides evaluate the same IEEE-754 double operations in the same order, so
the only difference left is where positions live: SUMO's lane positions are offset by
1000 m (ROAD_OFFSET), whose rounding (ulp(1e3) = 1.1e-13 m per step) accumulates over at
most 10^4 steps to < 1e-9 m and feeds the speeds and accelerations through the gap.
Measured deviations are ~1e-11 m (see the closing notes), far inside these bounds.
"""

from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import numpy as np
import pytest

from platoonlab.engine import simulate
from platoonlab.core.rng import run_keys
from platoonlab.scenario.build import build_model
from platoonlab.scenario.load import LoadedScenario, validate

from platoonlab.adapters.sumo.plexe_run import run_plexe_in_sumo

TOLERANCE = {"position": 1e-9, "speed": 1e-9, "acceleration": 1e-8}

LEADERS = {
    "sinusoid": {"type": "sinusoid", "command": "acceleration", "mean": 25.0, "amplitude": 3.0, "frequency": 0.2},
    "braking": {"type": "emergency-braking", "command": "acceleration", "speed": 25.0, "t_brake": 5.0,
                "decel": 8.0},
    # A speed profile: the leader tracks v_ref(t) with u_0 = a_ref + k_v (v_ref - v_0).
    "trapezoid-speed": {"type": "trapezoid", "command": "track-speed", "v_initial": 20.0, "v_cruise": 28.0,
                        "v_final": 15.0, "accel": 1.5, "decel": 2.0, "t_start": 2.0, "cruise_time": 5.0},
}


def scenario(controller: str, integrator: str, dt: float, leader: str, duration: float = 20.0) -> dict:
    return {
        "schema_version": 1, "name": f"xcheck-{controller}",
        "simulation": {"dt": dt, "duration": duration, "integrator": integrator},
        # Heterogeneous: per-vehicle lags, lengths, limits and gains.
        "platoon": {"followers": 4, "lag": [0.5, 0.4, 0.6, 0.5, 0.3], "length": [4.0, 4.5, 12.0, 4.0, 5.0],
                    "u_min": [-9.0, -8.0, -6.0, -9.0, -7.0], "u_max": 2.5,
                    "initial": {"position_error": [0.5, -0.3, 0.0, 0.8]}},
        "leader": LEADERS[leader],
        "topology": {"type": "lpf"},
        "network": {"type": "prescribed", "delay": {"type": "constant", "value": 0.0}},
        "controller": {"type": controller, "cc_desired_speed": 100.0, "ploeg_h": [0.5, 0.5, 0.6, 0.7, 0.5],
                       "omega_n": [0.2, 0.2, 0.25, 0.2, 0.3], "acc_headway": [1.5, 1.2, 1.5, 1.8, 1.5]},
    }


def _model(data: dict):
    return build_model(LoadedScenario(validate(data, "xcheck"), "xcheck", None))


def sumo_run(data: dict) -> dict:
    """SUMO's trajectories of the scenario (runs in a fresh process, see ``compare``)."""
    sumo = run_plexe_in_sumo(_model(data), ballistic=data["simulation"]["integrator"] == "plexe-ballistic")
    return {name: getattr(sumo, name) for name in TOLERANCE}


def compare(data: dict):
    # Each SUMO run in a process of its own: libsumo is a process-wide singleton, and SUMO's
    # CC model reads memory it never initialized (see the harness), so nothing carries over.
    with ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn")) as pool:
        sumo = pool.submit(sumo_run, data).result()
    mine = simulate(_model(data), run_keys(0, 1))
    assert mine.engine == "compiled"  # the default engine is the one held against SUMO
    return {name: float(np.abs(getattr(mine, name)[:, 0] - sumo[name]).max()) for name in TOLERANCE}, mine


@pytest.mark.parametrize("dt", [0.01, 0.1])
@pytest.mark.parametrize("integrator", ["plexe-euler", "plexe-ballistic"])
@pytest.mark.parametrize("controller", ["acc", "cacc", "ploeg", "flatbed", "consensus"])
@pytest.mark.parametrize("leader", ["sinusoid", "braking", "trapezoid-speed"])
def test_trajectories_equal_sumos(controller, integrator, dt, leader):
    deviation, mine = compare(scenario(controller, integrator, dt, leader))
    for name, limit in TOLERANCE.items():
        assert deviation[name] < limit, f"{name}: {deviation[name]:.3g} > {limit}"
    # The comparison is not vacuous: the platoon really moved and reacted.
    assert np.ptp(mine.speed[:, 0, -1]) > 2.0 and np.abs(mine.acceleration).max() > 0.5
