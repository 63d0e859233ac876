"""A simulated TurtleBot3 over ROS 2's DDS topics: subscribes ``/NS/cmd_vel``
(geometry_msgs/Twist), publishes ``/NS/odom`` (nav_msgs/Odometry) at a fixed rate.

Unicycle kinematics, x' = v cos(theta), y' = v sin(theta), theta' = omega, with the wheel
speed following the command through a first-order lag (v' = (v_cmd - v) / T, integrated
exactly over each period) and TurtleBot3 Burger's limits: |v| <= 0.22 m/s,
|omega| <= 2.84 rad/s (ROBOTIS e-manual, TurtleBot3 specifications). The lag T [s] is a
parameter (default 0.1 s, a documented guess: ROBOTIS gives no time constant). With the
velocity command the integral of an acceleration command u (plant_ros2.py), this is the
platoon's third-order model a' = (u - a) / T.

It stands at its initial pose and speed (the scenario's initial state), publishing it,
until its first command: the run's t = 0, whenever the processes took to start.

    python -m platoonlab.deploy.ros2.turtlebot_sim --ns tb3_0 --x 0.9 --domain 7 --rate 50
"""

import argparse
import math
import signal
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from .messages import Header, Odometry, Twist, dds_topic, stamp

V_MAX = 0.22  # [m/s]
OMEGA_MAX = 2.84  # [rad/s]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ns", required=True)
    ap.add_argument("--x", type=float, default=0.0)
    ap.add_argument("--y", type=float, default=0.0)
    ap.add_argument("--v", type=float, default=0.0, help="initial speed [m/s]")
    ap.add_argument("--lag", type=float, default=0.1)
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--domain", type=int, default=0)
    args = ap.parse_args()
    stop = []
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    dp = DomainParticipant(args.domain)
    odom = DataWriter(dp, Topic(dp, dds_topic(f"/{args.ns}/odom"), Odometry))
    cmd = DataReader(dp, Topic(dp, dds_topic(f"/{args.ns}/cmd_vel"), Twist))
    x, y, theta, v, omega = args.x, args.y, 0.0, min(args.v, V_MAX), 0.0
    v_cmd, omega_cmd = v, 0.0
    period = 1.0 / args.rate
    decay = math.exp(-period / args.lag)
    print("ready", flush=True)
    start = time.monotonic()
    k = 0
    commanded = False
    while not stop:
        for sample in cmd.take(N=16):
            if isinstance(sample, Twist):
                v_cmd = max(-V_MAX, min(V_MAX, sample.linear.x))
                omega_cmd = max(-OMEGA_MAX, min(OMEGA_MAX, sample.angular.z))
                commanded = True
        if not commanded:  # at its initial state until the run starts
            v_cmd, omega_cmd = v, 0.0
            period_moved = 0.0
        else:
            period_moved = period
        # exact lag over the period; position by the trapezoid of the speed
        v_next = v_cmd + (v - v_cmd) * decay
        omega = omega_cmd
        distance = 0.5 * (v + v_next) * period_moved
        x += distance * math.cos(theta)
        y += distance * math.sin(theta)
        theta += omega * period_moved
        v = v_next
        msg = Odometry(header=Header(stamp=stamp(time.time_ns()), frame_id="odom"), child_frame_id="base_footprint")
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(theta / 2), math.cos(theta / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, omega
        odom.write(msg)
        k += 1
        wait = start + k * period - time.monotonic()
        if wait > 0:
            time.sleep(wait)


if __name__ == "__main__":
    main()
