"""The DMPC deployed (turtlebot3-dmpc): each follower's process sends its predicted
trajectory with its beacons (wire version 2) and steps the controller with the ones it
received. Short runs: 3 robots, a few seconds at 20 Hz."""

from __future__ import annotations

import json
import os
import threading

import numpy as np
import pyarrow.parquet as pq
import pytest

from platoonlab.deploy import wire
from platoonlab.deploy.launcher import DeployOptions, deploy
from platoonlab.deploy.transport import Inbox


def test_the_inbox_rejects_a_trajectory_of_another_horizon_and_a_follower_without_one():
    inbox = Inbox({1: None, 0: None}, 0, horizon=5, trajectory_from={1})
    plain = wire.Beacon(1, 3, 10, (0.0, 0.0, 0.0, 0.0), 0.0)
    longer = wire.Beacon(1, 3, 10, (0.0,) * 4, 0.0, trajectory=(0.0,) * 3 * 8, made=0)
    assert inbox.accept(wire.encode(plain), 10) is None and inbox.accept(wire.encode(longer), 10) is None
    assert inbox.rejected == 2


def test_the_attacker_forges_dmpc_trajectories_as_the_engine_falsifies_them(tmp_path):
    """Follower 1's position +0.1 m from 1 s, 20 ms emulated latency (the forgery, 1 ns after
    the genuine beacon, is then always the one used): every forgery carries a trajectory moved
    as the engine's attack moves it (control/dmpc/controller.py), so the twin that keeps the
    attack is the deployed run; the twin without it shows what the lie did (micrometres:
    a_ij = 0.01, and from ~4 s the followers are in their terminal mode, solving nothing)."""
    attack = 'attacks=[{type="falsification", targets=[1], field="position", offset=0.1, start=1.0}]'
    latency = 'network.latency={type="constant", value=0.02}'
    out = tmp_path / "run"
    deploy("turtlebot3-dmpc", out, DeployOptions(duration=6.0), overrides=[attack, latency], report=False)
    metrics = json.loads((out / "metrics.json").read_text())
    att, c, twin = metrics["realtime"]["attacker"], metrics["controller"], metrics["twin"]
    assert att["forged"] >= 90 and att["forged_accepted"] >= att["forged"] - 2  # to follower 2, from 1 s at 20 Hz
    assert att["rejected_datagrams"] == 0  # a forgery without a trajectory would have been rejected
    assert all(v == 0.0 for v in c["constraint_violation_max"].values())
    skipped = sum(v["skipped_steps"] for v in metrics["realtime"]["vehicles"].values())
    if c["stale_links"] == 0 and c["delay_steps_max"] == 0 and skipped == 0:
        assert twin["with_attacks"]["max_gap_difference"] == 0.0
    else:
        assert twin["with_attacks"]["max_gap_difference"] < 5e-3
    assert twin["max_gap_difference"] > 1e-7  # the lie acted


@pytest.fixture(scope="module")
def sim_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("dmpc") / "run"
    deploy("turtlebot3-dmpc", out, DeployOptions(duration=5.0, auth=True), report=False)  # signed: the tag covers the trajectory
    return out


def test_deployed_dmpc_equals_its_twin_to_the_last_bit(sim_folder):
    """Every follower solved its own Problem 1 with the trajectories it received; the twin,
    the engine's DMPC on the same generation steps, used the ones every vehicle shares in
    the engine. Equal states mean equal trajectories (ignoring the received ones and
    solving with this process's own guesses was measured at 5e-6 m: the weights a_ij are
    0.01). Exact while no round waited and no step was skipped: a process that stalls
    100-150 ms at an instant waits alone, the twin's rounds, global, wait for all (then
    millimetres: the DoS case of docs/deploy.md, 0.5 mm RMS, 1.8 mm at most)."""
    metrics = json.loads((sim_folder / "metrics.json").read_text())
    rt, c = metrics["realtime"], metrics["controller"]
    assert rt["authenticated"] and all(v.get("rejected_datagrams") == 0 for v in rt["vehicles"].values())
    assert rt["links"]["2<-1"]["received"] >= 100  # 5 s of 20 Hz beacons with trajectories
    assert metrics["twin"]["followers_compared"] == [1, 2]
    skipped = sum(v["skipped_steps"] for v in rt["vehicles"].values())
    if c["stale_links"] == 0 and c["delay_steps_max"] == 0 and skipped == 0:  # the run of every quiet machine
        assert metrics["twin"]["max_gap_difference"] == 0.0
    else:  # a stall on a loaded machine
        assert metrics["twin"]["max_gap_difference"] < 5e-3


def test_deployed_dmpc_metrics_and_records(sim_folder):
    metrics = json.loads((sim_folder / "metrics.json").read_text())
    c = metrics["controller"]
    assert c["constraint_violation_max"] == {"input": 0.0, "speed": 0.0, "acceleration": 0.0, "jerk": 0.0}
    assert c["rounds"] >= 21  # 26 when no round waits (every T = 0.2 s of 5 s), each wait of one period one fewer
    assert c["solves"] > 0 and sum(c["solver_outcomes"].values()) >= c["solves"]
    ts = pq.read_table(sim_folder / "timeseries.parquet").to_pydict()
    mode = np.array(ts["dmpc_mode"], dtype=float).reshape(-1, 3)
    assert np.isnan(mode[:, 0]).all() and np.isfinite(mode[:, 1:]).all()
    from typer.testing import CliRunner

    from platoonlab.cli import app

    result = CliRunner().invoke(app, ["report", str(sim_folder)])
    assert result.exit_code == 0, result.output
    # The DMPC's figures, drawn by the page from the deployed records (PNGs only with --static).
    figures = json.loads((sim_folder / "plots" / "figures.json").read_text())["figures"]
    (speeds,) = [f for f in figures if f["name"] == "dmpc_speeds"]
    assert len(speeds["data"]) >= 3 and all(len(trace["y"]) > 10 for trace in speeds["data"][:3])


