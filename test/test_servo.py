"""The simulated robot's position servos, and the rig that obeys setpoints, against closed forms and an
independent discretisation."""

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import cont2discrete

from flexmove_ros.core.planning import plan_sine
from flexmove_ros.core.servo import ServoAxes, loop_frequency
from flexmove_ros.core.simulation import RigConfig, VirtualRig

START = 1_800_000_000 * 10**9


def test_bandwidth_is_the_minus_3_db_frequency():
    for f in (0.5, 5.0, 50.0, 400.0):  # a slow loop below 1 Hz too
        w = loop_frequency(f)
        s = 2j * math.pi * f
        assert abs(w * w / (s + w) ** 2) == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    with pytest.raises(ValueError):
        loop_frequency(0.0)


@pytest.mark.parametrize("h", [1e-7, 3.3e-4, 6.67e-4, 0.01, 0.2])
def test_closed_form_step_is_the_matrix_exponential(h):
    servo = ServoAxes(50.0)
    m = np.zeros((3, 3))
    m[:2, :2] = servo.a
    m[1, 2] = 1.0
    e = expm(m * h)
    phi, gamma = servo.transition(h)
    assert np.allclose(phi, e[:2, :2], rtol=1e-10, atol=1e-14)
    assert np.allclose(gamma, e[:2, 2], rtol=1e-10, atol=1e-18)


def test_step_response_is_critically_damped_and_holds_between_setpoints():
    servo = ServoAxes(30.0, n=3)
    servo.reset([0.0, 0.1, -0.2])
    servo.command([0.01, 0.1, -0.2])
    w = servo.w
    t = 0.0
    for h_ns in [100_000, 250_000, 1_000_000, 3_000_000, 20_000_000]:
        servo.advance(h_ns)
        t += h_ns * 1e-9
        expected = 0.01 * (1 - (1 + w * t) * math.exp(-w * t))  # no overshoot
        assert servo.position[0] == pytest.approx(expected, rel=1e-9, abs=1e-15)
        assert servo.velocity[0] == pytest.approx(0.01 * w * w * t * math.exp(-w * t), rel=1e-9, abs=1e-15)
        assert servo.position[1:] == pytest.approx([0.1, -0.2], abs=1e-15)  # the others hold theirs


def test_feed_forward_tracks_a_ramp_without_lag():
    """With velocity feed-forward a ramp is followed exactly once the start transient has gone; without
    it, the loop lags by 2/w."""
    for ff, _lag in ((True, 0.0), (False, None)):
        servo = ServoAxes(50.0, feed_forward=ff, n=1)
        servo.reset([0.0])
        v = 0.3
        h = 100_000
        for i in range(1, 4001):  # 0.4 s of a ramp, setpoints every 0.1 ms
            servo.command([v * i * h * 1e-9], [v], [0.0])
            servo.advance(h)
        t = 4001 * h * 1e-9
        error = v * (t - h * 1e-9) - servo.position[0]
        if ff:
            assert abs(error) < v * h * 1e-9  # within one setpoint step of the held setpoint
        else:
            assert error == pytest.approx(v * 2 / servo.w, rel=0.05)


def test_acceleration_feed_forward_removes_the_lag_a_over_w_squared():
    """x = a t^2 / 2 commanded with its velocity and acceleration is followed within a setpoint step;
    with its velocity alone (no acceleration given), e'' + 2 w e' + w^2 e = a leaves it a / w^2
    further behind."""
    a, h = 2.0, 100_000
    errors = []
    for given in (True, False):
        servo = ServoAxes(50.0, feed_forward=True, n=1)
        servo.reset([0.0])
        for i in range(1, 4001):  # 0.4 s, setpoints every 0.1 ms
            t = i * h * 1e-9
            servo.command([a * t * t / 2], [a * t], [a] if given else None)
            servo.advance(h)
        errors.append(a * t * t / 2 - servo.position[0])
    assert abs(errors[0]) <= a * t * h * 1e-9  # within one setpoint step (the held velocity carries it on)
    assert errors[1] - errors[0] == pytest.approx(a / servo.w**2, rel=0.01)


