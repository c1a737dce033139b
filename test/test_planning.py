import math
import re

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


def test_a_move_held_at_a_sample_ends_there_at_rest(robot, limits):
    from flexmove_ros.core.planning import SAMPLE_FIELDS, held_at

    traj = plan_sine(robot, limits, [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0], 5.78)
    i = traj.t.size // 3
    held = held_at(traj, i)
    assert held.t.size == i + 1 and held.t[-1] == traj.t[i]
    for f in ("t", "position", "joint_position"):
        np.testing.assert_array_equal(getattr(held, f), getattr(traj, f)[: i + 1])
    for f in ("velocity", "acceleration", "joint_velocity", "joint_acceleration"):
        np.testing.assert_array_equal(getattr(held, f)[:-1], getattr(traj, f)[:i])
        assert not np.any(getattr(held, f)[-1]) and np.any(getattr(traj, f)[i])
    np.testing.assert_array_equal(held.goal, traj.position[i])
    np.testing.assert_array_equal(traj.goal, [0.205, 0.0, 0.0])  # the original is left as it was
    assert np.any(traj.velocity[i])
    # an index past the end holds at the last sample
    last = held_at(traj, traj.t.size + 5)
    assert all(getattr(last, f).shape == getattr(traj, f).shape for f in SAMPLE_FIELDS)


@pytest.mark.parametrize("size,rate,path_rate", [(1501, 1500.0, 100.0), (3001, 1500.0, 7.3), (10, 1500.0, 1e3)])
def test_a_coarser_path_keeps_the_samples_nearest_its_grid_and_the_last(size, rate, path_rate):
    from flexmove_ros.core.planning import path_samples

    keep = path_samples(size, rate, path_rate)
    assert keep[0] == 0 and keep[-1] == size - 1 and np.all(np.diff(keep) > 0)
    # each kept sample but the last is the one nearest to a grid time j / path_rate
    t = keep[:-1] / rate
    j = np.arange(keep.size - 1)
    assert np.all(np.abs(t - j / path_rate) <= 0.5 / rate + 1e-12)
    assert keep.size - 1 == math.ceil((size - 1) / rate * path_rate - 1e-9)


def test_a_path_as_fine_as_the_samples_keeps_them_all():
    from flexmove_ros.core.planning import path_samples

    np.testing.assert_array_equal(path_samples(7, 1500.0, 1500.0), np.arange(7))
    np.testing.assert_array_equal(path_samples(7, 1500.0, 3000.0), np.arange(7))


def test_the_duration_floor_of_each_limit_alone(robot):
    """Each limit made the binding one in turn: the floor is its closed form on the line, or on the
    actuator that travels furthest."""
    from flexmove_ros.core.planning import duration_floor

    start, goal = np.array([-0.1, 0.05, 0.0]), np.array([0.1, -0.05, 0.02])
    length = float(np.linalg.norm(goal - start))
    travel = float(np.max(np.abs(robot.inverse(goal) - robot.inverse(start))))
    big = 1e6
    cases = [
        (Limits(1e-3, big, big, big, big), length / 1e-3),
        (Limits(big, 1e-3, big, big, big), 2 * math.sqrt(length / 1e-3)),
        (Limits(big, big, 1e-3, big, big), (32 * length / 1e-3) ** (1 / 3)),
        (Limits(big, big, big, 1e-3, big), travel / 1e-3),
        (Limits(big, big, big, big, 1e-3), 2 * math.sqrt(travel / 1e-3)),
    ]
    for lim, floor in cases:
        assert duration_floor(robot, lim, start, goal) == pytest.approx(floor, rel=1e-12)


@pytest.mark.parametrize("name, unit", [("velocity", "m/s"), ("acceleration", "m/s^2")])
def test_a_sampled_move_beyond_an_actuator_limit_is_named_at_its_first_sample(robot, limits, name, unit):
    """The paper's move checked against an actuator velocity (acceleration) limit below its peak: the
    violation is the first sample over it, the actuator fastest there, and the message says which
    limit, when and by how much."""
    import dataclasses

    from flexmove_ros.core.planning import check_trajectory

    traj = plan_sine(robot, limits, [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0], 5.78)
    peaks = np.abs(getattr(traj, f"joint_{name}"))
    limit = 0.5 * float(np.max(peaks))
    tight = dataclasses.replace(limits, **{f"actuator_max_{name}": limit})
    v = check_trajectory(robot, tight, traj)
    i = int(np.flatnonzero(np.max(peaks, axis=1) > limit)[0])
    j = int(np.argmax(peaks[i]))
    assert v.kind == "actuator" and v.index == i and i > 0
    assert v.message == (
        f"actuator {j} {name} {peaks[i, j]:.4g} {unit} at t = {traj.t[i]:.4f} s "
        f"exceeds actuator_max_{name} {limit:g} {unit}"
    )
    assert check_trajectory(robot, limits, traj) is None


