#!/usr/bin/env python3
"""Write the CDR bytes Cyclone DDS's own serializer gives each ROS 2 message uwbnav speaks.

  python3 make_golden.py [OUT_DIR]      (default: this script's directory)

Needs the `cyclonedds` wheel from PyPI (11.0.1: `pip install cyclonedds==11.0.1`); it opens no
socket (serialization only). Each message gets fixed, awkward values (an odd-length frame id,
so that the padding before the next double shows, negative numbers, a non-trivial covariance)
and is written as `<name>.cdr`: the 4-byte encapsulation header and the XCDR1 payload, exactly
what a ROS 2 node on rmw_cyclonedds sends. `src/golden.rs` builds the same values in Rust and
compares the bytes. Rerun this only when a message is added; commit what it writes.

The ROS 2 programs in Python (tests/ros2_peer.py, the ros2 benchmark's peer) import the message
classes and `rmw_qos` from here: one definition of the wire they speak.
"""
import os
import sys
from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, sequence, uint32
from cyclonedds.util import duration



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
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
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
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class PoseWithCovarianceStamped(
    IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"
):
    header: Header = field(default_factory=Header)
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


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


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped] = field(default_factory=list)


def rmw_qos(depth, transient=False):
    """The QoS rmw_cyclonedds gives an rclcpp endpoint of the default profile (keep last
    `depth`, reliable, volatile): writers that never dispose, an infinite lease, XCDR1 data and
    the type hash in USER_DATA (a zero hash: no type description is published)."""
    return Qos(
        Policy.History.KeepLast(depth),
        Policy.Reliability.Reliable(max_blocking_time=duration(infinite=True)),
        Policy.Durability.TransientLocal if transient else Policy.Durability.Volatile,
        Policy.WriterDataLifecycle(autodispose=False),
        Policy.Liveliness.Automatic(lease_duration=duration(infinite=True)),
        Policy.DataRepresentation(use_cdrv0_representation=True),
        Policy.Userdata(data=b"typehash=RIHS01_" + b"0" * 64 + b";"),
    )


# the values: src/golden.rs builds the same ones
COV = [0.5 * i - 3.25 for i in range(36)]
HEADER = Header(Time(1766545200, 123456789), "odom")
POSE = Pose(Point(1.5, -2.25, 0.125), Quaternion(0.0, 0.0, 0.6, 0.8))
TWIST = Twist(Vector3(0.3, -0.01, 0.0), Vector3(0.0, 0.0, -1.25))

MESSAGES = {
    "time": Time(-7, 999999999),
    "header": Header(Time(3, 4), "map"),
    "pose_stamped": PoseStamped(HEADER, POSE),
    "pose_with_covariance_stamped": PoseWithCovarianceStamped(
        Header(Time(1766545200, 5), "map"), PoseWithCovariance(POSE, COV)
    ),
    "twist": TWIST,
    "twist_stamped": TwistStamped(Header(Time(9, 10), "base_link"), TWIST),
    "odometry": Odometry(
        HEADER,
        "base_link",
        PoseWithCovariance(POSE, COV),
        TwistWithCovariance(TWIST, list(reversed(COV))),
    ),
    "tf_message": TFMessage(
        [
            TransformStamped(
                Header(Time(11, 12), "map"),
                "odom",
                Transform(Vector3(0.5, 0.25, 0.0), Quaternion(0.0, 0.0, -0.6, 0.8)),
            ),
            TransformStamped(
                Header(Time(13, 14), "odom"),
                "base_link",
                Transform(Vector3(-1.0, 2.0, 0.0), Quaternion()),
            ),
        ]
    ),
    "tf_message_empty": TFMessage([]),
}


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    for name, msg in MESSAGES.items():
        data = msg.serialize()
        # a round trip through Cyclone's own decoder
        assert type(msg).deserialize(data) == msg, name
        with open(os.path.join(out, f"{name}.cdr"), "wb") as f:
            f.write(data)
        print(f"{name}.cdr: {len(data)} bytes, {type(msg).__idl_typename__}")


if __name__ == "__main__":
    main()
