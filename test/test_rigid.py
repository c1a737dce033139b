import math

import numpy as np
import pytest

from flexmove_ros.core.planning import Limits, plan_rigid, plan_sine, plan_stop
from flexmove_ros.core.rigid import RigidProfile

START, GOAL = np.array([-0.205, 0, 0]), np.array([0.205, 0, 0])


def test_rigid_move_respects_limits_and_ends_at_rest():
    prof = RigidProfile.move(0.41, 1.0, 10.0, 200.0)
    t = np.linspace(-0.1, prof.duration + 0.1, 20001)
    s, v, a = prof.sample(t)
    assert s[0] == 0 and s[-1] == 0.41 and v[-1] == 0 and a[-1] == 0
    assert np.max(np.abs(v)) <= 1.0 + 1e-9 and np.max(np.abs(a)) <= 10.0 + 1e-9
    jerk = np.diff(a) / np.diff(t)
    assert np.max(np.abs(jerk)) <= 200.0 * 1.01
    # time-optimal: no slower than a bang-bang bound, far faster than the n = 2 sine move
    assert prof.duration >= 0.41 / 1.0
    assert prof.duration < 0.5 * 2 * 2 * np.pi / 5.78


def test_stop_from_a_moving_state():
    prof = RigidProfile.stop(0.1, 0.3, -0.5, 1.0, 10.0, 200.0)
    s, v, a = prof.sample(np.array([0.0, prof.duration]))
    assert s[0] == pytest.approx(0.1) and v[0] == pytest.approx(0.3) and a[0] == pytest.approx(-0.5)
    assert v[1] == 0 and a[1] == 0 and prof.distance > 0.1


def test_plan_rigid_holds_actuator_limits(robot, limits):
    tight = Limits(**{**limits.__dict__, "actuator_max_acceleration": 4.0})
    traj = plan_rigid(robot, tight, START, GOAL)
    assert np.max(traj.actuator_peaks()[1]) <= 4.0
    assert np.array_equal(traj.position[-1], GOAL)
    assert traj.duration > plan_rigid(robot, limits, START, GOAL).duration


def test_plan_stop_continues_the_state_and_stops_early(robot, limits):
    traj = plan_sine(robot, limits, START, GOAL, 5.78)
    i = traj.t.size // 3
    stop = plan_stop(robot, limits, traj, i)
    assert stop.t[0] == traj.t[i]
    assert np.allclose(stop.position[0], traj.position[i], atol=1e-12)
    assert np.allclose(stop.velocity[0], traj.velocity[i], atol=1e-12)
    assert np.allclose(stop.acceleration[0], traj.acceleration[i], atol=1e-9)
    assert np.allclose(stop.velocity[-1], 0) and np.allclose(stop.acceleration[-1], 0)
    assert stop.position[-1][0] < GOAL[0] and stop.t[-1] < traj.t[-1]
    assert np.max(stop.actuator_peaks()[1]) <= limits.actuator_max_acceleration


def test_joined_and_remainder_keep_every_sample_array(robot, limits):
    from flexmove_ros.core.planning import SAMPLE_FIELDS, joined, remainder

    traj = plan_sine(robot, limits, START, GOAL, 5.78)
    i = traj.t.size // 2
    stop = plan_stop(robot, limits, traj, i)
    whole = joined(traj, i, stop)
    rest = remainder(traj, i)
    for f in SAMPLE_FIELDS:
        assert np.array_equal(getattr(whole, f), np.concatenate([getattr(traj, f)[:i], getattr(stop, f)]))
        assert np.array_equal(getattr(rest, f), getattr(traj, f)[i:])
    assert np.array_equal(whole.goal, stop.position[-1]) and np.array_equal(rest.goal, traj.goal)


