"""The planner node over real DDS: plan_move, the stream, refusals, stop, execute, parameters."""

import math
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.srv import GetPlan
from rosutil import LATCHED, Driver, NodeProcess, Probe, isolate, latest_status
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from flexmove_ros.core.planning import path_samples, plan_sine
from flexmove_ros.io.config import default_params, limits_from_params, robot_from_params
from flexmove_ros.io.diagnostics import LAST_PLAN, STREAM
from flexmove_ros.io.move_info import values_of
from flexmove_ros.tools.client import path_setpoints

pytestmark = pytest.mark.timeout(300)

HOME = [-0.205, 0.0, 0.0]
GOAL = [0.205, 0.0, 0.0]
RATE = 1500.0


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    isolate()
    rclpy.init()
    log = tmp_path_factory.mktemp("planner") / "planner.log"
    planner = NodeProcess(
        "flexmove_ros.nodes.planner", ["-p", f"home:={HOME}", "-p", "realtime_priority:=10"], log_path=log
    )
    probe = Probe()
    driver = Driver(robot_from_params(default_params("planner")), HOME)  # the robot's joint_states
    stream = probe.record_raw(JointTrajectory, "joint_trajectory")
    planned = probe.record(JointTrajectory, "planned_trajectory", LATCHED)
    diags = probe.record(DiagnosticArray, "/diagnostics")
    client = probe.create_client(GetPlan, "plan_move")
    assert client.wait_for_service(30), planner.log()
    probe.spin_for(0.5)  # let the subscriptions match
    assert probe.spin_until(
        lambda: (
            stream_status({"diags": diags}) is not None
            and {kv.key: kv.value for kv in stream_status({"diags": diags}).values}.get("joint_states_fresh") == "true"
        ),
        30,
    )
    yield {"probe": probe, "stream": stream, "planned": planned, "diags": diags, "planner": planner}
    driver.close()
    probe.destroy_node()
    rclpy.shutdown()
    planner.stop()
    assert planner.proc.returncode == 0, planner.log()[-3000:]


def request(goal, start=None, frame="world"):
    req = GetPlan.Request()
    req.goal.header.frame_id = frame
    req.goal.pose.position.x, req.goal.pose.position.y, req.goal.pose.position.z = map(float, goal)
    if start is not None:
        req.start.header.frame_id = frame
        req.start.pose.position.x, req.start.pose.position.y, req.start.pose.position.z = map(float, start)
    return req


def wait_idle(ros, timeout=20.0):
    """Until the last plan's move has streamed its final setpoint and the planner says idle."""
    probe = ros["probe"]

    def idle():
        st = stream_status(ros)
        return st is not None and st.message.startswith("idle")

    ros["diags"].clear()
    assert probe.spin_until(idle, timeout)


def stream_status(ros):
    return latest_status(ros["diags"], STREAM)


def last_plan_status(ros):
    return latest_status(ros["diags"], LAST_PLAN)


def stream_stats(ros):
    """The planner's own count of the last move: setpoints published, ticks overrun."""
    st = stream_status(ros)
    if st is None:
        raise AssertionError("no stream diagnostics")
    values = {kv.key: kv.value for kv in st.values}
    return {key: int(values[key]) for key in ("published", "overruns")}


def stamps(msgs):
    return np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs], dtype=np.int64)


def assert_a_trajectory_controller_would_take(traj, asked_ns):
    """The checks ros2_control's joint_trajectory_controller applies to an incoming trajectory."""
    names = list(traj.joint_names)
    assert names and len(set(names)) == len(names), names  # joint names present and unique
    for p in traj.points:  # one position (velocity, acceleration) per joint, no effort
        assert len(p.positions) == len(names) and len(p.velocities) == len(names)
        assert len(p.accelerations) == len(names) and len(p.effort) == 0
    t = np.array([p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in traj.points])
    assert t[0] >= 0 and np.all(np.diff(t) > 0)  # time_from_start strictly increasing
    last = traj.points[-1]
    assert list(last.velocities) == [0.0] * len(names) and list(last.accelerations) == [0.0] * len(names)
    # its start is not in the past: the planner stamps it start_delay (50 ms) after the request
    assert stamps([traj])[0] >= asked_ns + 40_000_000


