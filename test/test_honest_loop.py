"""The honest loop: the simulated robot obeys the setpoint stream it is sent, and the monitor reports
what that stream did to the object.

Here the test itself is the stream (its setpoints built with the planner's own core, sent at 1.5 kHz
with absolute deadlines from a thread), so that it can send a doctored one: zero accelerations, every
20th setpoint skipped, 5 % skipped in one block.  The reference for each is the offline model of the
rig (``core.simulation.VirtualRig``: the same servos, kinematics and plant) fed the setpoints at the
times they were really sent.
"""

import math
import threading
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from nav_msgs.srv import GetPlan
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosutil import NodeProcess, wait_planner_sees
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from flexmove_ros.core.planning import plan_sine
from flexmove_ros.core.simulation import RigConfig, VirtualRig
from flexmove_ros.io.move_info import MoveInfo, move_name
from flexmove_ros.nodes import convert

# an object twice as stiff as the paper's: the same mm for the same relative error of k, moves half as long
K_PLAN = 2 * 5.78
K_TRUE = K_PLAN * 1.1  # a plant 10 % stiffer than planned: about 9 mm left by an honest stream
NAMES = ["actuator_x", "actuator_y", "actuator_z"]
LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture(scope="module")
def loop(probe, tmp_path_factory):
    logs = tmp_path_factory.mktemp("honest")
    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer",
        [
            "-p",
            f"sim.natural_frequency:={K_TRUE}",
            "-p",
            "sim.damping_ratio:=0.0",
            "-p",
            "sim.noise_std:=0.001",
            "-p",
            "sim.home:=[-0.205, 0.0, 0.0]",
        ],  # where the first streamed move starts
        log_path=logs / "accel.log",
    )
    monitor = NodeProcess(
        "flexmove_ros.nodes.monitor",
        ["-p", "natural_frequency:=1.0"],  # never the fallback
        log_path=logs / "monitor.log",
    )
    statuses = {}
    probe.create_subscription(
        DiagnosticStatus, "residual_oscillation", lambda s: statuses.__setitem__(s.name, s), LATCHED
    )
    pubs = {
        "planned": probe.create_publisher(
            JointTrajectory,
            "planned_trajectory",
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL),
        ),
        "info": probe.create_publisher(DiagnosticStatus, "planned_move", LATCHED),
        "stream": probe.create_publisher(
            JointTrajectory, "joint_trajectory", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        ),
    }
    assert probe.spin_until(
        lambda: (
            pubs["stream"].get_subscription_count() >= 1
            and pubs["planned"].get_subscription_count() >= 1
            and pubs["info"].get_subscription_count() >= 1
        ),
        30,
    ), accel.log() + monitor.log()
    probe.spin_for(1.0)
    yield probe, pubs, statuses, accel, monitor
    monitor.stop()
    accel.stop()


def _stream(pub, messages, stamps_ns):
    """Publish serialized setpoints at their stamps (absolute deadlines); the times they went out."""
    sent = np.zeros(len(messages), dtype=np.int64)
    for i, (data, due) in enumerate(zip(messages, stamps_ns.tolist())):
        while True:
            left = due - time.time_ns()
            if left <= 0:
                break
            time.sleep(min(left * 1e-9, 0.0005) if left > 300_000 else 0)
        pub.publish(data)
        sent[i] = time.time_ns()
    return sent


