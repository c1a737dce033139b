"""Moves from a ringing object over real DDS: the monitor's object_state against the simulated rig's
truth, a move planned from rest against one with cancel_oscillation, settle, and a stale estimate.

A 0.2 m sine move with n = 2.5 on a matched plant leaves the object ringing (about 4.6 mm); the rig
follows the stream as a servo, and every residual is the monitor's."""

import math
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.srv import GetPlan
from rosutil import LATCHED, RELIABLE, NodeProcess, wait_planner_sees
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from flexmove_ros.core.units import stamp_ns
from flexmove_ros.io.move_info import values_of

pytestmark = pytest.mark.timeout(600)
K, ZETA = 5.78, 0.005
PERIOD = 2 * math.pi / K


@pytest.fixture(scope="module")
def ring(probe, tmp_path_factory):
    logs = tmp_path_factory.mktemp("ringing")
    procs = {
        "planner": NodeProcess(
            "flexmove_ros.nodes.planner",
            [
                "-p",
                "home:=[-0.1, 0.0, 0.0]",
                "-p",
                f"natural_frequency:={K}",
                "-p",
                f"damping_ratio:={ZETA}",
                "-p",
                "frequency_uncertainty:=0.0",
                "-p",
                "residual_tolerance_mm:=0.5",
            ],
            log_path=logs / "planner.log",
        ),
        "accelerometer": NodeProcess(
            "flexmove_ros.nodes.accelerometer",
            [
                "-p",
                "sim.home:=[-0.1, 0.0, 0.0]",
                "-p",
                f"sim.natural_frequency:={K}",
                "-p",
                f"sim.damping_ratio:={ZETA}",
                "-p",
                "sim.noise_std:=0.002",
            ],
            log_path=logs / "accel.log",
        ),
        "monitor": NodeProcess(
            "flexmove_ros.nodes.monitor", ["-p", f"natural_frequency:={K}"], log_path=logs / "monitor.log"
        ),
    }
    statuses = probe.record(DiagnosticStatus, "residual_oscillation", LATCHED)
    estimate = probe.record(JointState, "object_state", RELIABLE)
    truth = probe.record(JointState, "sim/object_state", RELIABLE)
    diags = probe.record(JointState, "joint_states", RELIABLE)  # where the robot's actuators are
    records = probe.record(DiagnosticStatus, "planned_move", LATCHED)
    box = []
    sub = probe.create_subscription(Imu, "accel", box.append, 100)
    assert probe.spin_until(lambda: len(box) > 20, 30), procs["accelerometer"].log()
    probe.destroy_subscription(sub)
    wait_planner_sees(probe, 1, stream=1)  # the monitor on planned_trajectory, the robot on the stream
    yield probe, procs, statuses, estimate, truth, diags, records
    for p in procs.values():
        p.stop()


def move(ring, goal_x, **params):
    probe, procs = ring[0], ring[1]
    if params:
        assert all(r.successful for r in probe.set_params("planner", **params))
    req = GetPlan.Request()
    req.goal.pose.position.x = goal_x
    resp = probe.call(GetPlan, "plan_move", req, timeout=30)
    assert resp.plan.poses, procs["planner"].log()[-2000:]
    return report(ring, resp.plan.poses[0].header.stamp)


def report(ring, stamp):
    probe, procs, statuses = ring[0], ring[1], ring[2]
    name = f"move {stamp.sec}.{stamp.nanosec:09d}"
    assert probe.spin_until(lambda: any(s.name == name for s in statuses), 40), procs["monitor"].log()[-2000:]
    s = next(s for s in statuses if s.name == name)
    return s, values_of(s)


def start_state(ring, name) -> str:
    """What the planner says move ``name`` started from (its planned_move record)."""
    probe, records = ring[0], ring[6]
    assert probe.spin_until(lambda: any(r.name == name for r in records), 10), name
    return values_of(next(r for r in records if r.name == name)).get("start_state", "")


def settle(probe, patience: float = 5.0):
    """The planner's settle; a refusal because its newest object_state is too old, or from before the
    last move ended (a busy machine delays the monitor's estimates), is asked again for ``patience`` s."""
    deadline = time.monotonic() + patience
    while True:
        resp = probe.call(Trigger, "settle", Trigger.Request(), timeout=20)
        late = "object_state is" in resp.message and ("s old" in resp.message or "before the last move" in resp.message)
        if resp.success or not late or time.monotonic() > deadline:
            return resp
        probe.spin_for(0.1)


def make_it_ring(ring, goal_x):
    """From rest (the rig's object reset), a sine move with n = 2.5: the ring it leaves (mm)."""
    for _ in range(3):
        assert ring[0].set_params("accelerometer", **{"sim.seed": 0})[0].successful  # the object at rest
        s, v = move(ring, goal_x, profile="sine", periods=2.5, cancel_oscillation=False)
        if "beyond its look-ahead" not in s.message:
            break
        # a busy machine held the stream back beyond its look-ahead: that move is invalid, said so, and
        # is made again (back, then to goal_x once more)
        assert s.level == DiagnosticStatus.ERROR and v["amplitude_mm"] == "nan", s.message
        move(ring, -goal_x, profile="sine", periods=2.5, cancel_oscillation=False)
    assert float(v["amplitude_mm"]) > 3.0, v
    return float(v["amplitude_mm"])


