"""The ROS 2 plant: ROS 2's messages in CDR over Cyclone DDS, checked against ROS 2's own
message definitions (the rosbags typestore of ROS 2 Humble), a simulated TurtleBot3 over
the DDS topics, and a short deployed run of three simulated robots."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")

from rosbags.typesys import Stores, get_typestore  # noqa: E402

from platoonlab.deploy.launcher import DeployOptions, deploy  # noqa: E402
from platoonlab.deploy.ros2.messages import Header, Odometry, Twist, dds_topic, stamp  # noqa: E402

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
DOMAIN = 100 + os.getpid() % 100  # a DDS domain of this test run's own


def odometry_example() -> Odometry:
    msg = Odometry(header=Header(stamp=stamp(1_767_225_600_123_456_789), frame_id="odom"),
                   child_frame_id="base_footprint")
    msg.pose.pose.position.x, msg.pose.pose.position.y = 1.25, -0.5
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = 0.25, 0.968
    msg.pose.covariance[7] = 3.0
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = 0.05, -0.1
    msg.twist.covariance[35] = 0.5
    return msg


def test_messages_are_ros2_cdr_bit_for_bit():
    msg = odometry_example()
    raw = msg.serialize()
    assert raw[:4] == b"\x00\x01\x00\x00"  # CDR little-endian encapsulation, as ROS 2 sends
    decoded = TYPESTORE.deserialize_cdr(raw, "nav_msgs/msg/Odometry")
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (1_767_225_600, 123_456_789)
    assert decoded.header.frame_id == "odom" and decoded.child_frame_id == "base_footprint"
    assert decoded.pose.pose.position.x == 1.25 and decoded.pose.pose.orientation.w == 0.968
    assert decoded.pose.covariance[7] == 3.0 and decoded.twist.covariance[35] == 0.5
    assert decoded.twist.twist.linear.x == 0.05 and decoded.twist.twist.angular.z == -0.1
    assert bytes(TYPESTORE.serialize_cdr(decoded, "nav_msgs/msg/Odometry")) == raw
    twist = Twist()
    twist.linear.x, twist.angular.z = 0.2, 1.5
    back = TYPESTORE.deserialize_cdr(twist.serialize(), "geometry_msgs/msg/Twist")
    assert (back.linear.x, back.angular.z) == (0.2, 1.5)
    assert bytes(TYPESTORE.serialize_cdr(back, "geometry_msgs/msg/Twist")) == twist.serialize()
    assert dds_topic("/tb3_0/odom") == "rt/tb3_0/odom"


def test_simulated_turtlebot_over_dds_follows_its_velocity_command():
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    robot = subprocess.Popen([sys.executable, "-m", "platoonlab.deploy.ros2.turtlebot_sim", "--ns", "tb3_test",
                              "--x", "0.4", "--rate", "50", "--domain", str(DOMAIN)], stdout=subprocess.PIPE)
    try:
        assert robot.stdout.readline().strip() == b"ready"
        dp = DomainParticipant(DOMAIN)
        odom = DataReader(dp, Topic(dp, dds_topic("/tb3_test/odom"), Odometry))
        cmd = DataWriter(dp, Topic(dp, dds_topic("/tb3_test/cmd_vel"), Twist))
        still = []
        end = time.monotonic() + 20
        while time.monotonic() < end and len(still) < 10:  # no command yet: it stands at its initial pose
            still += [s for s in odom.take(N=16) if isinstance(s, Odometry)]
            time.sleep(0.02)
        assert len(still) >= 10 and all(s.pose.pose.position.x == 0.4 and s.twist.twist.linear.x == 0.0
                                        for s in still)
        received = []
        command = Twist()
        command.linear.x = 0.5  # above the Burger's 0.22 m/s: clipped by the robot
        while time.monotonic() < end and len(received) < 100:
            cmd.write(command)
            received += [s for s in odom.take(N=16) if isinstance(s, Odometry)]
            time.sleep(0.02)
        assert len(received) >= 100
        for sample in received:  # what was published decodes with ROS 2's definition
            msg = TYPESTORE.deserialize_cdr(sample.serialize(), "nav_msgs/msg/Odometry")
            assert msg.header.frame_id == "odom" and msg.child_frame_id == "base_footprint"
        speeds = np.array([s.twist.twist.linear.x for s in received])
        x = np.array([s.pose.pose.position.x for s in received])
        assert 0.4 <= received[0].pose.pose.position.x < 0.41
        assert speeds.max() <= 0.22 + 1e-12 and speeds[-1] > 0.2  # lag 0.1 s: there within ~1 s
        assert (np.diff(x) >= 0).all() and x[-1] > 0.45
    finally:
        robot.terminate()
        robot.wait(timeout=10)


def test_three_simulated_turtlebots_deployed_over_ros2(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(DOMAIN + 1))
    out = tmp_path / "run"
    # TurtleBot3 scale: 0.25 m gaps, leader 0.05 -> 0.1 -> 0.05 m/s; lag 0.1 s as the simulated robot's
    overrides = ["platoon.followers=2", "platoon.length=0.18", "platoon.lag=0.1", "platoon.u_min=-0.5",
                 "platoon.u_max=0.5", "spacing.distance=0.25", "leader.v_initial=0.05", "leader.v_cruise=0.1",
                 "leader.v_final=0.05", "leader.accel=0.1", "leader.decel=0.1", "leader.t_start=0.5",
                 "leader.cruise_time=1.0"]
    deploy("deploy-lpf-loopback", out, DeployOptions(duration=4.0, plant="ros2-sim"), overrides=overrides,
           report=False)
    metrics = json.loads((out / "metrics.json").read_text())
    assert json.loads((out / "manifest.json").read_text())["deploy"]["plant"] == "ros2-sim"
    ts = pq.read_table(out / "timeseries.parquet").to_pydict()
    speed = np.array(ts["speed"]).reshape(-1, 3)
    gap = np.array(ts["gap"], dtype=float).reshape(-1, 3)[:, 1:]
    assert speed.shape[0] == 401 and np.isfinite(speed).all()
    assert speed[:, 0].max() == pytest.approx(0.1, abs=0.005)  # the robots moved as the leader's profile
    assert np.abs(gap - 0.25).max() < 0.05 and metrics["realtime"]["running"]["collisions"] == 0
    # The robot is the platoon's model (same lag): the twin differs by odometry sampling only
    assert metrics["twin"]["rms_gap_difference"] <= 0.01


def test_the_acceleration_is_taken_over_the_odometry_stamps_not_the_control_step():
    """A step that finds no new odometry keeps its state; the next, finding a message two
    periods on, divides the speed change by the stamps' 0.1 s, not by dt = 0.05 s. The
    odometry's x starts at 0 where the robot stands, at the scenario's initial position."""
    from platoonlab.deploy.plant_ros2 import RosPlant

    def odom(t_ns: int, x: float, v: float) -> Odometry:
        msg = Odometry(header=Header(stamp=stamp(t_ns), frame_id="odom"), child_frame_id="base_footprint")
        msg.pose.pose.position.x, msg.twist.twist.linear.x = x, v
        return msg

    class Reader:
        def __init__(self, batches):
            self.batches = list(batches)

        def take(self, N):
            return self.batches.pop(0)

    t0 = 1_767_225_600_000_000_000
    plant = object.__new__(RosPlant)
    plant.dt, plant._Odometry, plant.state = 0.05, Odometry, np.zeros((1, 1, 4))
    plant.has_odometry, plant._last, plant.odometry_messages, plant.origin = False, None, 0, None
    plant.odom = Reader([[odom(t0, 0.0, 0.10)], [], [odom(t0 + 50_000_000, 0.005, 0.11), odom(t0 + 100_000_000, 0.011, 0.12)]])
    plant.state[0, 0, 0] = -0.5  # the scenario's initial position; the robot's odometry starts at 0
    plant.sense()
    assert plant.state[0, 0, :3].tolist() == [-0.5, 0.10, 0.0]
    plant.sense()  # nothing new: the state is kept
    assert plant.state[0, 0, :3].tolist() == [-0.5, 0.10, 0.0]
    plant.sense()  # the newest of two: (0.12 - 0.10) / 0.1 s; positions from the first message's origin
    assert plant.state[0, 0, 0] == pytest.approx(-0.489, abs=1e-15) and plant.state[0, 0, 1] == 0.12
    assert plant.state[0, 0, 2] == pytest.approx(0.2, rel=1e-9) and plant.odometry_messages == 3
