"""The post-move window (core.window), without ROS: its bounds, what counts as data missing or no
motion, and its metrics against a free oscillation whose amplitude is known in closed form."""

import math

import numpy as np
import pytest

from flexmove_ros.core.units import NS
from flexmove_ros.core.window import (
    MIN_SAMPLES,
    MOTION_MIN_EXPECTED,
    evaluate,
    expected_motion,
    motion_problem,
    select,
    stamp_gaps,
    window_bounds,
)

K = 5.78
FS = 1000.0


def test_the_window_is_window_s_after_the_end_or_periods_of_k():
    assert window_bounds(7 * NS, 0.0, window_s=2.5) == (7 * NS, 7 * NS + 2_500_000_000)  # k unused
    assert window_bounds(7 * NS, K) == (7 * NS, 7 * NS + round(3 * 2 * math.pi / K * NS))
    assert window_bounds(7 * NS, K, window_s=-1.0, window_periods=2.0) == (7 * NS, 7 * NS + round(4 * math.pi / K * NS))
    with pytest.raises(ValueError, match="the window's natural_frequency"):
        window_bounds(7 * NS, 0.0)


def test_select_keeps_both_ends():
    t, y = select([1, 2, 3, 4, 5], [10, 20, 30, 40, 50], 2, 4)
    assert t.tolist() == [2, 3, 4] and y.tolist() == [20.0, 30.0, 40.0]
    assert t.dtype == np.int64 and y.dtype == np.float64


def sine(n, amplitude=1.0, t0_ns=0):
    t = t0_ns + np.arange(n, dtype=np.int64) * round(NS / FS)
    return t, amplitude * np.sin(2 * math.pi * 2.0 * t * 1e-9)


def test_motion_is_checked_only_when_planned_above_the_noise_and_sampled():
    t, y = sine(2000, 0.001)
    assert math.isnan(motion_problem(t, y, 0, int(t[-1]), MOTION_MIN_EXPECTED * 0.99)[1])
    assert math.isnan(motion_problem(t, y, 0, int(t[-1]), float("nan"))[1])
    problem, measured = motion_problem(t, y, 0, int(t[-1]), MOTION_MIN_EXPECTED)
    assert problem.startswith("no motion: the tip swung 0.000999 m/s^2 during the move against a planned 0.05 m/s^2")
    assert measured == pytest.approx(0.001 * math.sin(0.49 * math.pi), rel=1e-3)  # the 1st..99th percentile
    # fewer samples than a window needs: the window itself says what is missing
    assert motion_problem(t[: MIN_SAMPLES - 1], y[: MIN_SAMPLES - 1], 0, int(t[-1]), 1.0) == (
        None,
        pytest.approx(math.nan, nan_ok=True),
    )
    assert motion_problem(t[:MIN_SAMPLES], y[:MIN_SAMPLES], 0, int(t[-1]), 1.0)[0] is not None


def test_a_tip_that_swings_a_tenth_of_the_planned_acceleration_moved():
    t, y = sine(2000, 1.0)
    swing = math.sin(0.49 * math.pi)
    assert motion_problem(t, y, 0, int(t[-1]), 9.99 * swing)[0] is None
    assert motion_problem(t, y, 0, int(t[-1]), 10.01 * swing)[0] is not None


def test_samples_missing_are_counted_from_the_steps_between_stamps():
    period = round(NS / FS)
    t = np.cumsum([0, period, 2 * period, period, round(1.5 * period), round(3.4 * period), period])
    assert stamp_gaps(t, FS) == 1 + 2  # a step of 2 periods misses 1, of 3.4 misses 2; of 1.5, none
    assert stamp_gaps(np.arange(10) * period, FS) == 0
    assert stamp_gaps(t, float("nan")) == 0 and stamp_gaps(t, 0.0) == 0 and stamp_gaps(t[:1], FS) == 0


