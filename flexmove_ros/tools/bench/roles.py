"""Helper roles, each a process of its own (``python -m flexmove_ros.tools.bench ROLE ...``): a subscriber
that counts what arrives, the baseline rclpy timer publisher, and a bare paced loop."""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from ...core.deadlines import LatenessStats
from ...core.units import NS


def role_subscribe(topic: str, seconds: float, kind: str = "joint_trajectory") -> None:
    """Count messages on ``topic`` (JointTrajectory or Imu) for ``seconds``; print JSON."""
    import struct

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu
    from trajectory_msgs.msg import JointTrajectory

    from ...nodes.tap import RawTap

    rclpy.init()
    tap = RawTap("bench_subscriber")
    stamps = []
    recv_ns = []

    def on_msg(_topic, data: bytes, info):  # the header's stamp is the first field of both types
        recv_ns.append(info.get("received_timestamp") or time.time_ns())
        sec, nanosec = struct.unpack_from("<iI", data, 4)
        stamps.append(sec * NS + nanosec)

    msg_type = Imu if kind == "imu" else JointTrajectory
    tap.subscribe(
        msg_type,
        tap.node.resolve_topic_name(topic),
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
        on_msg,
    )
    print(json.dumps({"ready": True}), flush=True)
    time.sleep(seconds)
    tap.close()
    rclpy.try_shutdown()
    s = np.array(stamps, dtype=np.int64)
    r = np.array(recv_ns, dtype=np.int64)
    lat = (r - s) * 1e-9 if s.size else np.zeros(0)
    import tempfile

    with tempfile.NamedTemporaryFile(prefix="flexmove-stamps-", suffix=".npy", delete=False) as fh:
        np.save(fh, s)
        path = fh.name
    print(
        json.dumps(
            {
                "received": int(s.size),
                "unique": int(np.unique(s).size),
                "stamps": path,
                "latency_p50": float(np.percentile(lat, 50)) if lat.size else None,
                "latency_p99": float(np.percentile(lat, 99)) if lat.size else None,
            }
        ),
        flush=True,
    )


