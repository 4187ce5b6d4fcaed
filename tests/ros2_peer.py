#!/usr/bin/env python3
"""The ROS 2 side of uwbnav's ROS 2 bridge tests: a robot and its simulator in plain Cyclone DDS.

  ros2_peer.py START_X START_Y START_THETA REPORT.json [--stale-odom-at S] [--seconds S] [--teleop]
              [--gid-length 16|24]

It speaks ROS 2 Jazzy's wire as rmw_cyclonedds does (Humble's with --gid-length 24: the graph's
GIDs are 24 bytes there) (topics `rt/<name>`, types
`<pkg>::msg::dds_::<Type>_`, XCDR1, reliable, volatile, keep last): a unicycle that obeys
geometry_msgs/Twist on /cmd_vel (the newest command, held at most 0.5 s, as a base driver's
timeout does), and publishes at 50 Hz /odom (nav_msgs/Odometry odom -> base_link, its
twist the commanded one) and /ground_truth (nav_msgs/Odometry map -> base_link, the true
pose). With --stale-odom-at S it stops publishing /odom for one second from S seconds on.
With --teleop it also has a writer on /cmd_vel, as a teleop node would (it sends nothing).
It records what the bridge publishes (/uwbnav/pose, /tf, /cmd_vel, and the nodes of
ros_discovery_info) and writes REPORT.json on SIGTERM or after --seconds.
Run it only inside a network namespace that holds nothing but loopback: DDS discovery
multicasts.
"""
import argparse
import json
import math
import pathlib
import signal
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, sequence, uint8
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

# the ROS 2 messages, defined once: the classes the golden CDR files of processes/ros2-msgs are
# made from (so the peer speaks exactly the bytes the bridge's messages are tested against)
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / "processes/ros2-msgs/golden"))
from make_golden import (  # noqa: E402
    rmw_qos,
    Header,
    Odometry,
    Point,
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Quaternion,
    TFMessage,
    Time,
    Twist,
    TwistWithCovariance,
    Vector3,
)


def graph_types(gid_length):
    """rmw_dds_common's graph messages (`ros_discovery_info`) with GIDs of `gid_length` bytes:
    16 since Iron (uint8[16]), 24 in Humble (char[24]); an entry of the other length does not
    decode."""

    @dataclass
    class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
        data: array[uint8, gid_length] = field(default_factory=lambda: [0] * gid_length)

    @dataclass
    class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
        node_namespace: str = ""
        node_name: str = ""
        reader_gid_seq: sequence[Gid] = field(default_factory=list)
        writer_gid_seq: sequence[Gid] = field(default_factory=list)

    @dataclass
    class ParticipantEntitiesInfo(
        IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"
    ):
        gid: Gid = field(default_factory=Gid)
        node_entities_info_seq: sequence[NodeEntitiesInfo] = field(default_factory=list)

    return ParticipantEntitiesInfo


def stamp():
    t = time.time()
    return Time(int(t), int((t % 1) * 1e9))


def yaw_q(th):
    return Quaternion(0.0, 0.0, math.sin(th / 2), math.cos(th / 2))