def test_01_paper_move_streams_the_planned_setpoints(ros):
    probe, stream, planned = ros["probe"], ros["stream"], ros["planned"]
    stream.clear()
    planned.clear()
    asked_ns = time.time_ns()
    resp = probe.call(GetPlan, "plan_move", request(GOAL, start=HOME))
    params = default_params("planner")
    robot, limits = robot_from_params(params), limits_from_params(params)
    expected = plan_sine(robot, limits, HOME, GOAL, 5.78, 0.0, RATE)
    n = expected.t.size
    assert n == math.ceil(expected.profile.duration * RATE) + 1
    poses = resp.plan.poses
    # the path: setpoints at path_rate_hz (100 Hz), the first and the exact end point
    keep = path_samples(n, RATE, 100.0)
    assert len(poses) == keep.size == math.ceil(expected.profile.duration * 100.0) + 1
    assert path_setpoints(resp.plan, RATE) == n
    got = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in poses])
    assert np.allclose(got, expected.position[keep], atol=1e-12)
    assert np.array_equal(got[-1], GOAL)
    pose_ns = stamps(poses)
    assert np.all(np.diff(pose_ns) > 0)
    assert abs((pose_ns[-1] - pose_ns[0]) * 1e-9 - (n - 1) / RATE) < 1e-6
    assert np.allclose((pose_ns[:-1] - pose_ns[0]) * 1e-9, np.arange(len(poses) - 1) * 0.01, atol=0.5 / RATE)

    # a second request while the move streams is refused, not queued
    busy = probe.call(GetPlan, "plan_move", request([0.0, 0.0, 0.0]))
    assert len(busy.plan.poses) == 0

    assert probe.spin_until(lambda: planned, 10)
    whole = planned[-1]
    assert len(whole.points) == n
    assert_a_trajectory_controller_would_take(whole, asked_ns)
    pos = np.array([list(p.positions) for p in whole.points])
    assert np.allclose(pos, robot.inverse(expected.position), atol=1e-12)
    assert stamps([whole])[0] == pose_ns[0]

    wait_idle(ros)
    stats = stream_stats(ros)
    msgs = list(stream)
    # every tick of the move is either published or, when the loop woke after its successor was
    # due, counted as an overrun (a late tick skips to the current setpoint); how often that
    # happens, and whether a subscriber starved by a loaded machine misses any, is measured by
    # flexmove bench stream rather than asserted here
    print("stream:", stats, "received", len(msgs))
    assert stats["published"] + stats["overruns"] == n
    assert 0 < len(msgs) <= stats["published"]
    ns = stamps(msgs)
    assert np.all(np.diff(ns) > 0)
    ticks = (ns - pose_ns[0]) * RATE / 1e9
    assert np.allclose(ticks, np.round(ticks), atol=1e-3) and round(ticks[-1]) == n - 1
    # each message: its tick's setpoint, the next lookahead_points of the move, then
    # lookahead_tail_points more lookahead_tail_step ticks apart, and the move's last once they reach
    # it; setpoint k ticks on at time_from_start k / rate_hz
    defaults = default_params("planner", ("orthoglide.yaml", "planner.yaml"))
    look, tail, step = (int(defaults[k]) for k in ("lookahead_points", "lookahead_tail_points", "lookahead_tail_step"))
    assert look > 0 and tail > 0 and step > 1
    for m, i in zip(msgs, np.round(ticks).astype(int)):
        want = list(range(i, min(i + look + 1, n)))
        if want[-1] < n - 1:
            want += [j for j in range(i + look + step, i + look + tail * step + 1, step) if j < n - 1]
            want += [n - 1] if i + look + tail * step >= n - 1 else []
        assert len(m.points) == len(want)
        offsets = [p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in m.points]
        assert offsets == [round((j - i) * 1e9 / RATE) for j in want]
        assert np.array_equal(np.array([list(p.positions) for p in m.points]), pos[want])
        assert np.array_equal(
            np.array([list(p.velocities) for p in m.points]),
            np.array([list(whole.points[j].velocities) for j in want]),
        )
    last = msgs[-1].points[0]
    assert len(msgs[-1].points) == 1
    assert np.array_equal(np.array(last.positions), robot.inverse(np.array(GOAL)))
    assert list(last.velocities) == [0.0, 0.0, 0.0] and list(last.accelerations) == [0.0, 0.0, 0.0]


