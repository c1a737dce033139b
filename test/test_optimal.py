"""The time-optimal robust move: physics checked by an independent ODE integration of the damped
mode on the sampled move, limits on the samples, and the duration against the other profiles."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexmove_ros.core.autoselect import plan_auto
from flexmove_ros.core.optimal import (
    KnotProfile,
    Robustness,
    SearchTimeout,
    input_weights,
    plan_optimal,
    residual_weights,
    shortest_robust_move,
)
from flexmove_ros.core.planning import PlanningError

A, B = [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0]
K, ZETA = 5.78, 0.005


def ode_residual(t, u, k, zeta):
    """Free-swing amplitude after the base acceleration u(t) (linear between samples), by solve_ivp."""
    f = lambda tt, y: [y[1], -np.interp(tt, t, u) - 2 * zeta * k * y[1] - k * k * y[0]]
    x, v = solve_ivp(f, (t[0], t[-1]), [0.0, 0.0], max_step=5e-4, rtol=1e-10, atol=1e-14).y[:, -1]
    wd = k * math.sqrt(1 - zeta**2)
    return math.hypot(x, (v + zeta * k * x) / wd)


def test_the_residual_weights_are_the_duhamel_integral():
    """|c(k) . u| / wd is the free swing of the damped mode, for any piecewise-linear u with rest ends."""
    rng = np.random.default_rng(3)
    n, h = 60, 0.02
    u = np.r_[0.0, rng.normal(size=n - 1), 0.0]
    t = np.arange(n + 1) * h
    for k in (3.0, 5.78, 9.0):
        c = residual_weights(n, h, [k], ZETA)[0]
        ours = abs(c @ u) / (k * math.sqrt(1 - ZETA**2))
        assert ours == pytest.approx(ode_residual(t, u, k, ZETA), rel=1e-6)


def test_the_input_weights_take_a_resonant_input_to_second_order_in_the_product():
    """A smooth input at the oscillator's own frequency (what large deflection's equivalent inputs drive
    mode 2 with), 1.4 ms apart at 125 rad/s: the trapezoidal weights give the Duhamel integral (closed
    form) to 0.02 %; the line between the samples, integrated exactly, loses (w h)^2 / 12 of it."""
    w, big_t = 125.0, 0.96
    t = np.linspace(0.0, big_t, 673)  # 1.43 ms apart
    e = np.sin(w * t)
    # int_0^T sin(w s) exp(i w (T - s)) ds, undamped
    exact = np.exp(1j * w * big_t) * (big_t - (1 - np.exp(-2j * w * big_t)) / (2j * w)) / 2j
    ours = (input_weights(t, [w], 0.0) @ e)[0]
    assert abs(ours - exact) < 2e-4 * abs(exact)
    line = residual_weights(t.size - 1, t[1], [w], 0.0)[0] @ e  # the line integrated exactly, its ends included
    loss = (w * t[1]) ** 2 / 12
    assert abs(abs(line) / abs(exact) - (1 - loss)) < 0.2 * loss  # the loss the weights avoid


def test_knot_profile_integrates_its_acceleration_exactly():
    u = np.r_[0.0, 3.0, 3.0, -1.0, -5.0, 0.0]
    p = KnotProfile(0.1, u)
    t = np.linspace(0, p.duration, 2001)
    s, v, a = p.sample(t)
    assert np.allclose(a[::400], u)
    assert np.allclose(np.gradient(s, t), v, atol=1e-3) and np.allclose(np.gradient(v, t), a, atol=0.2)
    assert s[-1] == pytest.approx(p.distance) and p.sample([p.duration + 1])[0][0] == p.distance


@pytest.mark.parametrize("uncertainty,tolerance,longest", [(0.05, 1e-3, 1.50), (0.0, 1e-3, 0.93), (0.10, 1e-3, 1.9)])
def test_the_optimal_move_is_robust_within_the_limits_and_short(robot, limits, uncertainty, tolerance, longest):
    traj = plan_optimal(robot, limits, A, B, K, ZETA, uncertainty, tolerance)
    t, u = traj.t, traj.acceleration[:, 0]
    allowed = 1e-5 if uncertainty == 0 else tolerance
    # the residual across the band, by an independent integration of the sampled move
    for k in np.linspace(K * (1 - uncertainty), K * (1 + uncertainty), 5 if uncertainty else 1):
        assert ode_residual(t, u, k, ZETA) <= allowed * 1.02, k
    assert traj.profile.worst_residual <= allowed
    # rest to rest, within every limit (velocity between knots included)
    assert np.array_equal(traj.position[-1], B) and np.allclose(traj.velocity[-1], 0) and u[-1] == 0
    assert np.max(traj.velocity[:, 0]) <= limits.max_velocity * (1 + 1e-6)
    assert np.min(traj.velocity[:, 0]) >= -1e-9  # it never backs up
    assert np.max(np.abs(u)) <= limits.max_acceleration * (1 + 1e-6)
    assert np.max(np.abs(np.diff(u))) * traj.rate_hz <= limits.max_jerk * (1 + 1e-6)
    vpeak, apeak = traj.actuator_peaks()
    assert np.all(vpeak <= limits.actuator_max_velocity) and np.all(apeak <= limits.actuator_max_acceleration)
    # and short: under the stated bound, and shorter than the best sine or shaped move that qualifies
    assert traj.t[-1] <= longest
    if uncertainty:
        other = plan_auto(robot, limits, A, B, K, ZETA, uncertainty, tolerance)
        assert traj.t[-1] < 0.7 * other.trajectory.t[-1]


def test_a_problem_without_a_robust_move_is_refused_with_the_reason(robot, limits):
    # the budget it names is the one it was given, not what was left of it for its last search
    with pytest.raises(PlanningError, match=r"^optimal: no optimal move found within 0\.05 s of search \(CPU time"):
        plan_optimal(robot, limits, A, B, K, ZETA, 0.5, 1e-7, max_solve_s=0.05)
    with pytest.raises(PlanningError, match="tolerance must be > 0"):
        plan_optimal(robot, limits, A, B, K, ZETA, 0.05, 0.0)
    # a move that exists, but not within 10 ms of search: the budget holds whatever the search found
    with pytest.raises(PlanningError, match=r"within 0\.01 s of search"):
        plan_optimal(robot, limits, A, B, K, ZETA, 0.05, 1e-3, max_solve_s=0.01)
    # the search alone names its own budget, as a SearchTimeout (an OptimalError)
    with pytest.raises(SearchTimeout, match=r"^no optimal move found within 0\.02 s of search \(CPU time"):
        shortest_robust_move(0.41, 1.0, 10.0, 200.0, Robustness(K, ZETA, 0.05, 1e-3), 0.5, max_solve_s=0.02)


def test_a_motion_that_returns_ends_where_it_started():
    """The program's knots of a motion out and back (settle's): held at 0 from its end on, not scaled
    onto a length; a move's knots are scaled onto its exact length."""
    from flexmove_ros.core.optimal import _knot_profile

    h = 0.02
    back = _knot_profile(h, np.array([0.0, 1.0, -1.0, -1.0, 1.0, 0.0]), 0.0)
    s, v, _ = back.sample([0.0, 2.5 * h, back.duration, back.duration + 1.0])
    assert back.distance == 0.0 and s[[0, 2, 3]].tolist() == [0.0, 0.0, 0.0] and v[3] == 0.0
    assert s[1] > 0.0  # out on the way
    forward = _knot_profile(h, np.array([0.0, 1.0, 0.0, -1.0, 0.0]), 1e-3)
    assert forward.distance == 1e-3 and forward.sample([forward.duration])[0][0] == 1e-3
    assert forward.sample([forward.duration - 1e-9])[0][0] == pytest.approx(1e-3, rel=1e-6)


