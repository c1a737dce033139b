"""The drive's rule for messages with look-ahead (core.lookahead), and the rig that follows it."""

import numpy as np
import pytest

from flexmove_ros.core.deadlines import StallGuard
from flexmove_ros.core.lookahead import LookAhead, held_setpoints, pad, quintic
from flexmove_ros.core.planning import plan_sine
from flexmove_ros.core.simulation import RigConfig, VirtualRig
from flexmove_ros.io.config import default_params, lookahead_from_params


def _held(arrived, stamps, offsets, positions, velocities, accelerations):
    return held_setpoints(arrived, *pad(list(zip(stamps, offsets, positions, velocities, accelerations)), m=2))


START = 1_800_000_000 * 10**9
RATE = 1500.0


def _points(values, n):
    return np.array([[v, 0.0] for v in values[:n]], dtype=float)


def test_one_point_messages_are_held_from_their_arrival():
    t, pos, _vel, _ = _held(
        [10, 25, 40],
        [0, 15, 30],
        [[0], [0], [0]],
        [_points([1.0], 1), _points([2.0], 1), _points([3.0], 1)],
        [np.zeros((1, 2))] * 3,
        [np.zeros((1, 2))] * 3,
    )
    assert t.tolist() == [10, 25, 40] and pos[:, 0].tolist() == [1.0, 2.0, 3.0]


def test_the_look_ahead_is_followed_until_the_next_message_arrives():
    offs = np.array([0, 10, 20, 30])
    a = _points([1.0, 1.1, 1.2, 1.3], 4)
    b = _points([2.0, 2.1, 2.2, 2.3], 4)
    zeros = np.zeros((4, 2))
    # a stamped 100 arrives at 103; b stamped 110 arrives late, at 125: a's points at 110 and 120 are
    # followed, b takes over at its arrival with its point due then (115 <= 125 < 130: its 2nd)
    t, pos, _, _ = _held([103, 125], [100, 110], [offs, offs], [a, b], [zeros, zeros], [zeros, zeros])
    assert t.tolist() == [103, 110, 120, 125, 130, 140]
    assert pos[:, 0].tolist() == [1.0, 1.1, 1.2, 2.1, 2.2, 2.3]
    # a message that arrives before its stamp starts with its first point
    t, pos, _, _ = _held([95], [100], [offs], [a], [zeros], [zeros])
    assert t.tolist() == [95, 110, 120, 130] and pos[:, 0].tolist() == [1.0, 1.1, 1.2, 1.3]
    # arrivals out of order or equal still give increasing times
    t, _, _, _ = _held([103, 103, 90], [100, 100, 100], [offs] * 3, [a] * 3, [zeros] * 3, [zeros] * 3)
    assert np.all(np.diff(t) > 0)


def _stream(traj, lookahead, stall_at: int, stall_ticks: int, latency_ns: int = 0):
    """The messages a stream sends for ``traj`` when held back ``stall_ticks`` at tick ``stall_at``
    and catching up as the stream does (StallGuard, max_skip 2): (arrival ns, message) pairs.
    ``lookahead``: a LookAhead, or its dense points alone."""
    if not isinstance(lookahead, LookAhead):
        lookahead = LookAhead(lookahead)
    n = traj.t.size
    tick_ns = 1e9 / RATE
    guard, out, i, wall = StallGuard(2, 10_000), [], 0, 0
    while i < n:
        if wall == stall_at:
            wall += stall_ticks
        tick = min(guard.choose(i, wall), n - 1)
        ticks = lookahead.ticks(tick, n)
        stamp = START + round(tick * tick_ns)
        offsets = np.round((ticks - tick) * tick_ns).astype(np.int64)
        arrived = START + round(wall * tick_ns) + latency_ns
        out.append(
            (
                arrived,
                (
                    stamp,
                    offsets,
                    traj.joint_position[ticks],
                    traj.joint_velocity[ticks],
                    traj.joint_acceleration[ticks],
                ),
            )
        )
        i, wall = tick + 1, wall + 1
    return out


def _residual(robot, stream, k, seconds: float) -> np.ndarray:
    rig = VirtualRig(robot, RigConfig(natural_frequency=k, damping_ratio=0.0, feed_forward=True))
    rig.follow([a for a, _ in stream], [m for _, m in stream])
    assert rig.received == len(stream) and rig.rejected == 0
    grid = START + np.arange(0, round(seconds * 1500)) * 666_667
    return rig.samples(grid)[2]