def test_turtlebot3_dmpc_over_ros2_converges_and_every_cmd_vel_decodes(tmp_path, monkeypatch):
    pytest.importorskip("cyclonedds")
    pytest.importorskip("rosbags")
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from rosbags.typesys import Stores, get_typestore

    from platoonlab.deploy.ros2.messages import Twist, dds_topic

    domain = 200 + os.getpid() % 30
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    dp = DomainParticipant(domain)
    readers = {i: DataReader(dp, Topic(dp, dds_topic(f"/tb3_{i}/cmd_vel"), Twist)) for i in range(3)}
    got = {i: [] for i in range(3)}
    done = threading.Event()

    def listen():
        while not done.is_set():
            for i, r in readers.items():
                got[i] += [s.serialize() for s in r.take(N=64) if isinstance(s, Twist)]
            done.wait(0.005)

    listener = threading.Thread(target=listen)
    listener.start()
    out = tmp_path / "run"
    try:
        deploy("turtlebot3-dmpc", out, DeployOptions(duration=10.0, plant="ros2-sim"), report=False)
    finally:
        done.set()
        listener.join()
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    for i in range(3):
        assert len(got[i]) >= 0.9 * 200  # one command a step (20 Hz for 10 s), most of them heard here
        speeds = [typestore.deserialize_cdr(raw, "geometry_msgs/msg/Twist").linear.x for raw in got[i]]
        assert min(speeds) >= 0.0 and max(speeds) <= 0.22
    metrics = json.loads((out / "metrics.json").read_text())
    # Issue 31: no constraint violated (the acceleration from the odometry's stamps: plant_ros2.py)
    assert metrics["controller"]["constraint_violation_max"] == {"input": 0.0, "speed": 0.0, "acceleration": 0.0,
                                                                  "jerk": 0.0}
    ts = pq.read_table(out / "timeseries.parquet").to_pydict()
    speed = np.array(ts["speed"]).reshape(-1, 3)
    centre = np.array(ts["gap"], dtype=float).reshape(-1, 3)[:, 1:] + 0.138
    # The seed's Figures 10-11: speeds at 0.05 m/s, 0.25 m between centres (here by 9 s)
    assert np.abs(speed[-20:] - 0.05).max() < 0.005 and np.abs(centre[-20:] - 0.25).max() < 0.01
    # The robot is an exact lag of its velocity command, the twin's plant Euler's: 1 cm allowed
    assert metrics["twin"]["rms_gap_difference"] <= 0.01


def test_turtlebot3_dmpc_holds_the_seed_s_numbers_and_converges_simulated():
    """Yan 2020 Section 5.2 / Table 1: T = 0.2 s, N = 5, d0 = 0.25 m between centres, robots
    at rest at 0.90 / 0.40 / 0 m, the leader at 0.05 m/s, at most 0.22 m/s."""
    from platoonlab.platoon.run import execute
    from platoonlab.scenario.load import load

    out = execute(load("turtlebot3-dmpc", ["simulation.duration=20"]))
    m, res = out.model, out.result
    p = m.controller.p
    assert (p.every * m.grid.dt, p.horizon) == (pytest.approx(0.2), 5)
    assert p.offset.tolist() == pytest.approx([0.0, 0.25, 0.5])
    assert (m.initial[0] - m.initial[0, -1]).tolist() == pytest.approx([0.9, 0.4, 0.0])
    assert m.initial[1].tolist() == [0.05, 0.0, 0.0] and list(m.controller.spec.speed) == [0.0, 0.22]
    assert res.speed.max() <= 0.22 and res.speed.min() >= 0.0
    centre = res.position[:, 0, :-1] - res.position[:, 0, 1:]
    assert np.abs(centre[-1] - 0.25).max() < 1e-3 and np.abs(res.speed[-1, 0] - 0.05).max() < 1e-3


def test_killing_follower_1_leaves_follower_2_running_on_its_stale_link(tmp_path):
    """Follower 2's link from follower 1 goes silent: its rounds wait out the horizon and
    shift the last trajectory received (Assumption 4's fallback); it keeps following."""
    from platoonlab.deploy.faults import Fault

    out = tmp_path / "run"
    deploy("turtlebot3-dmpc", out, DeployOptions(duration=4.0, faults=[Fault("kill", 1, 1.5)]), report=False)
    metrics = json.loads((out / "metrics.json").read_text())
    rt = metrics["realtime"]
    assert rt["vehicles"]["2"]["last_step"] == 80 and rt["vehicles"]["1"]["last_step"] < 40
    assert rt["running"]["collisions"] == 0
    assert "vehicle(s) 1 did not run here to the end" in metrics["controller"]["why"]
    ts = pq.read_table(out / "timeseries.parquet").to_pydict()
    stale = np.array(ts["dmpc_stale"], dtype=float).reshape(-1, 3)[:, 2]
    assert stale[-1] > 0  # follower 2 counted rounds whose link from 1 was stale
