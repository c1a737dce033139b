"""flexmove calibrate over real DDS on the simulated plant: the k and zeta it finds, and what it refuses."""

import subprocess
import sys

import pytest
import yaml
from nav_msgs.srv import GetPlan
from sensor_msgs.msg import Imu

from flexmove_ros.core.beam import CantileverBeam
from rosutil import NodeProcess, wait_planner_sees

pytestmark = pytest.mark.timeout(600)
K0 = 5.78


def start(tmp_path, planner_args=(), accel_args=(), monitor=True):
    procs = {"planner": NodeProcess("flexmove_ros.nodes.planner", ["-p", "home:=[-0.1, 0.0, 0.0]", *planner_args],
                                    log_path=tmp_path / "planner.log"),
             "accelerometer": NodeProcess("flexmove_ros.nodes.accelerometer", ["-p", "sim.home:=[-0.1, 0.0, 0.0]",
                                                                              *accel_args],
                                          log_path=tmp_path / "accel.log")}
    if monitor:
        procs["monitor"] = NodeProcess("flexmove_ros.nodes.monitor", ["-p", f"natural_frequency:={K0}"],
                                       log_path=tmp_path / "monitor.log")
    return procs


def stop(procs):
    for p in procs.values():
        p.stop()


def wait_for_samples(probe, procs):
    """Until the accelerometer publishes; the subscription is dropped again so that a 1.5 kHz
    stream does not crowd the probe's executor (its service responses would starve)."""
    box = []
    sub = probe.create_subscription(Imu, "accel", box.append, 100)
    try:
        assert probe.spin_until(lambda: len(box) > 20, 30), procs["accelerometer"].log()
    finally:
        probe.destroy_subscription(sub)
    wait_planner_sees(probe, len(procs) - 2, stream=1)  # the monitor if there is one; the robot on the stream


def move_and_report(probe, statuses, goal_x):
    req = GetPlan.Request()
    req.goal.pose.position.x = goal_x
    resp = probe.call(GetPlan, "plan_move", req, timeout=30)
    assert resp.plan.poses
    st = resp.plan.poses[0].header.stamp
    name = f"move {st.sec}.{st.nanosec:09d}"
    assert probe.spin_until(lambda: any(s.name == name for s in statuses), 40)
    s = next(s for s in statuses if s.name == name)
    return s, {kv.key: kv.value for kv in s.values}


def reset_plant(probe):
    assert probe.set_params("accelerometer", **{"sim.seed": 0})[0].successful


@pytest.mark.parametrize("mass", [0.02, 0.09])
def test_calibrate_finds_k_and_zeta_of_the_simulated_plant(probe, tmp_path, mass):
    k_true = CantileverBeam(tip_mass=mass).natural_frequency
    zeta = 0.01
    procs = start(tmp_path, ["-p", f"natural_frequency:={0.95 * k_true}"],
                  ["-p", f"sim.tip_mass:={mass}", "-p", f"sim.damping_ratio:={zeta}", "-p", "sim.noise_std:=0.002"],
                  monitor=False)
    try:
        wait_for_samples(probe, procs)
        out = tmp_path / "cal"
        proc = subprocess.run([sys.executable, "-m", "flexmove_ros.cli", "calibrate", "--moves", "3", "--out",
                               str(out)], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        doc = yaml.safe_load((out / "calibration.yaml").read_text())["planner"]["ros__parameters"]
        assert doc["natural_frequency"] == pytest.approx(k_true, rel=0.005)
        assert doc["damping_ratio"] == pytest.approx(zeta, rel=0.2)
        assert (out / "fits.png").stat().st_size > 5000
        # the planner's parameters are as they were
        assert probe.get_param("planner", "natural_frequency") == pytest.approx(0.95 * k_true)
        assert probe.get_param("planner", "periods") == 0.0
    finally:
        stop(procs)


def test_calibrate_refuses_when_there_is_nothing_to_measure(probe, tmp_path):
    # the beam flexes across the moves: the accelerometer sees noise only
    procs = start(tmp_path, [], ["-p", "sim.direction:=[0.0, 1.0, 0.0]", "-p", "sim.noise_std:=0.002"], monitor=False)
    try:
        wait_for_samples(probe, procs)
        out = tmp_path / "cal"
        proc = subprocess.run([sys.executable, "-m", "flexmove_ros.cli", "calibrate", "--moves", "2", "--out",
                               str(out), "--travel", "0.1"], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 1
        assert "not writing a result" in proc.stderr and "noise" in proc.stderr
        assert not (out / "calibration.yaml").exists()
    finally:
        stop(procs)
