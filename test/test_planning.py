import math

import numpy as np
import pytest

from flexmove_ros.core.planning import Limits, PlanningError, plan_sine, sample_line, tick_times
from flexmove_ros.core.profiles import SineProfile

START, GOAL = np.array([-0.205, 0, 0]), np.array([0.205, 0, 0])


def test_tick_times_cover_the_move():
    t = tick_times(2.174, 1500)
    assert t[0] == 0 and t[-1] >= 2.174 and t[-2] < 2.174
    assert t.size == math.ceil(2.174 * 1500) + 1
    assert tick_times(1.0, 1000).size == 1001


def test_paper_move_is_n2_and_joint_motion_matches_ik(robot, limits):
    traj = plan_sine(robot, limits, START, GOAL, 5.78)
    assert traj.profile.periods == 2
    assert np.array_equal(traj.position[-1], GOAL)
    assert np.allclose(traj.joint_position, robot.inverse(traj.position), atol=1e-15)
    # joint velocity and acceleration agree with differentiating the joint positions
    h = 1.0 / traj.rate_hz
    inner = slice(2, -3)
    assert np.allclose(np.gradient(traj.joint_position, h, axis=0)[inner], traj.joint_velocity[inner], atol=1e-5)
    assert np.allclose(np.gradient(traj.joint_velocity, h, axis=0)[inner], traj.joint_acceleration[inner], atol=1e-3)
    assert np.allclose(traj.joint_velocity[[0, -1]], 0) and np.allclose(traj.joint_acceleration[[0, -1]], 0)


def test_actuator_limits_raise_n(robot, limits):
    base = plan_sine(robot, limits, START, GOAL, 5.78)
    vpeak, _ = base.actuator_peaks()
    tight = Limits(**{**limits.__dict__, "actuator_max_velocity": 0.6 * float(np.max(vpeak))})
    slow = plan_sine(robot, tight, START, GOAL, 5.78)
    assert slow.profile.periods > 2
    assert np.max(slow.actuator_peaks()[0]) <= tight.actuator_max_velocity
    smaller = sample_line(robot, START, GOAL, SineProfile(0.41, 5.78, slow.profile.periods - 1), 1500)
    assert np.max(smaller.actuator_peaks()[0]) > tight.actuator_max_velocity


def test_fixed_periods_honoured_or_refused(robot, limits):
    assert plan_sine(robot, limits, START, GOAL, 5.78, periods=3).profile.periods == 3
    assert plan_sine(robot, limits, START, GOAL, 5.78, periods=2.5).profile.periods == 2.5
    tight = Limits(**{**limits.__dict__, "max_velocity": 0.2})
    with pytest.raises(PlanningError, match="velocity"):
        plan_sine(robot, tight, START, GOAL, 5.78, periods=2)


@pytest.mark.parametrize(
    "start,goal,match",
    [
        (START, START, "zero-length"),
        (START, [0.4, 0, 0], "workspace"),
        ([np.nan, 0, 0], GOAL, "not finite"),
        ([0.25, 0.25, 0.0], [0.25, 0.25, 0.25], "singularity"),
    ],
)
def test_bad_moves_refused(robot, limits, start, goal, match):
    with pytest.raises(PlanningError, match=match):
        plan_sine(robot, limits, start, goal, 5.78)


def test_bad_periods_and_frequency_refused(robot, limits):
    with pytest.raises(PlanningError, match="periods"):
        plan_sine(robot, limits, START, GOAL, 5.78, periods=1.5)
    with pytest.raises(PlanningError, match="natural_frequency"):
        plan_sine(robot, limits, START, GOAL, -1.0)