def test_a_stop_asked_outside_the_move_stops_from_its_first_or_last_sample(robot, limits):
    traj = plan_sine(robot, limits, [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0], 5.78)
    first, last = plan_stop(robot, limits, traj, 0), plan_stop(robot, limits, traj, traj.t.size - 1)
    for asked, like in ((-7, first), (traj.t.size + 3, last), (traj.t.size, last)):
        stop = plan_stop(robot, limits, traj, asked)
        np.testing.assert_array_equal(stop.t, like.t)
        np.testing.assert_array_equal(stop.position, like.position)
    # from the first sample the robot is at rest at the start; from the last, at rest at the goal
    assert first.t[0] == traj.t[0] and np.allclose(first.position, traj.start, atol=1e-12)
    assert last.t[0] == traj.t[-1] and np.allclose(last.position, traj.goal, atol=1e-12)
    second = plan_stop(robot, limits, traj, 1)
    assert second.t[0] == traj.t[1]


def test_the_peaks_are_each_actuators_own_and_the_rigid_move_is_sampled_at_1500_hz(robot, limits):
    traj = plan_rigid(robot, limits, [-0.1, -0.05, 0.02], [0.1, 0.08, -0.03])
    assert np.diff(traj.t) == pytest.approx(1 / 1500.0) and traj.rate_hz == 1500.0
    vpeak, apeak = traj.actuator_peaks()
    np.testing.assert_array_equal(vpeak, np.abs(traj.joint_velocity).max(axis=0))
    np.testing.assert_array_equal(apeak, np.abs(traj.joint_acceleration).max(axis=0))
    assert vpeak.shape == apeak.shape == (3,) and len(set(vpeak.tolist())) == 3


@pytest.mark.parametrize("which", ["velocity", "acceleration"])
def test_a_rigid_move_slows_until_the_binding_actuator_limit_holds(robot, which):
    """Cartesian limits far above what one actuator allows: the move is scaled down by that actuator's
    own ratio until it holds, not by a fixed step (which would run out of attempts)."""
    slow = {"velocity": (0.05, 50.0), "acceleration": (5.0, 0.2)}[which]
    lim = Limits(1.0, 10.0, 200.0, *slow)
    traj = plan_rigid(robot, lim, [-0.1, 0.0, 0.0], [0.1, 0.0, 0.0])
    vpeak, apeak = traj.actuator_peaks()
    assert np.max(vpeak) <= lim.actuator_max_velocity * (1 + 1e-9)
    assert np.max(apeak) <= lim.actuator_max_acceleration * (1 + 1e-9)
    binding = (
        np.max(vpeak) / lim.actuator_max_velocity
        if which == "velocity"
        else np.max(apeak) / lim.actuator_max_acceleration
    )
    assert binding > 0.8  # close to the limit, not far below it


def test_a_rigid_profile_refuses_each_limit_with_its_unit():
    for args, why in [
        ((0.0, 1.0, 10.0, 200.0), "distance must be a finite number > 0 m, got 0.0"),
        ((0.4, -1.0, 10.0, 200.0), "max_velocity must be a finite number > 0 m/s, got -1.0"),
        ((0.4, 1.0, 0.0, 200.0), "max_acceleration must be a finite number > 0 m/s^2, got 0.0"),
        ((0.4, 1.0, 10.0, math.inf), "max_jerk must be a finite number > 0 m/s^3, got inf"),
    ]:
        with pytest.raises(ValueError) as err:
            RigidProfile.move(*args)
        assert str(err.value) == why


def test_a_rigid_move_that_leaves_the_workspace_is_refused_at_the_sample_that_does(robot, limits):
    """A profile longer than its line (0.2 m beyond the goal at 0.2 m) leaves the 0.25 m box: refused at
    once with the first sample outside, not slowed down (a slower move goes just as far)."""
    from flexmove_ros.core.planning import PlanningError, rigid_on_line

    calls = []

    def make(scale):
        calls.append(scale)
        return RigidProfile.move(0.4, scale * 1.0, scale * 10.0, scale * 200.0)

    with pytest.raises(PlanningError, match=r"^sample at t = \d\.\d{4} s: point \(0\.25\d*, 0, 0\) m is outside"):
        rigid_on_line(robot, limits, [0.0, 0.0, 0.0], [0.2, 0.0, 0.0], make, 1500.0)
    assert calls == [1.0]