@pytest.mark.parametrize("batch", [1, 7, 10_000])
def test_a_stall_shorter_than_the_look_ahead_moves_the_object_as_if_on_time(robot, limits, batch):
    traj = plan_sine(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78, rate_hz=RATE)
    seconds = traj.t[-1] + 1.0
    on_time = _residual(robot, _stream(traj, 15, 0, 0), 5.78, seconds)
    stalled = _stream(traj, 15, 600, 14)
    rig = VirtualRig(robot, RigConfig(natural_frequency=5.78, damping_ratio=0.0, feed_forward=True))
    for j in range(0, len(stalled), batch):  # as the node takes them: in batches
        chunk = stalled[j : j + batch]
        rig.follow([a for a, _ in chunk], [m for _, m in chunk])
    grid = START + np.arange(0, round(seconds * 1500)) * 666_667
    assert np.max(np.abs(rig.samples(grid)[2] - on_time)) < 1e-6 * np.max(np.abs(on_time))  # ns roundings
    # the same stall without look-ahead, or with too short a one, is felt
    for lookahead in (0, 5):
        felt = _residual(robot, _stream(traj, lookahead, 600, 14), 5.78, seconds)
        assert np.max(np.abs(felt - on_time)) > 1e-3 * np.max(np.abs(on_time))


@pytest.mark.parametrize("batch", [1, 7, 10_000])
def test_a_stall_within_the_sparse_tail_moves_the_object_as_if_on_time(robot, limits, batch):
    # 100 ms held back: beyond the dense points, within the default tail's reach; the drive follows the
    # quintic between tail points, which is the plan to within its sixth derivative
    look = lookahead_from_params(default_params("planner", ("planner.yaml",)))
    assert look.dense < 150 < look.horizon < 200
    traj = plan_sine(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78, rate_hz=RATE)
    seconds = traj.t[-1] + 1.0
    on_time = _residual(robot, _stream(traj, 15, 0, 0), 5.78, seconds)
    stalled = _stream(traj, look, 600, 150)
    rig = VirtualRig(robot, RigConfig(natural_frequency=5.78, damping_ratio=0.0, feed_forward=True))
    for j in range(0, len(stalled), batch):
        chunk = stalled[j : j + batch]
        rig.follow([a for a, _ in chunk], [m for _, m in chunk])
    grid = START + np.arange(0, round(seconds * 1500)) * 666_667
    assert np.max(np.abs(rig.samples(grid)[2] - on_time)) < 1e-6 * np.max(np.abs(on_time))
    # the dense points alone, or a stall beyond the tail, are felt
    for look_, stall in ((LookAhead(look.dense), 150), (look, 200)):
        felt = _residual(robot, _stream(traj, look_, 600, stall), 5.78, seconds)
        assert np.max(np.abs(felt - on_time)) > 1e-3 * np.max(np.abs(on_time))


def test_the_ticks_a_message_carries():
    look = LookAhead(3, 4, 5)
    assert look.horizon == 23
    assert look.ticks(10, 100).tolist() == [10, 11, 12, 13, 18, 23, 28, 33]
    # near the end: the tail stops short of the last setpoint, which is carried once the horizon reaches it
    assert look.ticks(70, 100).tolist() == [70, 71, 72, 73, 78, 83, 88, 93]
    assert look.ticks(80, 100).tolist() == [80, 81, 82, 83, 88, 93, 98, 99]
    assert look.ticks(90, 100).tolist() == [90, 91, 92, 93, 98, 99]
    assert look.ticks(97, 100).tolist() == [97, 98, 99]
    for i in range(100):  # every message: its own tick first, increasing, within the move and the horizon
        got = look.ticks(i, 100)
        assert got[0] == i and np.all(np.diff(got) > 0) and got[-1] <= min(99, i + 23)
        assert (got[-1] == 99) == (i + 23 >= 99)
        ticks, layout = look.layout(i, 100)  # what the stream builds a message from
        assert ticks.tolist() == got.tolist() and layout == tuple((got - i).tolist())
    assert LookAhead(3).ticks(10, 100).tolist() == [10, 11, 12, 13]
    assert LookAhead(3).ticks(97, 100).tolist() == [97, 98, 99] and LookAhead(3).ticks(98, 100).tolist() == [98, 99]
    assert LookAhead().ticks(10, 100).tolist() == [10]
    for bad in ((-1, 0, 1), (0, 2, 5), (2, 1, 0)):
        with pytest.raises(ValueError):
            LookAhead(*bad)


