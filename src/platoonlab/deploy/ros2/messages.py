"""The ROS 2 messages a robot is driven with, as Cyclone DDS types under ROS 2's names.

ROS 2 maps a message ``pkg/msg/Name`` to the DDS type ``pkg::msg::dds_::Name_`` and a
topic ``/ns/name`` to the DDS topic ``rt/ns/name`` (the rmw's mapping, used by every DDS
rmw, Cyclone's included); its payload is plain CDR (XCDR1, little-endian). The fields below
are those of ROS 2's message definitions (builtin_interfaces/Time, std_msgs/Header,
geometry_msgs Point, Quaternion, Pose, PoseWithCovariance, Vector3, Twist,
TwistWithCovariance, nav_msgs/Odometry), in their order: tests/deploy/test_ros2.py checks
each serialized message against the ``rosbags`` typestore of ROS 2 Humble.
"""

# No `from __future__ import annotations`: Cyclone DDS resolves the field types at run time.

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, uint32


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist = field(default_factory=Twist)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


#: ROS 2 type name of each message class (what `ros2 topic info` shows).
ROS_TYPES = {Odometry: "nav_msgs/msg/Odometry", Twist: "geometry_msgs/msg/Twist"}


def dds_topic(ros_topic: str) -> str:
    """The DDS topic of a ROS 2 topic: ``/tb3_0/odom`` -> ``rt/tb3_0/odom``."""
    return "rt/" + ros_topic.strip("/")


def stamp(t_ns: int) -> Time:
    return Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))
