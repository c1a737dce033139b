"""The accelerometer node over real DDS: the simulated rig, UDP ingestion, CSV replay."""

import math
import socket
import struct
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.srv import GetPlan
from rosutil import NodeProcess, wait_planner_sees
from sensor_msgs.msg import Imu
from trajectory_msgs.msg import JointTrajectory

from flexmove_ros.core.beam import CantileverBeam
from flexmove_ros.core.profiles import SineProfile
from flexmove_ros.core.sensor import SensorModel
from flexmove_ros.core.simulation import RigConfig, VirtualRig
from flexmove_ros.io import fa101
from flexmove_ros.io.diagnostics import SAMPLES, latest
from flexmove_ros.io.move_info import values_of
from flexmove_ros.tools.client import path_setpoints

pytestmark = pytest.mark.timeout(300)
SENSOR = SensorModel(sensitivity_v_per_g=1.0)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def samples(msgs):
    t = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs], dtype=np.int64)
    a = np.array([m.linear_acceleration.x for m in msgs])
    return t, a


def accel_status(diags):
    st = latest(diags, SAMPLES)
    return (st, values_of(st)) if st is not None else (None, {})


@pytest.mark.parametrize(
    "ratio,noise,follow",
    [(1.1, 0.001, "planned_trajectory"), (1.0, 0.002, "planned_trajectory"), (1.1, 0.001, "joint_trajectory")],
)
def test_simulated_tip_oscillation_matches_the_closed_form(probe, robot, tmp_path, ratio, noise, follow):
    """A planned move that reached the simulated robot after its start (a busy machine) is counted late
    there and has no valid result: then it is run again, with fresh nodes (the object at rest)."""
    for attempt in range(3):
        logs = tmp_path / f"run{attempt}"
        logs.mkdir()
        if _closed_form_run(probe, robot, logs, ratio, noise, follow):
            return
    pytest.fail("the simulated robot counted the planned move late in 3 runs in a row")


