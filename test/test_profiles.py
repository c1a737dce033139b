import itertools
import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from flexmove_ros.core.profiles import SineProfile, minimal_periods, relative_motion
from flexmove_ros.core.residual import residual_vibration

CASES = [(0.41, 5.78, 2), (0.41, 5.78, 3), (0.12, 20.0, 2), (0.3, 2.5, 5), (1.0, 40.0, 7)]


@pytest.mark.parametrize("L,k,n", CASES)
def test_moment_ratios_and_boundaries(L, k, n):
    prof = SineProfile(L, k, n)
    t1 = prof.duration
    assert t1 == pytest.approx(2 * math.pi * n / k, rel=1e-15)
    u = lambda t: prof.sample(t)[2]
    v = lambda t: prof.sample(t)[1]
    assert quad(u, 0, t1, limit=200)[0] == pytest.approx(0.0, abs=1e-12 * L * k)
    assert quad(v, 0, t1, limit=200)[0] == pytest.approx(L, rel=1e-10)
    s, vv, a = prof.sample(np.array([0.0, t1]))
    assert s[0] == 0.0 and s[1] == pytest.approx(L, rel=1e-14)
    assert np.allclose(vv, 0.0, atol=1e-15) and np.allclose(a, 0.0, atol=1e-15)


def test_sample_holds_end_states_outside_the_move():
    prof = SineProfile(0.41, 5.78, 2)
    s, v, a = prof.sample(np.array([-1.0, prof.duration + 0.5, 100.0]))
    assert s.tolist() == [0.0, 0.41, 0.41]
    assert v.tolist() == [0.0, 0.0, 0.0] and a.tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("L,k,n", CASES)
def test_sample_is_consistent_by_differentiation_and_peaks(L, k, n):
    prof = SineProfile(L, k, n)
    t = np.linspace(0, prof.duration, 20001)
    s, v, a = prof.sample(t)
    h = t[1] - t[0]
    assert np.allclose(np.gradient(s, h)[1:-1], v[1:-1], atol=1e-6 * prof.peak_velocity)
    assert np.allclose(np.gradient(v, h)[1:-1], a[1:-1], atol=1e-6 * prof.peak_acceleration)
    jerk = prof.jerk(t)
    assert np.allclose(np.gradient(a, h)[1:-1], jerk[1:-1], atol=1e-5 * prof.peak_jerk)
    assert np.max(v) == pytest.approx(prof.peak_velocity, rel=1e-6)
    assert np.max(np.abs(a)) == pytest.approx(prof.peak_acceleration, rel=1e-6)
    assert np.max(np.abs(jerk)) == pytest.approx(prof.peak_jerk, rel=1e-12)


def _moments(prof):
    u = lambda t: prof.sample(t)[2]
    k = prof.natural_frequency
    c = quad(lambda t: u(t) * math.cos(k * t), 0, prof.duration, limit=400)[0]
    s = quad(lambda t: u(t) * math.sin(k * t), 0, prof.duration, limit=400)[0]
    return c, s


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_moment_conditions_hold_for_integer_n(n):
    prof = SineProfile(0.41, 5.78, n)
    c, s = _moments(prof)
    scale = prof.peak_acceleration * prof.duration
    assert abs(c) < 1e-10 * scale and abs(s) < 1e-10 * scale


@pytest.mark.parametrize("n", [2.25, 2.5, 3.7])
def test_moment_conditions_fail_for_non_integer_n(n):
    prof = SineProfile(0.41, 5.78, n)
    c, s = _moments(prof)
    scale = prof.peak_acceleration * prof.duration
    assert math.hypot(c, s) > 1e-3 * scale
    assert not prof.is_period_tied


@pytest.mark.parametrize("bad", [1.0, 1.999, 0.0, -3.0, float("nan"), float("inf")])
def test_periods_below_two_refused(bad):
    with pytest.raises(ValueError, match="periods"):
        SineProfile(0.41, 5.78, bad)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(distance=0.0),
        dict(distance=-1),
        dict(distance=float("nan")),
        dict(natural_frequency=0.0),
        dict(natural_frequency=float("inf")),
    ],
)
def test_bad_distance_or_frequency_refused(kwargs):
    args = dict(distance=0.41, natural_frequency=5.78, periods=2) | kwargs
    with pytest.raises(ValueError):
        SineProfile(**args)