def test_quintic_is_the_polynomial_through_both_ends():
    rng = np.random.default_rng(3)
    poly = np.polynomial.Polynomial(rng.normal(size=6))  # any quintic is its own interpolant
    d1, d2 = poly.deriv(), poly.deriv(2)
    T, tau = 0.02, np.linspace(0.0, 0.02, 9)
    p, v, a = quintic(T, poly(0), d1(0), d2(0), poly(T), d1(T), d2(T), tau)
    assert np.allclose(p, poly(tau), rtol=0, atol=1e-12)
    assert np.allclose(v, d1(tau), rtol=0, atol=1e-9)
    assert np.allclose(a, d2(tau), rtol=0, atol=1e-6)


def test_the_drive_follows_the_quintic_between_sparse_points():
    # points at 0, 1, 2 ticks of 10 ns, then 12 and 22: between 2 and 12 the curve, every 10 ns
    offs = np.array([0, 10, 20, 120, 220])
    rng = np.random.default_rng(4)
    pos, vel, acc = (rng.normal(size=(5, 2)) for _ in range(3))
    t, p, v, a = _held([1000], [1000], [offs], [pos], [vel], [acc])
    assert t.tolist() == [1000 + x for x in range(0, 230, 10)]
    assert np.array_equal(p[[0, 1, 2, 12, 22]], pos)
    want = quintic(100e-9, pos[2], vel[2], acc[2], pos[3], vel[3], acc[3], (np.arange(1, 10) * 10e-9)[:, None])
    for got, w in zip((p[3:12], v[3:12], a[3:12]), want):
        assert np.allclose(got, w, rtol=1e-12, atol=1e-12)
    # a message arriving inside a span starts on the curve at its arrival, and the next message cuts it
    t2, p2, _, _ = _held([1055, 1175], [1000, 1000], [offs, offs], [pos, pos], [vel, vel], [acc, acc])
    assert t2[0] == 1055 and t2[1] == 1060 and np.all(t2[t2 < 1175] < 1175)
    mid = quintic(100e-9, pos[2], vel[2], acc[2], pos[3], vel[3], acc[3], np.array([[35e-9]]))[0]
    assert np.allclose(p2[0], mid[0])
    assert 1175 in t2.tolist() and 1120 in t2.tolist()


def test_messages_not_finite_or_out_of_reach_are_refused_whole(robot):
    rig = VirtualRig(robot, RigConfig(natural_frequency=6.0), home=[0.0, 0.0, 0.0])
    rho = robot.inverse(np.array([0.0, 0.0, 0.0]))
    good = np.array([rho, rho])
    bad = good.copy()
    bad[1, 0] = np.nan
    z = np.zeros((2, 3))
    assert rig.follow([START, START + 10], [(START, [0, 5], good, z, z), (START, [0, 5], bad, None, None)]) == 1
    assert rig.received == 1 and rig.rejected == 1 and rig.late == 0
    # a message that arrives after the rig simulated its time takes effect at once, counted late
    rig.samples(START + np.arange(1, 4) * 10**6)
    assert rig.follow([START + 2 * 10**6], [(START + 2 * 10**6, [0], good[:1], None, None)]) == 1
    assert rig.received == 2 and rig.late == 1
    # refusals are counted over the rig's life, not per batch
    assert rig.follow([START + 3 * 10**6], [(START + 3 * 10**6, [0, 5], bad, None, None)]) == 0
    assert rig.rejected == 2 and rig.received == 2
    assert rig.follow([], []) == 0 and (rig.received, rig.rejected, rig.late) == (2, 2, 1)  # an empty batch


def test_padded_stamps_keep_every_nanosecond_of_a_wall_clock_time():
    """Stamps near 1.8e18 ns (2027 in Unix time) are kept as integers: as float64 they would round to
    256 ns."""
    stamps = [1_800_000_000_000_000_001, 1_800_000_000_000_000_003]
    padded = pad([(s, [0, 5], np.zeros((2, 3)), None, None) for s in stamps])[0]
    assert padded.dtype == np.int64 and padded.tolist() == stamps