def _move(loop, robot, limits, start, goal, keep=None, zero_fields=False):
    """One move streamed by the test; returns (the monitor's status values, the model's residual m)."""
    probe, pubs, statuses, _, _ = loop
    assert probe.set_params("accelerometer", **{"sim.seed": 0})[0].successful  # the object at rest
    traj = plan_sine(robot, limits, start, goal, K_PLAN)
    start_ns = time.time_ns() + 600_000_000  # after the reset in the rig's time, which lags by 0.5 s
    stamps = convert.stamps_ns(start_ns, traj.t, traj.t[0])
    keep = np.ones(traj.t.size, bool) if keep is None else keep
    vel = 0 * traj.joint_velocity if zero_fields else traj.joint_velocity
    acc = 0 * traj.joint_acceleration if zero_fields else traj.joint_acceleration
    msgs = []
    for i in np.flatnonzero(keep):
        m = JointTrajectory(
            joint_names=NAMES,
            points=[
                JointTrajectoryPoint(
                    positions=traj.joint_position[i].tolist(), velocities=vel[i].tolist(), accelerations=acc[i].tolist()
                )
            ],
        )
        m.header.stamp = convert.stamp(int(stamps[i]))
        msgs.append(serialize_message(m))
    pubs["planned"].publish(
        convert.joint_trajectory_message(
            NAMES, start_ns, traj.t, traj.joint_position, traj.joint_velocity, traj.joint_acceleration
        )
    )
    line = np.asarray(goal, float) - np.asarray(start, float)
    info = MoveInfo(
        start_ns=start_ns,
        duration_s=float(traj.t[-1]),
        natural_frequency=K_PLAN,
        damping_ratio=0.0,
        profile="sine",
        periods="2",
        distance_m=float(np.linalg.norm(line)),
        direction=tuple(line / np.linalg.norm(line)),
        peak_acceleration=float(np.max(np.abs(traj.acceleration @ (line / np.linalg.norm(line))))),
        setpoints=int(traj.t.size),
        rate_hz=traj.rate_hz,
    )
    pubs["info"].publish(
        DiagnosticStatus(name=info.name, values=[KeyValue(key=k, value=v) for k, v in info.to_values().items()])
    )
    out = {}
    th = threading.Thread(target=lambda: out.setdefault("sent", _stream(pubs["stream"], msgs, stamps[keep])))
    th.start()
    while th.is_alive():
        probe.spin_for(0.05)
    th.join()
    name = move_name(start_ns)
    assert probe.spin_until(lambda: name in statuses, 30), loop[4].log()[-2000:]
    v = {kv.key: kv.value for kv in statuses[name].values}
    # the model: the rig's own servos, kinematics and plant, fed what was sent, from rest: at the times
    # it was sent (what the rig felt), and at the planned times (what a stream without jitter would do)
    models = []
    for times in (out["sent"], stamps[keep]):
        rig = VirtualRig(robot, RigConfig(natural_frequency=K_TRUE, damping_ratio=0.0))
        rig.samples(np.array([start_ns - 10_000_000]))
        rig.command([start_ns - 5_000_000], [traj.joint_position[0]])  # where the previous move left it
        rig.command(times, traj.joint_position[keep], vel[keep], acc[keep])
        rig.samples(start_ns + np.arange(0, int((traj.t[-1] + 0.5) * 1500)) * 666_667)
        x, xd = rig.plant.state
        models.append(math.hypot(x, xd / K_TRUE))
    return statuses[name], v, models[0], models[1]


def test_the_monitor_reports_what_the_stream_did(loop, robot, limits):
    """This test streams the setpoints itself, from a Python thread at 1.5 kHz: beside a CPU-bound process
    that thread now and then loses a setpoint (the move is then reported invalid, rightly) or its sends
    reach the robot later than it recorded them (the model then misses the block's jump by a few %).
    Every check must hold in one of three rounds; a quiet machine passes the first."""
    failures = []
    for _ in range(3):
        try:
            _the_four_streams(loop, robot, limits)
            return
        except AssertionError as exc:
            failures.append(str(exc)[:400])
            print(f"round failed on this machine's load: {failures[-1]}")
    raise AssertionError("; ".join(failures))


