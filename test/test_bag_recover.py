"""A recorder killed mid-session leaves a cut bag; `flexmove bag recover` and a `flexmove record` started
on it make it a whole bag every tool reads (over real DDS, real processes)."""

import os
import signal
import subprocess
import sys
import time

import pytest
from rosutil import NodeProcess
from sensor_msgs.msg import Imu

from flexmove_ros.io.bags import is_cut, verify_bag
from flexmove_ros.io.imu_cdr import ImuWire
from flexmove_ros.nodes import qos

pytestmark = pytest.mark.timeout(240)


def _killed_recording(probe, tmp_path, name):
    out = tmp_path / name
    rec = NodeProcess(
        "flexmove_ros.nodes.recorder", ["-p", f"out:={out}", "-p", "topics:=[accel]"], log_path=tmp_path / f"{name}.log"
    )
    pub = probe.create_publisher(Imu, "/accel", qos.KHZ)
    try:
        assert probe.spin_until(lambda: probe.count_subscribers("/accel") >= 1, 60), rec.log()
        probe.spin_for(0.5)
        wire = ImuWire("accel")
        t0 = time.time_ns()
        for i in range(20000):
            pub.publish(wire.encode(t0 + i * 666_667, [0.0, 0.0, 9.81]))
            if i % 100 == 0:
                time.sleep(0.01)
        probe.spin_for(1.0)
        os.kill(rec.proc.pid, signal.SIGKILL)
        rec.proc.wait(10)
    finally:
        probe.destroy_publisher(pub)
        rec.stop()
    assert is_cut(out), list(out.iterdir())
    return out


def _mcap_reads(folder) -> int:
    from mcap.reader import make_reader

    with open(next(folder.glob("*.mcap")), "rb") as fh:
        return sum(1 for _ in make_reader(fh).iter_messages())


def _flexmove(*args):
    return subprocess.run(
        [sys.executable, "-m", "flexmove_ros.tools.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_flexmove_bag_recover_makes_a_killed_recorders_bag_whole(probe, tmp_path):
    out = _killed_recording(probe, tmp_path, "bag")
    proc = _flexmove("bag", "recover", str(out))
    assert proc.returncode == 0, proc.stderr
    counts = verify_bag(out)  # rosbags, mcap and metadata.yaml agree
    assert counts["/accel"] > 1000 and _mcap_reads(out) == counts["/accel"]
    again = _flexmove("bag", "recover", str(out))
    assert again.returncode == 1 and "not a bag cut short" in again.stderr


def test_flexmove_record_recovers_a_cut_bag_at_its_path_and_never_writes_over_it(probe, tmp_path):
    out = _killed_recording(probe, tmp_path, "session")
    proc = _flexmove("record", "--out", str(out), "--topics", "accel")
    assert proc.returncode == 1, proc.stderr
    assert "recovered it in place" in proc.stderr, proc.stderr
    assert _mcap_reads(out) == verify_bag(out)["/accel"] > 1000
