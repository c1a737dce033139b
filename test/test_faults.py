"""Faults and hostile input against the live nodes: no node dies, the stream never jumps."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterValue
from rcl_interfaces.srv import SetParameters
from rosutil import Driver, NodeProcess, free_udp_port, wait_planner_sees
from sensor_msgs.msg import JointState
from test_stream_process import stream_pid
from trajectory_msgs.msg import JointTrajectory

from flexmove_ros.core.whereabouts import Whereabouts
from flexmove_ros.io.bags import verify_bag
from flexmove_ros.io.config import default_params, robot_from_params
from flexmove_ros.io.diagnostics import LAST_PLAN, SAMPLES, STREAM, latest
from flexmove_ros.io.move_info import level_of, values_of
from flexmove_ros.tools.client import path_setpoints

D = default_params("planner", ("orthoglide.yaml", "planner.yaml"))
STEP_BOUND = (1 + D["max_skip"]) * D["limits.actuator_max_velocity"] / D["rate_hz"]  # m between two setpoints


def _malformed(name="anything"):
    return SetParameters.Request(parameters=[ParameterMsg(name=name, value=ParameterValue(type=99))])


def _ask(probe, x):
    """The planner's answer to a plan to ``x`` (empty when it refused)."""
    req = GetPlan.Request()
    req.goal.pose.position.x = x
    # a loaded machine may hold the planner's answer back; a wait that is not needed costs nothing
    return probe.call(GetPlan, "plan_move", req, timeout=90)


def _plan(probe, x, planner=None):
    """The plan to ``x`` (an empty one fails, with the tail of ``planner``'s log: the refusal's reason)."""
    resp = _ask(probe, x)
    assert resp.plan.poses, planner.log()[-1500:] if planner is not None else "an empty plan"
    return resp


def _plan_from_the_robot(probe, x, planner):
    """``_plan`` once the planner has fresh joint_states; asked again (3 times at most) when they went
    stale meanwhile and it refused for that (a simulated robot starved on a busy machine publishes
    late): what is judged is where the plan starts, not how fresh a starved robot's news was."""
    stale = "where the robot is is not known"
    for _ in range(3):
        wait_planner_sees(probe, 0, stream=2)  # the simulated robot and this probe; fresh joint_states
        refusals = planner.log().count(stale)
        resp = _ask(probe, x)
        if resp.plan.poses:
            return resp
        probe.spin_until(lambda: planner.log().count(stale) > refusals, 2)
        assert planner.log().count(stale) > refusals, planner.log()[-1500:]  # refused for another reason
    pytest.fail("the planner found the robot's joint_states stale 3 times in a row: " + planner.log()[-1500:])


