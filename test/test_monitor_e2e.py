"""Planner + simulated accelerometer + monitor over real DDS: the residual reported for every move."""

import math

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.srv import GetPlan
from rosutil import NodeProcess, isolate, loop_probe, wait_planner_sees
from sensor_msgs.msg import Imu

from flexmove_ros.core.planning import plan_rigid
from flexmove_ros.core.profiles import SineProfile
from flexmove_ros.core.residual import residual_vibration
from flexmove_ros.io.config import default_params, limits_from_params, robot_from_params
from flexmove_ros.io.diagnostics import SAMPLES, STREAM, latest

pytestmark = pytest.mark.timeout(400)
K_PLAN = 5.78
ZETA = 0.005
A, B = [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0]


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    isolate()
    rclpy.init()
    logs = tmp_path_factory.mktemp("e2e")
    procs = {
        "planner": NodeProcess(
            "flexmove_ros.nodes.planner",
            ["-p", f"home:={A}", "-p", f"natural_frequency:={K_PLAN}"],
            log_path=logs / "planner.log",
        ),
        "accelerometer": NodeProcess(
            "flexmove_ros.nodes.accelerometer",
            [
                "-p",
                f"sim.natural_frequency:={K_PLAN}",
                "-p",
                f"sim.damping_ratio:={ZETA}",
                "-p",
                "sim.noise_std:=0.001",
                "-p",
                f"sim.home:={A}",
            ],
            log_path=logs / "accel.log",
        ),
        "monitor": NodeProcess(
            "flexmove_ros.nodes.monitor", ["-p", f"natural_frequency:={K_PLAN}"], log_path=logs / "monitor.log"
        ),
    }
    with loop_probe(procs) as (probe, statuses, state):
        state.update(at=A, logs=logs, plant=(K_PLAN, ZETA))
        yield probe, statuses, state


def _move_once(rig):
    """Move to the other end; return (the monitor's status of that move, its values, the stream's status)."""
    probe, statuses, state = rig
    goal = B if state["at"] == A else A
    req = GetPlan.Request()
    req.goal.pose.position.x = goal[0]
    # from where the last move ended: checked against joint_states, and the planner's only clue
    # while the simulated robot is down
    req.start.header.frame_id = "world"
    req.start.pose.position.x = state["at"][0]
    # a plan for the beam's modes takes about 30 s of the planner's CPU (it may search for up to
    # LARGE_SOLVE_S), and a busy machine gives it about half a core: the answer is waited for, not timed
    resp = probe.call(GetPlan, "plan_move", req, timeout=150)
    assert resp.plan.poses, state["procs"]["planner"].log()[-2000:]
    state["from"], state["at"] = state["at"], goal
    stamp = resp.plan.poses[0].header.stamp
    name = f"move {stamp.sec}.{stamp.nanosec:09d}"
    assert probe.spin_until(lambda: any(s.name == name for s in statuses), 40), state["procs"]["monitor"].log()
    status = next(s for s in statuses if s.name == name)
    stream = _stream_status(probe, state)
    if stream.level == DiagnosticStatus.ERROR:  # a stall ended the move held: the robot is where it held
        where = {kv.key: kv.value for kv in stream.values}.get("measured_position", "")
        if where:
            state["at"] = [float(x) for x in where.strip("()").split(",")]
    # nothing lost or late on the way: the simulated robot's own counts, from its diagnostics
    rig_status = latest(state["diags"], SAMPLES)
    if rig_status is not None:
        counts = {kv.key: kv.value for kv in rig_status.values}
        assert counts.get("setpoints_lost") == "0" and counts.get("setpoints_late") == "0", counts
    return status, {kv.key: kv.value for kv in status.values}, stream


