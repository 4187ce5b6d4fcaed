#!/usr/bin/env python3
"""The ROS 2 side of `uwbnav bench ros2`, in plain Cyclone DDS with rmw_cyclonedds' QoS.

  ros2_peer.py rx --pose-topic T --cmd-topic T --out FILE
  ros2_peer.py tx --pose-topic T --cmd-topic T --cycles N --rate HZ --out FILE
  ros2_peer.py robot --rate HZ [--odom-topic T --truth-topic T]

rx: a reader of PoseWithCovarianceStamped and one of Twist, woken by a Cyclone WaitSet (no
polling: its wake-up is Cyclone's own); each sample is written as one line
`pose|cmd CLOCK_MONOTONIC_ns VALUE` (the pose's position.x, the twist's linear.x) the moment it
is taken.
tx: the baseline's sender: every 1/HZ s a pose, and half a period later a twist, each carrying
the cycle's number k as 0.01 k, each written as `pose|cmd CLOCK_MONOTONIC_ns VALUE` just
before it is written to DDS. It first waits until both writers are matched.
robot: what a ROS 2 base and its simulator publish at HZ: /odom and /ground_truth, a robot at
rest, so that the bridge under measurement carries its whole load.

Every role ends when its parent exits (or on SIGTERM). Run it only inside a network namespace
that holds nothing but loopback: DDS discovery multicasts.
"""
import argparse
import os
import signal
import sys
import time

from cyclonedds.core import ReadCondition, SampleState, ViewState, InstanceState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from make_golden import (  # noqa: E402
    Header,
    Odometry,
    Point,
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Quaternion,
    Time,
    Twist,
    Vector3,
    rmw_qos,
)

STOP = {"now": False}


def stopping(parent):
    return STOP["now"] or os.getppid() != parent


def rx(a, dp, parent):
    r_pose = DataReader(dp, Topic(dp, a.pose_topic, PoseWithCovarianceStamped), qos=rmw_qos(10))
    r_cmd = DataReader(dp, Topic(dp, a.cmd_topic, Twist), qos=rmw_qos(10))
    ws = WaitSet(dp)
    any_state = SampleState.Any | ViewState.Any | InstanceState.Any
    for r in (r_pose, r_cmd):
        ws.attach(ReadCondition(r, any_state))
    with open(a.out, "w", buffering=1) as out:
        while not stopping(parent):
            ws.wait(duration(milliseconds=200))
            for m in r_pose.take(N=32):
                t = time.monotonic_ns()
                if isinstance(m, PoseWithCovarianceStamped):
                    out.write(f"pose {t} {m.pose.pose.position.x!r}\n")
            for m in r_cmd.take(N=32):
                t = time.monotonic_ns()
                if isinstance(m, Twist):
                    out.write(f"cmd {t} {m.linear.x!r}\n")


def tx(a, dp, parent):
    w_pose = DataWriter(dp, Topic(dp, a.pose_topic, PoseWithCovarianceStamped), qos=rmw_qos(10))
    w_cmd = DataWriter(dp, Topic(dp, a.cmd_topic, Twist), qos=rmw_qos(10))
    give_up = time.monotonic() + 10.0
    while not (w_pose.get_matched_subscriptions() and w_cmd.get_matched_subscriptions()):
        if time.monotonic() > give_up or stopping(parent):
            sys.exit("ros2_peer tx: no reader matched within 10 s")
        time.sleep(0.01)
    period = 1.0 / a.rate
    with open(a.out, "w", buffering=1) as out:
        start = time.monotonic() + 0.2
        for k in range(a.cycles):
            if stopping(parent):
                break
            x = 0.01 * k
            time.sleep(max(0.0, start + k * period - time.monotonic()))
            msg = PoseWithCovarianceStamped(
                Header(Time(0, 0), "map"),
                PoseWithCovariance(Pose(Point(x, 0.0, 0.0), Quaternion(0.0, 0.0, 0.0, 1.0)),
                                   [0.0] * 36),
            )
            t = time.monotonic_ns()
            w_pose.write(msg)
            out.write(f"pose {t} {x!r}\n")
            time.sleep(max(0.0, start + (k + 0.5) * period - time.monotonic()))
            t = time.monotonic_ns()
            w_cmd.write(Twist(Vector3(x, 0.0, 0.0), Vector3(0.0, 0.0, 0.0)))
            out.write(f"cmd {t} {x!r}\n")
        # the last samples' acknowledgements before the participant goes
        time.sleep(0.3)


def robot(a, dp, parent):
    w_odom = DataWriter(dp, Topic(dp, a.odom_topic, Odometry), qos=rmw_qos(10))
    w_truth = DataWriter(dp, Topic(dp, a.truth_topic, Odometry), qos=rmw_qos(10))
    period = 1.0 / a.rate
    nxt = time.monotonic()
    while not stopping(parent):
        now = time.time()
        stamp = Time(int(now), int((now % 1) * 1e9))
        for w, frame in ((w_odom, "odom"), (w_truth, "map")):
            w.write(Odometry(Header(stamp, frame), "base_link"))
        nxt += period
        time.sleep(max(0.0, nxt - time.monotonic()))


def main():
    a = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    a.add_argument("role", choices=("rx", "tx", "robot"))
    a.add_argument("--pose-topic", default="rt/uwbnav/pose")
    a.add_argument("--cmd-topic", default="rt/cmd_vel")
    a.add_argument("--odom-topic", default="rt/odom")
    a.add_argument("--truth-topic", default="rt/ground_truth")
    a.add_argument("--out")
    a.add_argument("--cycles", type=int, default=100)
    a.add_argument("--rate", type=float, default=10.0)
    args = a.parse_args()
    signal.signal(signal.SIGTERM, lambda *_: STOP.update(now=True))
    signal.signal(signal.SIGINT, lambda *_: STOP.update(now=True))
    parent = os.getppid()
    dp = DomainParticipant(0)
    {"rx": rx, "tx": tx, "robot": robot}[args.role](args, dp, parent)


if __name__ == "__main__":
    main()