def test_robustness_grid():
    assert Robustness(6.0, 0.0, 0.0, 1e-3).grid(9).tolist() == [6.0]
    assert Robustness(6.0, 0.0, 0.0, 1e-3).allowed == 1e-5
    g = Robustness(6.0, 0.0, 0.1, 1e-3).grid(5)
    assert g[0] == pytest.approx(5.4) and g[-1] == pytest.approx(6.6)


@pytest.mark.parametrize("uncertainty,tolerance", [(0.05, 1e-3), (0.0, 1e-5)])
def test_a_coarse_search_refined_costs_little_duration(uncertainty, tolerance):
    """The search on 40 ms knots, then solved again on 20 ms knots that split them, against a search on
    20 ms knots throughout: never shorter than it (it has fewer moves to choose from), at most 1 %
    longer, and its refined move keeps the residual on the 20 ms knots."""
    spec = Robustness(K, ZETA, uncertainty, tolerance)
    fine = shortest_robust_move(0.41, 1.0, 10.0, 200.0, spec, 0.5, search_knot_s=0.02)
    fast = shortest_robust_move(0.41, 1.0, 10.0, 200.0, spec, 0.5, search_knot_s=0.04)
    assert fine.duration * (1 - 0.002) <= fast.duration <= fine.duration * 1.01
    assert fast.h == pytest.approx(fast.duration / round(fast.duration / fast.h)) and fast.h < 0.021
    t = np.linspace(0.0, fast.duration, 3001)
    u = fast.sample(t)[2]
    for k in np.linspace(K * (1 - uncertainty), K * (1 + uncertainty), 3 if uncertainty else 1):
        assert ode_residual(t, u, k, ZETA) <= spec.allowed * 1.05, k