def move(rig, attempts: int = 3):
    """Move to the other end; return (the monitor's status of that move, its values).

    A move whose stream stalled beyond its look-ahead (the planner's stream status is not OK) did not
    move the robot as planned: the monitor must report it invalid, with no residual, and this asserts
    so.  The robot is then brought back to an end of the line, the plant to rest, and the move made
    again, at most ``attempts`` times in all; ``state["since"]`` is where the move that counts begins
    in the recorded stream, ``state["stalls"]`` how many were stalled."""
    _, _, state = rig
    for _ in range(attempts):
        state["since"] = len(state["stream"])
        status, v, stream = _move_once(rig)
        if stream.level == DiagnosticStatus.OK:
            return status, v
        state["stalls"] = state.get("stalls", 0) + 1
        assert status.level == DiagnosticStatus.ERROR and "beyond its look-ahead" in status.message, status.message
        assert math.isnan(float(v["amplitude_mm"])), v
        if state["at"] not in (A, B):  # it ended held part-way: on to an end of the line
            _move_once(rig)
        set_plant(rig, *state["plant"])
    pytest.fail(f"the stream stalled beyond its look-ahead in {attempts} moves in a row")


def expected_level(ref_mm: float, threshold_mm: float = 0.5):
    """The level the monitor must report for a residual of ``ref_mm`` (None within 10 % of the
    threshold, where the measurement's few per cent decide)."""
    if ref_mm <= 0.9 * threshold_mm:
        return DiagnosticStatus.OK
    if ref_mm >= 1.1 * threshold_mm:
        return DiagnosticStatus.WARN
    return None


def streamed(rig):
    """``(residual mm, stalled)`` of the stream's setpoints of the last move that counts (from
    ``state["since"]``, a count of recorded messages):
    the rig's own model (servos, kinematics, plant) fed them at the times they were sent, look-ahead
    included, and whether the stream stalled beyond its look-ahead (the planner then says so).  A closed
    form describes the move only when it did not.  ``rig[2]["how"]`` says how the stream went, for an
    assertion's message: the same messages taken on time (each when its stamp says) and the largest
    delays, so that a miss tells a stream that fell behind from a plan that differs."""
    probe, _, state = rig
    box, since = state["stream"], state["since"]
    probe.spin_for(0.2)
    sent, messages = box.sent_ns()[since:], box.setpoints(since)
    k, zeta = state["plant"]
    stamps = np.array([m[0] for m in messages], dtype=np.int64)
    on_time = _model_mm(np.maximum(stamps, sent[0]), messages, k, zeta)
    state["how"] = (
        f"{len(messages)} messages; taken on time they leave {on_time:.4g} mm; sent at most "
        f"{(sent - stamps).max() * 1e-6:.2f} ms after their stamp, at most "
        f"{np.diff(sent).max(initial=0) * 1e-6:.2f} ms apart; stamps at most "
        f"{np.diff(stamps).max(initial=0) * 1e-6:.2f} ms apart"
    )
    # whether the stream stalled beyond its look-ahead: the planner's stream status for the last move is
    # then WARN (it caught up) or ERROR (it ended held), from its diagnostics
    stalled = _stream_status(probe, state).level != DiagnosticStatus.OK
    return _model_mm(sent, messages, k, zeta), stalled


def _model_mm(arrived_ns, messages, k, zeta) -> float:
    """The residual (mm) the rig's model is left with after ``messages``, each taking effect from
    ``arrived_ns``, and 0.3 s more."""
    from flexmove_ros.core.simulation import RigConfig, VirtualRig

    model = VirtualRig(robot_from_params(default_params("planner")), RigConfig(natural_frequency=k, damping_ratio=zeta))
    model.samples(np.array([arrived_ns[0] - 10**7]))
    model.follow(arrived_ns, messages)  # each message from when it was sent, look-ahead included
    model.samples(arrived_ns[0] + np.arange(0, int(((arrived_ns[-1] - arrived_ns[0]) * 1e-9 + 0.3) * 1500)) * 666_667)
    x, xd = model.plant.state
    return math.hypot(x, xd / k) * 1e3


def _stream_status(probe, state):
    """The planner's stream status once the last move has ended."""

    def ended():
        st = latest(state["diags"], STREAM)
        return st is not None and {kv.key: kv.value for kv in st.values}.get("streaming") == "false"

    assert probe.spin_until(ended, 10)
    return latest(state["diags"], STREAM)


