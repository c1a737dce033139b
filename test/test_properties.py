"""Properties that hold for every input, searched by hypothesis: the Orthoglide's kinematics invert
each other over the admissible workspace, the wire formats (FA101 datagrams, Imu and JointTrajectory
CDR) give back what was written, the stall guard never jumps, never goes back and ends every move
on time or says it ended it, and a drive that follows the stream's look-ahead is on the move at every
tick whenever a stall is within its horizon."""

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from flexmove_ros.core.deadlines import StallGuard  # noqa: E402
from flexmove_ros.core.lookahead import LookAhead, held_setpoints, pad  # noqa: E402
from flexmove_ros.io import fa101  # noqa: E402
from flexmove_ros.io.config import default_params, robot_from_params  # noqa: E402
from flexmove_ros.io.imu_cdr import ImuWire  # noqa: E402
from flexmove_ros.io.trajectory_cdr import SetpointWire, decode, decode_setpoints  # noqa: E402

ROBOT = robot_from_params(default_params("planner", ("orthoglide.yaml",)))
FINITE = st.floats(allow_nan=False, allow_infinity=False, width=64)
STAMP = st.integers(min_value=0, max_value=2**31 * 10**9 - 1)  # what a ROS stamp (int32 s) holds
PROPS = settings(max_examples=300, deadline=None)


POINT = st.tuples(*(st.floats(lo, hi) for lo, hi in zip(ROBOT.workspace_min, ROBOT.workspace_max)))


@PROPS
@given(POINT)
def test_forward_inverts_inverse_wherever_the_robot_may_go(p):
    p = np.array(p)
    assume(ROBOT.check(p) is None)  # inside the box, within stroke, away from singularities
    rho = ROBOT.inverse(p)
    assert np.max(np.abs(ROBOT.forward(rho) - p)) < 1e-12
    assert np.max(np.abs(ROBOT.inverse(ROBOT.forward(rho)) - rho)) < 1e-12


@PROPS
@given(
    st.integers(0, 2**32 - 1),
    st.integers(0, 10**18),
    st.integers(1, 10**7),
    st.lists(st.floats(-10.0, 10.0, width=32), min_size=1, max_size=fa101.MAX_SAMPLES),
)
def test_an_fa101_datagram_gives_back_what_was_sent(seq, t0, period, volts):
    pkt = fa101.decode(fa101.encode(seq, t0, period, volts))
    assert (pkt.sequence, pkt.t0_ns, pkt.period_ns) == (seq, t0, period)
    assert np.array_equal(pkt.volts, np.asarray(volts, dtype="<f4"))
    assert np.array_equal(pkt.times_ns(), t0 + period * np.arange(len(volts)))


@PROPS
@given(st.binary(max_size=200))
def test_any_bytes_are_an_fa101_packet_or_a_named_refusal(data):
    try:
        pkt = fa101.decode(data)
    except fa101.DatagramError as exc:
        assert exc.kind in {"truncated", "oversized", "magic", "version", "count", "period", "time", "nonfinite"}
    else:
        assert np.all(np.isfinite(pkt.volts)) and pkt.period_ns != 0


@PROPS
@given(STAMP, st.tuples(FINITE, FINITE, FINITE), st.text(max_size=40))
def test_an_imu_message_gives_back_its_stamp_and_acceleration(stamp, accel, frame):
    assume("\0" not in frame)
    got_stamp, got_accel, got_frame = ImuWire.decode(ImuWire(frame).encode(stamp, accel))
    assert (got_stamp, got_accel, got_frame) == (stamp, accel, frame)


@PROPS
@given(
    STAMP,
    st.integers(1, 12),  # points: the setpoint and its look-ahead
    st.integers(1, 6),  # joints
    st.floats(1.0, 4000.0),
    st.data(),
)
def test_a_setpoint_message_gives_back_every_point(stamp, n, m, rate, data):
    names = [f"j{i}" for i in range(m)]
    arrays = [np.array(data.draw(st.lists(FINITE, min_size=n * m, max_size=n * m))).reshape(n, m) for _ in range(3)]
    raw = SetpointWire(names, rate).encode(stamp, *arrays)
    fast = decode_setpoints(raw)
    assert fast.stamp_ns == stamp and list(fast.joint_names) == names
    for got, want in zip((fast.positions, fast.velocities, fast.accelerations), arrays):
        assert np.array_equal(got[0], want)
    assert np.array_equal(fast.offsets_ns[0], np.round(np.arange(n) * (1e9 / rate)).astype(np.int64))
    slow = decode(raw)  # the general decoder agrees, point by point
    assert slow.stamp_ns == stamp and len(slow.points) == n
    for i, point in enumerate(slow.points):
        assert point.positions == tuple(arrays[0][i]) and point.time_from_start_ns == fast.offsets_ns[0][i]


