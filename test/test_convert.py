"""The fast message builders produce exactly what the generated constructors do."""

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from flexmove_ros.io.imu_cdr import ImuWire
from flexmove_ros.nodes import convert

RNG = np.random.default_rng(0)
T = np.arange(7) / 1500.0 + 0.25
POS, VEL, ACC = (RNG.normal(size=(7, 3)) for _ in range(3))
START = 1_797_000_000_123_456_789


def test_path_message_bytes_match_generated_constructors():
    fast = convert.path_message("world", START, convert.stamps_ns(START, T, T[0]), POS)
    slow = Path(header=Header(frame_id="world", stamp=Time(sec=START // 10**9, nanosec=START % 10**9)))
    for t, p in zip(T, POS):
        ns = START + round((t - T[0]) * 1e9)
        slow.poses.append(
            PoseStamped(
                header=Header(frame_id="world", stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9)),
                pose=Pose(position=Point(x=p[0], y=p[1], z=p[2]), orientation=Quaternion(w=1.0)),
            )
        )
    # the same message on the wire (the bytes themselves can differ in the CDR alignment padding, which
    # the serializer leaves as it finds it: seen once, 3 bytes after an empty frame_id)
    assert deserialize_message(serialize_message(fast), Path) == slow
    back = deserialize_message(serialize_message(fast), Path)
    assert back.poses[3].pose.position.y == POS[3, 1]
    # the built objects stay ordinary messages: fields can be set and checked as usual
    fast.poses[0].pose.position.x = 1.5
    assert fast.poses[0].pose.position.x == 1.5


def test_joint_trajectory_message_round_trip():
    msg = convert.joint_trajectory_message(["a", "b", "c"], START, T, POS, VEL, ACC)
    slow = JointTrajectory(
        header=Header(stamp=Time(sec=START // 10**9, nanosec=START % 10**9)), joint_names=["a", "b", "c"]
    )
    for t, p, v, a in zip(T, POS, VEL, ACC):
        ns = round((t - T[0]) * 1e9)
        slow.points.append(
            JointTrajectoryPoint(
                positions=p.tolist(),
                velocities=v.tolist(),
                accelerations=a.tolist(),
                time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9),
            )
        )
    assert deserialize_message(serialize_message(msg), JointTrajectory) == slow  # (padding: see above)
    t, pos, vel, acc = convert.trajectory_arrays(deserialize_message(serialize_message(msg), JointTrajectory))
    assert np.allclose(t, T - T[0], atol=1e-9)
    assert np.array_equal(pos, POS) and np.array_equal(vel, VEL) and np.array_equal(acc, ACC)


def test_imu_wire_matches_rclpy_serialization():
    from sensor_msgs.msg import Imu

    for frame in ("", "accelerometer", "a", "tip_mass_sensor_frame"):
        wire = ImuWire(frame)
        raw = wire.encode(START, (0.25, -1.5, 9.81))
        msg = deserialize_message(raw, Imu)
        assert msg.header.frame_id == frame
        assert msg.header.stamp.sec == START // 10**9 and msg.header.stamp.nanosec == START % 10**9
        assert (msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z) == (0.25, -1.5, 9.81)
        assert msg.orientation_covariance[0] == -1.0 and msg.angular_velocity_covariance[0] == -1.0
        assert msg.orientation.w == 1.0 and msg.linear_acceleration_covariance.tolist() == [0.0] * 9
        ref = Imu()
        ref.header.frame_id = frame
        ref.header.stamp = Time(sec=START // 10**9, nanosec=START % 10**9)
        ref.linear_acceleration.x, ref.linear_acceleration.y, ref.linear_acceleration.z = 0.25, -1.5, 9.81
        ref.orientation_covariance[0] = -1.0
        ref.angular_velocity_covariance[0] = -1.0
        ser = serialize_message(ref)
        assert len(ser) == len(raw)
        assert ImuWire.decode(ser) == (START, (0.25, -1.5, 9.81), frame)


def test_trajectory_cdr_decodes_what_rclpy_serializes():
    from rclpy.serialization import serialize_message

    from flexmove_ros.io import trajectory_cdr

    rng = np.random.default_rng(5)
    cases = [JointTrajectory(), JointTrajectory(joint_names=["a"] * 0)]
    for npts, names in [(1, ["actuator_x", "actuator_y", "actuator_z"]), (4, ["j"]), (2, ["", "a_much_longer_name"])]:
        msg = JointTrajectory(
            joint_names=names,
            points=[
                JointTrajectoryPoint(
                    positions=rng.normal(size=len(names)).tolist(),
                    velocities=rng.normal(size=len(names) if i % 2 else 0).tolist(),
                    accelerations=rng.normal(size=len(names)).tolist(),
                    effort=[1.5] * i,
                    time_from_start=Duration(sec=i, nanosec=7 * i),
                )
                for i in range(npts)
            ],
        )
        msg.header.stamp = Time(sec=1_800_000_000 + npts, nanosec=999_999_999)
        msg.header.frame_id = "w" * npts
        cases.append(msg)
    for msg in cases:
        data = serialize_message(msg)
        got = trajectory_cdr.decode(data)
        assert got.stamp_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert got.frame_id == msg.header.frame_id and got.joint_names == tuple(msg.joint_names)
        assert len(got.points) == len(msg.points)
        for p, q in zip(got.points, msg.points):
            assert p.positions == tuple(q.positions) and p.velocities == tuple(q.velocities)
            assert p.accelerations == tuple(q.accelerations) and p.effort == tuple(q.effort)
            assert p.time_from_start_ns == q.time_from_start.sec * 10**9 + q.time_from_start.nanosec
        # anything cut short, or not a message at all, is an error of its own kind, never another one
        for cut in range(0, len(data) - 1, 3):
            try:
                trajectory_cdr.decode(data[:cut])
            except trajectory_cdr.TrajectoryDecodeError:
                pass
    for junk in (b"", b"\x00\x01\x00\x00" + b"\xff" * 40, bytes(rng.integers(0, 256, 300, dtype=np.uint8))):
        with pytest.raises(trajectory_cdr.TrajectoryDecodeError):
            trajectory_cdr.decode(junk)


@pytest.mark.parametrize(
    "names,frame,n",
    [
        (["actuator_x", "actuator_y", "actuator_z"], "", 3263),
        (["a", "bb", "ccc"], "wörld", 5),
        (["ab", "c"], "w", 1),
        (["x", "y", "z"], "", 0),
        (["x"], "abcd", 3),
    ],
)
def test_trajectory_bytes_are_what_rclpy_reads_as_the_message(names, frame, n):
    """io.trajectory_cdr.encode, for every alignment of its header: rclpy deserializes it to the
    message the generated constructors build, and our decoder reads it back.  (Bytes differ only
    where rclpy's serializer leaves padding and a trailing word uninitialized.)"""
    from flexmove_ros.io import trajectory_cdr

    m = len(names)
    pos, vel, acc = (RNG.normal(size=(n, m)) for _ in range(3))
    tfs = np.round(np.arange(n) / 1500.0 * 1e9).astype(np.int64) + 2 * 10**9
    ref = JointTrajectory(
        header=Header(stamp=Time(sec=START // 10**9, nanosec=START % 10**9), frame_id=frame),
        joint_names=names,
        points=[
            JointTrajectoryPoint(
                positions=list(pos[i]),
                velocities=list(vel[i]),
                accelerations=list(acc[i]),
                time_from_start=Duration(sec=int(tfs[i]) // 10**9, nanosec=int(tfs[i]) % 10**9),
            )
            for i in range(n)
        ],
    )
    data = trajectory_cdr.encode(START, names, tfs, pos, vel, acc, frame_id=frame)
    assert deserialize_message(data, JointTrajectory) == ref
    back = trajectory_cdr.decode(data)
    assert back.joint_names == tuple(names) and back.frame_id == frame and back.stamp_ns == START
    assert [p.time_from_start_ns for p in back.points] == tfs.tolist()
    assert np.array_equal(np.array([p.accelerations for p in back.points]).reshape(n, m), acc)


def test_setpoint_bytes_are_the_one_point_message():
    from flexmove_ros.io.trajectory_cdr import SetpointWire

    for names in (["actuator_x", "actuator_y", "actuator_z"], ["a", "b"], ["j"]):
        wire = SetpointWire(names)
        p, v, a = (RNG.normal(size=len(names)).tolist() for _ in range(3))
        msg = deserialize_message(wire.encode(START, p, v, a), JointTrajectory)
        assert msg == JointTrajectory(
            header=Header(stamp=Time(sec=START // 10**9, nanosec=START % 10**9)),
            joint_names=names,
            points=[JointTrajectoryPoint(positions=p, velocities=v, accelerations=a)],
        )


def test_setpoint_bytes_with_lookahead_are_the_multi_point_message():
    from flexmove_ros.io.trajectory_cdr import SetpointWire

    for names in (["actuator_x", "actuator_y", "actuator_z"], ["a", "b"], ["j"]):
        wire = SetpointWire(names, rate_hz=1500.0)
        # the next setpoints one per tick, or a sparse tail after them (core.lookahead.LookAhead)
        for ticks in (None, None, None, (0, 1, 2, 17, 32, 40)):
            n = len(ticks) if ticks else RNG.choice([1, 2, 16])
            p, v, a = (RNG.normal(size=(n, len(names))) for _ in range(3))
            msg = deserialize_message(wire.encode(START, p, v, a, ticks), JointTrajectory)
            offsets = [round(k * 1e9 / 1500.0) for k in (ticks or range(n))]
            assert msg == JointTrajectory(
                header=Header(stamp=Time(sec=START // 10**9, nanosec=START % 10**9)),
                joint_names=names,
                points=[
                    JointTrajectoryPoint(
                        positions=list(p[k]),
                        velocities=list(v[k]),
                        accelerations=list(a[k]),
                        time_from_start=Duration(sec=0, nanosec=offsets[k]),
                    )
                    for k in range(n)
                ],
            )


def test_decode_setpoints_reads_rclpy_messages_fast_path_or_not():
    from flexmove_ros.io import trajectory_cdr

    names = ["actuator_x", "actuator_y", "actuator_z"]
    pos, vel, acc = (RNG.normal(size=(5, 3)) for _ in range(3))
    stamp = Time(sec=START // 10**9, nanosec=START % 10**9)
    full = JointTrajectory(
        header=Header(stamp=stamp, frame_id="f"),
        joint_names=names,
        points=[
            JointTrajectoryPoint(
                positions=list(pos[k]),
                velocities=list(vel[k]),
                accelerations=list(acc[k]),
                time_from_start=Duration(sec=0, nanosec=1000 * k),
            )
            for k in range(5)
        ],
    )
    got = trajectory_cdr.decode_setpoints(serialize_message(full))
    assert got.stamp_ns == START and got.joint_names == tuple(names)
    assert got.offsets_ns.tolist() == [[1000 * k for k in range(5)]]
    assert np.array_equal(got.positions[0], pos) and np.array_equal(got.velocities[0], vel)
    assert np.array_equal(got.accelerations[0], acc)
    # positions only (the general path): no velocities or accelerations
    bare = JointTrajectory(
        header=Header(stamp=stamp),
        joint_names=names,
        points=[JointTrajectoryPoint(positions=list(pos[k])) for k in range(2)],
    )
    got = trajectory_cdr.decode_setpoints(serialize_message(bare))
    assert got.velocities is None and got.accelerations is None and np.array_equal(got.positions[0], pos[:2])
    uneven = JointTrajectory(
        header=Header(stamp=stamp), joint_names=names, points=[JointTrajectoryPoint(positions=[1.0, 2.0])]
    )
    with pytest.raises(trajectory_cdr.TrajectoryDecodeError):
        trajectory_cdr.decode_setpoints(serialize_message(uneven))
    with pytest.raises(trajectory_cdr.TrajectoryDecodeError):
        trajectory_cdr.decode_setpoints(serialize_message(full)[:-60])


def test_decode_batch_reads_runs_of_one_layout_at_once_and_names_the_malformed():
    from flexmove_ros.io import trajectory_cdr
    from flexmove_ros.io.trajectory_cdr import SetpointWire

    names = ["actuator_x", "actuator_y", "actuator_z"]
    wire = SetpointWire(names, rate_hz=1500.0)
    rows = RNG.normal(size=(40, 3, 3))
    msgs = [wire.encode(START + i, rows[i : i + 4, 0], rows[i : i + 4, 1], rows[i : i + 4, 2]) for i in range(36)]
    msgs += [wire.encode(START + 36, rows[36:38, 0], rows[36:38, 1], rows[36:38, 2])]  # fewer points: a new run
    other = JointTrajectory(
        header=Header(stamp=Time(sec=1, nanosec=2)),
        joint_names=names,
        points=[JointTrajectoryPoint(positions=[1.0, 2.0, 3.0])],
    )
    msgs += [b"\x00\x01\x00\x00garbage", serialize_message(other), msgs[0]]
    runs, malformed = trajectory_cdr.decode_batch(msgs)
    assert malformed == [37]
    assert [idx for idx, _ in runs] == [list(range(36)), [36], [38], [39]]
    first = runs[0][1]
    assert first.positions.shape == (36, 4, 3) and first.stamps_ns.tolist() == [START + i for i in range(36)]
    for i in range(36):  # each message read back as the one-message reader and rclpy read it
        one = trajectory_cdr.decode_setpoints(msgs[i])
        assert np.array_equal(first.positions[i], one.positions[0]) and np.array_equal(
            first.positions[i], rows[i : i + 4, 0]
        )
        assert np.array_equal(first.accelerations[i], rows[i : i + 4, 2])
        assert first.offsets_ns[i].tolist() == [round(k * 1e9 / 1500) for k in range(4)]
    assert runs[2][1].velocities is None and runs[2][1].stamp_ns == 1_000_000_002
    assert np.array_equal(runs[3][1].positions, first.positions[:1])