def reference(rig, closed_form_mm: float) -> float:
    """What the monitor should report for the last move: the closed form, checked against the model of the
    setpoints sent (``move`` made it again until its stream did not stall beyond its look-ahead)."""
    model_mm, stalled = streamed(rig)
    assert not stalled, "move() returns only a move whose stream stayed within its look-ahead"
    # the model of what was sent agrees with the physics of the plan
    assert model_mm == pytest.approx(closed_form_mm, rel=0.02, abs=0.02), (model_mm, closed_form_mm, rig[2]["how"])
    return closed_form_mm


def set_plant(rig, k_true, zeta=ZETA):
    probe = rig[0]
    results = probe.set_params(
        "accelerometer", **{"sim.natural_frequency": float(k_true), "sim.damping_ratio": float(zeta)}
    )
    assert all(r.successful for r in results)
    rig[2]["plant"] = (float(k_true), float(zeta))


def test_matched_frequency_leaves_no_oscillation(rig):
    set_plant(rig, K_PLAN, zeta=0.0)  # the paper's model: no damping
    status, v = move(rig)
    ref = reference(rig, 0.0)
    assert float(v["amplitude_mm"]) < 0.1 + 1.1 * ref, (v["amplitude_mm"], ref, status.message, rig[2]["how"])
    assert expected_level(ref) in (None, status.level), (ref, status.message)
    # a stream that fell behind catches up: the move ends on time either way
    assert float(v["move_duration_s"]) == pytest.approx(SineProfile(0.41, K_PLAN, 2).duration, abs=2e-3)
    assert int(v["samples"]) > 1000


def test_matched_frequency_with_damping_leaves_what_damping_predicts(rig):
    # integer n cancels the residual of an undamped object only: 0.5 % damping leaves ~0.66 mm
    set_plant(rig, K_PLAN, zeta=ZETA)
    status, v = move(rig)
    closed = SineProfile(0.41, K_PLAN, 2).residual(K_PLAN, ZETA) * 1e3
    assert closed > 0.3
    expected_mm = reference(rig, closed)
    assert float(v["amplitude_mm"]) == pytest.approx(expected_mm, rel=0.10)
    assert expected_level(expected_mm) in (None, status.level), (expected_mm, status.message)


@pytest.mark.parametrize("error", [0.03, -0.10])
def test_frequency_error_gives_the_predicted_residual(rig, error):
    k_true = K_PLAN * (1 + error)
    set_plant(rig, k_true)
    status, v = move(rig)
    expected_mm = reference(rig, SineProfile(0.41, K_PLAN, 2).residual(k_true, ZETA) * 1e3)
    assert float(v["amplitude_mm"]) == pytest.approx(expected_mm, rel=0.10)
    assert float(v["frequency_hz"]) == pytest.approx(k_true / (2 * math.pi), rel=0.01)
    # the swing decays as the plant's own damping says (identified within 1.1 % in six runs here)
    assert float(v["damping_ratio"]) == pytest.approx(ZETA, rel=0.05)
    assert status.level == (DiagnosticStatus.WARN if expected_mm > 0.5 else DiagnosticStatus.OK)


def test_rigid_and_non_integer_moves_swing_as_physics_predicts(rig):
    probe = rig[0]
    set_plant(rig, K_PLAN)
    params = default_params("planner")
    robot, limits = robot_from_params(params), limits_from_params(params)
    assert probe.set_params("planner", profile="rigid")[0].successful
    try:
        status, v = move(rig)
        traj = plan_rigid(robot, limits, rig[2]["from"], rig[2]["at"])
        d = (traj.goal - traj.start) / np.linalg.norm(traj.goal - traj.start)
        closed = residual_vibration(traj.acceleration @ d, traj.t, K_PLAN, ZETA) * 1e3
        assert closed > 5.0  # the rigid move leaves mm of swing
        expected = reference(rig, closed)
        assert float(v["amplitude_mm"]) == pytest.approx(expected, rel=0.10)
        assert status.level == DiagnosticStatus.WARN
    finally:
        assert probe.set_params("planner", profile="sine")[0].successful
    assert probe.set_params("planner", periods=2.5)[0].successful
    set_plant(rig, K_PLAN)  # the rigid move's swing decays slowly: start the next one from rest
    try:
        status, v = move(rig)
        expected = reference(rig, SineProfile(0.41, K_PLAN, 2.5).residual(K_PLAN, ZETA) * 1e3)
        assert float(v["amplitude_mm"]) == pytest.approx(expected, rel=0.10)
        assert float(v["amplitude_mm"]) > 5 * 0.1
    finally:
        assert probe.set_params("planner", periods=0.0)[0].successful


