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


def _textbook_kalman(k, zeta, r, q_u, q_ratio, q_b, p0, samples):
    """The Kalman filter of (x, x', b) written out here: the model discretised by the exponential of
    one block matrix (first-order hold on u), then the usual predict and update; returns the state,
    covariance and normalised innovations after the samples (t, y, u), skipping non-finite ones and
    times that do not increase."""
    from scipy.linalg import expm

    a = np.array([[0.0, 1.0, 0.0], [-k * k, -2 * zeta * k, 0.0], [0.0, 0.0, 0.0]])
    b = np.array([0.0, -1.0, 0.0])
    h_row = np.array([-k * k, -2 * zeta * k, 1.0])
    s, p, nis, last = np.zeros(3), np.array(p0, dtype=float), [], None
    for t, y, u in samples:
        if not all(map(math.isfinite, (t, y, u))) or (last is not None and t <= last[0]):
            continue
        if last is not None:
            h, u0 = t - last[0], last[1]
            block = np.zeros((5, 5))
            block[:3, :3], block[:3, 3], block[3, 4] = a, b, 1.0
            e = expm(block * h)
            phi, m0, m1 = e[:3, :3], e[:3, 3], e[:3, 4]
            s = phi @ s + m0 * u0 + m1 * (u - u0) / h
            q = q_u + q_ratio * max(abs(u0), abs(u))
            p = phi @ p @ phi.T + q * q * np.outer(m0, m0)
            p[2, 2] += q_b * h
        last = (t, u)
        innov = y - h_row @ s
        var = h_row @ p @ h_row + r
        gain = p @ h_row / var
        s, p = s + gain * innov, p - np.outer(gain, h_row @ p)
        nis.append(innov * innov / var)
    return s, p, nis


def test_the_estimator_is_the_textbook_kalman_filter_of_its_model():
    k, zeta, noise = 5.78, 0.02, 0.01
    rng = np.random.default_rng(11)
    t = np.cumsum(rng.uniform(0.5e-3, 1.0e-3, 600))  # uneven steps
    u = 2.0 * np.sin(3.0 * t)
    y = 0.3 * np.sin(k * t) + 0.01 + rng.normal(0.0, noise, t.size)
    y[50], t[80], u[120] = math.nan, t[79], math.inf  # a bad sample, a repeated time, a bad input
    est = OscillationEstimator(k, zeta, noise)
    est.update(t[:300], y[:300], u[:300])
    est.update(t[300:], y[300:], u[300:])
    s, p, nis = _textbook_kalman(
        k, zeta, noise**2, 0.05, 0.2, 1e-3**2, np.diag([0.05**2, (0.05 * k) ** 2, 1.0]), zip(t, y, u)
    )
    np.testing.assert_allclose(est.s, s, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(est.p, p, rtol=1e-6, atol=1e-14)
    assert len(nis) == 597 and est.consistency == pytest.approx(np.mean(nis[-256:]), rel=1e-6)
    e = est.estimate()
    assert (e.t, e.x, e.v) == (t[-1], pytest.approx(s[0], rel=1e-7), pytest.approx(s[1], rel=1e-7))
    assert (e.x_std, e.v_std) == pytest.approx((math.sqrt(p[0, 0]), math.sqrt(p[1, 1])), rel=1e-6)
    assert (e.natural_frequency, e.damping_ratio) == (k, zeta)


def test_the_estimator_with_every_setting_its_own():
    k, zeta = 7.0, 0.1
    rng = np.random.default_rng(4)
    t = np.arange(1, 401) / 1000.0
    u = np.linspace(-1.0, 3.0, t.size)
    y = 0.2 * np.cos(k * t) + rng.normal(0.0, 0.02, t.size)
    est = OscillationEstimator(
        k, zeta, 0.02, input_noise_std=0.1, bias_walk=0.01, initial_std=0.2, input_noise_ratio=0.5
    )
    est.update(t, y, u)
    s, p, _ = _textbook_kalman(k, zeta, 0.02**2, 0.1, 0.5, 0.01**2, np.diag([0.04, (0.2 * k) ** 2, 1.0]), zip(t, y, u))
    np.testing.assert_allclose(est.s, s, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(est.p, p, rtol=1e-6, atol=1e-14)
    assert OscillationEstimator(k, zeta, 0.02).estimate() is None
    assert OscillationEstimator(k, zeta, 0.02).consistency == math.inf
    with pytest.raises(ValueError, match=r"^accel_noise_std must be a finite number > 0 m/s\^2, got 0.0$"):
        OscillationEstimator(k, zeta, 0.0)


def test_white_noise_from_the_second_differences_despite_a_trend():
    from flexmove_ros.core.oscillation import white_noise_std

    rng = np.random.default_rng(8)
    n = 20000
    trend = 1.0 * np.arange(n) ** 2  # a constant second difference of 2, above the noise: taken out by its median
    assert white_noise_std(trend + rng.normal(0.0, 0.5, n)) == pytest.approx(0.5, rel=0.02)
    assert white_noise_std(np.zeros(8)) == 0.0  # 8 samples: enough
    with pytest.raises(ValueError, match="at least 8 samples needed to measure the noise, got 7"):
        white_noise_std(np.zeros(7))