def test_rig_along_x_matches_an_independent_zoh_discretisation(robot, limits):
    """Along x through the isotropic point, the x actuator drives the platform's x one to one, so the
    chain setpoint -> servo -> base acceleration -> object is the linear system (rho, rho', x, x')
    under a zero-order hold; scipy's cont2discrete discretises it independently of the rig's code."""
    k, zeta, bw = 6.3, 0.01, 20.0
    traj = plan_sine(robot, limits, [-0.2, 0, 0], [0.2, 0, 0], 5.78)
    rig = VirtualRig(robot, RigConfig(natural_frequency=k, damping_ratio=zeta, servo_bandwidth_hz=bw))
    period = 666_667
    t_ns = START + np.arange(traj.t.size) * period
    rig.command(t_ns, traj.joint_position)
    grid = START + np.arange(traj.t.size + 3000) * period
    _, _, tip = rig.samples(grid)
    w = loop_frequency(bw)
    # state (rho, rho', x, x'): rho'' = w^2 (r - rho) - 2 w rho', x'' = -rho'' - 2 zeta k x' - k^2 x
    a = np.array([[0, 1, 0, 0], [-w * w, -2 * w, 0, 0], [0, 0, 0, 1], [w * w, 2 * w, -k * k, -2 * zeta * k]])
    b = np.array([[0], [w * w], [0], [-w * w]])
    ad, bd, *_ = cont2discrete((a, b, np.eye(4), np.zeros((4, 1))), period * 1e-9, method="zoh")
    r = traj.joint_position[:, 0] - traj.joint_position[0, 0]
    r = np.concatenate([r, np.full(3000, r[-1])])
    s = np.zeros(4)
    ref = np.empty(grid.size)
    for i in range(grid.size):
        ref[i] = -(k * k * s[2] + 2 * zeta * k * s[3])
        s = ad @ s + bd[:, 0] * r[i]
    assert np.max(np.abs(tip - ref)) < 2e-3 * np.max(np.abs(ref))
    after = grid > t_ns[-1] + 50_000_000
    assert np.max(np.abs(tip[after])) == pytest.approx(np.max(np.abs(ref[after])), rel=2e-3)


def _residual(robot, traj, k_true, keep=None, **command):
    rig = VirtualRig(robot, RigConfig(natural_frequency=k_true, damping_ratio=0.0, **command.pop("config", {})))
    t_ns = START + np.round(traj.t * 1e9).astype(np.int64)
    keep = np.ones(t_ns.size, bool) if keep is None else keep
    rig.command(t_ns[keep], traj.joint_position[keep], **{k: v[keep] for k, v in command.items()})
    grid = START - 10**8 + np.arange(0, int((traj.t[-1] + 1.0) * 1500)) * 666_667
    rig.samples(grid)
    x, xd = rig.plant.state
    return math.hypot(x, xd / k_true)


def test_the_rig_obeys_positions_not_the_feed_forward_fields(robot, limits):
    traj = plan_sine(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78)
    k = 5.78 * 1.1
    closed = traj.profile.residual(k)
    honest = _residual(robot, traj, k, velocities=traj.joint_velocity, accelerations=traj.joint_acceleration)
    zeros = _residual(robot, traj, k, velocities=0 * traj.joint_velocity, accelerations=0 * traj.joint_acceleration)
    assert zeros == pytest.approx(honest, rel=1e-12)
    # the servo keeps the move's spectral zero and changes the rest by |H(ik)| = 1 / (1 + (k/w)^2)
    w = loop_frequency(50.0)
    assert honest == pytest.approx(closed / (1 + (k / w) ** 2), rel=1e-4)
    assert _residual(robot, traj, 5.78) < 1e-3 * closed
    # with feed-forward the rig follows the fields too
    ff = _residual(
        robot,
        traj,
        k,
        velocities=traj.joint_velocity,
        accelerations=traj.joint_acceleration,
        config={"feed_forward": True},
    )
    assert ff == pytest.approx(closed, rel=1e-3)


