"""One stream per robot: a planner refuses to stream, or stops its move, while another node publishes
on its stream topic; the simulated robot refuses interleaved streams and follows neither."""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.srv import GetPlan
from rosutil import NodeProcess, latest_status
from trajectory_msgs.msg import JointTrajectory

from flexmove_ros.io.config import default_params, robot_from_params
from flexmove_ros.io.diagnostics import SAMPLES, latest
from flexmove_ros.io.move_info import values_of
from flexmove_ros.io.trajectory_cdr import SetpointWire
from flexmove_ros.nodes import qos
from flexmove_ros.tools.client import path_setpoints

pytestmark = pytest.mark.timeout(240)
HOME = [-0.2, 0.0, 0.0]
JOINTS = ["actuator_x", "actuator_y", "actuator_z"]


def _request(x):
    req = GetPlan.Request()
    req.goal.pose.position.x = x
    return req


def _planner(tmp_path, name="planner"):
    return NodeProcess(
        "flexmove_ros.nodes.planner",
        ["-r", f"__node:={name}", "-p", "start_at_home:=true", "-p", f"home:={HOME}"],
        log_path=tmp_path / f"{name}.log",
    )


def _counts(values):
    return {k: v for k, v in values.items() if k.startswith("setpoints_") or k in ("actuator_positions", "lag_s")}


def _diags(probe):
    arrays = []
    sub = probe.create_subscription(DiagnosticArray, "/diagnostics", arrays.append, 50)
    return arrays, sub


def test_two_planners_on_one_robot_both_refuse_naming_the_other(probe, tmp_path):
    a, b = _planner(tmp_path, "planner"), _planner(tmp_path, "planner_b")
    stream = probe.record_raw(JointTrajectory, "joint_trajectory")
    arrays, sub = _diags(probe)
    try:
        assert probe.spin_until(lambda: probe.count_publishers("/joint_trajectory") >= 2, 60), (a.log(), b.log())
        refused = lambda name: latest_status(arrays, lambda n: n == f"{name}: last plan")
        named = lambda: [
            refused(n)
            for n in ("planner", "planner_b")
            if refused(n) is not None
            and ("/planner_b_stream" if n == "planner" else "/planner_stream") in refused(n).message
        ]
        for _ in range(5):  # the graph names a publisher's node a little after it lists the publisher
            probe.spin_for(0.5)
            resp = probe.call(GetPlan, "plan_move", _request(0.1), timeout=30)
            assert len(resp.plan.poses) == 0
            if probe.spin_until(named, 3):
                break
        st = named()[0]
        assert "one stream per robot" in st.message and st.level == DiagnosticStatus.WARN, st.message
        probe.spin_for(0.5)
        assert len(stream) == 0  # nothing moved
    finally:
        probe.destroy_subscription(sub)
        a.stop()
        b.stop()


def test_a_publisher_appearing_on_the_stream_topic_stops_the_move(probe, tmp_path):
    planner = _planner(tmp_path)
    stream = probe.record_raw(JointTrajectory, "joint_trajectory")
    arrays, sub = _diags(probe)
    intruder = None
    try:
        assert probe.spin_until(lambda: probe.count_publishers("/joint_trajectory") >= 1, 60), planner.log()
        probe.spin_for(0.5)
        resp = probe.call(GetPlan, "plan_move", _request(0.2), timeout=30)
        planned = path_setpoints(resp.plan, 1500.0)
        assert planned > 3000
        probe.spin_for(0.6)
        intruder = probe.create_publisher(JointTrajectory, "/joint_trajectory", qos.KHZ)
        ended = lambda: (
            latest_status(arrays, lambda n: n == "planner: stream") is not None
            and values_of(latest_status(arrays, lambda n: n == "planner: stream")).get("streaming") == "false"
            and "one stream per robot" in latest_status(arrays, lambda n: n == "planner: stream").message
        )
        assert probe.spin_until(ended, 10), planner.log()[-1500:]
        st = latest_status(arrays, lambda n: n == "planner: stream")
        # named, or by its endpoint when the graph has not told the node's name yet
        assert st.level == DiagnosticStatus.ERROR and (
            "/probe" in st.message or "not yet named (endpoint" in st.message
        ), st.message
        # brought to rest, not frozen at speed (the stop's last messages may still be on their way to
        # this probe's tap when the planner says idle)
        at_rest = lambda: np.allclose(list(stream[-1].points[0].velocities), 0.0, atol=1e-12)
        assert probe.spin_until(at_rest, 5), list(stream[-1].points[0].velocities)
        assert len(stream.messages()) < 0.8 * planned  # stopped well before its end
        # and while the intruder is there, nothing more is planned
        assert len(probe.call(GetPlan, "plan_move", _request(-0.1), timeout=30).plan.poses) == 0
    finally:
        if intruder is not None:
            probe.destroy_publisher(intruder)
        probe.destroy_subscription(sub)
        planner.stop()


def test_the_simulated_robot_follows_neither_of_two_interleaved_streams(probe, tmp_path):
    rig = NodeProcess("flexmove_ros.nodes.accelerometer", ["-p", f"sim.home:={HOME}"], log_path=tmp_path / "rig.log")
    arrays, sub = _diags(probe)
    pubs = [probe.create_publisher(JointTrajectory, "/joint_trajectory", qos.KHZ) for _ in range(2)]
    try:
        # this module's probe taps the stream already: the rig's own servo subscription is what is awaited
        assert probe.spin_until(lambda: probe.matched("/joint_trajectory", "accelerometer_servo", pubs), 60), rig.log()
        probe.spin_for(1.0)  # matched both ways
        robot = robot_from_params(default_params("planner"))
        home = robot.inverse(np.array(HOME))
        wire, zero = SetpointWire(JOINTS, 1500.0), np.zeros((1, 3))
        t0 = time.time_ns()
        for i in range(1500):  # two streams, 5 mm apart, stamped 0.2 ms apart, interleaved, for 2 s
            for k, pub in enumerate(pubs):
                target = home + np.array([0.005 * (k + 1), 0.0, 0.0])
                pub.publish(wire.encode(t0 + i * 666_667 + k * 200_000, target[None, :], zero, zero))
            time.sleep(0.0013)
        rig_status = lambda: latest(arrays, SAMPLES)
        # a busy machine may hold the rig's loop back for seconds: what it counts is the point, not when
        assert probe.spin_until(
            lambda: rig_status() is not None and int(values_of(rig_status()).get("setpoints_interleaved", 0)) > 100, 45
        ), (len(arrays), rig_status() and _counts(values_of(rig_status())), rig.log()[-1000:])
        st = rig_status()
        assert st.level == DiagnosticStatus.ERROR and "two streams" in st.message, st.message
        actual = np.array([float(x) for x in values_of(st)["actuator_positions"].split()])
        assert np.allclose(actual, home, atol=1e-4), (actual, home)  # it held where it was
    finally:
        for pub in pubs:
            probe.destroy_publisher(pub)
        probe.destroy_subscription(sub)
        rig.stop()
