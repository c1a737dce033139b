"""Moves from a ringing object: the optimal move planned from the object's state, and settle, each
checked by an independent integration of the damped mode (solve_ivp) from that state."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexmove_ros.core.optimal import KNOT_S, plan_optimal
from flexmove_ros.core.planning import PlanningError
from flexmove_ros.core.residual import band_residual
from flexmove_ros.core.settle import plan_settle
from flexmove_ros.io.config import default_params, limits_from_params, robot_from_params

K, ZETA = 5.78, 0.005
RING = (9e-3, 0.0)  # the state a 0.2 m move with n = 2.5 leaves, about: 9 mm
A, B = np.array([0.1, 0.0, 0.0]), np.array([-0.1, 0.0, 0.0])


@pytest.fixture(scope="module")
def robot_limits():
    d = default_params("planner")
    return robot_from_params(d), limits_from_params(d)


def ode_residual(t, u, k, zeta, initial):
    """Free-swing amplitude after the base acceleration u(t) (linear between samples) from ``initial``."""
    f = lambda tt, y: [y[1], -np.interp(tt, t, u) - 2 * zeta * k * y[1] - k * k * y[0]]
    x, v = solve_ivp(f, (t[0], t[-1]), list(initial), max_step=5e-4, rtol=1e-10, atol=1e-14).y[:, -1]
    wd = k * math.sqrt(1 - zeta**2)
    return math.hypot(x, (v + zeta * k * x) / wd)


def test_the_residual_of_a_ringing_start_is_exact():
    t = np.linspace(0.0, 1.7, 2551)
    u = 2.0 * np.sin(2 * np.pi * t / 1.7)
    got = band_residual(u, t, [K * 0.97, K, K * 1.04], ZETA, RING)
    want = [ode_residual(t, u, k, ZETA, RING) for k in (K * 0.97, K, K * 1.04)]
    assert got == pytest.approx(want, rel=1e-6)


@pytest.mark.parametrize("uncertainty,tolerance", [(0.0, 1e-5), (0.05, 5e-4)])
def test_a_move_planned_from_the_ringing_state_ends_at_rest(robot_limits, uncertainty, tolerance):
    robot, limits = robot_limits
    traj = plan_optimal(robot, limits, A, B, K, ZETA, uncertainty, tolerance, initial=RING)
    t, u = traj.t, traj.acceleration @ np.array([-1.0, 0.0, 0.0])  # along the line (the flexible axis is x)
    allowed = max(tolerance, 1e-5)
    for k in np.linspace(K * (1 - uncertainty), K * (1 + uncertainty), 3 if uncertainty else 1):
        # no direction given: the state is along the line, as u is
        assert ode_residual(t, u, k, ZETA, RING) <= allowed * 1.05, k
    # the same move planned from rest leaves about the ring
    rest = plan_optimal(robot, limits, A, B, K, ZETA, uncertainty, tolerance)
    left = ode_residual(rest.t, rest.acceleration @ np.array([-1.0, 0.0, 0.0]), K, ZETA, RING)
    assert left > 5e-3
    assert np.array_equal(traj.position[-1], B) and np.allclose(traj.velocity[-1], 0)


def test_the_ringing_state_is_taken_along_the_flexible_axis(robot_limits):
    robot, limits = robot_limits
    traj = plan_optimal(robot, limits, A, B, K, ZETA, 0.0, 1e-5, initial=RING, direction=(1.0, 0.0, 0.0))
    u_axis = traj.acceleration @ np.array([1.0, 0.0, 0.0])
    assert ode_residual(traj.t, u_axis, K, ZETA, RING) <= 1.05e-5
    with pytest.raises(PlanningError, match="across the object's flexible axis"):
        plan_optimal(robot, limits, A, B, K, ZETA, 0.0, 1e-5, initial=RING, direction=(0.0, 1.0, 0.0))


def test_settle_stills_the_object_where_the_robot_is(robot_limits):
    robot, limits = robot_limits
    here = np.array([0.02, -0.01, 0.0])
    traj = plan_settle(robot, limits, here, (1.0, 0.0, 0.0), K, ZETA, RING, 0.5e-3)
    u = traj.acceleration[:, 0]
    assert ode_residual(traj.t, u, K, ZETA, RING) <= 0.5e-3 * 1.05
    assert traj.t[-1] <= 1.5 * 2 * math.pi / K  # within 1.5 natural periods
    assert np.max(np.abs(traj.position[-1] - here)) <= 1e-6 and np.allclose(traj.velocity[[0, -1]], 0)
    assert np.allclose(traj.position[:, 1:], here[1:])  # along the axis only
    vpeak, apeak = traj.actuator_peaks()
    assert np.all(vpeak <= limits.actuator_max_velocity) and np.all(apeak <= limits.actuator_max_acceleration)
    assert np.max(np.abs(u)) <= limits.max_acceleration * (1 + 1e-6)
    assert np.max(np.abs(np.diff(u))) * traj.rate_hz <= limits.max_jerk * (1 + 1e-6)
    # solved at last on a planned move's own knots, finer than the duration search's (out and back)
    assert traj.profile.h <= KNOT_S * (1 + 1e-9)


def test_settle_refuses_an_object_already_still(robot_limits):
    robot, limits = robot_limits
    with pytest.raises(PlanningError, match="already still"):
        plan_settle(robot, limits, [0.0, 0.0, 0.0], (1.0, 0.0, 0.0), K, ZETA, (1e-4, 0.0), 0.5e-3)


@pytest.mark.parametrize("state", [(0.02, 0.0), (0.0, 0.1)])
def test_a_robust_settle_leaves_the_object_still_across_the_band(robot_limits, state):
    """Settled at k alone, a 20 mm swing is left at 1.9-2.6 mm for k (1 +- 0.05); settled over that band,
    within the tolerance everywhere in it (an independent integration of the object at the band's ends)."""
    robot, limits = robot_limits
    k, zeta, tol = 5.666, 0.005, 0.5e-3
    band = np.linspace(0.95 * k, 1.05 * k, 41)
    exact = plan_settle(robot, limits, [0, 0, 0], [1, 0, 0], k, zeta, state, tol)
    robust = plan_settle(robot, limits, [0, 0, 0], [1, 0, 0], k, zeta, state, tol, uncertainty=0.05)
    assert max(band_residual(exact.acceleration[:, 0], exact.t, band, zeta, state)) > 3 * tol
    assert max(band_residual(robust.acceleration[:, 0], robust.t, band, zeta, state)) <= tol
    for kk in (0.95 * k, 1.05 * k):
        assert ode_residual(robust.t, robust.acceleration[:, 0], kk, zeta, state) <= tol * 1.01


def test_settle_refuses_with_the_reason_and_changes_nothing(robot_limits):
    robot, limits = robot_limits
    here = np.array([0.02, -0.01, 0.0])
    refusals = [
        ((np.array([math.nan, 0.0, 0.0]), (1.0, 0.0, 0.0)), r"^position"),
        ((here, (0.0, 0.0, 0.0)), r"^settle: the flexible axis must be a non-zero vector$"),
        ((here, (math.inf, 0.0, 0.0)), r"^direction"),
        ((np.array([2.0, 0.0, 0.0]), (1.0, 0.0, 0.0)), r"^settle: "),  # outside the workspace
    ]
    for (position, direction), match in refusals:
        with pytest.raises(PlanningError, match=match):
            plan_settle(robot, limits, position, direction, K, ZETA, RING, 0.5e-3)


def test_settle_refuses_an_object_within_its_tolerance_at_its_edge(robot_limits):
    """Still means a free swing at most the tolerance, over the band: at the tolerance it is refused,
    just above it a settle is planned."""
    from flexmove_ros.core.residual import free_amplitude

    robot, limits = robot_limits
    state = (0.0, 0.9e-3 * K)  # a swing that starts at the middle, moving
    amp = free_amplitude(*state, K, ZETA)
    assert amp == pytest.approx(0.9e-3, rel=1e-3)
    with pytest.raises(PlanningError) as err:
        plan_settle(robot, limits, [0.0, 0.0, 0.0], (1.0, 0.0, 0.0), K, ZETA, state, 1e-3)
    assert str(err.value) == "settle: the object is already still (within 1 mm)"
    with pytest.raises(PlanningError, match="already still"):
        plan_settle(robot, limits, [0.0, 0.0, 0.0], (1.0, 0.0, 0.0), K, ZETA, state, amp)
    traj = plan_settle(robot, limits, [0.0, 0.0, 0.0], (1.0, 0.0, 0.0), K, ZETA, state, 0.98 * amp)
    assert ode_residual(traj.t, traj.acceleration[:, 0], K, ZETA, state) <= amp
    # the swing is the damped one's: at zeta = 0.3 this state swings 1/sqrt(1 - 0.09) = 1.048 times as
    # far as an undamped reading says, so 1.02 times that reading is not still
    damped = free_amplitude(*state, K, 0.3)
    assert damped == pytest.approx(0.9e-3 / math.sqrt(1 - 0.09), rel=1e-9)
    traj = plan_settle(robot, limits, [0.0, 0.0, 0.0], (1.0, 0.0, 0.0), K, 0.3, state, 1.02 * 0.9e-3)
    assert ode_residual(traj.t, traj.acceleration[:, 0], K, 0.3, state) <= 1.02 * 0.9e-3


def test_settle_along_an_axis_of_any_length_at_the_default_rate(robot_limits):
    robot, limits = robot_limits
    here = np.array([0.02, -0.01, 0.0])
    unit = plan_settle(robot, limits, here, (1.0, 0.0, 0.0), K, ZETA, RING, 0.5e-3)
    long = plan_settle(robot, limits, here, (2.5, 0.0, 0.0), K, ZETA, RING, 0.5e-3)
    np.testing.assert_allclose(long.position, unit.position, rtol=0, atol=1e-12)
    assert unit.rate_hz == 1500.0 and np.diff(unit.t) == pytest.approx(1 / 1500.0)
    with pytest.raises(PlanningError):
        plan_settle(robot, limits, here, (1.0, 0.0, 0.0), K, ZETA, RING, 0.5e-3, max_duration=0.2)