def free(seconds, amplitude_m, k=K, zeta=0.01, t0_ns=0):
    """Tip acceleration of a free, damped oscillation of displacement amplitude ``amplitude_m``."""
    t = t0_ns + np.arange(round(seconds * FS) + 1, dtype=np.int64) * round(NS / FS)
    s = (t - t0_ns) * 1e-9
    wd = k * math.sqrt(1 - zeta**2)
    x = amplitude_m * np.exp(-zeta * k * s) * np.cos(wd * s)
    # a = x'' exactly
    a = (
        amplitude_m
        * np.exp(-zeta * k * s)
        * ((zeta * k) ** 2 * np.cos(wd * s) + 2 * zeta * k * wd * np.sin(wd * s) - wd**2 * np.cos(wd * s))
    )
    return t, a, x


def test_a_free_oscillation_gives_its_amplitude_frequency_and_damping():
    t, a, x = free(4.0, 0.002)
    r = evaluate(t, a, int(t[0]), int(t[-1]), FS, K)
    assert r.problem is None and r.samples == t.size and r.expected == pytest.approx(4.0 * FS)
    m = r.metrics
    assert m.frequency_hz == pytest.approx(K / (2 * math.pi), rel=1e-3)
    assert m.damping_ratio == pytest.approx(0.01, rel=0.02)
    # half the peak-to-peak of the displacement, within what the fit's curve leaves of the decay
    assert m.amplitude_mm == pytest.approx(0.5 * (x.max() - x.min()) * 1e3, rel=0.02)


def test_a_window_without_enough_data_gives_why_and_no_metrics():
    t, a, _ = free(4.0, 0.002)
    end = int(t[-1])
    r = evaluate(t[:0], a[:0], 0, end, FS, K)
    assert r.metrics is None and r.samples == 0
    assert r.problem == "no accelerometer samples in the evaluation window (accelerometer silent or stale)"
    r = evaluate(t[:10], a[:10], 0, int(t[9]), FS, K)
    assert r.problem == "data missing: 10 of about 9 samples in the evaluation window" and r.samples == 10
    # 89 % of what the window's length promises is missing data; 90 % is enough
    n = t.size
    assert evaluate(t[: int(0.89 * n)], a[: int(0.89 * n)], 0, end, FS, K).problem.startswith("data missing: ")
    assert evaluate(t[: int(0.91 * n)], a[: int(0.91 * n)], 0, end, FS, K).problem is None
    holes = np.delete(np.arange(n), [1000, 1001, 2500])
    r = evaluate(t[holes], a[holes], 0, end, FS, K)
    assert r.problem == "data missing: 3 samples lost inside the evaluation window (gaps in their stamps)"
    assert r.metrics is None and r.samples == n - 3


def test_mode1_ratio_reads_mode_1_apart_from_a_higher_mode():
    t, a, x = free(4.0, 0.002)
    s = t * 1e-9
    higher = 0.5 * np.sin(125.0 * s)  # a second mode at 125 rad/s, 0.5 m/s^2
    r = evaluate(t, a + higher, int(t[0]), int(t[-1]), FS, K, mode1_ratio=5.0)
    assert r.metrics.mode1_cutoff_hz == pytest.approx(5.0 * K / (2 * math.pi))
    assert r.metrics.higher_rms_accel == pytest.approx(0.5 / math.sqrt(2), rel=0.05)
    assert r.metrics.amplitude_mm == pytest.approx(0.5 * (x.max() - x.min()) * 1e3, rel=0.03)
    plain = evaluate(t, a, int(t[0]), int(t[-1]), FS, K)
    assert math.isnan(plain.metrics.mode1_cutoff_hz)


def test_the_planned_acceleration_seen_along_the_sensor():
    assert expected_motion(2.0, [1, 0, 0], [2, 0, 0]) == pytest.approx(2.0)
    assert expected_motion(-2.0, [1, 0, 0], [-1, 0, 0]) == pytest.approx(2.0)
    assert expected_motion(2.0, [1, 1, 0], [1, 0, 0]) == pytest.approx(math.sqrt(2))
    assert expected_motion(2.0, [0, 1, 0], [1, 0, 0]) == 0.0
    for d, s in (([0, 0, 0], [1, 0, 0]), ([1, 0, 0], [0, 0, 0]), ([1, 0], [1, 0, 0]), ([1, 0, 0], [math.nan, 0, 0])):
        assert math.isnan(expected_motion(2.0, d, s))