def test_a_malformed_parameter_request_kills_no_node(probe, tmp_path):
    nodes = {
        "planner": NodeProcess(
            "flexmove_ros.nodes.planner", ["-p", "home:=[-0.1, 0.0, 0.0]"], log_path=tmp_path / "planner.log"
        ),
        "accelerometer": NodeProcess(
            "flexmove_ros.nodes.accelerometer", ["-p", "sim.home:=[-0.1, 0.0, 0.0]"], log_path=tmp_path / "accel.log"
        ),
        "monitor": NodeProcess("flexmove_ros.nodes.monitor", [], log_path=tmp_path / "monitor.log"),
        "recorder": NodeProcess(
            "flexmove_ros.nodes.recorder", ["-p", f"out:={tmp_path / 'bag'}"], log_path=tmp_path / "recorder.log"
        ),
    }
    diags = probe.record(DiagnosticArray, "/diagnostics")
    joints = probe.record_raw(JointState, "joint_states")  # the simulated robot's, where it is
    robot = robot_from_params(D)
    try:
        for name in nodes:
            client = probe.create_client(SetParameters, f"/{name}/set_parameters")
            assert client.wait_for_service(30), nodes[name].log()
            probe.destroy_client(client)
        # the recorder subscribes to a topic when its discovery timer sees it (a move sent before then
        # is recorded only from that point on): the stream's subscribers are the simulated robot and it
        wait_planner_sees(probe, 0, stream=2)
        resp = _plan(probe, 0.1)  # the planner is mid-move while it is sent the request
        for name in nodes:
            res = probe.call(SetParameters, f"/{name}/set_parameters", _malformed("rate_hz"), timeout=10)
            assert len(res.results) == 1 and not res.results[0].successful, name
            assert "not a valid" in res.results[0].reason, res.results[0].reason
        probe.spin_for(1.0)
        assert all(n.alive() for n in nodes.values()), {k: n.log()[-500:] for k, n in nodes.items()}
        end = resp.plan.poses[-1].header.stamp
        while time.time_ns() < end.sec * 10**9 + end.nanosec + 500_000_000:
            probe.spin_for(0.1)
        # the move went on to its end: the stream idle, every setpoint published or skipped by a late tick
        planned = path_setpoints(resp.plan, D["rate_hz"])

        def ended():
            st = latest(diags, STREAM)
            v = values_of(st) if st is not None else {}
            return v.get("streaming") == "false" and int(v.get("published", 0)) > 0

        diags.clear()
        assert probe.spin_until(ended, 10), nodes["planner"].log()[-1500:]
        st = latest(diags, STREAM)
        v = values_of(st)
        if int(v["published"]) + int(v["overruns"]) < planned:
            # a machine loaded far enough stalls the stream beyond max_stall: the planner ends the move
            # and says so (what test_a_stalled_stream_never_jumps judges); the request is not the cause
            assert "beyond max_stall" in st.message and level_of(st.level) == 2, (st.message, v, planned)
        # still working: a valid parameter and a second move, once the robot's joint_states show it at the
        # first move's goal (the rig follows the stream with a lag, more on a busy machine)
        ok = probe.set_params("planner", rate_hz=1500.0)
        assert ok[0].successful
        goal = np.array([0.1, 0.0, 0.0])

        def at_goal() -> bool:
            return bool(joints) and np.linalg.norm(robot.forward(np.array(list(joints[-1].position))) - goal) < 1e-6

        assert probe.spin_until(at_goal, 10), joints[-1:]
        _plan(probe, -0.1, nodes["planner"])
    finally:
        for n in nodes.values():
            n.stop()
    counts = verify_bag(tmp_path / "bag")  # what the recorder wrote meanwhile reads back whole, with both readers
    assert counts.get("/joint_trajectory", 0) > 1000