def main():
    a = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    a.add_argument("x", type=float)
    a.add_argument("y", type=float)
    a.add_argument("theta", type=float)
    a.add_argument("report")
    a.add_argument("--stale-odom-at", type=float, default=None)
    a.add_argument("--teleop", action="store_true")
    a.add_argument("--seconds", type=float, default=120.0)
    a.add_argument("--gid-length", type=int, choices=(16, 24), default=16,
                   help="the graph's GID length: 16 (Jazzy, Iron, Kilted) or 24 (Humble)")
    args = a.parse_args()
    ParticipantEntitiesInfo = graph_types(args.gid_length)

    dp = DomainParticipant(0)
    w_odom = DataWriter(dp, Topic(dp, "rt/odom", Odometry), qos=rmw_qos(10))
    w_truth = DataWriter(dp, Topic(dp, "rt/ground_truth", Odometry), qos=rmw_qos(10))
    t_cmd = Topic(dp, "rt/cmd_vel", Twist)
    r_cmd = DataReader(dp, t_cmd, qos=rmw_qos(10))
    # a teleop's writer: in the graph, silent
    _teleop = DataWriter(dp, t_cmd, qos=rmw_qos(10)) if args.teleop else None
    r_pose = DataReader(dp, Topic(dp, "rt/uwbnav/pose", PoseWithCovarianceStamped), qos=rmw_qos(10))
    r_tf = DataReader(dp, Topic(dp, "rt/tf", TFMessage), qos=rmw_qos(100))
    r_graph = DataReader(
        dp, Topic(dp, "ros_discovery_info", ParticipantEntitiesInfo), qos=rmw_qos(1, transient=True)
    )

    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))

    x, y, th = args.x, args.y, args.theta
    odo = [0.0, 0.0, 0.0]
    cmd, cmd_at = (0.0, 0.0), None
    report = {"cmd_vel": 0, "cmd_vel_moving": 0, "last_cmd_vel": None, "poses": 0,
              "pose_frames": [], "pose_errors_m": [], "tf_pairs": [], "nodes": [],
              "cmd_vel_while_stale": [], "odom_published": 0,
              # every /cmd_vel as [UNIX time received, linear.x, angular.z]
              "cmd_vel_log": []}
    history = []  # (unix time, x, y)
    t0 = time.time()
    dt = 0.02
    next_t = t0
    while not stop["now"] and time.time() - t0 < args.seconds:
        now = time.time()
        for m in r_cmd.take(N=100):
            if not isinstance(m, Twist):
                continue
            c = (m.linear.x, m.linear.y, m.linear.z, m.angular.x, m.angular.y, m.angular.z)
            cmd, cmd_at = (m.linear.x, m.angular.z), now
            report["cmd_vel"] += 1
            report["cmd_vel_log"].append([now, m.linear.x, m.angular.z])
            report["last_cmd_vel"] = list(c)
            if any(abs(v) > 1e-9 for v in c):
                report["cmd_vel_moving"] += 1
            s = args.stale_odom_at
            if s is not None and s + 0.3 <= now - t0 <= s + 1.0:
                report["cmd_vel_while_stale"].append(list(c))
        for m in r_pose.take(N=100):
            if not isinstance(m, PoseWithCovarianceStamped):
                continue
            report["poses"] += 1
            if m.header.frame_id not in report["pose_frames"]:
                report["pose_frames"].append(m.header.frame_id)
            ts = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            near = min(history, key=lambda h: abs(h[0] - ts), default=None)
            if near is not None:
                report["pose_errors_m"].append(
                    math.hypot(m.pose.pose.position.x - near[1], m.pose.pose.position.y - near[2])
                )
        for m in r_tf.take(N=100):
            if isinstance(m, TFMessage):
                for t in m.transforms:
                    pair = [t.header.frame_id, t.child_frame_id]
                    if pair not in report["tf_pairs"]:
                        report["tf_pairs"].append(pair)
        for m in r_graph.take(N=10):
            if isinstance(m, ParticipantEntitiesInfo):
                for n in m.node_entities_info_seq:
                    name = f"{n.node_namespace.rstrip('/')}/{n.node_name}"
                    if name not in report["nodes"]:
                        report["nodes"].append(name)
        if now < next_t:
            time.sleep(min(0.005, next_t - now))
            continue
        next_t += dt
        v, w = cmd if cmd_at is not None and now - cmd_at <= 0.5 else (0.0, 0.0)
        x += v * math.cos(th) * dt
        y += v * math.sin(th) * dt
        th += w * dt
        odo[0] += v * math.cos(odo[2]) * dt
        odo[1] += v * math.sin(odo[2]) * dt
        odo[2] += w * dt
        history.append((now, x, y))
        history = history[-200:]
        st = stamp()
        tw = TwistWithCovariance(Twist(Vector3(v, 0, 0), Vector3(0, 0, w)))
        w_truth.write(Odometry(Header(st, "map"), "base_link",
                               PoseWithCovariance(Pose(Point(x, y, 0), yaw_q(th))), tw))
        s = args.stale_odom_at
        if s is None or not (s <= now - t0 < s + 1.0):
            w_odom.write(Odometry(Header(st, "odom"), "base_link",
                                  PoseWithCovariance(Pose(Point(odo[0], odo[1], 0), yaw_q(odo[2]))),
                                  tw))
            report["odom_published"] += 1
    report["final_pose"] = [x, y, th]
    with open(args.report, "w") as f:
        json.dump(report, f)


if __name__ == "__main__":
    main()
