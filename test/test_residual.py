import itertools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexmove_ros.core.residual import end_state, free_amplitude, residual_vibration


def _ode_end_state(t, u, k, zeta):
    """Independent integration of x'' + 2 zeta k x' + k^2 x = -u with u linearly interpolated."""

    def rhs(tt, y):
        return [y[1], -np.interp(tt, t, u) - 2 * zeta * k * y[1] - k * k * y[0]]

    # integrate segment by segment so the kinks of the interpolant are honoured
    y = np.zeros(2)
    for a, b in itertools.pairwise(t):
        y = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-15).y[:, -1]
    return y


@pytest.mark.parametrize("zeta", [0.0, 0.01, 0.3])
def test_exact_for_piecewise_linear_input_on_a_coarse_irregular_grid(zeta):
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.05, 0.4, 12))
    u = rng.normal(0, 2.0, t.size)
    k = 7.0
    x, v = end_state(u, t, k, zeta)
    xe, ve = _ode_end_state(t, u, k, zeta)
    assert x == pytest.approx(xe, rel=1e-8, abs=1e-13)
    assert v == pytest.approx(ve, rel=1e-8, abs=1e-12)


def test_step_response_closed_form():
    # a constant acceleration held for T from rest: x = -u/k^2 (1 - cos kT), v = -u/k sin kT
    k, u0, big_t = 3.0, 1.5, 1.234
    t = np.array([0.0, big_t])
    x, v = end_state([u0, u0], t, k)
    assert x == pytest.approx(-u0 / k**2 * (1 - math.cos(k * big_t)), rel=1e-13)
    assert v == pytest.approx(-u0 / k * math.sin(k * big_t), rel=1e-13)


def test_free_amplitude_undamped_and_damped():
    assert free_amplitude(0.003, 0.0, 5.0) == pytest.approx(0.003)
    assert free_amplitude(0.0, 0.02, 5.0) == pytest.approx(0.004)
    # damped: x(t) = A e^{-zeta k t} cos(wd t) starts with amplitude A
    k, zeta, amp = 5.0, 0.1, 0.01
    assert free_amplitude(amp, -zeta * k * amp, k, zeta) == pytest.approx(amp, rel=1e-12)


def test_no_input_no_residual_and_short_inputs():
    t = np.linspace(0, 2, 50)
    assert residual_vibration(np.zeros_like(t), t, 6.0) == 0.0
    assert residual_vibration([1.0], [0.0], 6.0) == 0.0


@pytest.mark.parametrize(
    "args,why",
    [
        ((np.ones(3), np.array([0.0, 1.0, 1.0]), 5.0), "t must be strictly increasing"),
        ((np.ones(3), np.array([0.0, 1.0]), 5.0), "accel and t must have the same length, got 3 and 2"),
        ((np.array([1.0, np.nan]), np.array([0.0, 1.0]), 5.0), "accel and t must be finite"),
        ((np.ones(2), np.array([0.0, np.inf]), 5.0), "accel and t must be finite"),
        ((np.ones(2), np.array([0.0, 1.0]), 0.0), "natural_frequency"),  # k <= 0
    ],
)
def test_bad_inputs_refused_saying_why(args, why):
    with pytest.raises(ValueError) as err:
        residual_vibration(*args)
    assert why in str(err.value)


def test_damping_ratio_out_of_range_refused():
    with pytest.raises(ValueError, match="damping_ratio"):
        residual_vibration([0, 1], [0, 1], 5.0, 1.0)
