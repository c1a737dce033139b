"""The drive's rule for messages with look-ahead (core.lookahead), and the rig that follows it."""

import numpy as np
import pytest

from flexmove_ros.core.deadlines import StallGuard
from flexmove_ros.core.lookahead import held_setpoints, pad
from flexmove_ros.core.planning import plan_sine
from flexmove_ros.core.simulation import RigConfig, VirtualRig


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


def _stream(traj, lookahead: int, stall_at: int, stall_ticks: int, latency_ns: int = 0):
    """The messages a stream sends for ``traj`` when held back ``stall_ticks`` at tick ``stall_at``
    and catching up as the stream does (StallGuard, max_skip 2): (arrival ns, message) pairs."""
    n = traj.t.size
    tick_ns = 1e9 / RATE
    guard, out, i, wall = StallGuard(2, 10_000), [], 0, 0
    while i < n:
        if wall == stall_at:
            wall += stall_ticks
        tick = min(guard.choose(i, wall), n - 1)
        end = min(tick + 1 + lookahead, n)
        stamp = START + round(tick * tick_ns)
        offsets = np.round(np.arange(end - tick) * tick_ns).astype(np.int64)
        arrived = START + round(wall * tick_ns) + latency_ns
        out.append(
            (
                arrived,
                (
                    stamp,
                    offsets,
                    traj.joint_position[tick:end],
                    traj.joint_velocity[tick:end],
                    traj.joint_acceleration[tick:end],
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


def test_messages_not_finite_or_out_of_reach_are_refused_whole(robot):
    rig = VirtualRig(robot, RigConfig(natural_frequency=6.0), home=[0.0, 0.0, 0.0])
    rho = robot.inverse(np.array([0.0, 0.0, 0.0]))
    good = np.array([rho, rho])
    bad = good.copy()
    bad[1, 0] = np.nan
    z = np.zeros((2, 3))
    assert rig.follow([START, START + 10], [(START, [0, 5], good, z, z), (START, [0, 5], bad, None, None)]) == 1
    assert rig.received == 1 and rig.rejected == 1