@pytest.mark.parametrize(
    "req,why",
    [
        (request([float("nan"), 0, 0]), "not finite"),
        (request([0.6, 0, 0]), "workspace"),
        (request([0.25, 0.25, 0.25]), "singularity"),
        (request(GOAL), "zero-length"),
        (request([0.0, 0.1, 0.0], frame="map"), "frame"),
        (request([0.0, 0.1, 0.0], start=[0.1, 0.0, 0.0]), "start"),
    ],
)
def test_02_refusals_give_empty_path_reason_and_no_motion(ros, req, why):
    probe, stream = ros["probe"], ros["stream"]
    stream.clear()
    ros["diags"].clear()
    resp = probe.call(GetPlan, "plan_move", req)
    assert len(resp.plan.poses) == 0
    # a periodic status sent before this refusal may still come first: wait for the one that names it
    assert probe.spin_until(lambda: last_plan_status(ros) is not None and why in last_plan_status(ros).message, 5), (
        last_plan_status(ros)
    )
    status = last_plan_status(ros)
    assert status.message.startswith("refused") and why in status.message
    probe.spin_for(0.3)
    assert stream == []


def test_02b_the_tools_client_asks_again_then_names_the_planners_reason(ros):
    probe, stream = ros["probe"], ros["stream"]
    stream.clear()
    said = []
    refused = lambda: int(values_of(last_plan_status(ros))["refused"])
    before = refused() if last_plan_status(ros) is not None else None
    with pytest.raises(AssertionError, match=r"plan_move refused the far move: .*workspace"):
        probe.client.plan_move([0.6, 0.0, 0.0], "the far move", retries=1, pause_s=0.2, say=said.append)
    assert len(said) == 1 and "workspace" in said[0] and "asking again" in said[0]
    if before is not None:  # the planner counted both requests
        assert probe.spin_until(lambda: refused() >= before + 2, 5)
    probe.spin_for(0.3)
    assert stream == []


def test_03_stop_brings_the_move_smoothly_to_rest(ros):
    probe, stream = ros["probe"], ros["stream"]
    stream.clear()
    resp = probe.call(GetPlan, "plan_move", request(HOME))  # back from GOAL, 2.17 s
    n_planned = path_setpoints(resp.plan, RATE)
    assert n_planned > 3000
    probe.spin_for(0.7)
    res = probe.call(Trigger, "stop", Trigger.Request())
    assert res.success, res.message
    wait_idle(ros)
    probe.spin_for(0.3)  # the stream's last messages may still be on their way to the probe's tap when it says idle
    msgs = list(stream)
    assert len(msgs) < 0.7 * n_planned
    acc = np.array([list(m.points[0].accelerations) for m in msgs])
    vel = np.array([list(m.points[0].velocities) for m in msgs])
    assert np.allclose(vel[-1], 0.0, atol=1e-12) and np.allclose(acc[-1], 0.0, atol=1e-12)
    limits = limits_from_params(default_params("planner"))
    assert np.max(np.abs(acc)) <= limits.actuator_max_acceleration
    assert np.max(np.abs(vel)) <= limits.actuator_max_velocity
    # jerk-limited: no jump in acceleration between setpoints beyond the Cartesian jerk (x path gain);
    # the setpoints' own stamps give the time between them (a late tick may have skipped some)
    dt = np.diff(stamps(msgs)) * 1e-9
    assert np.max(np.abs(np.diff(acc, axis=0)) / dt[:, None]) < 2.0 * limits.max_jerk
    # and a second stop has nothing to stop
    again = probe.call(Trigger, "stop", Trigger.Request())
    assert not again.success and "nothing" in again.message