# 50 ms: within the messages' look-ahead (110 ms), the robot followed the plan (OK); 0.2 s: beyond it,
# held and caught up (WARN); 0.5 s: beyond max_stall, the move ended held (ERROR)
@pytest.mark.parametrize("stall_s,level", [(0.05, 0), (0.2, 1), (0.5, 2)])
def test_a_stalled_stream_never_jumps(probe, tmp_path, stall_s, level):
    planner = NodeProcess(
        "flexmove_ros.nodes.planner",
        ["-p", "home:=[-0.205, 0.0, 0.0]", "-p", "start_at_home:=true"],
        log_path=tmp_path / "planner.log",
    )
    diags = []
    sub = probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 50)
    try:
        stream = probe.record_raw(JointTrajectory, "joint_trajectory")
        assert probe.spin_until(lambda: probe.count_publishers("/joint_trajectory") >= 1, 60), planner.log()
        probe.spin_for(1.0)
        pid = stream_pid(planner)
        resp = _plan(probe, 0.205)
        planned = path_setpoints(resp.plan, D["rate_hz"])
        st = resp.plan.poses[0].header.stamp
        while time.time_ns() < st.sec * 10**9 + st.nanosec + 800_000_000:  # mid-move, at speed
            probe.spin_for(0.02)
        os.kill(pid, signal.SIGSTOP)
        time.sleep(stall_s)
        os.kill(pid, signal.SIGCONT)

        def ended():  # the stream's status after the move: idle, and what the stall did
            status = latest(diags, STREAM)
            return (
                status is not None
                and status.message.startswith("idle")
                and values_of(status).get("published") not in (None, "", "0")
            )

        assert probe.spin_until(ended, 20), planner.log()
        probe.spin_for(0.3)  # the tap drains the last messages
        status = latest(diags, STREAM)
        values = values_of(status)
        msgs = stream.messages()
        pos = np.array([list(m.points[0].positions) for m in msgs])
        steps = np.max(np.abs(np.diff(pos, axis=0)), axis=1)
        assert steps.max() <= STEP_BOUND * 1.001, (steps.max(), STEP_BOUND, status.message)
        # accounted for: every setpoint published but for a few skipped by late ticks, or (beyond
        # max_stall) the move ended where it was, held
        assert level_of(status.level) == level, status.message
        # a stall within the look-ahead leaves the stream OK and says nothing of the move but its numbers
        assert ("the stream stalled" in status.message) == (level > 0), values
        assert level > 0 or int(values["stalls"]) >= 1, values  # counted, though ridden through
        # as far behind as the process was stopped (the catch-up's short runs of overruns are one lag)
        assert float(values["longest_lag_ms"]) >= 0.9 * stall_s * 1e3, values
        published, overruns = int(values["published"]), int(values["overruns"])
        assert published == len(msgs), (published, len(msgs))  # every one published was received
        if level <= 1:
            # every setpoint was published or, skipped by a late tick (at most max_skip at once), counted
            assert planned - published <= overruns and ("caught up" in status.message) == (level == 1), (
                planned,
                published,
                overruns,
                status.message,
            )
            assert np.allclose(pos[-1], msgs[-1].points[0].positions) and np.allclose(
                list(msgs[-1].points[0].velocities), 0.0
            )
        else:
            assert "the move ended at setpoint" in status.message and len(msgs) < planned - 300
            assert np.allclose(list(msgs[-1].points[0].velocities), 0.0)  # held
            assert np.allclose(pos[-1], pos[-2])  # where the robot was holding
    finally:
        probe.destroy_subscription(sub)
        planner.stop()


def test_settings_that_cannot_work_are_refused_with_the_reason(probe, tmp_path):
    planner = NodeProcess(
        "flexmove_ros.nodes.planner",
        ["-p", "home:=[-0.1, 0.0, 0.0]", "-p", "start_at_home:=true"],
        log_path=tmp_path / "planner.log",
    )
    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer", ["-p", "source:=udp", "-p", "udp.port:=0"], log_path=tmp_path / "accel.log"
    )
    bad_start = NodeProcess(
        "flexmove_ros.nodes.accelerometer",
        ["-p", "source:=udp", "-p", "udp.port:=0", "-p", "udp.allowed_sender:=not an address"],
        log_path=tmp_path / "bad.log",
    )
    try:
        assert probe.spin_until(lambda: "planner ready" in planner.log(), 60), planner.log()
        refused = {
            "robot.leg_length": 1e-6,  # no leg reaches the robot where it is
            "robot.workspace_min": [0.0, -0.25, -0.25],  # a box that leaves the robot (x = -0.1) outside
            "rate_hz": 20000.0,  # beyond what a stream can hold
            "natural_frequency": 1e-3,
            "periods": 1e4,
        }
        for name, value in refused.items():
            (res,) = probe.set_params("planner", **{name: value})
            assert not res.successful and res.reason, (name, res)
        (res,) = probe.set_params("planner", **{"robot.leg_length": 1e-6})
        assert "current position" in res.reason or "leg" in res.reason, res.reason
        # a move longer than max_duration is refused before anything streams
        assert probe.set_params("planner", natural_frequency=0.2)[0].successful  # n = 2: 63 s
        req = GetPlan.Request()
        req.goal.pose.position.x = 0.1
        resp = probe.call(GetPlan, "plan_move", req, timeout=30)
        assert not resp.plan.poses
        assert probe.spin_until(lambda: "max_duration" in planner.log(), 5), planner.log()[-800:]
        # and a move too short to be one (1e-12 m streamed 3263 setpoints once)
        req.goal.pose.position.x = -0.1 + 1e-12
        assert not probe.call(GetPlan, "plan_move", req, timeout=30).plan.poses
        assert probe.spin_until(lambda: "zero-length move" in planner.log(), 5), planner.log()[-800:]
        # the accelerometer: an allowed sender must be an address, at set time and at start-up
        assert probe.spin_until(lambda: "accelerometer ready" in accel.log(), 60), accel.log()
        (res,) = probe.set_params("accelerometer", **{"udp.allowed_sender": "not an address"})
        assert not res.successful and "IP address" in res.reason
        assert probe.set_params("accelerometer", **{"udp.allowed_sender": "127.0.0.1"})[0].successful
        bad_start.proc.wait(60)
        assert bad_start.proc.returncode == 1 and "IP address" in bad_start.log()
    finally:
        for n in (planner, accel, bad_start):
            n.stop()


