"""The monitor's window: bounded by what it keeps, never a residual across the next move, and a monitor
started late says what it missed (over real DDS, the probe standing in for planner and sensor)."""

import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rosutil import NodeProcess
from sensor_msgs.msg import Imu
from trajectory_msgs.msg import JointTrajectory

from flexmove_ros.core.units import NS
from flexmove_ros.io import trajectory_cdr
from flexmove_ros.io.imu_cdr import ImuWire
from flexmove_ros.io.move_info import move_name
from flexmove_ros.nodes import qos

pytestmark = pytest.mark.timeout(240)
K = 5.78
NAMES = ["actuator_x", "actuator_y", "actuator_z"]


def _plan(start_ns: int, duration_s: float) -> bytes:
    """A planned_trajectory of a move of ``duration_s`` from ``start_ns`` (the monitor needs its span)."""
    t = np.linspace(0.0, duration_s, 11)
    z = np.zeros((t.size, 3))
    return trajectory_cdr.encode(start_ns, NAMES, np.round(t * NS).astype(np.int64), z, z, z)


def _samples(pub, t0_ns: int, seconds: float, rate=1500.0):
    wire = ImuWire("accel")
    n = int(seconds * rate)
    for i in range(n):
        t = t0_ns + round(i * NS / rate)
        pub.publish(wire.encode(t, [0.02 * math.sin(K * i / rate), 0.0, 0.0]))
        if i % 30 == 0:
            time.sleep(max(0.0, (t - time.time_ns()) * 1e-9))  # no faster than real time


@pytest.fixture(scope="module")
def monitor(probe, tmp_path_factory):
    node = NodeProcess(
        "flexmove_ros.nodes.monitor",
        ["-p", f"natural_frequency:={K}", "-p", "stale_after_s:=1.0"],
        log_path=tmp_path_factory.mktemp("monitor") / "monitor.log",
    )
    reports = probe.record(DiagnosticStatus, "residual_oscillation", qos.RECORDS)
    yield node, reports
    node.stop()


def test_a_window_longer_than_what_is_kept_is_refused(probe, monitor):
    node, _ = monitor
    assert probe.spin_until(lambda: probe.count_subscribers("/accel") >= 1, 60), node.log()
    (res,) = probe.set_params("monitor", window_s=150.0)
    assert not res.successful
    (res,) = probe.set_params("monitor", window_periods=500.0)  # 543 s at k = 5.78
    assert not res.successful and "more than this monitor keeps" in res.reason, res.reason
    assert probe.set_params("monitor", window_s=10.0)[0].successful
    assert probe.set_params("monitor", window_s=0.0)[0].successful  # back to window_periods


def test_a_window_that_overlaps_the_next_move_gives_no_residual(probe, monitor):
    node, reports = monitor
    planned = probe.create_publisher(JointTrajectory, "/planned_trajectory", qos.TRAJECTORY)
    accel = probe.create_publisher(Imu, "/accel", qos.KHZ)
    assert probe.spin_until(lambda: probe.count_subscribers("/accel") >= 1, 60), node.log()
    probe.spin_for(1.0)
    t0 = time.time_ns() + 300_000_000
    first, second = t0, t0 + 1_570_000_000  # 1.57 s apart: inside the first's 3.26 s window
    planned.publish(_plan(first, 0.5))
    probe.spin_for(0.1)
    planned.publish(_plan(second, 0.5))
    _samples(accel, t0 - 500_000_000, 6.0)
    by_name = lambda name: next((r for r in reports if r.name == name), None)
    assert probe.spin_until(lambda: by_name(move_name(first)) is not None, 15), node.log()[-1500:]
    r = by_name(move_name(first))
    assert r.level == DiagnosticStatus.ERROR and "overlaps the next move" in r.message, r.message
    assert {kv.key: kv.value for kv in r.values}["amplitude_mm"] == "nan"


def test_a_monitor_started_after_a_move_says_it_missed_it(probe, tmp_path):
    # in a namespace of its own: the other tests' monitor lives on beside it
    planned = probe.create_publisher(JointTrajectory, "/late/planned_trajectory", qos.TRAJECTORY)
    accel = probe.create_publisher(Imu, "/late/accel", qos.KHZ)
    past = time.time_ns() - 5 * NS
    planned.publish(_plan(past, 0.5))  # latched: a monitor started later still gets it
    probe.spin_for(0.3)
    node = NodeProcess(
        "flexmove_ros.nodes.monitor",
        ["-r", "__ns:=/late", "-p", f"natural_frequency:={K}", "-p", "stale_after_s:=1.0"],
        log_path=tmp_path / "late_monitor.log",
    )
    reports = probe.record(DiagnosticStatus, "/late/residual_oscillation", qos.RECORDS)
    try:
        assert probe.spin_until(lambda: probe.count_subscribers("/late/accel") >= 1, 60), node.log()
        probe.spin_for(1.0)
        _samples(accel, time.time_ns(), 2.0)
        assert probe.spin_until(lambda: any(r.name == move_name(past) for r in reports), 15), node.log()[-1500:]
        r = next(r for r in reports if r.name == move_name(past))
        assert r.message.startswith("not evaluated") and "silent" not in r.message, r.message
        assert r.level == DiagnosticStatus.WARN
    finally:
        node.stop()