def test_04_parameters_refused_or_used_by_the_next_plan(ros):
    probe = ros["probe"]
    for name, value in [
        ("natural_frequency", -1.0),
        ("rate_hz", 0.0),
        ("limits.max_velocity", 0.0),
        ("profile", "bogus"),
        ("periods", 1.5),
        ("lookahead_points", 0),  # the tail's points need a dense one: its spacing is the drive's tick
    ]:
        (result,) = probe.set_params("planner", **{name: value})
        assert not result.successful and result.reason, name
    assert probe.get_param("planner", "natural_frequency") == 5.78
    (ok,) = probe.set_params("planner", natural_frequency=2.89)
    assert ok.successful
    here = platform_position(ros)
    target = [0.1, 0.0, 0.0] if here[0] < 0.05 else [-0.1, 0.0, 0.0]
    resp = probe.call(GetPlan, "plan_move", request(target))
    assert path_setpoints(resp.plan, RATE) == math.ceil(2 * math.pi * 2 / 2.89 * RATE) + 1
    wait_idle(ros)
    probe.set_params("planner", natural_frequency=5.78)
    # start_tolerance as set now: a start 0.5 mm from the measured position is refused at 0.1 mm
    here = platform_position(ros)
    assert probe.set_params("planner", start_tolerance=1e-4, auto_execute=False)[0].successful
    try:
        off = probe.call(GetPlan, "plan_move", request([0.0, 0.05, 0.0], start=here + [5e-4, 0.0, 0.0]))
        assert len(off.plan.poses) == 0
        refused = lambda: (st := last_plan_status(ros)) is not None and "start_tolerance 0.0001" in st.message
        assert probe.spin_until(refused, 5)
    finally:
        assert probe.set_params("planner", start_tolerance=1e-3, auto_execute=True)[0].successful


def platform_position(ros):
    """Where the last streamed setpoint left the platform (forward kinematics of the actuators)."""
    robot = robot_from_params(default_params("planner"))
    return robot.forward(np.array(list(ros["stream"][-1].points[0].positions)))


def test_05_execute_waits_for_the_call_and_rigid_is_faster(ros):
    probe = ros["probe"]
    assert probe.set_params("planner", auto_execute=False, profile="rigid")[0].successful
    here = platform_position(ros)
    target = [here[0], 0.1, 0.0]
    ros["stream"].clear()
    resp = probe.call(GetPlan, "plan_move", request(target))
    n = path_setpoints(resp.plan, RATE)
    assert 0 < n < 0.5 * math.ceil(2 * math.pi * 2 / 5.78 * RATE)
    probe.spin_for(0.3)
    assert ros["stream"] == []
    res = probe.call(Trigger, "execute", Trigger.Request())
    assert res.success, res.message
    wait_idle(ros)
    stats = stream_stats(ros)
    assert stats["published"] + stats["overruns"] == n and 0 < len(ros["stream"]) <= stats["published"]
    again = probe.call(Trigger, "execute", Trigger.Request())
    assert not again.success
    assert probe.set_params("planner", auto_execute=True, profile="sine")[0].successful


def test_06_path_rate_hz_samples_the_path_of_the_same_move(ros):
    """path_rate_hz >= rate_hz gives every setpoint; a lower one a path on its grid, first and last kept."""
    probe = ros["probe"]
    here = platform_position(ros)
    target = [here[0], here[1] + (0.1 if here[1] < 0.05 else -0.1), 0.0]
    assert probe.set_params("planner", auto_execute=False, path_rate_hz=RATE)[0].successful
    try:
        paths = {}
        for path_rate in (RATE, 7.3):
            assert probe.set_params("planner", path_rate_hz=path_rate)[0].successful
            resp = probe.call(GetPlan, "plan_move", request(target))
            paths[path_rate] = (
                np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in resp.plan.poses]),
                stamps(resp.plan.poses),
            )
        full, ns_full = paths[RATE]
        n = full.shape[0]
        assert n > 1000 and np.allclose(np.diff(ns_full) * 1e-9, 1 / RATE, atol=1e-6)
        sampled, ns = paths[7.3]
        keep = path_samples(n, RATE, 7.3)
        assert np.array_equal(sampled, full[keep]) and np.array_equal(sampled[-1], full[-1])
        assert np.array_equal(ns - ns[0], ns_full[keep] - ns_full[0])
        grid = np.arange(ns.size - 1) / 7.3  # each kept setpoint is the one nearest its grid time
        assert np.all(np.abs((ns[:-1] - ns[0]) * 1e-9 - grid) <= 0.5 / RATE + 1e-9)
    finally:
        probe.set_params("planner", auto_execute=True, path_rate_hz=100.0)