def test_silent_accelerometer_is_an_error_and_the_next_move_works(rig):
    probe, _statuses, state = rig
    state["procs"]["accelerometer"].stop()
    status, v = move(rig)
    assert status.level == DiagnosticStatus.ERROR
    assert "no accelerometer samples" in status.message or "data missing" in status.message
    assert state["procs"]["monitor"].alive()
    state["procs"]["accelerometer"] = NodeProcess(
        "flexmove_ros.nodes.accelerometer",
        [
            "-p",
            f"sim.natural_frequency:={K_PLAN}",
            "-p",
            "sim.damping_ratio:=0.0",
            "-p",
            "sim.noise_std:=0.001",
            "-p",
            f"sim.home:={state['at']}",
        ],  # the robot is where the planner left it
        log_path=state["logs"] / "accel2.log",
    )
    box = []
    sub = probe.create_subscription(Imu, "accel", box.append, 100)
    assert probe.spin_until(lambda: len(box) > 50, 30)
    probe.destroy_subscription(sub)
    wait_planner_sees(probe, 1, stream=1)
    state["plant"] = (K_PLAN, 0.0)
    status, v = move(rig)
    ref = reference(rig, 0.0)  # a stall of the stream on a loaded machine leaves some
    assert float(v["amplitude_mm"]) < 0.1 + 1.1 * ref, (v["amplitude_mm"], ref, status.message, rig[2]["how"])
    assert expected_level(ref) in (None, status.level), (ref, status.message)


# the monitor's amplitude agrees with the physics within a few per cent (test_honest_loop): a move
# planned to the tolerance's edge may read that much above it
MEASURED = 1.02


# the band's edges, where a robust move leaves the most (test_optimal checks the whole band offline),
# and its middle
@pytest.mark.parametrize("profile,ratio", [("optimal", 0.95), ("optimal", 1.0), ("optimal", 1.05), ("auto", 0.95)])
def test_robust_profiles_keep_the_residual_within_tolerance_across_the_band(rig, profile, ratio):
    probe = rig[0]
    assert probe.set_params(
        "planner", profile=profile, damping_ratio=ZETA, frequency_uncertainty=0.05, residual_tolerance_mm=1.0
    )[0].successful
    try:
        set_plant(rig, K_PLAN * ratio)
        status, v = move(rig)
        model_mm, stalled = streamed(rig)
        print(
            f"{profile} on k x {ratio}: monitor {v['amplitude_mm']} mm, model of the stream {model_mm:.4g} mm, "
            f"{v['move_duration_s']} s"
        )
        assert not stalled
        assert model_mm <= 1.0 and float(v["amplitude_mm"]) <= 1.0 * MEASURED, (model_mm, status.message, rig[2]["how"])
        # and much quicker than the paper's profile for the same guarantee (n = 5: 5.4 s), or ZVD's 2.3 s
        assert float(v["move_duration_s"]) < 0.3 * SineProfile(0.41, K_PLAN, 5).duration
        # the same move with the paper's n = 2 leaves several times the tolerance at the band's edges
        assert SineProfile(0.41, K_PLAN, 2).residual(K_PLAN * 1.05, ZETA) > 3e-3
    finally:
        assert probe.set_params("planner", profile="sine", damping_ratio=0.0)[0].successful