def test_the_edges_of_the_window_rules():
    # any positive window_s is a length, even under a second; a refused k says so in its unit
    assert window_bounds(0, K, window_s=0.5) == (0, 500_000_000)
    with pytest.raises(ValueError) as err:
        window_bounds(0, -1.0)
    assert str(err.value) == "the window's natural_frequency must be a finite number > 0 rad/s, got -1.0"
    # the swing is read between the 1st and 99th percentiles: 1.5 % of outliers count, at the bound too
    y = np.zeros(1000)
    y[:15] = -1.0
    t = np.arange(1000, dtype=np.int64) * 1_000_000
    assert motion_problem(t, y, 0, int(t[-1]), 1.0) == (None, 0.5)
    square = np.where(np.arange(1000) % 2, 1.0, -1.0)
    assert motion_problem(t, square, 0, int(t[-1]), 10.0) == (None, 1.0)  # exactly a tenth: it moved
    # two stamps are enough to count what is missing between them, at any finite rate
    assert stamp_gaps([0, 3 * 1_000_000], FS) == 2
    assert stamp_gaps([0, 6 * NS], 0.5) == 2
    assert stamp_gaps([0, 3 * 1_000_000], math.inf) == 0
    # the sensor's axis as given: a malformed one is no axis
    assert math.isnan(expected_motion(2.0, [1, 0, 0], [1, 0]))


def test_what_the_window_expects_and_what_it_says_when_the_metrics_fail():
    t0 = 9 * NS
    t, a, _ = free(4.0, 0.002, t0_ns=t0)
    r = evaluate(t, a, t0, int(t[-1]), FS, K)
    assert r.expected == (int(t[-1]) - t0) * 1e-9 * FS
    assert evaluate(t[:0], a[:0], t0, int(t[-1]), FS, K).expected == r.expected
    # an unknown sample rate expects nothing and counts no gaps: the samples there are evaluated
    assert evaluate(t, a, t0, int(t[-1]), math.nan, K).expected == 0.0
    assert evaluate(t, a, t0, int(t[-1]), math.nan, K).metrics is not None
    # exactly MIN_SAMPLES, exactly 90 % of what the window promises: enough
    few = evaluate(t[:MIN_SAMPLES], a[:MIN_SAMPLES], t0, int(t[MIN_SAMPLES - 1]), FS, K)
    assert not (few.problem or "").startswith("data missing")
    n = int(0.9 * t.size)
    end = t0 + round(n / 0.9 / FS * NS)  # the window promises n / 0.9 samples
    assert not (evaluate(t[:n], a[:n], t0, end, FS, K).problem or "").startswith("data missing")
    # noise alone and no k to fall back on: the metrics cannot be had, and the result says why
    rng = np.random.default_rng(2)
    failed = evaluate(t, rng.normal(0.0, 1e-3, t.size), t0, int(t[-1]), FS, 0.0)
    assert failed.metrics is None and failed.samples == t.size and failed.expected == r.expected
    assert failed.problem == "evaluation failed: no usable natural frequency (fallback 0.0)"


def test_a_window_missing_data_still_says_what_it_expected():
    t, a, _ = free(4.0, 0.002)
    end = int(t[-1])
    few = evaluate(t[:10], a[:10], 0, end, FS, K)
    assert few.expected == end * 1e-9 * FS
    holes = np.delete(np.arange(t.size), [1000])
    gap = evaluate(t[holes], a[holes], 0, end, FS, K)
    assert gap.problem.startswith("data missing: 1 samples lost") and gap.expected == end * 1e-9 * FS


def test_the_fit_quality_a_window_asks_for_is_the_one_its_metrics_use():
    t, a, _ = free(4.0, 0.002)
    rng = np.random.default_rng(5)
    noisy = a + rng.normal(0.0, 0.3 * np.std(a), a.size)
    loose = evaluate(t, noisy, int(t[0]), int(t[-1]), FS, K, min_r2=0.5).metrics
    strict = evaluate(t, noisy, int(t[0]), int(t[-1]), FS, K, min_r2=0.99).metrics
    assert 0.5 < loose.identification.r2 < 0.99
    assert loose.identification.valid and not strict.identification.valid
