"""The ``ros2`` plant: the vehicle is a ROS 2 robot driven as a TurtleBot3 is, over DDS.

Each step the vehicle reads the robot's newest ``/NS/odom`` (nav_msgs/Odometry): position r
= pose.position.x + an origin (the robots drive along x), speed v = twist.linear.x,
acceleration a = the change of v between the last two odometry messages over the time
between their header stamps (not over the control step: the robot publishes on its own
clock, so a step may see no new message and the next two periods' worth; dividing by dt
then doubled a). The origin is set by the first message: a TurtleBot3's odometry starts
where the robot stands (ROBOTIS' bringup), and the robot stands at the scenario's initial
position, so origin = initial r - first x (0 for the simulated robot, which publishes its
position in the platoon's frame). The controller's acceleration command u (saturated as
the scenario's integrator does) becomes the velocity command the robot takes,
v_cmd(k+1) = clip(v_cmd(k) + u dt, 0, 0.22 m/s), published on ``/NS/cmd_vel``
(geometry_msgs/Twist, linear.x). Topics and types are ROS 2's (ros2/messages.py), so the
same process drives a real TurtleBot3 on the same DDS domain (docs/deploy.md).
"""

from __future__ import annotations

import numpy as np

from ..core.history import ACC, CTL, POS, SPD
from ..vehicles.dynamics import make_integrator
from .plant_sim import one_vehicle

V_MAX = 0.22  # [m/s] TurtleBot3 Burger


class RosPlant:
    def __init__(self, model, i: int, namespace: str, domain: int):
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        from .ros2.messages import Odometry, Twist, dds_topic

        self.i, self.dt = i, model.grid.dt
        self.saturation = make_integrator(model.integrator, one_vehicle(model.vehicles, i), self.dt)
        self.state = np.zeros((1, 1, 4))
        self.state[0, 0, :3] = model.initial[:, i]
        self._Twist = Twist
        self.participant = DomainParticipant(domain)
        self.odom = DataReader(self.participant, Topic(self.participant, dds_topic(f"/{namespace}/odom"), Odometry))
        self.cmd = DataWriter(self.participant, Topic(self.participant, dds_topic(f"/{namespace}/cmd_vel"), Twist))
        self._Odometry = Odometry
        self.v_cmd = float(model.initial[1, i])
        self.odometry_messages = 0
        self.has_odometry = False
        self._last = None  # (stamp [ns], v) of the newest odometry message
        self.origin = None  # [m] added to the odometry's x, set by the first message

    def wait_for_odometry(self, timeout: float = 30.0) -> bool:
        import time

        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.sense()
            if self.has_odometry:
                return True
            time.sleep(0.01)
        return False

    def sense(self) -> None:
        """The newest odometry into the state (r, v, a); the command field is kept."""
        newest = None
        for sample in self.odom.take(N=64):
            if isinstance(sample, self._Odometry):
                newest = sample
                self.odometry_messages += 1
        if newest is None:
            return
        own = self.state[0, 0]
        v = float(newest.twist.twist.linear.x)
        t = newest.header.stamp.sec * 1_000_000_000 + newest.header.stamp.nanosec  # [ns]: exact differences
        if self._last is None:
            own[ACC] = 0.0
        elif t > self._last[0]:
            own[ACC] = (v - self._last[1]) / ((t - self._last[0]) * 1e-9)
        self._last = (t, v)
        x = float(newest.pose.pose.position.x)
        if self.origin is None:
            self.origin = float(own[POS]) - x  # own[POS] is the scenario's initial position until now
        own[POS], own[SPD] = x + self.origin, v
        self.has_odometry = True

    def command(self, u: float) -> float:
        return float(self.saturation.command(self.state, np.array([[u]]))[0, 0])

    def advance(self, k: int, u_raw: float, u_cmd: float) -> None:
        self.v_cmd = float(np.clip(self.v_cmd + u_cmd * self.dt, 0.0, V_MAX))
        msg = self._Twist()
        msg.linear.x = self.v_cmd
        self.cmd.write(msg)
        self.state[0, 0, CTL] = u_cmd