@PROPS
@given(
    st.integers(0, 5),  # max_skip
    st.integers(0, 200),  # max_stall_ticks
    st.integers(1, 400),  # setpoints of the move
    st.lists(st.tuples(st.integers(0, 399), st.integers(0, 300)), max_size=30),  # (setpoint, ticks slept there)
)
def test_the_stall_guard_never_jumps_and_ends_at_the_goal_or_says_it_ended(max_skip, max_stall, n, stalls):
    """A tick loop over a move of n setpoints whose clock runs ahead now and then (a stall): each tick
    publishes the next setpoint or one at most max_skip beyond it, never an earlier one nor one the
    clock has not reached; the move reaches its last setpoint unless it fell more than max_stall_ticks
    behind, and then, only then, the guard ends it where it is."""
    guard = StallGuard(max_skip, max_stall)
    at = dict(stalls)
    expected, tick, published, worst = 0, 0, [], 0
    while expected < n:
        tick += at.pop(expected, 0)
        due = min(max(tick, expected), n - 1)  # the setpoint the clock says is current
        lag = due - expected
        chosen = guard.choose(expected, due)
        if guard.ended:
            assert lag > max_stall and chosen == expected  # it holds where it is: no jump
            assert guard.stalls[-1] == (expected, lag)
            break
        assert lag <= max_stall  # ended only when the lag is beyond it
        worst = max(worst, lag)
        assert expected <= chosen <= min(due, expected + max_skip)
        published.append(chosen)
        expected, tick = chosen + 1, tick + 1
    assert published == sorted(set(published))  # never back, never the same setpoint twice
    if not guard.ended:
        assert published[-1] == n - 1 and worst <= max_stall


@PROPS
@given(
    st.integers(1, 6),  # dense look-ahead points
    st.integers(0, 8),  # tail points
    st.integers(2, 12),  # ticks between them
    st.integers(2, 160),  # setpoints of the move
    st.integers(0, 150),  # the tick where the stream stalls
    st.integers(0, 120),  # how many ticks it stalls
    st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),  # the move: a quintic in time
)
def test_a_drive_following_the_look_ahead_is_on_the_move_at_every_tick_within_its_horizon(
    dense, sparse, step, n, stall_at, stall, coeffs
):
    """Messages of a quintic move (a degree-5 polynomial, which the drive's quintic reproduces exactly)
    on one joint, and the clock on another (its position the tick, a line), one per wall tick with a
    stall and the StallGuard's catch-up: the drive holds the move's setpoint of every tick at that tick
    exactly when no message had to reach further than the look-ahead's horizon before the next one
    arrived; otherwise it holds an earlier one for at least a tick."""
    look, tick_ns = LookAhead(dense, sparse, step), 1000
    span = n * tick_ns * 1e-9
    poly = np.polynomial.Polynomial(coeffs)

    def move(t_ns, d):  # the d-th derivative of both joints at t_ns: (len, 2)
        t_ns = np.asarray(t_ns, dtype=float)
        clock = [t_ns / tick_ns, np.full_like(t_ns, 1e9 / tick_ns), np.zeros_like(t_ns)][d]
        return np.stack([poly.deriv(d)(t_ns * 1e-9 / span) / span**d, clock], axis=1)

    guard, messages, walls, ats, i, wall = StallGuard(2, 10**6), [], [], [], 0, 0
    while i < n:
        if wall == stall_at:
            wall += stall
        at = min(guard.choose(i, wall), n - 1)
        due = look.ticks(at, n) * tick_ns
        messages.append((at * tick_ns, due - at * tick_ns, *(move(due, d) for d in range(3))))
        walls.append(wall)
        ats.append(at)
        i, wall = at + 1, wall + 1
    t, p, v, _ = held_setpoints(np.array(walls) * tick_ns, *pad(messages, m=2))
    assert np.all(np.diff(t) > 0)
    # how far each message arriving within the move had to reach: to the tick before the next one
    # arrived (or the move's end)
    reach = max((min(w - 1, n - 1) - a for w, a, w0 in zip(walls[1:] + [n], ats, walls) if w0 <= n - 1), default=0)
    ticks = np.arange(walls[0], n)
    held = p[np.searchsorted(t, ticks * tick_ns, side="right") - 1]
    on_the_move = np.allclose(held[:, 1], ticks, rtol=0, atol=1e-6)
    assert on_the_move == (reach <= look.horizon), (reach, look.horizon)
    if on_the_move:  # and whatever it holds within the move is the move then
        scale = 1.0 + np.max(np.abs(coeffs))
        within = t <= (n - 1) * tick_ns
        assert np.allclose(p[within, 0], move(t[within], 0)[:, 0], rtol=0, atol=1e-9 * scale)
        assert np.allclose(v[within, 0], move(t[within], 1)[:, 0], rtol=0, atol=1e-6 * scale / span)