def _ode_residual(prof, w, zeta):
    def rhs(t, y):
        u = prof.sample(np.array(t))[2]
        return [y[1], -u - 2 * zeta * w * y[1] - w * w * y[0]]

    sol = solve_ivp(rhs, (0, prof.duration), [0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-14)
    x, v = sol.y[:, -1]
    wd = w * math.sqrt(1 - zeta * zeta)
    return math.hypot(x, (v + zeta * w * x) / wd)


@pytest.mark.parametrize("L,k,n", CASES)
def test_residual_zero_at_integer_n(L, k, n):
    assert SineProfile(L, k, n).residual(k) < 1e-9 * L


@pytest.mark.parametrize("L,k,n", [(0.41, 5.78, 2), (0.2, 12.0, 3), (0.41, 5.78, 2.5)])
@pytest.mark.parametrize("ratio", [0.8, 0.9, 0.97, 1.03, 1.1, 1.3])
@pytest.mark.parametrize("zeta", [0.0, 0.02])
def test_residual_agrees_with_ode_integration(L, k, n, ratio, zeta):
    prof = SineProfile(L, k, n)
    expected = _ode_residual(prof, ratio * k, zeta)
    assert prof.residual(ratio * k, zeta) == pytest.approx(expected, rel=0.01)
    # and with the general piecewise-linear residual on a fine sampling
    t = np.linspace(0, prof.duration, 4001)
    assert residual_vibration(prof.sample(t)[2], t, ratio * k, zeta) == pytest.approx(expected, rel=0.01)


def test_residual_grows_as_true_frequency_departs():
    prof = SineProfile(0.41, 5.78, 2)
    above = [prof.residual(5.78 * (1 + e)) for e in (0.0, 0.01, 0.03, 0.05, 0.1)]
    below = [prof.residual(5.78 * (1 - e)) for e in (0.0, 0.01, 0.03, 0.05, 0.1)]
    assert all(a < b for a, b in itertools.pairwise(above))
    assert all(a < b for a, b in itertools.pairwise(below))


def test_relative_motion_matches_paper_closed_form():
    L, k, n = 0.41, 5.78, 2
    prof = SineProfile(L, k, n)
    p = k / n
    t = np.linspace(0, prof.duration, 500)
    x, v, a = relative_motion(prof, t, k)
    g = L * p * p / (2 * math.pi * (k * k - p * p))
    assert np.allclose(x, g * (p / k * np.sin(k * t) - np.sin(p * t)), atol=1e-15)
    g3 = L * p**3 / (2 * math.pi * (k * k - p * p))
    assert np.allclose(v, g3 * (np.cos(k * t) - np.cos(p * t)), atol=1e-14)
    assert np.allclose(a, g3 * (p * np.sin(p * t) - k * np.sin(k * t)), atol=1e-13)


def test_relative_motion_off_frequency_matches_ode_through_and_after_the_move():
    prof = SineProfile(0.41, 5.78, 2)
    w = 5.78 * 1.1
    t_eval = np.linspace(0, prof.duration + 3.0, 700)

    def rhs(t, y):
        return [y[1], -prof.sample(np.array(t))[2] - w * w * y[0]]

    sol = solve_ivp(rhs, (0, t_eval[-1]), [0, 0], t_eval=t_eval, method="DOP853", rtol=1e-11, atol=1e-14)
    x, v, a = relative_motion(prof, t_eval, w)
    assert np.allclose(x, sol.y[0], atol=1e-8)
    assert np.allclose(v, sol.y[1], atol=1e-7)
    u = prof.sample(t_eval)[2]
    assert np.allclose(a, -u - w * w * sol.y[0], atol=1e-6)
    after = t_eval > prof.duration
    assert np.max(np.abs(x[after])) == pytest.approx(prof.residual(w), rel=1e-3)


def test_relative_motion_at_resonance_is_finite_and_right():
    prof = SineProfile(0.41, 5.78, 2)
    w = prof.p  # the object's frequency equals the drive's
    t = np.linspace(0, prof.duration, 300)

    def rhs(t, y):
        return [y[1], -prof.sample(np.array(t))[2] - w * w * y[0]]

    sol = solve_ivp(rhs, (0, t[-1]), [0, 0], t_eval=t, method="DOP853", rtol=1e-11, atol=1e-14)
    x, v, _ = relative_motion(prof, t, w)
    assert np.allclose(x, sol.y[0], atol=1e-8)
    assert np.allclose(v, sol.y[1], atol=1e-8)


# --------------------------------------------------------------------------- minimal_periods
def _peaks(L, k, n):
    p = k / n
    return L * p / math.pi, L * p * p / (2 * math.pi), L * p**3 / (2 * math.pi)


@pytest.mark.parametrize("L,k", [(0.41, 5.78), (0.2, 30.0), (1.0, 60.0)])
@pytest.mark.parametrize("n", [2, 3, 5, 11])
@pytest.mark.parametrize("which", [0, 1, 2])
def test_minimal_periods_boundary(L, k, n, which):
    peaks = _peaks(L, k, n)
    loose = [1e9, 1e9, 1e9]
    just_above = list(loose)
    just_above[which] = peaks[which] * (1 + 1e-9)
    just_below = list(loose)
    just_below[which] = peaks[which] * (1 - 1e-9)
    assert minimal_periods(L, k, *just_above) == n
    assert minimal_periods(L, k, *just_below) == n + 1


def test_minimal_periods_never_below_two_and_jerk_optional():
    assert minimal_periods(0.41, 5.78, 100.0, 100.0) == 2
    assert minimal_periods(0.41, 5.78, 100.0, 100.0, None) == 2
    # the paper's case under moderate limits
    assert minimal_periods(0.41, 5.78, 0.2, 10.0) == math.ceil(0.41 * 5.78 / (math.pi * 0.2))


@pytest.mark.parametrize(
    "limits", [(0.0, 1.0), (1.0, -1.0), (float("nan"), 1.0), (1.0, 1.0, 0.0), (1.0, float("nan"), 1.0)]
)
def test_minimal_periods_refuses_bad_limits(limits):
    from flexmove_ros.core.profiles import TooManyPeriods

    with pytest.raises(ValueError, match="max_") as err:
        minimal_periods(0.41, 5.78, *limits)
    assert not isinstance(err.value, TooManyPeriods)  # a bad limit is not a cap that was too low


def test_minimal_periods_refuses_when_none_fits():
    """The velocity bound L k / (pi vmax) needs n = 7.54e8: beyond the cap, which says so."""
    from flexmove_ros.core.profiles import TooManyPeriods

    with pytest.raises(TooManyPeriods, match=r"^no n <= 100 respects the limits \(needs n >= 7\.543e\+08\)"):
        minimal_periods(0.41, 5.78, 1e-9, 1.0, max_periods=100)


@pytest.mark.parametrize("n", [2, 3, 5])
def test_the_damped_sine_leaves_the_damped_mode_at_rest(n):
    """Same duration as the paper's, rest to rest over L, both damped moment conditions met
    (quadrature), and no residual by an independent ODE integration; the paper's leaves mm."""
    from scipy.integrate import quad, solve_ivp

    from flexmove_ros.core.profiles import DampedSineProfile

    k, zeta, length = 5.78, 0.005, 0.41
    paper, damped = SineProfile(length, k, n), DampedSineProfile(length, k, n, zeta)
    assert damped.duration == paper.duration
    t1 = damped.duration
    u = lambda t: float(damped.sample(np.array([t]))[2][0])
    assert quad(u, 0, t1, limit=200)[0] == pytest.approx(0.0, abs=1e-12)  # ends at rest
    assert quad(lambda t: (t1 - t) * u(t), 0, t1, limit=200)[0] == pytest.approx(length, rel=1e-10)  # over L
    s, v, a = damped.sample(np.array([0.0, t1]))
    assert s[-1] == length and v[-1] == 0.0 and abs(a[0]) < 1e-12
    wd = k * math.sqrt(1 - zeta**2)
    for part in (math.cos, math.sin):  # int exp(-zeta k (t1 - t)) {cos, sin}(wd (t1 - t)) u(t) dt = 0
        m = quad(lambda t: math.exp(-zeta * k * (t1 - t)) * part(wd * (t1 - t)) * u(t), 0, t1, limit=400)[0]
        assert abs(m) < 1e-9, (part, m)

    def swing(profile):
        f = lambda t, y: [y[1], -float(profile.sample(np.array([t]))[2][0]) - 2 * zeta * k * y[1] - k * k * y[0]]
        x, xd = solve_ivp(f, (0, t1), [0.0, 0.0], max_step=2e-3, rtol=1e-11, atol=1e-14).y[:, -1]
        return math.hypot(x, (xd + zeta * k * x) / wd)

    assert swing(damped) < 1e-8  # m: < 0.01 um
    assert swing(paper) > 5e-5
    assert damped.residual(k, zeta) < 1e-8
    # the correction is small: the peaks move by about a per cent
    assert damped.peak_acceleration == pytest.approx(paper.peak_acceleration, rel=0.02)


def test_the_damped_sine_without_damping_is_the_papers():
    from flexmove_ros.core.profiles import DampedSineProfile

    t = np.linspace(0, 3, 999)
    for n in (2, 2.5):
        a, b = SineProfile(0.41, 5.78, n).sample(t), DampedSineProfile(0.41, 5.78, n, 0.0).sample(t)
        assert all(np.allclose(x, y, atol=1e-15) for x, y in zip(a, b))
    # a non-integer n is a comparison run: not corrected
    assert (
        len(DampedSineProfile(0.41, 5.78, 2.5, 0.01).sines) == 1
        and not DampedSineProfile(0.41, 5.78, 2.5, 0.01).cosines
    )


def test_plan_sine_honours_the_damping(robot, limits):
    from flexmove_ros.core.planning import plan_sine
    from flexmove_ros.core.residual import residual_vibration

    a, b = [-0.205, 0, 0], [0.205, 0, 0]
    plain = plan_sine(robot, limits, a, b, 5.78)
    corrected = plan_sine(robot, limits, a, b, 5.78, damping_ratio=0.005)
    assert corrected.t.size == plain.t.size and np.array_equal(corrected.position[-1], b)
    left = residual_vibration(corrected.acceleration[:, 0], corrected.t, 5.78, 0.005)
    assert left < 1e-5 < residual_vibration(plain.acceleration[:, 0], plain.t, 5.78, 0.005)


@pytest.mark.parametrize("zeta", [0.05, 0.3])
def test_relative_motion_of_a_damped_object_matches_ode_before_through_and_after_the_move(zeta):
    """Before the move at rest; through it the forced damped response; after it the damped free
    oscillation, against an independent integration of x'' + 2 zeta w x' + w^2 x = -u."""
    prof = SineProfile(0.41, 5.78, 2)
    w = 5.78 * 0.93
    t_eval = np.linspace(0, prof.duration + 3.0, 700)

    def rhs(t, y):
        return [y[1], -prof.sample(np.array(t))[2] - 2 * zeta * w * y[1] - w * w * y[0]]

    sol = solve_ivp(rhs, (0, t_eval[-1]), [0, 0], t_eval=t_eval, method="DOP853", rtol=1e-11, atol=1e-14)
    x, v, a = relative_motion(prof, t_eval, w, zeta)
    assert np.allclose(x, sol.y[0], rtol=0, atol=1e-8)
    assert np.allclose(v, sol.y[1], rtol=0, atol=1e-7)
    u = prof.sample(t_eval)[2]
    assert np.allclose(a, -u - 2 * zeta * w * sol.y[1] - w * w * sol.y[0], rtol=0, atol=1e-6)
    # before the move, and at its very start, nothing moves
    x0, v0, a0 = relative_motion(prof, [-1.0, -1e-3, 0.0], w, zeta)
    assert x0.tolist() == v0.tolist() == [0.0, 0.0, 0.0] and a0.tolist() == [0.0, 0.0, 0.0]
    assert x0.dtype == float


@pytest.mark.parametrize("zeta", [0.0, 0.05])
def test_the_jerk_is_the_derivative_of_the_acceleration_inside_the_move_and_zero_outside(zeta):
    from flexmove_ros.core.profiles import DampedSineProfile

    for prof in (
        SineProfile(0.41, 5.78, 2),
        DampedSineProfile(0.41, 5.78, 2, zeta),
        DampedSineProfile(0.3, 9.0, 3, zeta),
    ):
        t1, h = prof.duration, 1e-6
        t = np.linspace(0.0, t1, 301)[1:-1]
        numeric = (prof.sample(t + h)[2] - prof.sample(t - h)[2]) / (2 * h)
        np.testing.assert_allclose(prof.jerk(t), numeric, rtol=0, atol=1e-6 * prof.peak_jerk)
        # at both ends the jerk is the one inside (inclusive), just outside it is 0
        inside = prof.jerk(np.array([0.0, t1]))
        np.testing.assert_allclose(
            inside, [(prof.sample(h)[2] - 0.0) / h, (0.0 - prof.sample(t1 - h)[2]) / h], rtol=1e-4
        )
        assert prof.jerk(np.array([-1e-9, t1 + 1e-9])).tolist() == [0.0, 0.0]
        assert prof.jerk([0.0]).dtype == float


def test_a_damped_sine_at_rest_before_and_after_and_its_peaks():
    from flexmove_ros.core.profiles import DampedSineProfile

    prof = DampedSineProfile(0.41, 5.78, 2, 0.05)
    assert type(DampedSineProfile(0.41, 5.78, 2, 0).damping_ratio) is float and prof.damping_ratio == 0.05
    s, v, a = prof.sample(np.array([-0.5, 0.0, prof.duration, prof.duration + 1.0]))
    assert s.tolist() == [0.0, 0.0, 0.41, 0.41] and v.tolist() == a.tolist() == [0.0] * 4
    dense = np.linspace(0.0, prof.duration, 200001)
    _, v, a = prof.sample(dense)
    assert prof.peak_velocity == pytest.approx(np.max(np.abs(v)), rel=1e-7)
    assert prof.peak_acceleration == pytest.approx(np.max(np.abs(a)), rel=1e-7)
    assert prof.peak_jerk == pytest.approx(np.max(np.abs(prof.jerk(dense))), rel=1e-7)
    # the residual's damping defaults to none: on an undamped object, the correction leaves a little
    assert prof.residual(5.78) == prof.residual(5.78, 0.0) > 1e-5
    assert prof.residual(5.78, 0.05) < 1e-9


def test_the_damped_sines_velocity_and_position_integrate_its_acceleration():
    from scipy.integrate import cumulative_trapezoid

    from flexmove_ros.core.profiles import DampedSineProfile

    prof = DampedSineProfile(0.41, 5.78, 3, 0.08)
    assert prof.cosines  # the correction's cosine terms are there
    t = np.linspace(0.0, prof.duration, 400001)
    s, v, a = prof.sample(t)
    np.testing.assert_allclose(v, cumulative_trapezoid(a, t, initial=0.0), rtol=0, atol=1e-9)
    np.testing.assert_allclose(s, cumulative_trapezoid(v, t, initial=0.0), rtol=0, atol=1e-9)
    assert s[-1] == 0.41 and abs(v[-2]) < 1e-6


def test_minimal_periods_refuses_each_limit_with_its_unit():
    for args, why in [
        ((0.0, 5.78, 1.0, 10.0, 200.0), "distance must be a finite number > 0 m, got 0.0"),
        ((0.41, 5.78, 0.0, 10.0, 200.0), "max_velocity must be a finite number > 0 m/s, got 0.0"),
        ((0.41, 5.78, 1.0, -1.0, 200.0), "max_acceleration must be a finite number > 0 m/s^2, got -1.0"),
        ((0.41, 5.78, 1.0, 10.0, 0.0), "max_jerk must be a finite number > 0 m/s^3, got 0.0"),
    ]:
        with pytest.raises(ValueError) as err:
            minimal_periods(*args)
        assert str(err.value) == why


def test_a_sine_profile_refuses_a_distance_with_its_unit():
    with pytest.raises(ValueError) as err:
        SineProfile(0.0, 5.78, 2)
    assert str(err.value) == "distance must be a finite number > 0 m, got 0.0"
