"""A stamp far from the node's clock is counted and dropped, and never blinds a node (over real DDS)."""

import socket
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.srv import GetPlan
from rosutil import NodeProcess, free_udp_port, latest_status
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Header

from flexmove_ros.io import fa101
from flexmove_ros.io.diagnostics import SAMPLES, latest
from flexmove_ros.io.imu_cdr import ImuWire
from flexmove_ros.io.move_info import values_of
from flexmove_ros.nodes import convert, qos

pytestmark = pytest.mark.timeout(240)
FUTURE_NS = 2_100_000_000 * 10**9  # 2036: a valid time, far ahead of the clock


def _diags(probe):
    arrays = []
    return arrays, probe.create_subscription(DiagnosticArray, "/diagnostics", arrays.append, 50)


def test_one_sample_from_the_future_does_not_blind_the_monitor(probe, tmp_path):
    monitor = NodeProcess("flexmove_ros.nodes.monitor", [], log_path=tmp_path / "monitor.log")
    pub = probe.create_publisher(Imu, "/accel", qos.KHZ)
    filtered = probe.record_raw(Imu, "/accel_filtered", qos.KHZ)
    arrays, sub = _diags(probe)
    try:
        assert probe.spin_until(lambda: probe.count_subscribers("/accel") >= 1, 60), monitor.log()
        probe.spin_for(1.0)
        wire = ImuWire("accel")
        pub.publish(wire.encode(FUTURE_NS, [0.1, 0.0, 0.0]))
        t0 = time.time_ns()
        for i in range(1500):
            pub.publish(wire.encode(t0 + i * 666_667, [0.01 * np.sin(i / 50), 0.0, 0.0]))
            if i % 15 == 0:
                time.sleep(0.01)
        assert probe.spin_until(lambda: len(filtered) > 1400, 10), (len(filtered), monitor.log()[-800:])
        state = lambda: latest_status(arrays, lambda n: n.endswith("object state"))
        assert probe.spin_until(
            lambda: state() is not None and values_of(state()).get("samples_implausible") == "1", 5
        ), state()
    finally:
        probe.destroy_subscription(sub)
        probe.destroy_publisher(pub)
        monitor.stop()


def _udp_accelerometer(probe, tmp_path):
    """An accelerometer on a free UDP port (not judged stale after a short burst), ready and matched:
    ``(node, port, its /accel recorded)``."""
    port = free_udp_port()
    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer",
        ["-p", "source:=udp", "-p", f"udp.port:={port}", "-p", "stale_after_s:=60.0"],
        log_path=tmp_path / "accel.log",
    )
    got = probe.record_raw(Imu, "/accel", qos.KHZ)
    # its diagnostics start once its UDP socket is bound
    arrays, sub = _diags(probe)
    assert probe.spin_until(
        lambda: latest(arrays, SAMPLES) is not None and probe.count_publishers("/accel") >= 1, 60
    ), accel.log()
    probe.destroy_subscription(sub)
    probe.spin_for(1.5)  # the graph shows the publisher a little before it has matched this subscription
    return accel, port, got


def test_a_datagram_from_the_future_is_counted_and_dropped(probe, tmp_path):
    arrays, sub = _diags(probe)
    accel, port, got = _udp_accelerometer(probe, tmp_path)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            tx.sendto(fa101.encode(0, FUTURE_NS, 666_667, np.zeros(15, np.float32)), ("127.0.0.1", port))
            t0 = time.time_ns()
            for i in range(1, 51):
                tx.sendto(
                    fa101.encode(i, t0 + i * 15 * 666_667, 666_667, np.zeros(15, np.float32)), ("127.0.0.1", port)
                )
                time.sleep(0.002)
        assert probe.spin_until(lambda: len(got) == 750, 10), len(got)
        st = lambda: latest(arrays, SAMPLES)
        assert probe.spin_until(lambda: st() is not None and values_of(st()).get("malformed.clock") == "1", 5), st()
        stamps = [convert.to_ns(m.header.stamp) for m in got.messages()]
        assert max(stamps) < time.time_ns() + 2 * 10**9  # nothing from 2036 was published
    finally:
        probe.destroy_subscription(sub)
        accel.stop()


def test_an_object_state_from_the_future_is_not_planned_from(probe, tmp_path):
    planner = NodeProcess(
        "flexmove_ros.nodes.planner",
        [
            "-p",
            "start_at_home:=true",
            "-p",
            "home:=[-0.2, 0.0, 0.0]",
            "-p",
            "cancel_oscillation:=true",
            "-p",
            "profile:=optimal",
        ],
        log_path=tmp_path / "planner.log",
    )
    pub = probe.create_publisher(JointState, "/object_state", 10)
    arrays, sub = _diags(probe)
    try:
        assert probe.spin_until(lambda: probe.count_subscribers("/object_state") >= 1, 60), planner.log()
        probe.spin_for(0.5)
        for _ in range(5):  # a swing of 4 mm, stamped in 2036
            pub.publish(
                JointState(
                    header=Header(stamp=convert.stamp(FUTURE_NS)),
                    name=["x"],
                    position=[0.004],
                    velocity=[0.0],
                    effort=[1e-5],
                )
            )
            probe.spin_for(0.02)
        req = GetPlan.Request()
        req.goal.pose.position.x = 0.1
        assert probe.call(GetPlan, "plan_move", req, timeout=30).plan.poses
        last = lambda: latest_status(arrays, lambda n: n == "planner: last plan")
        assert probe.spin_until(lambda: last() is not None and "start_state" in values_of(last()), 10), last()
        start_state = values_of(last())["start_state"]
        assert start_state.startswith("rest: no object_state"), start_state  # not the phantom swing
        stream = lambda: latest_status(arrays, lambda n: n == "planner: stream")
        # counted (the planner takes the newest object_state of each 20 ms batch: 1 to 5 of them here)
        assert probe.spin_until(
            lambda: stream() is not None and 1 <= int(values_of(stream()).get("object_state_ignored", "0")) <= 5, 5
        ), stream()
    finally:
        probe.destroy_subscription(sub)
        planner.stop()


def test_a_second_sender_disturbs_nothing_and_is_reported(probe, tmp_path):
    """Two valid senders on the accelerometer's port: the good one had been taken to 0 of 750 delivered."""
    arrays, sub = _diags(probe)
    accel, port, got = _udp_accelerometer(probe, tmp_path)
    try:
        with (
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as good,
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other,
        ):
            t0 = time.time_ns()
            for i in range(50):
                good.sendto(
                    fa101.encode(i, t0 + i * 15 * 666_667, 666_667, np.zeros(15, np.float32)), ("127.0.0.1", port)
                )
                other.sendto(
                    fa101.encode(5000 + i, t0 + i * 15 * 666_667 + 1000, 666_667, np.ones(15, np.float32)),
                    ("127.0.0.1", port),
                )
                time.sleep(0.002)
        good_ones = lambda: sum(1 for m in got.messages() if m.linear_acceleration.x == 0.0)
        assert probe.spin_until(lambda: len(got) >= 1500, 10), len(got)
        assert good_ones() == 750
        st = lambda: latest(arrays, SAMPLES)
        assert probe.spin_until(lambda: st() is not None and values_of(st()).get("senders") == "2", 5), st()
        assert st().level == DiagnosticStatus.WARN and "udp.allowed_sender" in st().message, st().message
    finally:
        probe.destroy_subscription(sub)
        accel.stop()