def test_no_datagram_silences_the_accelerometer_and_a_restarted_sender_is_heard(probe, tmp_path):
    import socket
    import struct

    from diagnostic_msgs.msg import DiagnosticArray as Arr
    from sensor_msgs.msg import Imu

    from flexmove_ros.io import fa101

    port = free_udp_port()
    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer",
        ["-p", "source:=udp", "-p", f"udp.port:={port}", "-p", "diagnostics_period:=0.2"],
        log_path=tmp_path / "accel.log",
    )
    box, diags = [], []
    sub = probe.create_subscription(Imu, "accel", box.append, 5000)
    dsub = probe.create_subscription(Arr, "/diagnostics", diags.append, 50)
    try:
        assert probe.spin_until(lambda: latest(diags, SAMPLES), 30), accel.log()
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        dest = ("127.0.0.1", port)
        period, t0 = 666_667, time.time_ns()
        # a session of 1000 datagrams, the header's time at its extremes, then the sender restarts at 0
        for seq in range(1000):
            sock.sendto(fa101.encode(seq, t0 + seq * period, period, [0.01]), dest)
        for t_first in (3 * 10**18, 2**63 - 1, 2**64 - 1):
            sock.sendto(
                struct.pack("<4sBBHIQI", fa101.MAGIC, 1, 0, 1, 1000, t_first, period) + struct.pack("<f", 0.5), dest
            )
        for seq in range(100):
            sock.sendto(fa101.encode(seq, t0 + (2000 + seq) * period, period, [0.02]), dest)
        sock.close()
        assert probe.spin_until(lambda: len(box) >= 1100, 10), (len(box), accel.log()[-800:])
        probe.spin_for(0.5)
        st = latest(diags, SAMPLES)
        v = values_of(st)
        assert v["malformed.time"] == "3" and v["sender_restarts"] == "1" and v["loop_failures"] == "0", v
        assert accel.alive()
    finally:
        probe.destroy_subscription(sub)
        probe.destroy_subscription(dsub)
        accel.stop()


def test_a_source_loop_that_fails_is_restarted_and_said_so(probe):
    from rclpy.parameter import Parameter

    from flexmove_ros.nodes.accelerometer.node import AccelerometerNode

    node = AccelerometerNode(parameter_overrides=[Parameter("source", value="udp"), Parameter("udp.port", value=0)])
    try:
        calls = []

        def flaky():
            calls.append(1)
            if len(calls) < 3:
                raise struct_error("unpack requires a buffer of 24 bytes")

        node._supervised(flaky)  # fails twice, restarted each time, then ends
        assert len(calls) == 3
        c = node._counters
        assert c.loop_failures == 2 and "unpack requires" in c.last_failure
        got = []
        node._diag_pub.publish = got.append  # what the next diagnostics say
        node._publish_diagnostics()
        (status,) = got[0].status
        assert (
            status.level in (2, b"\x02") and "failed 2 times" in status.message and "unpack requires" in status.message
        )
    finally:
        node.close()
        node.destroy_node()


class struct_error(Exception):
    pass


