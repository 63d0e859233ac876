"""The SUMO co-simulation back-end: SUMO moves the vehicles, platoonlab does the rest."""

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from platoonlab.adapters.sumo.tools import binary
from platoonlab.core.errors import InputError
from platoonlab.run.pipeline import run_scenario
from platoonlab.platoon.run import execute
from platoonlab.scenario.load import load

LOSSY = ["simulation.duration=15", "runs=2"]  # beacons at 10 Hz, 30 % losses, ACC fallback


def test_cosimulation_equals_the_native_sumo_update_under_delays_and_losses():
    native = execute(load("cacc-sinusoid-lossy", LOSSY)).result
    cosim = execute(load("cacc-sinusoid-lossy", LOSSY + ["backend.type=sumo"])).result
    assert cosim.states.shape == native.states.shape
    assert (native.engine, cosim.engine) == ("compiled", "numpy")  # SUMO plants run on the numpy loop
    assert np.abs(native.age).max() > 0.2  # the network really delayed and lost beacons
    # Same command path and update on both sides (SUMO applies platoonlab's accelerations
    # through its CC model): only float rounding of SUMO's 1000 m lane offset remains.
    np.testing.assert_allclose(cosim.position, native.position, atol=1e-9, rtol=0)
    np.testing.assert_allclose(cosim.speed, native.speed, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(cosim.age, native.age)


def test_any_controller_drives_in_sumo():
    sets = ["simulation.duration=20", "simulation.integrator=plexe-euler"]
    native = execute(load("lpf-trapezoid", sets)).result
    cosim = execute(load("lpf-trapezoid", sets + ["backend.type=sumo"])).result  # adaptive sync
    np.testing.assert_allclose(cosim.position, native.position, atol=1e-9, rtol=0)
    np.testing.assert_allclose(cosim.gains, native.gains, atol=1e-9, rtol=0)


def test_a_users_network_and_route(tmp_path):
    (tmp_path / "n.nod.xml").write_text('<nodes><node id="a" x="0" y="0"/><node id="b" x="700" y="0"/>'
                                        '<node id="c" x="5000" y="400"/></nodes>')
    (tmp_path / "e.edg.xml").write_text('<edges><edge id="e1" from="a" to="b" numLanes="1" speed="70"/>'
                                        '<edge id="e2" from="b" to="c" numLanes="1" speed="70"/></edges>')
    subprocess.run([str(binary("netconvert")), "-n", str(tmp_path / "n.nod.xml"), "-e", str(tmp_path / "e.edg.xml"),
                    "-o", str(tmp_path / "two.net.xml"), "--no-warnings"], check=True, capture_output=True)
    sets = ["simulation.duration=25", f'backend={{type="sumo", net="{tmp_path / "two.net.xml"}", '
                                      'route=["e1", "e2"], depart_offset=300.0}']
    cosim = execute(load("cacc-sinusoid", sets)).result
    native = execute(load("cacc-sinusoid", ["simulation.duration=25"])).result
    assert cosim.position[-1, 0, 0] + 300 > 700  # the leader crossed onto the bent second edge
    # Along the route the motion is the same; positions come from SUMO's odometer here.
    np.testing.assert_allclose(cosim.position, native.position, atol=1e-8, rtol=0)


def test_run_folder_has_fcd_a_sumocfg_and_a_replay(tmp_path):
    folder, _ = run_scenario(load("cacc-sinusoid", ["simulation.duration=2", "backend.type=sumo"]),
                             tmp_path / "run", report=False)
    sumo = folder / "sumo" / "run0"
    for name in ("fcd.xml", "run.sumocfg", "platoon.rou.xml", "road.net.xml", "replay.py"):
        assert (sumo / name).is_file(), name
    assert (sumo / "fcd.xml").read_text().count("<timestep") == 201
    # the manifest names the SUMO that ran: the libsumo fcd.xml's header says wrote it, and its
    # eclipse-sumo of the same release (pyproject.toml pins both)
    recorded = json.loads((folder / "manifest.json").read_text())["sumo"]
    header = re.search(r"by Eclipse SUMO libsumo v?(\d+\.\d+\.\d+)", (sumo / "fcd.xml").read_text()[:2000])
    assert header is not None and recorded["eclipse-sumo"] == header.group(1) == recorded["libsumo"]
    replay = subprocess.run([sys.executable, "replay.py"], cwd=sumo, capture_output=True, text=True,
                            env={**os.environ, "SUMO_BINARY": "sumo", "REPLAY_CHECK": "1"}, timeout=120)
    assert replay.returncode == 0, replay.stderr
    # Every vehicle where fcd.xml has it at every step, and SUMO has nothing to warn about
    # (the first replay script drew ~4000 emergency-braking warnings on a 20 s run).
    assert "replayed 201 steps, max position deviation 0 m" in replay.stdout, replay.stdout
    assert "warning" not in (replay.stdout + replay.stderr).lower(), replay.stderr[:2000]


def test_cosimulation_refuses_an_integrator_sumo_does_not_have():
    with pytest.raises(InputError, match="simulation.integrator"):
        execute(load("lpf-trapezoid", ["simulation.duration=1", "backend.type=sumo"]))


def test_the_dmpc_drives_in_sumo_over_lossy_beacons():
    sets = ["simulation.duration=20", "simulation.integrator=plexe-euler", "runs=2"]
    native = execute(load("dmpc-turtlebot", sets)).result
    cosim = execute(load("dmpc-turtlebot", sets + ["backend.type=sumo"])).result
    assert np.abs(native.age).max() > 0.2 and native.vehicle_records["dmpc_relaxed"][-1, :, 1:].sum() > 0
    np.testing.assert_allclose(cosim.position, native.position, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(cosim.age, native.age)
    for name in ("dmpc_mode", "dmpc_n_k", "dmpc_solves", "dmpc_rounds"):  # the same decisions on both sides
        np.testing.assert_array_equal(cosim.vehicle_records[name], native.vehicle_records[name], err_msg=name)


def test_sumo_refuses_initial_accelerations():
    with pytest.raises(InputError, match="platoon.initial.acceleration"):
        execute(load("dmpc-paper", ["simulation.duration=1", "simulation.integrator=plexe-euler", "backend.type=sumo"]))