def test_a_sampled_move_that_leaves_the_workspace_is_named_at_its_first_sample_outside(robot, limits):
    """The paper's move checked on a robot whose box ends at x = 0.1 m: refused at the first sample past
    it, with its time and the robot's own reason."""
    import dataclasses

    from flexmove_ros.core.planning import check_trajectory

    traj = plan_sine(robot, limits, [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0], 5.78)
    small = dataclasses.replace(robot, workspace_max=(0.1, robot.workspace_max[1], robot.workspace_max[2]))
    v = check_trajectory(small, limits, traj)
    i = int(np.flatnonzero(traj.position[:, 0] > 0.1 + 1e-12)[0])
    assert v.kind == "workspace" and v.index == i
    assert v.message == f"sample at t = {traj.t[i]:.4f} s: {small.check(traj.position[i])}"


def test_a_plan_too_long_to_sample_is_refused_before_it_is_sampled(robot, limits):
    from flexmove_ros.core.planning import MAX_SAMPLES, sample_count

    with pytest.raises(PlanningError) as err:
        sample_count(MAX_SAMPLES / 1500.0, 1500.0)
    seconds = MAX_SAMPLES / 1500.0
    assert str(err.value) == (
        f"a move of {seconds:.4g} s at 1500 Hz would take {MAX_SAMPLES + 1:.3g} samples, more than {MAX_SAMPLES}"
    )
    with pytest.raises(PlanningError, match="samples"):  # k = 1e-3 rad/s: a 3.5 h move
        plan_sine(robot, limits, [-0.1, 0, 0], [0.1, 0, 0], 1e-3, 0.0, 1500.0)


def test_the_paper_sine_is_sampled_at_the_streams_rate_unless_told(robot, limits):
    traj = plan_sine(robot, limits, [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0], 5.78)
    assert np.diff(traj.t) == pytest.approx(np.full(traj.t.size - 1, 1 / 1500.0), rel=1e-9)


def test_a_damped_sine_whose_correction_passes_a_limit_takes_one_period_more(robot, limits):
    """zeta = 0.1 under a 0.6 m/s^2 limit: the paper's n = 2 fits (0.545 m/s^2), but its damped
    correction peaks above the limit, so the plan is the damped sine of n = 3."""
    import dataclasses

    from flexmove_ros.core.profiles import DampedSineProfile

    slow = dataclasses.replace(limits, max_acceleration=0.6)
    assert SineProfile(0.41, 5.78, 2).peak_acceleration <= 0.6 < DampedSineProfile(0.41, 5.78, 2, 0.1).peak_acceleration
    traj = plan_sine(robot, slow, [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0], 5.78, damping_ratio=0.1)
    assert isinstance(traj.profile, DampedSineProfile) and traj.profile.periods == 3
    assert traj.profile.peak_acceleration <= 0.6


def test_a_sine_of_given_n_beyond_a_limit_is_refused_naming_it(robot, limits):
    import dataclasses

    slow = dataclasses.replace(limits, max_acceleration=0.3)
    peak = SineProfile(0.41, 5.78, 2).peak_acceleration
    with pytest.raises(PlanningError) as err:
        plan_sine(robot, slow, [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0], 5.78, periods=2)
    assert str(err.value) == f"n = 2 needs peak acceleration {peak:.4g}, above the limit 0.3"


@pytest.mark.parametrize("which", ["start", "goal"])
def test_an_endpoint_the_robot_may_not_be_at_is_refused_naming_it(robot, limits, which):
    inside, outside = [0.0, 0.0, 0.0], [0.4, 0.0, 0.0]
    ends = (outside, inside) if which == "start" else (inside, outside)
    with pytest.raises(PlanningError) as err:
        plan_sine(robot, limits, *ends, 5.78)
    assert str(err.value) == f"{which}: {robot.check(outside)}"


@pytest.mark.parametrize("which", ["start", "goal"])
@pytest.mark.parametrize(
    "bad,why", [([0.0, math.nan, 0.0], "is not finite: [0.0, nan, 0.0]"), ([0.1, 0.2], "must have 3")]
)
def test_an_endpoint_that_is_no_point_is_refused_naming_it(robot, limits, which, bad, why):
    ends = (bad, [0.1, 0.0, 0.0]) if which == "start" else ([0.1, 0.0, 0.0], bad)
    with pytest.raises(PlanningError, match=rf"^{which} {re.escape(why)}"):
        plan_sine(robot, limits, *ends, 5.78)


def test_a_move_over_the_whole_line_ends_exactly_at_its_goal(robot):
    """The last sample is the goal itself, bit for bit, where start + length * direction rounds
    elsewhere."""
    rng = np.random.default_rng(7)
    off = 0
    for _ in range(20):
        start, goal = rng.uniform(-0.15, 0.15, 3), rng.uniform(-0.15, 0.15, 3)
        length = float(np.linalg.norm(goal - start))
        traj = sample_line(robot, start, goal, SineProfile(length, 5.78, 2), 1500.0)
        assert np.array_equal(traj.position[-1], goal)
        off += not np.array_equal(start + length * ((goal - start) / length), goal)
    assert off > 0  # the rounding this guards against happens for some of these lines