def test_skipped_setpoints_are_held(robot, limits):
    """A skipped setpoint is a held one.  Every 20th skipped is a delay of 1/20 of a tick on average
    and keeps the move's spectral zero; 5 % skipped in one block is a stall followed by a jump."""
    traj = plan_sine(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78)
    k = 5.78 * 1.1
    honest = _residual(robot, traj, k)
    every = np.ones(traj.t.size, bool)
    every[19::20] = False
    assert _residual(robot, traj, k, keep=every) == pytest.approx(honest, rel=1e-3)
    assert _residual(robot, traj, 5.78, keep=every) < 1e-3 * honest
    block = np.ones(traj.t.size, bool)
    n = traj.t.size
    block[n // 2 : n // 2 + n // 20] = False
    # the stall (0.11 s held) and the jump at its end (43 mm at 0.38 m/s) leave the object swinging
    assert _residual(robot, traj, 5.78, keep=block) > 5e-3


def test_a_command_replaces_the_queued_future_and_late_ones_count(robot, limits):
    traj = plan_sine(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78)
    rig = VirtualRig(robot, RigConfig(natural_frequency=5.78, damping_ratio=0.0))
    t_ns = START + np.round(traj.t * 1e9).astype(np.int64)
    assert rig.command(t_ns, traj.joint_position) == traj.t.size
    # a new command from half-way: the rest of the old one is dropped
    half = traj.t.size // 2
    hold = np.repeat(traj.joint_position[half : half + 1], 10, axis=0)
    rig.command(t_ns[half : half + 10], hold)
    rig.samples(START + np.arange(0, 4 * 1500) * 666_667)
    assert rig.actual_positions == pytest.approx(traj.joint_position[half], abs=1e-9)
    assert rig.late == 0
    rig.command([START], [traj.joint_position[0]])  # long simulated: takes effect now, counted late
    assert rig.late == 1
    # nonsense is refused and counted, the rest taken
    bad = traj.joint_position[:3].copy()
    bad[1, 0] = np.nan
    bad[2] = [5.0, 5.0, 5.0]  # out of reach
    assert rig.command(START + 10**10 + np.arange(3), bad) == 1
    assert rig.rejected == 2
    assert rig.command(START + 2 * 10**10 + np.arange(2), bad[1:]) == 0
    assert rig.rejected == 4  # counted over the rig's life, not per command


def test_actuators_at_looks_ahead_as_the_simulation_then_goes(robot, limits):
    """What the rig reports now (``actuators_at``, ahead of its samples) is where its samples then
    find the actuators, through a move, a replacing batch and a re-sync; the looking ahead changes
    nothing in the simulation."""
    traj = plan_sine(robot, limits, [-0.1, 0.0, 0.0], [0.1, 0.0, 0.0], 5.78, 2, 1500.0)
    t_ns = 10**9 + np.round(traj.t * 1e9).astype(np.int64)
    home = [-0.1, 0.0, 0.0]
    rig = VirtualRig(robot, RigConfig(natural_frequency=6.0), home=home)
    twin = VirtualRig(robot, RigConfig(natural_frequency=6.0), home=home)
    p0, v0 = rig.actuators_at(0)
    assert np.allclose(p0, robot.inverse(np.array(home))) and np.all(v0 == 0.0)
    for r in (rig, twin):
        r.command(t_ns, traj.joint_position)
    grid = np.arange(0, 4 * 10**9, 666_667, dtype=np.int64)
    looked, stopped = [], False
    for i, upto in enumerate(range(0, grid.size, 750)):  # 0.5 s of samples a call, looking 0.3 s ahead
        chunk = grid[upto : upto + 750]
        if i == 2:  # a batch replaces the rest of the move: a stop where the robot is
            stop_at = int(chunk[0]) + 100_000_000
            for r in (rig, twin):
                r.command([stop_at], [traj.joint_position[traj.t.size // 2]])
            stopped = True
        if chunk.size == 0:
            break
        ahead = int(chunk[-1]) + 300_000_000
        got = rig.actuators_at(ahead)
        looked.append((ahead, stopped, got[0].copy(), got[1].copy()))
        rig.samples(chunk)
        twin.samples(chunk)
    a_true = twin.samples(np.array([grid[-1] + 10**6]))[2]
    assert np.array_equal(rig.samples(np.array([grid[-1] + 10**6]))[2], a_true)  # unchanged by looking
    # each look ahead against a fresh rig simulated up to that time with the setpoints it then had
    assert len(looked) == 8
    for ahead, with_stop, pos, vel in looked:
        check = VirtualRig(robot, RigConfig(natural_frequency=6.0), home=home)
        check.command(t_ns, traj.joint_position)
        if with_stop:
            check.command([stop_at], [traj.joint_position[traj.t.size // 2]])
        check.samples(np.r_[grid[grid < ahead], ahead])
        assert np.allclose(pos, check.servo.position, atol=1e-12), ahead
        assert np.allclose(vel, check.servo.velocity, atol=1e-9), ahead


def test_actuators_at_with_feed_forward_forward_back_and_again(robot, limits):
    """With the setpoints' velocities and accelerations fed forward, a look ahead at any time, later,
    earlier or the same again, is where a fresh rig simulated to that time finds the actuators."""
    traj = plan_sine(robot, limits, [-0.1, 0.0, 0.0], [0.1, 0.0, 0.0], 5.78, 2, 1500.0)
    config = RigConfig(natural_frequency=6.0, feed_forward=True)
    home = [-0.1, 0.0, 0.0]

    def loaded():
        r = VirtualRig(robot, config, home=home)
        r.add_move(10**9, traj.t, traj.joint_position, traj.joint_velocity, traj.joint_acceleration)
        return r

    rig = loaded()
    grid = np.arange(0, 4 * 10**9, 666_667, dtype=np.int64)
    rig.samples(grid[grid < 1_500_000_000])
    for ahead in (1_800_000_000, 2_400_000_000, 1_900_000_000, 1_900_000_000, 2_000_333_333, 3_900_000_000):
        pos, vel = (x.copy() for x in rig.actuators_at(ahead))
        check = loaded()
        check.samples(np.r_[grid[grid < ahead], ahead])
        assert np.allclose(pos, check.servo.position, atol=1e-12), ahead
        assert np.allclose(vel, check.servo.velocity, atol=1e-9), ahead
    # without feed forward the same setpoints are followed otherwise
    plain = VirtualRig(robot, RigConfig(natural_frequency=6.0), home=home)
    plain.add_move(10**9, traj.t, traj.joint_position, traj.joint_velocity, traj.joint_acceleration)
    assert not np.allclose(plain.actuators_at(2_000_000_000)[1], rig.actuators_at(2_000_000_000)[1], atol=1e-6)


def test_a_move_added_after_its_start_was_simulated_queues_only_what_is_ahead(robot, limits):
    traj = plan_sine(robot, limits, [-0.1, 0.0, 0.0], [0.1, 0.0, 0.0], 5.78, 2, 1500.0)
    rig = VirtualRig(robot, RigConfig(natural_frequency=6.0), home=[-0.1, 0.0, 0.0])
    rig.samples(np.array([10**9 + 1_000_000_000], dtype=np.int64))  # simulated 1 s into the move
    queued = rig.add_move(10**9, traj.t, traj.joint_position, traj.joint_velocity, traj.joint_acceleration)
    assert queued == np.count_nonzero(traj.t > 1.0)
    assert rig.late == traj.t.size - queued  # what was simulated without it came late
    # the same move again (a stop republishes it with its start): what is left replaced, not counted again
    assert rig.add_move(10**9, traj.t, traj.joint_position, traj.joint_velocity, traj.joint_acceleration) == queued
    assert rig.late == traj.t.size - queued
    assert (
        rig.add_move(0, traj.t[:10], traj.joint_position[:10], traj.joint_velocity[:10], traj.joint_acceleration[:10])
        == 0
    )


def test_a_setpoint_with_a_bad_velocity_or_acceleration_is_refused_alone(robot):
    rig = VirtualRig(robot, RigConfig(natural_frequency=6.0), home=[0.0, 0.0, 0.0])
    pos = np.repeat(robot.inverse(np.zeros(3))[None, :], 4, axis=0)
    vel, acc = np.zeros((4, 3)), np.zeros((4, 3))
    vel[1, 2], acc[2, 0] = np.inf, np.nan
    assert rig.command(10**9 + np.arange(4) * 10**6, pos, vel, acc) == 2
    assert rig.rejected == 2


def test_a_reset_servo_holds_its_position_until_a_setpoint_comes():
    """Reset at rest: the loop's input is that position's, so it stays there (any bandwidth)."""
    for bandwidth in (5.0, 40.0):
        servo = ServoAxes(bandwidth, n=3)
        servo.reset([0.3, -0.2, 0.1])
        for h_ns in (1_000_000, 50_000_000, 500_000_000):
            servo.advance(h_ns)
        assert servo.position == pytest.approx([0.3, -0.2, 0.1], abs=1e-12)
        assert servo.velocity == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_a_home_out_of_reach_is_refused_with_the_reason(robot):
    with pytest.raises(ValueError, match=r"^home \[5\.0, 0\.0, 0\.0\] is out of the robot's reach$"):
        VirtualRig(robot, RigConfig(natural_frequency=6.0), home=[5.0, 0.0, 0.0])
