"""Closed loop over real DDS: the planner's auto_tune on the simulated plant."""

import itertools
import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.srv import GetPlan
from rosutil import LATCHED, NodeProcess, latest_status, wait_planner_sees
from sensor_msgs.msg import Imu

from flexmove_ros.io.diagnostics import LAST_PLAN
from flexmove_ros.io.move_info import values_of

pytestmark = pytest.mark.timeout(600)
K0 = 5.78


def start(tmp_path, planner_args=(), accel_args=(), monitor=True, monitor_k=K0):
    procs = {
        "planner": NodeProcess(
            "flexmove_ros.nodes.planner",
            ["-p", "home:=[-0.1, 0.0, 0.0]", *planner_args],
            log_path=tmp_path / "planner.log",
        ),
        "accelerometer": NodeProcess(
            "flexmove_ros.nodes.accelerometer",
            ["-p", "sim.home:=[-0.1, 0.0, 0.0]", *accel_args],
            log_path=tmp_path / "accel.log",
        ),
    }
    if monitor:
        procs["monitor"] = NodeProcess(
            "flexmove_ros.nodes.monitor", ["-p", f"natural_frequency:={monitor_k}"], log_path=tmp_path / "monitor.log"
        )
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


def tuning_of(probe, diags, done, timeout=10.0) -> dict:
    """The planner's last-plan diagnostics once ``done(values)`` holds for them (auto_tune's counts)."""
    values = lambda: values_of(st) if (st := latest_status(diags, LAST_PLAN)) is not None else {}
    assert probe.spin_until(lambda: "auto_tune_updates" in values() and done(values()), timeout), values()
    return values()


def reset_plant(probe):
    assert probe.set_params("accelerometer", **{"sim.seed": 0})[0].successful


def test_auto_tune_converges_within_three_moves(probe, tmp_path):
    # an object twice as stiff as the paper's: the same residual for the same relative error of k (the
    # sine's swing is L / (2 pi n^2) whatever k is), in moves and windows half as long
    k0 = 2 * K0
    k_true = 1.1 * k0
    procs = start(
        tmp_path,
        ["-p", "auto_tune:=true", "-p", f"natural_frequency:={k0}"],
        ["-p", f"sim.natural_frequency:={k_true}", "-p", "sim.damping_ratio:=0.0", "-p", "sim.noise_std:=0.001"],
        monitor_k=k0,
    )
    try:
        statuses = probe.record(DiagnosticStatus, "residual_oscillation", LATCHED)
        diags = probe.record(DiagnosticArray, "/diagnostics")
        wait_for_samples(probe, procs)
        ks = [probe.get_param("planner", "natural_frequency")]
        amps = []
        x = 0.1
        stalled = 0
        while len(amps) < 3:
            reset_plant(probe)
            s, v = move_and_report(probe, statuses, x)
            x = -x
            if s.level == DiagnosticStatus.ERROR and "beyond its look-ahead" in s.message and stalled < 2:
                # the stream fell behind on this busy machine, and the report says so: that move teaches
                # auto_tune nothing (k unchanged), and it is moved again
                stalled += 1
                print(f"move invalid on this machine's load: {s.message}")
                probe.spin_for(1.0)
                assert probe.get_param("planner", "natural_frequency") == ks[-1]
                continue
            amps.append(float(v["amplitude_mm"]))
            probe.spin_until(lambda: probe.get_param("planner", "natural_frequency") != ks[-1], 3)
            ks.append(probe.get_param("planner", "natural_frequency"))
        steps = [abs(b - a) / a for a, b in itertools.pairwise(ks)]
        assert all(s <= 0.1 + 1e-9 for s in steps)
        assert ks[-1] == pytest.approx(k_true, rel=0.005), ks
        # the robot obeys the stream: what is left after tuning includes what the stream's skipped
        # ticks did to the object (0.22 mm seen once on a loaded 2-core machine)
        assert amps[0] > 1.0 and amps[-1] < 0.3, amps
        # every report decided once: a step for each change of k, nothing for a stalled move's
        decided = lambda v: int(v["auto_tune_updates"]) + int(v["auto_tune_ignored"]) >= len(amps) + stalled
        tuning = tuning_of(probe, diags, decided)
        changes = [(a, b) for a, b in itertools.pairwise(ks) if b != a]
        assert int(tuning["auto_tune_updates"]) == len(changes) >= 1, tuning
        assert int(tuning["auto_tune_ignored"]) == len(amps) + stalled - len(changes), tuning
        if ks[-1] != ks[-2]:
            assert f"natural_frequency {ks[-2]:.6g} -> {ks[-1]:.6g} rad/s" in tuning["auto_tune_last"], tuning
    finally:
        stop(procs)


def test_auto_tune_ignores_a_silent_accelerometer_and_pure_noise(probe, tmp_path):
    procs = start(
        tmp_path,
        ["-p", "auto_tune:=true"],
        ["-p", f"sim.natural_frequency:={K0}", "-p", "sim.damping_ratio:=0.0", "-p", "sim.noise_std:=0.002"],
    )
    try:
        statuses = probe.record(DiagnosticStatus, "residual_oscillation", LATCHED)
        diags = probe.record(DiagnosticArray, "/diagnostics")
        wait_for_samples(probe, procs)
        # matched plant: the residual is below the noise, nothing to identify.  The robot obeys the
        # stream, so a stall of T s at speed v leaves about k v T^2 / 2 (0.1 mm for 10 ms of a 0.2 m
        # move): a 2 cm move keeps that well below the noise whatever this machine does
        s, v = move_and_report(probe, statuses, -0.08)
        assert math.isnan(float(v["frequency_hz"])), v
        tuning = tuning_of(probe, diags, lambda t: int(t["auto_tune_ignored"]) >= 1)
        assert "no update" in tuning["auto_tune_last"] and "not identified" in tuning["auto_tune_last"]
        procs["accelerometer"].stop()
        s, v = move_and_report(probe, statuses, -0.1)
        assert s.level == DiagnosticStatus.ERROR
        tuning = tuning_of(probe, diags, lambda t: int(t["auto_tune_ignored"]) >= 2)
        assert "no update" in tuning["auto_tune_last"] and "error" in tuning["auto_tune_last"]
        assert tuning["auto_tune_updates"] == "0" and tuning["auto_tune_ignored"] == "2"
        assert probe.get_param("planner", "natural_frequency") == K0
    finally:
        stop(procs)