def _burst(service, kind, calls=100, processes=4):
    """``calls`` concurrent calls of ``service`` from ``processes`` client processes at once: each
    call's outcome."""
    helper = os.path.join(os.path.dirname(__file__), "burst_client.py")
    procs = [
        subprocess.Popen(
            [sys.executable, helper, service, kind, str(calls // processes)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(processes)
    ]
    try:
        for p in procs:  # every client has found the service: then all call at once
            assert p.stdout.readline().strip() == "ready", p.communicate(timeout=60)[0]
        at = time.time() + 0.3
        outs = [p.communicate(f"{at}\n", timeout=60)[0] for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    results = []
    for out in outs:
        got = json.loads(out.strip().splitlines()[-1])
        assert isinstance(got, list), got
        results += got
    return results


def test_a_burst_of_requests_is_answered_in_full(probe, tmp_path):
    # n = 12: a 13 s move, still streaming when the burst of stops comes
    planner = NodeProcess(
        "flexmove_ros.nodes.planner",
        [
            "-p",
            "home:=[-0.1, 0.0, 0.0]",
            "-p",
            "periods:=40.0",
            "-p",
            "max_stall:=5.0",
        ],  # a loaded machine does not end it, nor the move (44 s) before the stops' burst reaches it
        log_path=tmp_path / "planner.log",
    )
    driver = Driver(robot_from_params(D), [-0.1, 0.0, 0.0])  # the robot's joint_states
    diags = probe.record(DiagnosticArray, "/diagnostics")
    try:
        wait_planner_sees(probe, 0)  # it has the driver's joint_states
        # 100 plan_move at once: every one answered within 5 s, exactly one move accepted (it streams),
        # the others refused as busy, without planning
        plans = _burst("/plan_move", "plan")
        assert len(plans) == 100 and all(r["answered"] for r in plans), (
            sum(r["answered"] for r in plans),
            planner.log()[-1500:],
        )
        assert sum(r["success"] for r in plans) == 1, planner.log()[-1500:]

        def refusals():  # the planner's own count, in its last-plan diagnostics
            st = latest(diags, LAST_PLAN)
            v = values_of(st) if st else {}
            return v.get("refused"), v.get("refused_busy")

        assert probe.spin_until(lambda: refusals() == ("99", "99"), 10), refusals()
        # 100 stop while that move streams: every one answered; the first that reaches it stops the move
        stops = _burst("/stop", "trigger")
        assert all(r["answered"] for r in stops), sum(r["answered"] for r in stops)
        assert any(r["success"] and r["message"].startswith("stopping") for r in stops), stops[:3]
        assert probe.spin_until(lambda: "move 1 done" in planner.log(), 20), planner.log()[-1500:]
        # 100 execute of one waiting plan: every one answered, exactly one starts it
        assert probe.set_params("planner", auto_execute=False, periods=2.0)[0].successful
        _plan(probe, -0.1)
        runs = _burst("/execute", "trigger")
        assert all(r["answered"] for r in runs), sum(r["answered"] for r in runs)
        assert sum(r["success"] for r in runs) == 1, [r["message"] for r in runs if r["success"]]
        assert probe.spin_until(lambda: "move 2 done" in planner.log(), 20), planner.log()[-1500:]
        print(
            "round trips (s): plan_move max",
            max(r["s"] for r in plans),
            "stop max",
            max(r["s"] for r in stops),
            "execute max",
            max(r["s"] for r in runs),
        )
    finally:
        driver.close()
        planner.stop()
    assert planner.proc.returncode == 0, planner.log()[-1500:]


def _first_pose(resp):
    p = resp.plan.poses[0].pose.position
    return np.array([p.x, p.y, p.z])


def test_the_planner_plans_from_where_the_robot_is(probe, tmp_path):
    """The simulated robot publishes joint_states and the planner plans from them: a planner started
    with a wrong home, or restarted after a move, streams from where the robot is; without fresh
    joint_states it plans only from request.start (or from home right after start-up if told so)."""
    robot = robot_from_params(D)
    rig_home = [0.05, 0.02, 0.0]
    # the planner's home is not where the robot is; its k is not the rig's (where the moves start is all this
    # test judges, and a stiffer k makes them short)
    args = ["-p", "home:=[-0.1, 0.0, 0.0]", "-p", "periods:=2.0", "-p", "natural_frequency:=20.0"]
    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer", ["-p", f"sim.home:={rig_home}"], log_path=tmp_path / "accel.log"
    )
    planner = NodeProcess("flexmove_ros.nodes.planner", args, log_path=tmp_path / "planner.log")
    stream = probe.record_raw(JointTrajectory, "joint_trajectory")
    joints = probe.record_raw(JointState, "joint_states")  # the simulated robot's, where it is
    try:
        assert probe.spin_until(lambda: "planner ready" in planner.log(), 60), planner.log()
        resp = _plan_from_the_robot(probe, 0.15, planner)
        assert np.allclose(_first_pose(resp), rig_home, atol=1e-9), _first_pose(resp)
        assert probe.spin_until(lambda: "move 1 done" in planner.log(), 20), planner.log()[-1500:]
        # the probe's tap may still be draining the move: until its last setpoint is at the goal
        goal, back = np.array([0.15, 0.0, 0.0]), np.array([-0.05, 0.0, 0.0])

        def at(positions, point) -> bool:
            """The actuator ``positions`` put the platform at ``point`` (within 1 um)."""
            return np.linalg.norm(robot.forward(np.array(list(positions))) - point) < 1e-6

        assert probe.spin_until(lambda: at(stream[-1].points[0].positions, goal), 10), stream[-1].points[0]
        before = np.array(list(stream[-1].points[0].positions))
        # a restarted planner (its home still wrong) goes on from where the robot is
        planner.stop()
        planner = NodeProcess("flexmove_ros.nodes.planner", args, log_path=tmp_path / "planner2.log")
        assert probe.spin_until(lambda: "planner ready" in planner.log(), 60), planner.log()
        count = len(stream)
        resp = _plan_from_the_robot(probe, back[0], planner)
        assert probe.spin_until(lambda: len(stream) > count + 10, 10)
        first = np.array(list(stream[count].points[0].positions))
        gap = float(np.linalg.norm(robot.forward(first) - robot.forward(before)))
        assert gap <= D["start_tolerance"], gap  # (from home it would be 0.15 m)
        assert probe.spin_until(lambda: "move 1 done" in planner.log(), 20), planner.log()[-1500:]
        # the robot is stopped only once its joint_states show it where the move ended: the rig follows the
        # stream with a lag (more on a busy machine), and a last joint_states short of the end would not
        # agree with request.start below
        # (against the goal itself: the probe's tap may still be draining the stream)
        assert probe.spin_until(lambda: bool(joints) and at(joints[-1].position, back), 10), joints[-1:]
        # no fresh joint_states: refused with the reason, unless request.start says where the robot is
        # (joint_states taken at rest where the last move ended count for Whereabouts.rest_timeout)
        accel.stop()
        probe.spin_for(Whereabouts.rest_timeout + 0.3)
        count = len(stream)
        with pytest.raises(AssertionError, match="where the robot is is not known"):  # the planner's reason
            probe.client.plan_move([0.1, 0.0, 0.0], "a move without joint_states", retries=0)
        req = GetPlan.Request()
        req.goal.pose.position.x = 0.1
        req.start.header.frame_id = "world"
        req.start.pose.position.x = back[0]
        resp = probe.call(GetPlan, "plan_move", req, timeout=30)
        assert resp.plan.poses, planner.log()[-2000:]
        assert np.allclose(_first_pose(resp), back)
    finally:
        planner.stop()
        accel.stop()
    # start_at_home: the first move (and only it) may start from home without joint_states
    planner = NodeProcess(
        "flexmove_ros.nodes.planner",
        [*args, "-p", "start_at_home:=true", "-p", "periods:=0.0"],
        log_path=tmp_path / "planner3.log",
    )
    try:
        assert probe.spin_until(lambda: "planner ready" in planner.log(), 60), planner.log()
        resp = _plan(probe, 0.0)
        assert np.allclose(_first_pose(resp), [-0.1, 0.0, 0.0])
        assert probe.spin_until(lambda: "move 1 done" in planner.log(), 20), planner.log()[-1500:]
        with pytest.raises(AssertionError, match="where the robot is is not known"):  # the second move
            probe.client.plan_move([0.1, 0.0, 0.0], "a second move without joint_states", retries=0)
    finally:
        planner.stop()
