"""The oscillation-state estimate against an independent integration of the single mode (solve_ivp)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexmove_ros.core.oscillation import OscillationEstimator

K, ZETA = 5.78, 0.005
RATE = 1500.0


def truth(t, u_of, x0, v0, k=K, zeta=ZETA):
    """Relative state (x, v) and the tip's absolute acceleration at times t, by solve_ivp."""
    f = lambda tt, y: [y[1], -u_of(tt) - 2 * zeta * k * y[1] - k * k * y[0]]
    sol = solve_ivp(f, (t[0], t[-1]), [x0, v0], t_eval=t, max_step=1e-3, rtol=1e-10, atol=1e-13)
    x, v = sol.y
    return x, v, -(k * k * x + 2 * zeta * k * v)


def pulse(tt):
    """A base acceleration burst between 1 and 2 s (a move's worth of input)."""
    return 0.3 * math.sin(2 * math.pi * (tt - 1.0)) if 1.0 <= tt <= 2.0 else 0.0


@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_the_estimate_follows_a_ringing_object_within_one_period(noise):
    t = np.arange(0.0, 6.0, 1.0 / RATE)
    x, v, tip = truth(t, pulse, 9e-3, 0.0)
    rng = np.random.default_rng(1)
    y = tip + 0.05 + noise * rng.standard_normal(t.size)  # a bias the filter has to find too
    u = np.array([pulse(tt) for tt in t])
    est = OscillationEstimator(K, ZETA, accel_noise_std=max(noise, 1e-3))
    period = 2 * math.pi / K
    amplitude = 9e-3  # the ring it starts with
    errors = []
    for i in range(0, t.size, 30):  # in batches, as the node feeds it
        est.update(t[i : i + 30], y[i : i + 30], u[i : i + 30])
        e = est.estimate()
        if t[i] > period:
            errors.append((abs(e.x - x[i + 29]), abs(e.v - v[i + 29]) / K))
    err = np.max(np.array(errors), axis=0)
    floor = 3 * noise / K**2  # what the noise alone leaves in x, about
    assert err[0] <= 0.05 * amplitude + floor and err[1] <= 0.05 * amplitude + floor, err
    final = est.estimate()
    assert final.amplitude == pytest.approx(math.hypot(x[-1], (v[-1] + ZETA * K * x[-1]) / K), rel=0.05, abs=floor)
    assert final.x_std < 0.05 * amplitude
    if noise:  # the innovations are as large as the noise says
        assert 0.5 < final.consistency < 2.0, final.consistency


def test_the_free_swing_is_predicted_ahead():
    t = np.arange(0.0, 3.0, 1.0 / RATE)
    x, v, tip = truth(t, lambda tt: 0.0, 5e-3, 0.02)
    est = OscillationEstimator(K, ZETA, accel_noise_std=1e-3)
    est.update(t[:3000], tip[:3000])
    e = est.estimate()
    xp, vp = e.state_at(t[-1])
    assert xp == pytest.approx(x[-1], abs=2e-4) and vp == pytest.approx(v[-1], abs=2e-4 * K)


def test_a_wrong_model_reads_as_inconsistent():
    t = np.arange(0.0, 4.0, 1.0 / RATE)
    _, _, tip = truth(t, lambda tt: 0.0, 9e-3, 0.0, k=1.3 * K)  # the object is not what the filter thinks
    est = OscillationEstimator(K, ZETA, accel_noise_std=1e-3)
    est.update(t, tip)
    assert est.estimate().consistency > 10.0
    good = OscillationEstimator(1.3 * K, ZETA, accel_noise_std=1e-3)
    good.update(t, tip)
    assert good.estimate().consistency < 3.0


@pytest.mark.parametrize("sigma", [0.0005, 0.002, 0.02])
def test_the_sensor_noise_is_measured_beside_the_objects_own_modes(sigma):
    """Mode 1 and mode 2 of the paper's beam ringing, plus white noise and a few outliers: its std."""
    from flexmove_ros.core.oscillation import white_noise_std

    rng = np.random.default_rng(3)
    t = np.arange(1500) / 1500.0
    x = 0.03 * np.cos(5.7 * t) + 0.03 * np.cos(125.0 * t) + rng.normal(0.0, sigma, t.size)
    x[::300] += 1.0  # spikes
    assert white_noise_std(x) == pytest.approx(sigma, rel=0.08, abs=2e-4)


def test_the_known_input_is_each_move_linear_between_samples_and_zero_outside():
    from flexmove_ros.core.oscillation import KnownInput

    known = KnownInput(keep=2)
    s1, s2 = 10**9, 3 * 10**9
    known.add(s1, [0.0, 0.1, 0.2], [0.0, 2.0, -1.0])
    known.add(s2, [0.0, 0.5], [4.0, 4.0])
    at = lambda *t: pytest.approx(known.at(np.array(t, dtype=np.int64)).tolist(), abs=1e-12)
    ms = 10**6
    assert at(s1 - 1, s1, s1 + 50 * ms, s1 + 100 * ms, s1 + 150 * ms, s1 + 200 * ms, s1 + 200 * ms + 1) == [
        0.0,
        0.0,
        1.0,
        2.0,
        0.5,
        -1.0,
        0.0,
    ]
    assert at(s2, s2 + 499 * ms, s2 + 501 * ms) == [4.0, 4.0, 0.0]
    # the same start again replaces that move
    known.add(s1, [0.0, 0.2], [3.0, 3.0])
    assert at(s1 + 150 * ms) == [3.0]
    # beyond ``keep`` moves, the oldest is forgotten
    known.add(5 * 10**9, [0.0, 0.1], [1.0, 1.0])
    assert at(s1 + 150 * ms, s2 + 10 * ms, 5 * 10**9) == [0.0, 4.0, 1.0]
    assert known.at(np.array([], dtype=np.int64)).shape == (0,)