def _the_four_streams(loop, robot, limits):
    a, b = [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0]
    plan = plan_sine(robot, limits, a, b, K_PLAN)
    n = plan.t.size  # setpoints of each move
    closed_mm = plan.profile.residual(K_TRUE) * 1e3  # the paper's closed form, the rig's plant 10 % stiffer
    every = np.ones(n, bool)
    every[19::20] = False
    block = np.ones(n, bool)
    block[n // 2 : n // 2 + n // 20] = False
    results, timely = {}, {}
    for case, (start, goal, keep, zero) in {
        "honest": (a, b, None, False),
        "zero_fields": (b, a, None, True),
        "every_20th": (a, b, every, False),
        "block": (b, a, block, False),
    }.items():
        status, values, model, on_time = _move(loop, robot, limits, start, goal, keep, zero)
        assert values["k_source"] == "planned_move" and float(values["k_planned"]) == pytest.approx(K_PLAN)
        results[case] = (float(values["amplitude_mm"]), model * 1e3, status.message)
        timely[case] = on_time * 1e3
    log = "; ".join(f"{c}: monitor {m:.4g} mm, model {r:.4g} mm" for c, (m, r, _) in results.items())
    honest = results["honest"][0]
    # the plant's mismatch, as the closed form says, for the honest stream on its planned times through
    # the rig's own servos (the rig's model; the test thread's own send times jitter on a loaded machine:
    # once 8.99 mm against 9.08)
    assert timely["honest"] == pytest.approx(closed_mm, rel=0.01), (timely, closed_mm, log)
    for measured, model, _ in results.values():
        assert measured == pytest.approx(model, rel=0.03, abs=0.05), log
    # (a) a position-controlled robot ignores the fields: it answers a stream with zero accelerations as it
    # answers the honest one, each against the model of its own timing (this thread's sends jitter from
    # move to move; with the same times the two are equal to the last digit: test_servo)
    ratio = {case: measured / model for case, (measured, model, _) in results.items()}
    assert ratio["zero_fields"] == pytest.approx(ratio["honest"], rel=0.02), log

    # (b) the residual changes by what the model says.  Every 20th setpoint held a tick longer is a
    # 33 us delay, so the model gives no change but that of this thread's own send jitter (exact
    # times: test_servo); 5 % held in one block is a 0.11 s stall and a jump, which doubles it
    def change(case):
        return results[case][0] - honest, results[case][1] - results["honest"][1]

    measured, model = change("every_20th")
    # the 33 us delays change nothing by themselves (the model on the planned times); what the model of
    # the times really sent adds is this thread's own jitter (large on a busy machine), and the monitor
    # follows that
    assert abs(timely["every_20th"] - timely["honest"]) < 0.02 * timely["honest"], (timely, log)
    assert abs(measured - model) < 0.1, log
    measured, model = change("block")
    assert model > 0.5 * results["honest"][1], log
    assert measured == pytest.approx(model, rel=0.05), log


def test_a_stream_that_reaches_no_one_leaves_the_object_still(loop, tmp_path):
    probe, _, statuses, _accel, monitor = loop
    assert probe.set_params("accelerometer", **{"sim.seed": 0})[0].successful
    planner = NodeProcess(
        "flexmove_ros.nodes.planner",
        [
            "-p",
            "home:=[-0.1, 0.0, 0.0]",
            "-p",
            f"natural_frequency:={K_PLAN}",
            "-r",
            "joint_trajectory:=/nowhere/joint_trajectory",
        ],
        log_path=tmp_path / "planner.log",
    )
    try:
        assert probe.spin_until(lambda: probe.count_publishers("/planned_move") >= 2, 30), planner.log()
        wait_planner_sees(probe, 0)  # it has the robot's joint_states: it plans from where the robot is
        req = GetPlan.Request()
        req.goal.pose.position.x = 0.1
        resp = probe.call(GetPlan, "plan_move", req, timeout=30)
        assert resp.plan.poses, planner.log()
        st = resp.plan.poses[0].header.stamp
        name = move_name(st.sec * 10**9 + st.nanosec)
        assert probe.spin_until(lambda: name in statuses, 30), monitor.log()[-2000:]
        s = statuses[name]
        v = {kv.key: kv.value for kv in s.values}
        # the robot was announced a move of which it got nothing: it counts every setpoint as lost, and
        # the object did not move (the monitor says either, and gives no residual)
        missed = s.message.startswith("invalid: the simulated robot missed")
        assert s.level == DiagnosticStatus.ERROR and (missed or s.message.startswith("no motion")), s.message
        assert v["amplitude_mm"] == "nan"
        if not missed:
            assert float(v["motion_accel"]) < 0.05 * float(v["expected_motion_accel"])
    finally:
        planner.stop()