def role_timer_publisher(rate: float, seconds: float, delay: float) -> None:
    """The baseline a user would write: an rclpy timer publishing one-point JointTrajectory at ``rate``.

    Each callback publishes the setpoint of the control tick that is current (the same rule as the
    flexmove stream), so lateness and skipped ticks are measured the same way."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    rclpy.init()
    node = rclpy.create_node("bench_timer_publisher")
    pub = node.create_publisher(
        JointTrajectory, "joint_trajectory", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    )
    period = 1.0 / rate
    count = round(seconds * rate) + 1
    t0 = time.perf_counter() + delay
    start_ns = time.time_ns() + round(delay * NS)
    stats = {"ticks": [], "late": [], "times": []}
    state = {"next": 0}

    def tick():
        now = time.perf_counter()
        if now < t0:
            return
        i = max(state["next"], math.floor((now - t0) / period))
        if i >= count:
            timer.cancel()
            return
        ns = start_ns + round(i * 1e9 / rate)
        msg = JointTrajectory(
            joint_names=["a", "b", "c"],
            points=[JointTrajectoryPoint(positions=[0.0, 0.0, 0.0], velocities=[0.0] * 3, accelerations=[0.0] * 3)],
        )
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns // NS, ns % NS
        pub.publish(msg)
        stats["ticks"].append(i)
        stats["late"].append(now - (t0 + i * period))
        stats["times"].append(now)
        state["next"] = i + 1

    timer = node.create_timer(period, tick)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    end = t0 + seconds + 0.5
    while time.perf_counter() < end and not timer.is_canceled():
        rclpy.spin_once(node, timeout_sec=0.01)
    cpu = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    node.destroy_node()
    rclpy.try_shutdown()
    st = LatenessStats()
    st.add(stats["ticks"], stats["late"], stats["times"])
    print(json.dumps({**st.summary(), "cpu": cpu, "expected": count}), flush=True)


def _stream_spin() -> float:
    """The spin before each deadline of the planner's stream with its default look-ahead, so that a
    baseline paces as the stream does (``deadlines.wake_spin``)."""
    from ...core.deadlines import wake_spin
    from ...io.config import default_params

    return wake_spin(default_params("planner", ("planner.yaml",))["lookahead_points"])


def role_bare_loop(rate: float, seconds: float, realtime_priority: int) -> None:
    """The machine's floor: the stream's deadline loop with nothing to publish, no ROS, no other
    thread, at the same rate, length and priority.  Whatever it skips, any publisher here skips."""
    import gc

    from ...core.deadlines import DeadlineClock, TickLog
    from ...nodes.planner.stream_process import set_realtime_priority

    refused = set_realtime_priority(realtime_priority)
    count = round(seconds * rate) + 1
    log = TickLog(count)
    clock = DeadlineClock(time.perf_counter() + 0.2, rate, _stream_spin())
    cpu0, wall0 = time.process_time(), time.perf_counter()
    gc.disable()
    i = 0
    while i < count:
        tick, late = clock.wait(i)
        if tick >= count:  # woke past the end: the last tick goes out now, late, the ones before it skipped
            tick, late = count - 1, time.perf_counter() - clock.deadline(count - 1)
        log.add(tick, late, time.perf_counter())
        i = tick + 1
    gc.enable()
    cpu = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    st = LatenessStats()
    st.add(*log.take())
    print(json.dumps({**st.summary(), "cpu": cpu, "expected": count, "refused": refused}), flush=True)


def role_raw_pair(rate: float, seconds: float, side: str) -> None:
    """The floor of transport here, bare rclpy and nothing of this package but the wire format: a
    raw publisher (``side`` "pub": a paced loop publishing serialized one-point JointTrajectory bytes
    at ``rate``) or a raw subscriber ("sub": a node no executor spins, its one subscription taken in
    batches every 20 ms by the main thread); prints JSON."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import JointTrajectory

    from ...core.deadlines import DeadlineClock
    from ...io.trajectory_cdr import SetpointWire

    qos = QoSProfile(depth=15000, reliability=ReliabilityPolicy.RELIABLE)
    rclpy.init()
    if side == "sub":
        node = rclpy.create_node("bench_raw_sub")
        sub = node.create_subscription(JointTrajectory, "/bench_raw", lambda _m: None, qos, raw=True)
        print(json.dumps({"ready": True}), flush=True)
        received, lost, last = 0, 0, None
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            time.sleep(0.02)
            with sub.handle:
                while (got := sub.handle.take_message(sub.msg_type, True)) is not None:
                    seq = got[1].get("publication_sequence_number")
                    if last is not None and seq is not None and seq > last + 1:
                        lost += seq - last - 1
                    received, last = received + 1, seq
        node.destroy_node()
        rclpy.try_shutdown()
        print(json.dumps({"received": received, "lost": lost}), flush=True)
        return
    node = rclpy.create_node("bench_raw_pub")
    pub = node.create_publisher(JointTrajectory, "/bench_raw", qos)
    wire = SetpointWire(["a", "b", "c"])
    zero = [0.0, 0.0, 0.0]
    time.sleep(1.0)  # discovery
    count = round(seconds * rate)
    clock = DeadlineClock(time.perf_counter() + 0.05, rate, _stream_spin())
    start_ns = time.time_ns()
    i = 0
    while i < count:
        tick, _ = clock.wait(i)
        pub.publish(wire.encode(start_ns + round(tick * 1e9 / rate), zero, zero, zero))
        i = tick + 1
    time.sleep(0.5)
    node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps({"published": count}), flush=True)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m flexmove_ros.tools.bench")
    sub = p.add_subparsers(dest="role", required=True)
    s = sub.add_parser("subscribe")
    s.add_argument("topic")
    s.add_argument("seconds", type=float)
    s.add_argument("kind", nargs="?", default="joint_trajectory", choices=("joint_trajectory", "imu"))
    t = sub.add_parser("timer-publisher")
    t.add_argument("rate", type=float)
    t.add_argument("seconds", type=float)
    t.add_argument("delay", type=float)
    b = sub.add_parser("bare-loop")
    b.add_argument("rate", type=float)
    b.add_argument("seconds", type=float)
    b.add_argument("realtime_priority", type=int)
    r = sub.add_parser("raw-pair")
    r.add_argument("rate", type=float)
    r.add_argument("seconds", type=float)
    r.add_argument("side", choices=("pub", "sub"))
    args = p.parse_args(argv)
    if args.role == "raw-pair":
        role_raw_pair(args.rate, args.seconds, args.side)
    elif args.role == "subscribe":
        role_subscribe(args.topic, args.seconds, args.kind)
    elif args.role == "bare-loop":
        role_bare_loop(args.rate, args.seconds, args.realtime_priority)
    else:
        role_timer_publisher(args.rate, args.seconds, args.delay)