def _closed_form_run(probe, robot, tmp_path, ratio, noise, follow) -> bool:
    """The move and its checks; False when the simulated robot counted the planned move late."""
    k_plan = 5.78
    k_true = k_plan * ratio
    planner = NodeProcess(
        "flexmove_ros.nodes.planner",
        ["-p", "home:=[-0.205, 0.0, 0.0]", "-p", f"natural_frequency:={k_plan}", "-p", "realtime_priority:=10"],
        log_path=tmp_path / "planner.log",
    )
    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer",
        [
            "-p",
            f"sim.natural_frequency:={k_true}",
            "-p",
            "sim.damping_ratio:=0.0",
            "-p",
            f"sim.noise_std:={noise}",
            "-p",
            f"sim.follow:={follow}",
            "-p",
            "sim.home:=[-0.205, 0.0, 0.0]",
        ],
        log_path=tmp_path / "accel.log",
    )
    box = None
    try:
        box = probe.record_raw(Imu, "accel")  # 1.5 kHz: a raw tap, which an executor callback is not
        assert probe.spin_until(lambda: len(box) > 100, 30), accel.log()
        if follow == "planned_trajectory":
            wait_planner_sees(probe, 1)
        else:  # the stream itself: wait until the rig's subscription is known, then a little more
            stream = probe.record_raw(JointTrajectory, "joint_trajectory")
            wait_planner_sees(probe, 0, stream=2)
        req = GetPlan.Request()
        req.goal.pose.position.x = 0.205
        resp = probe.call(GetPlan, "plan_move", req, timeout=30)
        assert resp.plan.poses, planner.log()
        start = resp.plan.poses[0].header.stamp
        start_ns = start.sec * 10**9 + start.nanosec
        prof = SineProfile(0.41, k_plan, 2)
        end_ns = start_ns + round(prof.duration * 1e9)
        period = 2 * np.pi / k_true
        assert probe.spin_until(lambda: samples([box[-1]])[0][0] > end_ns + 2.2 * period * 1e9, 30)
        if follow == "planned_trajectory" and "setpoints late)" in accel.log():
            return False
        t, a = samples(box.messages())  # one snapshot: more arrive meanwhile
        # one message per sample, on a 1.5 kHz grid
        assert np.all(np.diff(t) == round(1e9 / 1500))
        window = (t > end_ns) & (t <= end_ns + 2 * period * 1e9)
        rest = t < start_ns
        assert np.std(a[rest]) == pytest.approx(noise, rel=0.25)
        amplitude = np.max(np.abs(a[window])) / k_true**2
        expected = prof.residual(k_true)
        if follow == "joint_trajectory":
            # the rig moves as the setpoints that reached it say; on a loaded machine a stream that
            # started late or stalled skipped some (the planner counts them), so the reference is the
            # residual of the received setpoints (closed-form Duhamel integral, not the rig's ODE steps)
            # through the rig's own servo model (a position servo feels a stalled-then-jumping stream),
            # each setpoint at the time it was sent, as the node applies it
            msgs = stream.messages()
            ts = stream.sent_ns()
            assert ts.size == len(msgs) and np.all(ts > 0)
            model = VirtualRig(robot, RigConfig(natural_frequency=k_true, damping_ratio=0.0))
            model.samples(np.array([ts[0] - 10**7]))
            model.follow(ts, stream.setpoints())  # look-ahead included, as the node follows them
            model.samples(ts[0] + np.arange(0, int((prof.duration + 0.5) * 1500)) * 666_667)
            x, xd = model.plant.state
            received = math.hypot(x, xd / k_true)
            if len(msgs) == path_setpoints(resp.plan, 1500.0):
                assert received == pytest.approx(expected, rel=2e-3), planner.log()[-600:]
            expected = received
            # a stall beyond max_skip shifts the rest of the move: the free swing starts at its last setpoint
            assert probe.spin_until(lambda: samples([box[-1]])[0][0] > ts[-1] + 2.2 * period * 1e9, 30)
            t, a = samples(box.messages())  # one snapshot: more arrive meanwhile
            window = (t > ts[-1]) & (t <= ts[-1] + 2 * period * 1e9)
            amplitude = np.max(np.abs(a[window])) / k_true**2
        if ratio == 1.0:
            assert np.max(np.abs(a[window])) < 6 * noise  # nothing but noise
        else:
            assert amplitude == pytest.approx(expected, rel=0.02), (
                f"closed form {prof.residual(k_true):.6g} m; " + planner.log()[-600:] + accel.log()[-600:]
            )
        # during the move the sensor reads the base acceleration plus the swing
        moving = (t > start_ns) & (t < end_ns)
        assert np.max(np.abs(a[moving])) > 0.5 * prof.peak_acceleration
    finally:
        if box is not None:
            box.stop()
        planner.stop()
        accel.stop()
    assert accel.proc.returncode == 0, accel.log()
    return True


