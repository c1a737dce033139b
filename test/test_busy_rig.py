"""The simulated robot on a busy machine: its physics depend on what the stream sent and when, never
on when its own process got around to reading it.  Its process is stopped for 2 s in the middle of
a move (SIGSTOP, then SIGCONT): the monitor must report the same residual as for the same move
undisturbed, nothing lost, nothing late, and the rig must say how far behind it fell."""

import os
import signal
import threading
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.srv import GetPlan
from rosutil import NodeProcess, wait_planner_sees

from flexmove_ros.io.diagnostics import SAMPLES, latest
from flexmove_ros.io.move_info import move_name, values_of
from flexmove_ros.nodes import qos
from flexmove_ros.tools.client import plan_request

HALF = 0.205
STALL_S = 2.0


@pytest.fixture(scope="module")
def loop(probe, tmp_path_factory):
    logs = tmp_path_factory.mktemp("busy_rig")
    home = f"[{-HALF}, 0.0, 0.0]"
    planner = NodeProcess("flexmove_ros.nodes.planner", ["-p", f"home:={home}"], log_path=logs / "planner.log")
    # no sensor noise: the two residuals are compared within 2 %, and 1 mm/s^2 of noise alone moves
    # the monitor's reading by about 1 %
    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer",
        ["-p", f"sim.home:={home}", "-p", "sim.noise_std:=0.0"],
        log_path=logs / "accel.log",
    )
    monitor = NodeProcess("flexmove_ros.nodes.monitor", log_path=logs / "monitor.log")
    statuses = {}
    probe.create_subscription(
        DiagnosticStatus, "residual_oscillation", lambda s: statuses.__setitem__(s.name, s), qos.RECORDS
    )
    diags = probe.record(DiagnosticArray, "/diagnostics")
    wait_planner_sees(probe, 1, stream=1)  # the monitor; the rig follows the stream
    yield probe, statuses, diags, accel
    for node in (monitor, accel, planner):
        node.stop()


def _move(loop, goal, stall_after_s=None) -> DiagnosticStatus:
    probe, statuses, _, accel = loop
    assert probe.set_params("accelerometer", **{"sim.seed": 0})[0].successful  # the object at rest
    probe.spin_for(0.7)  # past the rig's lag: the reset is behind it
    resp = probe.call(GetPlan, "/plan_move", plan_request(goal))
    assert resp.plan.poses, "plan_move refused the move"
    name = move_name(resp.plan.poses[0].header.stamp.sec * 10**9 + resp.plan.poses[0].header.stamp.nanosec)
    if stall_after_s is not None:

        def stall():
            time.sleep(stall_after_s)
            os.kill(accel.proc.pid, signal.SIGSTOP)
            time.sleep(STALL_S)
            os.kill(accel.proc.pid, signal.SIGCONT)

        threading.Thread(target=stall, daemon=True).start()
    assert probe.spin_until(lambda: name in statuses, 30.0), f"no report of {name}"
    return statuses[name]


def _valid_move(loop, goal, stall_after_s=None, attempts: int = 3) -> DiagnosticStatus:
    """A move whose result is valid.  On a busy machine the planner's own stream may fall further
    behind than its look-ahead (the robot then did not follow the plan, and the monitor says so:
    asserted here); that move is no measure of the rig and is made again, back and forth."""
    for _ in range(attempts):
        status = _move(loop, goal, stall_after_s)
        if "beyond its look-ahead" not in status.message:
            return status
        assert status.level == DiagnosticStatus.ERROR and values_of(status)["amplitude_mm"] == "nan", status.message
        print(f"the stream itself stalled ({status.message}): the move is made again")
        _move(loop, [-goal[0], goal[1], goal[2]])
    raise AssertionError(f"the stream stalled beyond its look-ahead in {attempts} moves in a row")


def test_a_rig_stopped_for_2_s_mid_move_gives_the_same_residual(loop):
    probe, _, diags, _ = loop
    calm = _valid_move(loop, [HALF, 0.0, 0.0])
    _move(loop, [-HALF, 0.0, 0.0])  # back to the start
    stalled = _valid_move(loop, [HALF, 0.0, 0.0], stall_after_s=0.5)
    a, b = (float(values_of(s)["amplitude_mm"]) for s in (calm, stalled))
    print(f"undisturbed ±{a:.4f} mm, the rig stopped 2 s mid-move ±{b:.4f} mm ({100 * (b - a) / a:+.2f} %)")
    # (the planner's default k, 5.78 rad/s, is 2 % above the rig's beam: a few mm are left, WARN)
    assert calm.level != DiagnosticStatus.ERROR, calm.message
    assert stalled.level != DiagnosticStatus.ERROR, stalled.message
    assert 0.3 < a < 10.0  # the move's residual on the damped object, not noise
    assert abs(b - a) < 0.02 * a, f"undisturbed ±{a:.4f} mm, stalled 2 s ±{b:.4f} mm"
    probe.spin_for(1.5)
    rig = values_of(latest(diags, SAMPLES))
    assert rig["setpoints_lost"] == "0" and rig["setpoints_late"] == "0", rig
    assert float(rig["max_lag_s"]) > 1.5, rig  # it says how far behind it fell