def test_a_refusal_says_what_each_mode_leaves_against_what_is_allowed():
    from flexmove_ros.core.optimal import Flexibility, _refuse

    spec = Robustness(5.78, 0.005, 0.05, 1e-3)
    found = {"linear": 1.3e-3, "large": math.nan, "higher": [0.02, 0.05]}
    with pytest.raises(PlanningError) as err:
        _refuse(found, spec, Flexibility(), 7)
    assert (
        str(err.value)
        == "optimal: the sampled move leaves 1.3 mm of mode 1 over the band, against 1 mm, after 7 searches"
    )
    large = Flexibility(1.02, ((125.0, -0.03),), large=object())
    with pytest.raises(PlanningError) as err:
        _refuse({**found, "large": 2.5e-3}, spec, large, 3)
    assert str(err.value) == (
        "optimal: the sampled move leaves 2.5 mm of mode 1 at large deflection and 0.05 m/s^2 of a higher mode "
        f"(1 mm of mode 1 reads {1e-3 * 5.78**2:.3g} m/s^2) over the band, against 1 mm, after 3 searches"
    )
    # a large-deflection residual not reached: the linear one is what is said; at exact k the floor of 0.1 mm
    exact = Robustness(5.78, 0.0, 0.0, 1e-3)
    with pytest.raises(PlanningError) as err:
        _refuse(found, exact, large, 1)
    assert str(err.value) == (
        "optimal: the sampled move leaves 1.3 mm of mode 1 and 0.05 m/s^2 of a higher mode "
        f"(0.1 mm of mode 1 reads {1e-4 * 5.78**2:.3g} m/s^2) over the band, against 0.01 mm, after 1 searches"
    )


@pytest.mark.parametrize("which,limit", [("acceleration", 3.0), ("velocity", 0.25)])
def test_an_optimal_move_keeps_to_the_actuators_limit_where_it_binds(robot, limits, which, limit):
    """An actuator limit well below what the Cartesian one implies: the move keeps to it, close to it,
    and takes longer than with the robot's own limits."""
    import dataclasses

    start, goal = np.array([-0.1, 0.05, 0.0]), np.array([0.1, -0.05, 0.0])
    slow = dataclasses.replace(limits, **{f"actuator_max_{which}": limit})
    traj = plan_optimal(robot, slow, start, goal, 5.78, 0.005, 0.05, 1e-3)
    peak = np.max(traj.actuator_peaks()[0 if which == "velocity" else 1])
    assert 0.9 * limit < peak <= limit * (1 + 1e-9)
    assert traj.duration > plan_optimal(robot, limits, start, goal, 5.78, 0.005, 0.05, 1e-3).duration