def test_a_planned_move_that_reaches_the_rig_after_its_start_is_counted_late(probe, robot, tmp_path):
    """A planned_trajectory whose first points the simulated robot had already simulated past (a starved
    process, a slow network): it follows the rest, and counts the points it missed as late setpoints,
    in ERROR, so that the move's result is known to be invalid; published again (a stopped move keeps
    its start), it is not counted twice."""
    from flexmove_ros.nodes import qos
    from flexmove_ros.nodes.accelerometer.simulated import SIM_LAG_S
    from flexmove_ros.nodes.convert import joint_trajectory_message

    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer",
        ["-p", "sim.follow:=planned_trajectory", "-p", "sim.home:=[-0.205, 0.0, 0.0]"],
        log_path=tmp_path / "accel.log",
    )
    diags = probe.record(DiagnosticArray, "/diagnostics")
    pub = probe.create_publisher(JointTrajectory, "planned_trajectory", qos.TRAJECTORY)
    try:
        assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 60), accel.log()
        probe.spin_for(1.0)
        home = robot.inverse(np.array([-0.205, 0.0, 0.0]))
        t = np.arange(0, 3001) / 1500.0  # 2 s of standing still at home, its first 1.5 s past on the clock
        positions = np.repeat(home[None, :], t.size, axis=0)
        zero = np.zeros_like(positions)
        start = time.time_ns() - 1_500_000_000
        msg = joint_trajectory_message(["actuator_x", "actuator_y", "actuator_z"], start, t, positions, zero, zero)
        pub.publish(msg)
        late = lambda: int(accel_status(diags)[1].get("setpoints_late", 0))
        assert probe.spin_until(lambda: late() > 0, 20), (accel_status(diags), accel.log()[-800:])
        st, _ = accel_status(diags)
        # the simulation runs SIM_LAG_S behind the clock: at least what it had simulated of the move when
        # it was published (more if its delivery took a while), never more than the move
        assert (1.5 - SIM_LAG_S) * 1500 - 50 <= late() <= t.size, late()
        assert st.level == DiagnosticStatus.ERROR and "missed setpoints" in st.message, st.message
        assert "setpoints late" in accel.log()
        counted = late()
        pub.publish(msg)  # the same move again, as a stop publishes it
        probe.spin_for(2.0)
        assert late() == counted
    finally:
        probe.destroy_publisher(pub)
        accel.stop()


def test_sim_parameters_reconfigure_the_plant(probe, tmp_path):
    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer", ["-p", "sim.noise_std:=0.0"], log_path=tmp_path / "accel.log"
    )
    diags = probe.record(DiagnosticArray, "/diagnostics")

    def plant():  # what the rig says it carries
        st = latest(diags, SAMPLES)
        return "" if st is None else values_of(st).get("plant", "")

    box = probe.record_raw(Imu, "accel")  # 1.5 kHz: a raw tap
    try:
        assert probe.spin_until(lambda: len(box) > 10, 30), accel.log()
        (ok,) = probe.set_params("accelerometer", **{"sim.tip_mass": 0.02})
        assert ok.successful
        light = f"k = {CantileverBeam(tip_mass=0.02).natural_frequency:.5g} rad/s"
        diags.clear()
        assert probe.spin_until(lambda: plant().startswith(light), 5), plant()
        for name, value in [
            ("sim.damping_ratio", 1.5),
            ("sim.direction", [0.0, 0.0, 0.0]),
            ("sim.noise_std", -1.0),
            ("sensitivity_v_per_g", 0.0),
            ("axis", "w"),
        ]:
            (res,) = probe.set_params("accelerometer", **{name: value})
            assert not res.successful and res.reason, name
        diags.clear()  # the refused values changed nothing
        assert probe.spin_until(lambda: plant() != "", 5) and plant().startswith(light), plant()
    finally:
        box.stop()
        accel.stop()


