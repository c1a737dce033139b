"""The planner's watchdog over its stream process, and a stream that outlives its planner."""

import os
import signal
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.srv import GetPlan
from rosutil import NodeProcess, latest_status
from std_srvs.srv import Trigger
from test_stream_process import stream_pid, wait_for
from trajectory_msgs.msg import JointTrajectory

from flexmove_ros.io.config import default_params
from flexmove_ros.io.move_info import values_of
from flexmove_ros.tools.client import path_setpoints

pytestmark = pytest.mark.timeout(240)
D = default_params("planner", ("orthoglide.yaml", "planner.yaml"))
STEP_BOUND = (1 + D["max_skip"]) * D["limits.actuator_max_velocity"] / D["rate_hz"]  # m between two setpoints


def _start(probe, tmp_path):
    planner = NodeProcess(
        "flexmove_ros.nodes.planner",
        ["-p", "start_at_home:=true", "-p", "home:=[-0.2, 0.0, 0.0]"],
        log_path=tmp_path / "planner.log",
    )
    assert probe.spin_until(lambda: probe.count_publishers("/joint_trajectory") >= 1, 60), planner.log()
    pid = stream_pid(planner)
    probe.spin_for(0.5)
    return planner, pid


def _move(probe):
    req = GetPlan.Request()
    req.goal.pose.position.x = 0.2
    resp = probe.call(GetPlan, "plan_move", req, timeout=30)
    assert resp.plan.poses
    st = resp.plan.poses[0].header.stamp
    return path_setpoints(resp.plan, 1500.0), st.sec * 10**9 + st.nanosec


def test_a_hung_stream_process_is_noticed_at_once_and_stop_says_so(probe, tmp_path):
    planner, stream_pid = _start(probe, tmp_path)
    arrays = []
    sub = probe.create_subscription(DiagnosticArray, "/diagnostics", arrays.append, 50)
    try:
        _, start_ns = _move(probe)
        while time.time_ns() < start_ns + 500_000_000:
            probe.spin_for(0.01)
        os.kill(stream_pid, signal.SIGSTOP)
        stopped = time.monotonic()
        try:
            hung = lambda: (
                latest_status(arrays, lambda n: n == "planner: stream") is not None
                and latest_status(arrays, lambda n: n == "planner: stream").level == DiagnosticStatus.ERROR
            )
            assert probe.spin_until(hung, 5), planner.log()[-1500:]
            noticed = time.monotonic() - stopped
            st = latest_status(arrays, lambda n: n == "planner: stream")
            assert st.message.startswith("hung: ") and "the robot holds there" in st.message, st.message
            print(f"hung stream noticed after {noticed * 1e3:.0f} ms: {st.message}")
            assert noticed < 1.0  # 50 ms by design; the probe's own spin adds to what is measured here
            res = probe.call(Trigger, "stop", Trigger.Request(), timeout=10)
            assert not res.success and "published nothing" in res.message, res.message
        finally:
            os.kill(stream_pid, signal.SIGCONT)

        # once it goes on (the move ends, held or caught up), it is no longer hung
        def ended():
            st = latest_status(arrays, lambda n: n == "planner: stream")
            return values_of(st)["streaming"] == "false" and not st.message.startswith("hung")

        assert probe.spin_until(ended, 20), planner.log()[-1500:]
        probe.spin_for(1.5)  # and stays so
        st = latest_status(arrays, lambda n: n == "planner: stream")
        assert not st.message.startswith("hung"), st.message
        assert values_of(st)["streaming"] == "false", st.message
    finally:
        probe.destroy_subscription(sub)
        planner.stop()


def test_a_planner_killed_mid_move_leaves_the_robot_at_rest(probe, tmp_path):
    planner, stream_pid = _start(probe, tmp_path)
    stream = probe.record_raw(JointTrajectory, "joint_trajectory")
    try:
        planned, start_ns = _move(probe)
        while time.time_ns() < start_ns + 700_000_000:  # mid-move, at speed
            probe.spin_for(0.01)
        os.kill(planner.proc.pid, signal.SIGKILL)
        planner.proc.wait(10)

        def gone():
            try:
                with open(f"/proc/{stream_pid}/stat") as fh:
                    return fh.read().split(")")[-1].split()[0] == "Z"
            except FileNotFoundError:
                return True

        assert wait_for(gone, 10.0), "the stream process outlived its move"
        probe.spin_for(0.5)
        msgs = stream.messages()
        assert len(msgs) < 0.9 * planned  # it stopped early, on a stop of its own
        pos = np.array([list(m.points[0].positions) for m in msgs])
        vel = np.array([list(m.points[0].velocities) for m in msgs])
        assert np.max(np.abs(np.diff(pos, axis=0))) <= STEP_BOUND * 1.001  # smooth: never a jump
        assert np.allclose(vel[-1], 0.0, atol=1e-12)  # the last message is at rest
        assert np.max(np.abs(vel[len(msgs) // 2])) > 0.05  # (it was at speed when the planner died)
    finally:
        planner.stop()