@pytest.mark.parametrize("distance", [0.002, 0.01])
def test_a_short_move_is_planned_and_robust_over_its_band(robot, limits, distance):
    """A few mm: the move never backs up, so between knots its speed is held above what the jerk may bulge
    it by; on the search's 40 ms knots that floor alone would carry it past 10 mm within a second, so the
    knots are made finer for a short move rather than every longer duration refused."""
    start, goal = [-distance / 2, 0.0, 0.0], [distance / 2, 0.0, 0.0]
    traj = plan_optimal(robot, limits, start, goal, K, ZETA, 0.05, 1e-3)
    t, u = traj.t, traj.acceleration[:, 0]
    for k in (0.95 * K, K, 1.05 * K):
        assert ode_residual(t, u, k, ZETA) <= 1e-3 * 1.02, k
    assert np.allclose(traj.position[-1], goal) and np.min(traj.velocity[:, 0]) >= -1e-9
    assert np.max(np.abs(u)) <= limits.max_acceleration * (1 + 1e-6)
    # about as short as the best sine or shaped move that qualifies (auto's other candidates): the
    # program's polygon and margins keep it within a few % of them on so short a move, not below
    shaped = plan_auto(robot, limits, start, goal, K, ZETA, 0.05, 1e-3)
    assert traj.t[-1] <= shaped.trajectory.t[-1] * 1.05


def test_a_shaped_candidate_slowed_for_the_actuators_is_judged_again_as_slowed(robot, limits):
    """With an actuator acceleration limit that binds, auto's shaped pick is the slower move the robot
    can follow, and the residual it claims is that move's (independent integration), still within the
    exact tolerance."""
    from flexmove_ros.core.autoselect import plan_shaped
    from flexmove_ros.core.planning import Limits

    start, goal = np.array([-0.1, 0.05, 0.0]), np.array([0.1, -0.05, 0.0])
    slow = Limits(limits.max_velocity, limits.max_acceleration, limits.max_jerk, limits.actuator_max_velocity, 3.0)
    choice = plan_auto(robot, slow, start, goal, K, ZETA, 0.0, 1e-3)
    # ZV, the shortest shaper, still qualifies: tuned to k and the damping, the slowed move leaves
    # nothing at exact k when judged damped as it is (judged undamped, it would seem to leave 1.4 mm)
    assert choice.candidate.name == "zv"
    free = plan_shaped(robot, limits, start, goal, K, shaper=choice.candidate.profile.name, damping_ratio=ZETA)
    assert choice.trajectory.duration > 1.05 * free.duration  # slowed
    _, apeak = choice.trajectory.actuator_peaks()
    assert np.max(apeak) <= 3.0 * (1 + 1e-9)
    d = (goal - start) / np.linalg.norm(goal - start)
    t, u = choice.trajectory.t, choice.trajectory.acceleration @ d
    # the claim is the slowed profile's closed form: it differs from its 1.5 kHz samples' by the sampling
    # (1e-6 m here), where the move it was slowed from, or the same judged undamped, is off by 1 mm
    assert choice.candidate.worst_residual == pytest.approx(ode_residual(t, u, K, ZETA), abs=2e-6)
    assert choice.candidate.worst_residual <= 1e-5


def test_an_end_state_shift_is_its_free_swing_amplitude_in_the_residual_s_measure():
    """``end_shift``'s |z| / wd is the damped free swing of (x, v): sqrt(x^2 + ((v + zeta k x) / wd)^2),
    for a heavily damped mode too (where wd is well below k)."""
    from flexmove_ros.core.optimal import end_shift

    k = np.array([3.0, 5.78, 9.0])
    x, v = np.array([0.002, -0.001, 0.0005]), np.array([0.01, 0.0, -0.02])
    for zeta in (0.0, 0.3):
        wd = k * math.sqrt(1 - zeta**2)
        z = end_shift((x, v), k, zeta)
        np.testing.assert_allclose(np.abs(z) / wd, np.hypot(x, (v + zeta * k * x) / wd), rtol=1e-12)