def test_udp_counts_valid_samples_and_drops_every_malformed_kind(probe, tmp_path):
    port = free_port()
    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer",
        [
            "-p",
            "source:=udp",
            "-p",
            f"udp.port:={port}",
            "-p",
            "udp.allowed_sender:=127.0.0.1",
            "-p",
            "diagnostics_period:=0.2",
            "-p",
            "range_g:=2.0",
            "-p",
            "stale_after_s:=1.5",
        ],
        log_path=tmp_path / "accel.log",
    )
    box = probe.record_raw(Imu, "accel")  # bursts of a datagram's samples at once: a raw tap keeps each
    try:
        diags = []
        probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 50)
        assert probe.spin_until(lambda: accel_status(diags)[0] is not None, 30), accel.log()
        assert "stale" in accel_status(diags)[0].message
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        dest = ("127.0.0.1", port)
        t0 = time.time_ns()
        period = 666_667
        valid = 0
        volts_sent = []
        for seq in range(10):
            v = np.full(20, 0.01 * seq, dtype=np.float32)
            if seq == 3:
                v[5] = 9.99  # beyond the 2 g range: saturated, still published
            sock.sendto(fa101.encode(seq, t0 + seq * 20 * period, period, v), dest)
            valid += v.size
            volts_sent.append(v)
        hdr = struct.pack("<4sBBHIQI", fa101.MAGIC, 1, 0, 2, 20, t0, period)
        bad = [
            b"FA1",  # truncated
            b"\x00" * (fa101.MAX_DATAGRAM + 8),  # oversized
            b"XXXX" + hdr[4:] + b"\x00" * 8,  # wrong magic
            hdr + b"\x00" * 4,  # wrong count
            hdr + struct.pack("<ff", 1.0, float("nan")),  # NaN
            fa101.encode(4, t0, period, np.zeros(5, np.float32)),  # out of order (after 9)
        ]
        for data in bad:
            sock.sendto(data, dest)
        # a gap: sequence 12 after 9 (two missing), still valid
        sock.sendto(fa101.encode(12, t0 + 300 * period, period, np.ones(4, np.float32) * 0.5), dest)
        valid += 4
        other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        other.bind(("127.0.0.2", 0))
        other.sendto(fa101.encode(13, t0 + 400 * period, period, np.ones(3, np.float32)), dest)
        assert probe.spin_until(lambda: len(box) >= valid, 10)
        diags.clear()
        probe.spin_for(0.5)
        assert len(box) == valid
        t, a = samples(box.messages())
        expected_v = np.concatenate(volts_sent + [np.ones(4, np.float32) * 0.5]).astype(float)
        assert np.allclose(a, SENSOR.to_accel(expected_v), atol=1e-5)
        assert t[0] == t0 and t[1] - t[0] == period
        status, values = accel_status(diags)
        assert values["published"] == str(valid)
        assert values["malformed"] == "5" and values["out_of_order"] == "1" and values["rejected_sender"] == "1"
        assert values["dropped"] == "7" and values["sequence_gaps"] == "2" and values["saturated"] == "1"
        for kind in ("truncated", "oversized", "magic", "count", "nonfinite"):
            assert values[f"malformed.{kind}"] == "1", kind
        assert status.level == DiagnosticStatus.WARN and "saturated" in status.message
        assert accel.alive()
        # stale after silence
        assert probe.spin_until(lambda: "stale" in (accel_status(diags)[0].message or ""), 5)
        sock.close()
        other.close()
    finally:
        box.stop()
        accel.stop()
    assert accel.proc.returncode == 0, accel.log()


def test_csv_replay_publishes_every_row_with_recorded_timing(probe, tmp_path):
    path = tmp_path / "rec.csv"
    t = np.arange(400) / 1000.0 + 12.5
    volts = 0.1 * np.sin(2 * np.pi * 3 * t)
    path.write_text("time [s],volts\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, volts)))
    box = probe.record_raw(Imu, "accel")  # 1 kHz: a raw tap
    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer",
        ["-p", "source:=csv", "-p", f"csv.path:={path}"],
        log_path=tmp_path / "accel.log",
    )
    try:
        assert probe.spin_until(lambda: len(box) >= 400, 30), accel.log()
        probe.spin_for(0.3)
        assert len(box) == 400
        st, a = samples(box.messages())
        assert np.allclose(np.diff(st) * 1e-9, np.diff(t), atol=1e-9)
        assert np.allclose(a, SENSOR.to_accel(volts), atol=1e-9)
        # replayed at recorded speed: 0.4 s of data published over about 0.4 s (when the node wrote each)
        sent = box.sent_ns()
        assert np.all(sent > 0) and 0.3 < (sent[-1] - sent[0]) * 1e-9 < 1.5
    finally:
        box.stop()
        accel.stop()
