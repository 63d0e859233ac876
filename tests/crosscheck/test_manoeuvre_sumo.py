"""Manoeuvres co-simulated with SUMO on a multi-lane road: platoonlab decides, SUMO moves
the vehicles (docs/manoeuvres.md, "SUMO co-simulation")."""

import json
from dataclasses import replace

import numpy as np
import pytest

from platoonlab.core.errors import InputError
from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres.builtins import builtin
from platoonlab.manoeuvres.kind import KIND
from platoonlab.manoeuvres.lanes import MOVING, NO_CHANGE
from platoonlab.manoeuvres.loop import simulate
from platoonlab.manoeuvres.sumo import SumoLanes, cosimulate, sumo_update
from platoonlab.manoeuvres.sumo_compare import LATERAL_PEAK, deviations
from platoonlab.run.pipeline import run_scenario
from platoonlab.scenario.load import load


def _both(name, sets, runs, tmp_path):
    setup = builtin(name, sets)
    keys = run_keys(1, runs)
    cosim = cosimulate(setup, keys, tmp_path)
    native = simulate(setup, keys, plant=sumo_update(setup))
    return setup, cosim, native, deviations(cosim, native)


@pytest.mark.slow
def test_a_whole_platoon_changes_lane_in_sumo_as_in_platoonlab_under_losses(tmp_path):
    # The overtaking vehicle at 30 m/s: the leader's check holds from -24.123 + 5 t >= 27 m,
    # t = 10.2246 s: between two steps (at -20 m it holds at t = 10.2 s exactly, on a step,
    # where SUMO's 1e-11 m from platoonlab's positions can move the leader's start by a step).
    faster = ["others=[{lane=1, position=-20.123, speed=30.0}]", "simulation.duration=16"]
    setup, cosim, native, dev = _both("platoon-lane-change-lossy", faster, 1, tmp_path)
    co = cosim.result
    # The same decisions (same keys: the same losses), and SUMO's update is platoonlab's
    # plexe-euler: the motion along the road equals to the rounding of SUMO's lane offset.
    assert dev["decisions_agree"]
    assert dev["position_max"] < 1e-9 and dev["speed_max"] < 1e-9
    assert (co.done >= 0).all() and np.array_equal(co.done, native.done)
    # Every platoon vehicle ends in lane 1, in SUMO's own lane index too, and no instant has
    # SUMO's lane differ from the lane of platoonlab's centre.
    assert (cosim.lanes[-1, :, :5] == 1).all() and dev["lane_mismatches"] == 0
    # Across the road SUMO moves at a constant lateral speed W / T: up to 0.1467 W off the
    # quintic (eq. 5), the peak sampled every 0.1 s (s = 0.25: 0.1465 W).
    s = np.linspace(0, 1, 200001)
    assert LATERAL_PEAK == pytest.approx(np.abs(s - (10 * s**3 - 15 * s**4 + 6 * s**5)).max(), abs=1e-9)
    assert dev["lateral_bound"] - 0.005 < dev["lateral_max"] <= dev["lateral_bound"] + 1e-12
    # ... exactly the ramp W (t - t0) / T, from the step t0 its change began in platoonlab.
    W, T = setup.road.lane_width, setup.road.change_duration
    for i in range(5):
        mid = (co.y[:, 0, i] > 0) & (co.y[:, 0, i] < W)
        t0 = co.time[mid] - co.y[mid, 0, i] * T / W
        assert mid.sum() >= 30 and np.ptp(t0) < 1e-9
        assert abs(t0[0] / setup.dt - round(t0[0] / setup.dt)) < 1e-6  # on the step grid
        s = (co.time[mid] - t0[0]) / T  # native: the quintic of eq. (1) from the same instant
        np.testing.assert_allclose(native.y[mid, 0, i], W * (10 * s**3 - 15 * s**4 + 6 * s**5), atol=1e-9)
    assert dev["sumo_collision_runs"] == 0 and (co.collisions == 0).all()


@pytest.mark.slow
def test_a_vehicle_leaves_the_middle_in_sumo_as_in_platoonlab(tmp_path):
    _, cosim, native, dev = _both("leave-middle", ["simulation.duration=11"], 1, tmp_path)
    assert dev["decisions_agree"] and dev["position_max"] < 1e-9 and dev["lane_mismatches"] == 0
    assert cosim.lanes[-1, 0, 2] == 1 and dev["manoeuvres"][0]["completed_sumo"] == 1
    assert dev["sumo_collisions"] == 0


def test_sumo_reports_a_lane_change_into_a_vehicle_alongside(tmp_path):
    """The no-collision checks can fail: a change SUMO is told to make into a vehicle beside."""
    setup = builtin("platoon-lane-change")
    position, speed = setup.position.copy(), setup.speed.copy()
    position[5], speed[5] = -2.0, 25.0  # the overtaking vehicle, beside the leader at its speed
    setup = replace(setup, position=position, speed=speed)
    plant = SumoLanes(setup, tmp_path)
    try:
        change, target = np.full(setup.n, NO_CHANGE), setup.lane.copy()
        change[0], target[0] = MOVING, 1  # the leader, alongside vehicle 5 in lane 1
        for _ in range(250):
            plant.steer(change, target)
            plant.step(np.zeros(setup.n))
    finally:
        plant.close()
    assert (plant.collisions[0].collider, plant.collisions[0].victim) in ((0, 5), (5, 0))
    # where platoonlab's overlap begins too: |y_0 - y_5| < vehicle width 1.8 m at 3.5 (1 - s) < 1.8
    assert plant.collisions[0].step == int(np.ceil((1 - 1.8 / 3.5) * 400))  # step 195
    assert 0 < plant.y[0] < setup.road.lane_width  # still on its way, 2.5 s into a 4 s change


@pytest.mark.slow
def test_the_sumo_back_end_writes_its_run_folder(tmp_path):
    folder, _ = run_scenario(load("split", ["backend.type=sumo", "simulation.duration=8", "runs=1"]), tmp_path / "run",
                             report=False)
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["backend"] == "sumo" and manifest["sumo"]["libsumo"] == manifest["sumo"]["eclipse-sumo"]
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["sumo"]["position_max"] < 1e-9 and metrics["manoeuvres"][0]["completed"] == 1
    sumo = folder / "sumo" / "run0"
    assert (sumo / "fcd.xml").read_text().count("<timestep") == 801 and (sumo / "run.sumocfg").is_file()
    net = (sumo / "road.net.xml").read_text()
    assert net.count('<lane id="road_') == 2 and 'width="3.50"' in net  # the scenario's lanes and lane width
    (section,) = [s for s in KIND.report_sections(folder, manifest, metrics) if s.heading == "SUMO co-simulation"]
    assert "collision runs in SUMO" in section.body


@pytest.mark.parametrize("backend, field", [('{type="sumo", net="x.net.xml"}', "backend.net"),
                                            ('{type="sumo", depart_offset=40.0}', "backend.depart_offset")])
def test_what_the_generated_road_cannot_be_is_refused_naming_the_field(tmp_path, backend, field):
    # a user's network; a leader 40 m down the road, its last vehicle 45 m behind it (split: 6 x 9 m)
    with pytest.raises(InputError, match=field):
        run_scenario(load("split", [f"backend={backend}"]), tmp_path / "run", report=False)
    assert not (tmp_path / "run").exists()