def test_mode_1_residuals_are_the_damped_free_swing_at_any_damping(robot, limits):
    """The paper's sine, a heavily damped mode (zeta = 0.3): mode 1's residual at each frequency times
    the participation, against an independent integration."""
    from flexmove_ros.core.optimal import mode1_residuals
    from flexmove_ros.core.planning import plan_sine

    traj = plan_sine(robot, limits, A, B, K)
    t, u = traj.t, traj.acceleration[:, 0]
    freqs = [0.9 * K, 1.2 * K]
    got = mode1_residuals(u, t, freqs, 0.3, 1.5)
    np.testing.assert_allclose(got, [1.5 * ode_residual(t, u, k, 0.3) for k in freqs], rtol=1e-5)
    # from a ringing start, what is left does not depend on where the move's clock starts
    ringing = mode1_residuals(u, t, freqs, 0.3, 1.5, initial=(1e-3, 0.0))
    assert not np.allclose(ringing, got)
    np.testing.assert_allclose(mode1_residuals(u, t + 7.0, freqs, 0.3, 1.5, initial=(1e-3, 0.0)), ringing, rtol=1e-9)


@pytest.mark.parametrize("distance", [1e-4, 5e-4])
def test_a_travel_within_the_tolerance_is_planned_in_the_default_budget(robot, limits, distance):
    """0.1 and 0.5 mm at +-5 %, 1 mm: any move that never backs up leaves at most its length, so the
    search starts just above the rigid bound (it once started a natural period later, on knots fine
    enough for a short move, and ran out of its 2 s); what it leaves is checked by integration."""
    start, goal = np.array([-distance / 2, 0.0, 0.0]), np.array([distance / 2, 0.0, 0.0])
    traj = plan_optimal(robot, limits, start, goal, K, ZETA, 0.05, 1e-3)
    t, u = traj.t, traj.acceleration[:, 0]
    assert np.min(traj.velocity[:, 0]) >= -1e-9
    assert max(ode_residual(t, u, K * f, ZETA) for f in (0.95, 1.0, 1.05)) <= distance
    assert traj.t[-1] <= 0.2  # the search's floor of four 40 ms knots, not a natural period (1.09 s)


def test_auto_screens_the_paper_sine_with_the_damping_it_is_given(limits):
    """At zeta = 0.3 a sine's residual is far from the undamped one: each sine candidate's worst over
    the band is the damped free swing's, by an independent integration, at the band's ends and k."""
    from flexmove_ros.core.autoselect import screen
    from flexmove_ros.core.profiles import SineProfile

    cands = screen(0.41, limits, K, 0.3, 0.05, 1e-3, n_min=2)
    sines = [c for c in cands if isinstance(c.profile, SineProfile)][:2]
    for c in sines:
        t = np.linspace(0.0, c.profile.duration, 3001)
        u = c.profile.sample(t)[2]
        worst = max(ode_residual(t, u, K * f, 0.3) for f in (0.95, 1.0, 1.05))
        assert c.worst_residual == pytest.approx(worst, rel=2e-3)


def test_a_move_too_short_for_any_knots_is_refused_naming_the_knots_it_would_need(robot, limits):
    """1 um within 0.1 um: held above the jerk's bulge between knots, it would need knots a fraction of
    a ms apart, more than one linear program may have; the refusal names those knots, not the search's
    40 ms.  (Within 1 mm, a travel under the tolerance, it is planned just above the rigid bound.)"""
    with pytest.raises(PlanningError, match=r"on 0\.\d+ ms knots needs \d+ knots, more than 6600$"):
        plan_optimal(robot, limits, [-5e-7, 0.0, 0.0], [5e-7, 0.0, 0.0], K, ZETA, 0.0, 1e-7)