def test_the_estimate_follows_the_rig_within_one_period(ring):
    probe, _, _, estimate, truth, _, _ = ring
    make_it_ring(ring, 0.1)
    since_e, since_t = len(estimate), len(truth)
    probe.spin_for(2 * PERIOD)
    est = [(stamp_ns(m.header.stamp), m.position[0], m.velocity[0], m.effort[0]) for m in estimate[since_e:]]
    tru = [(stamp_ns(m.header.stamp), m.position[0], m.velocity[0]) for m in truth[since_t:]]
    assert len(est) > 50 * PERIOD and len(tru) > 50, (len(est), len(tru))  # >= 50 Hz
    t_e, x_e, v_e, std = (np.array(c) for c in zip(*est))
    t_t, x_t, v_t = (np.array(c) for c in zip(*tru))
    amplitude = float(np.max(np.abs(x_t)))
    inside = (t_t >= t_e[0]) & (t_t <= t_e[-1])
    err_x = np.abs(np.interp(t_t[inside], t_e, x_e) - x_t[inside])
    err_v = np.abs(np.interp(t_t[inside], t_e, v_e) - v_t[inside]) / K
    floor = 0.1e-3  # the noise floor of the estimate at this sensor noise, and 50 Hz of interpolation
    assert np.max(err_x) <= 0.05 * amplitude + floor and np.max(err_v) <= 0.05 * amplitude + floor, (
        np.max(err_x),
        np.max(err_v),
        amplitude,
    )
    assert np.max(std) < 0.05 * amplitude


def test_cancel_oscillation_ends_the_next_move_at_rest(ring):
    procs = ring[1]
    make_it_ring(ring, -0.1)
    _, from_rest = move(ring, 0.1, profile="optimal", cancel_oscillation=False)
    make_it_ring(ring, -0.1)
    status, cancelled = move(ring, 0.1, profile="optimal", cancel_oscillation=True)
    print(
        f"after a ringing start: planned from rest {from_rest['amplitude_mm']} mm, with cancel_oscillation "
        f"{cancelled['amplitude_mm']} mm ({cancelled['move_duration_s']} s)"
    )
    assert float(from_rest["amplitude_mm"]) > 2.0, from_rest
    assert float(cancelled["amplitude_mm"]) <= 0.5, (cancelled, procs["planner"].log()[-3000:])
    assert start_state(ring, status.name).startswith("the object's swing, ±"), status.name


def test_settle_is_refused_while_a_move_streams(ring):
    probe = ring[0]
    assert all(r.successful for r in probe.set_params("planner", profile="sine", periods=0.0))
    req = GetPlan.Request()
    req.goal.pose.position.x = -0.1
    resp = probe.call(GetPlan, "plan_move", req, timeout=30)
    assert resp.plan.poses
    busy = probe.call(Trigger, "settle", Trigger.Request(), timeout=20)
    assert not busy.success and "is streaming" in busy.message, busy.message
    report(ring, resp.plan.poses[0].header.stamp)


def test_settle_stills_the_object_where_the_robot_is(ring):
    probe, _procs, _, _, _, joints, _ = ring
    before = make_it_ring(ring, 0.1)
    probe.spin_for(0.5)
    here = np.array(joints[-1].position)
    resp = settle(probe)
    assert resp.success, resp.message
    assert probe.spin_until(
        lambda: any(values_of(r)["profile"] == "settle" for r in probe.received["planned_move"]), 10
    )
    record = next(r for r in reversed(probe.received["planned_move"]) if values_of(r)["profile"] == "settle")
    sec, nsec = values_of(record)["move_start"].split(".")
    _s, v = report(ring, Time(sec=int(sec), nanosec=int(nsec)))
    print(f"settle: {before:.3g} mm -> {v['amplitude_mm']} mm in {v['move_duration_s']} s: {resp.message}")
    assert float(v["amplitude_mm"]) <= 0.5, v
    assert float(v["move_duration_s"]) <= 1.5 * PERIOD
    # back where it started: the actuators within 1 um
    assert np.max(np.abs(np.array(joints[-1].position) - here)) <= 1e-6, (joints[-1].position, here)
    # nothing to settle now
    again = settle(probe)
    assert not again.success and ("still" in again.message or "at rest" in again.message), again.message


def test_a_stale_estimate_is_never_used(ring):
    probe, procs = ring[0], ring[1]
    make_it_ring(ring, -0.1)
    procs["accelerometer"].stop()
    probe.spin_for(1.0)  # object_state stops with the samples
    resp = probe.call(Trigger, "settle", Trigger.Request(), timeout=20)
    assert not resp.success and "nothing to settle from" in resp.message, resp.message
    assert probe.set_params("planner", profile="optimal", cancel_oscillation=True)[0].successful
    req = GetPlan.Request()
    req.goal.pose.position.x = 0.1
    req.start.header.frame_id = "world"  # joint_states stopped with the rig: the caller says where
    req.start.pose.position.x = -0.1
    resp = probe.call(GetPlan, "plan_move", req, timeout=30)
    assert resp.plan.poses
    st = resp.plan.poses[0].header.stamp
    state = start_state(ring, f"move {st.sec}.{st.nanosec:09d}")
    assert state.startswith(("rest: object_state is", "rest: no object_state")), state
