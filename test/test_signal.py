import math

import numpy as np
import pytest
from scipy import signal as sps

from flexmove_ros.core.signal import (
    StreamingFilter,
    butter_lowpass,
    identify_free_oscillation,
    residual_metrics,
    sample_rate,
    spectrum_peak,
    zero_phase,
)

FS = 1500.0


def damped(t, amp, k, zeta, phase=0.3):
    wd = k * math.sqrt(1 - zeta * zeta)
    return amp * np.exp(-zeta * k * t) * np.cos(wd * t + phase)


def test_butterworth_design_matches_the_specification():
    sos = butter_lowpass(4, 20.0, FS)
    assert sos.shape == (2, 6)
    _w, h = sps.sosfreqz(sos, worN=[0.5, 20.0, 200.0], fs=FS)
    gain = np.abs(h)
    assert gain[0] == pytest.approx(1.0, abs=1e-4)
    assert gain[1] == pytest.approx(1 / math.sqrt(2), rel=1e-3)  # -3 dB at the cut-off
    assert gain[2] < (20 / 200) ** 4 * 1.2  # 80 dB/decade
    for bad in [(0, 20.0), (4, 0.0), (4, 800.0)]:
        with pytest.raises(ValueError):
            butter_lowpass(*bad, FS)


def test_streaming_filter_in_batches_equals_one_call():
    rng = np.random.default_rng(0)
    x = 0.3 + rng.normal(size=3000)
    sos = butter_lowpass(4, 20.0, FS)
    f = StreamingFilter(sos)
    batches = np.concatenate([f.process(c) for c in np.array_split(x, 137)])
    whole = sps.sosfilt(sos, x, zi=sps.sosfilt_zi(sos) * x[0])[0]
    assert np.allclose(batches, whole, atol=1e-12)
    # a constant input passes without a start-up transient
    assert np.allclose(StreamingFilter(sos).process(np.full(100, 2.5)), 2.5)


def test_zero_phase_keeps_features_in_place():
    t = np.arange(0, 4, 1 / FS)
    x = np.sin(2 * math.pi * 1.0 * t)
    y = zero_phase(x + 0.02 * np.random.default_rng(1).normal(size=t.size), FS)
    inner = slice(300, -300)
    assert np.max(np.abs(y[inner] - x[inner])) < 0.02  # no lag, unlike the causal filter
    causal = StreamingFilter(butter_lowpass(4, 20.0, FS)).process(x)
    assert np.max(np.abs(causal[inner] - x[inner])) > 0.05


@pytest.mark.parametrize("k,zeta", [(5.78, 0.005), (11.27, 0.02), (28.2, 0.05)])
def test_identification_recovers_frequency_and_damping_from_noisy_periods(k, zeta):
    t = np.arange(0, 3 * 2 * math.pi / k, 1 / FS)
    rng = np.random.default_rng(2)
    y = damped(t, 0.3, k, zeta) + 0.02 + rng.normal(0, 0.01, t.size)
    ident = identify_free_oscillation(t, y)
    assert ident.valid and ident.r2 > 0.95
    assert ident.natural_frequency == pytest.approx(k, rel=0.003)
    assert ident.damping_ratio == pytest.approx(zeta, rel=0.25, abs=0.001)
    assert ident.amplitude == pytest.approx(0.3, rel=0.03)
    assert spectrum_peak(t, y) == pytest.approx(k, rel=0.05)


def test_pure_noise_gives_nan_not_a_made_up_value():
    t = np.arange(0, 3.0, 1 / FS)
    y = StreamingFilter(butter_lowpass(4, 20.0, FS)).process(np.random.default_rng(3).normal(0, 0.01, t.size))
    ident = identify_free_oscillation(t, y)
    assert not ident.valid and math.isnan(ident.natural_frequency) and math.isnan(ident.damping_ratio)
    m = residual_metrics(t, y, 5.78)
    assert math.isnan(m.frequency_hz) and m.k_used == 5.78
    assert m.amplitude_mm < 6 * m.rms_accel / 5.78**2 * 1e3  # noise level, nothing more


def test_residual_metrics_displacement_from_acceleration():
    k, zeta, x_amp = 6.3, 0.0, 0.004  # 4 mm swing
    t = np.arange(0, 3 * 2 * math.pi / k, 1 / FS)
    a = -k * k * damped(t, x_amp, k, zeta) + 0.05  # absolute tip acceleration plus a bias
    m = residual_metrics(t, a, fallback_frequency=5.0)
    assert m.amplitude_mm == pytest.approx(4.0, rel=1e-3)
    assert m.peak_to_peak_mm == pytest.approx(8.0, rel=1e-3)
    assert m.frequency_hz == pytest.approx(k / (2 * math.pi), rel=1e-4)
    assert m.rms_accel == pytest.approx(k * k * x_amp / math.sqrt(2), rel=0.01)
    assert m.samples == t.size
    with pytest.raises(ValueError):
        residual_metrics([], [], 5.0)


def test_sample_ring_keeps_the_latest_in_order():
    from flexmove_ros.core.signal import SampleRing

    ring = SampleRing(10)
    assert ring.last_stamp() is None
    for start in range(0, 25, 5):
        t = np.arange(start, start + 5, dtype=np.int64)
        ring.extend(t, t * 1.0, t * 2.0)
    t, _raw, filt = ring.window(0, 100)
    assert t.tolist() == list(range(15, 25)) and np.array_equal(filt, 2.0 * t)
    assert ring.window(17, 19)[0].tolist() == [17, 18, 19]
    assert ring.last_stamp() == 24
    big = np.arange(100, 130, dtype=np.int64)
    ring.extend(big, big * 1.0, big * 1.0)
    assert ring.window(0, 1000)[0].tolist() == list(range(120, 130))


@pytest.mark.parametrize("mode2_accel", [0.0, 0.03, 0.3])
def test_the_residual_of_mode_1_is_read_apart_from_mode_2(mode2_accel):
    """The paper's beam: 1 mm of mode 1 (0.9 Hz) with mode 2 ringing at 19.9 Hz on the 20 Hz cut-off.
    Filtered again at 5 k, the amplitude is mode 1's (its half peak-to-peak over the window, closed
    form) within 1 %, and mode 2's rms is reported apart; without, the reading is not mode 1's."""
    import math

    from flexmove_ros.core.signal import residual_metrics

    fs, k, zeta = 1500.0, 5.666, 0.005
    t = np.arange(0.0, 3 * 2 * math.pi / k, 1 / fs)
    x1 = 1e-3 * np.exp(-zeta * k * t) * np.cos(k * t + 0.3)  # the tip's swing of mode 1
    mode1 = -k * k * x1
    signal = mode1 + mode2_accel * np.exp(-zeta * 125.0 * t) * np.cos(125.0 * t + 1.0)
    truth = 0.5 * (x1.max() - x1.min()) * 1e3
    kept = residual_metrics(t, signal, k, mode1_cutoff_hz=5 * k / (2 * math.pi))
    assert kept.amplitude_mm == pytest.approx(truth, rel=1e-2)
    assert kept.higher_rms_accel == pytest.approx(float(np.sqrt(np.mean((signal - mode1) ** 2))), rel=0.05, abs=2e-4)
    mixed = residual_metrics(t, signal, k)
    assert math.isnan(mixed.higher_rms_accel)
    if mode2_accel > 0:  # mode 2 read as part of mode 1, or taken for the object's mode: not mode 1's residual
        assert abs(mixed.amplitude_mm / truth - 1) > 0.1


def test_sample_rate_from_the_median_spacing():
    t = np.arange(0, 3000) * 666_667  # 1.5 kHz in ns
    t_lossy = np.delete(t, [10, 11, 500])  # a few lost, one late
    t_lossy[100] += 400_000
    assert sample_rate(t) == pytest.approx(1e9 / 666_667, rel=1e-12)
    assert sample_rate(t_lossy) == pytest.approx(1e9 / 666_667, rel=1e-12)
    assert math.isnan(sample_rate(t[:1])) and math.isnan(sample_rate([5, 5, 5]))


def test_a_filter_that_cannot_be_is_refused_with_the_reason_its_edges_allowed():
    for order, cutoff, fs, why in (
        (0, 20.0, 1500.0, "filter order must be an integer in 1..16, got 0"),
        (17, 20.0, 1500.0, "filter order must be an integer in 1..16, got 17"),
        (4.0, 20.0, 1500.0, "filter order must be an integer in 1..16, got 4.0"),
        (4, 20.0, 0.0, "sample rate must be > 0 Hz, got 0.0"),
        (4, 20.0, math.inf, "sample rate must be > 0 Hz, got inf"),
        (4, 0.0, 1500.0, "cutoff_hz must lie in (0, 750) Hz for 1500 Hz sampling, got 0.0"),
        (4, 750.0, 1500.0, "cutoff_hz must lie in (0, 750) Hz for 1500 Hz sampling, got 750.0"),
        (4, math.nan, 1500.0, "cutoff_hz must lie in (0, 750) Hz for 1500 Hz sampling, got nan"),
    ):
        with pytest.raises(ValueError) as err:
            butter_lowpass(order, cutoff, fs)
        assert str(err.value) == why
    assert butter_lowpass(1, 0.5, 1.5).shape == (1, 6)  # a first order below 1 Hz at 1.5 Hz sampling
    assert butter_lowpass(16, 749.0, 1500.0).shape == (8, 6)
    # a low-pass: unit gain at DC, none at Nyquist
    _, h = sps.sosfreqz(butter_lowpass(4, 20.0, 1500.0), worN=[0.0, 750.0], fs=1500.0)
    assert abs(h[0]) == pytest.approx(1.0) and abs(h[1]) < 1e-9


def test_zero_phase_is_scipys_forward_backward_filter_at_4th_order_20_hz_padded_at_most_to_the_signal():
    rng = np.random.default_rng(4)
    sos = sps.butter(4, 20.0, fs=1500.0, output="sos")
    for n in (100, 16, 2):
        x = rng.normal(size=n)
        expected = sps.sosfiltfilt(sos, x, padlen=min(15, n - 1))  # 3 (2 sections + 1), as scipy's own
        assert np.array_equal(zero_phase(x, 1500.0), expected)
    assert zero_phase([0.7], 1500.0).shape == (1,)


def test_the_sample_rate_of_two_samples_and_of_any_positive_step():
    assert sample_rate([0, 666_667]) == pytest.approx(1500.0, rel=1e-6)
    assert sample_rate([5, 6, 7]) == 1e9
    assert math.isnan(sample_rate([7])) and math.isnan(sample_rate([3, 3, 3]))


def test_the_spectrum_peak_of_a_small_sinusoid_on_a_large_offset():
    for w, seconds in ((5.78, 8.0), (40.0, 2.0), (300.0, 2.0)):
        t = np.arange(round(seconds * FS)) / FS
        y = 250.0 + 1e-4 * np.sin(w * t + 0.3)
        assert spectrum_peak(t, y) == pytest.approx(w, rel=2e-3)


def test_a_clean_damped_sinusoid_is_fitted_exactly_from_its_first_sample():
    t = 3.0 + np.arange(1500) / FS  # a window that does not start at 0
    k, zeta, amp, offset = 30.0, 0.2, 2.0, 0.7
    y = damped(t - 3.0, amp, k, zeta, phase=0.9) + offset
    fit = identify_free_oscillation(t, y)
    assert fit.valid is True
    assert fit.natural_frequency == pytest.approx(k, rel=1e-6)  # k = |s + i w|, not w
    assert fit.damping_ratio == pytest.approx(zeta, rel=1e-5)
    assert fit.amplitude == pytest.approx(amp, rel=1e-6)  # at the window's first sample
    assert fit.r2 == pytest.approx(1.0, abs=1e-9) and fit.noise_std < 1e-6
    assert fit.params[4] == pytest.approx(offset, abs=1e-6) and fit.params[5] == 3.0
    np.testing.assert_allclose(fit.curve(t), y - offset, atol=1e-6)


def test_a_slowly_growing_oscillation_is_fitted_as_it_is():
    t = np.arange(3000) / FS
    y = np.exp(0.3 * t) * np.cos(20.0 * t)
    fit = identify_free_oscillation(t, y)
    assert fit.valid and fit.damping_ratio == pytest.approx(-0.3 / math.hypot(0.3, 20.0), rel=1e-5)


def test_the_fit_quality_is_one_less_the_residual_share_of_the_variance():
    rng = np.random.default_rng(11)
    t = np.arange(3000) / FS
    y = damped(t, 1.0, 20.0, 0.02) + rng.normal(0.0, 0.2, t.size) + 5.0
    fit = identify_free_oscillation(t, y)
    res = y - fit.curve(t) - fit.params[4]
    assert fit.r2 == pytest.approx(1.0 - np.sum(res**2) / np.sum((y - y.mean()) ** 2), rel=1e-9)
    assert fit.noise_std == pytest.approx(np.std(res), rel=1e-9)
    # the quality asked for is enough when it is met exactly
    assert identify_free_oscillation(t, y, min_r2=fit.r2).valid


def test_a_fit_too_weak_against_its_noise_is_no_identification():
    rng = np.random.default_rng(5)
    t = np.arange(6000) / FS
    noise = rng.normal(0.0, 1.0, t.size)
    y = 3.5 * np.cos(20.0 * t) + noise  # 3.5 times the noise: above the default 3
    assert identify_free_oscillation(t, y).valid
    strict = identify_free_oscillation(t, y, min_snr=10.0)  # a good fit (R^2 0.86) but not 10 x the noise
    assert strict.r2 > 0.8 and strict.valid is False
    assert math.isnan(strict.natural_frequency) and math.isnan(strict.damping_ratio)
    assert strict.amplitude == pytest.approx(3.5, rel=0.05) and strict.noise_std == pytest.approx(1.0, rel=0.05)
    assert len(strict.params) == 6


def test_what_cannot_be_fitted_gives_no_identification():
    t = np.arange(1500) / FS
    y = np.cos(20.0 * t)
    assert identify_free_oscillation(t[:16], np.cos(2000.0 * t[:16])).valid  # 16 samples, 5 periods
    assert not identify_free_oscillation(t[:15], np.cos(2000.0 * t[:15])).valid
    assert not identify_free_oscillation(t, y[:-1]).valid  # lengths differ
    y_nan = y.copy()
    y_nan[7] = math.nan
    assert not identify_free_oscillation(t, y_nan).valid
    assert not identify_free_oscillation(np.full(100, 2.0), y[:100]).valid  # no time passes
    # less than one period in the window: no frequency to tell; just over one: fitted
    period = 2 * math.pi / 20.0
    short = t[t <= 0.8 * period]
    assert not identify_free_oscillation(short, np.cos(20.0 * short)).valid
    longer = t[t <= 1.3 * period]
    assert identify_free_oscillation(longer, np.cos(20.0 * longer)).natural_frequency == pytest.approx(20.0, rel=1e-6)


def test_the_metrics_as_a_dict_name_every_field():
    t = np.arange(3000) / FS
    m = residual_metrics(t, damped(t, 1.0, 20.0, 0.02), 20.0)
    assert m.as_dict() == {
        "amplitude_mm": m.amplitude_mm,
        "peak_to_peak_mm": m.peak_to_peak_mm,
        "rms_accel": m.rms_accel,
        "frequency_hz": m.frequency_hz,
        "damping_ratio": m.damping_ratio,
        "k_used": m.k_used,
        "samples": 3000,
        "fit_r2": m.identification.r2,
        "mode1_cutoff_hz": m.mode1_cutoff_hz,
        "higher_rms_accel": m.higher_rms_accel,
    }  # (NaN fields compare equal as the same objects)


def test_the_metrics_of_a_clean_swing_are_its_closed_form():
    k, x_amp = 6.3, 0.004
    t = np.arange(0, 3 * 2 * math.pi / k, 1 / FS)
    m = residual_metrics(t, -k * k * damped(t, x_amp, k, 0.0) + 0.05, fallback_frequency=5.0)
    assert m.amplitude_mm == pytest.approx(4.0, rel=1e-5) and m.peak_to_peak_mm == pytest.approx(8.0, rel=1e-5)
    assert m.rms_accel == pytest.approx(k * k * x_amp / math.sqrt(2), rel=1e-5)
    assert (m.frequency_hz, m.k_used) == pytest.approx((k / (2 * math.pi), k), rel=1e-9)
    assert m.damping_ratio == pytest.approx(0.0, abs=1e-9) and m.identification.valid
    assert math.isnan(m.mode1_cutoff_hz) and math.isnan(m.higher_rms_accel)


def test_metrics_of_noise_use_the_fallback_frequency_and_identify_nothing():
    rng = np.random.default_rng(3)
    t = np.arange(3000) / FS
    a = 0.01 * rng.standard_normal(t.size)
    for fallback in (6.0, 0.5):  # any k > 0, however low
        m = residual_metrics(t, a, fallback_frequency=fallback)
        assert not m.identification.valid and math.isnan(m.frequency_hz) and math.isnan(m.damping_ratio)
        assert m.k_used == fallback
        assert m.amplitude_mm == pytest.approx(0.5 * (a.max() - a.min()) / fallback**2 * 1e3, rel=1e-12)
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="no usable natural frequency"):
            residual_metrics(t, a, fallback_frequency=bad)


@pytest.mark.parametrize("ratio", [1.5, 2.0, 3.0])
def test_the_mode_1_filter_takes_its_own_gain_back(ratio):
    """A cut-off only 1.5 to 3 times mode 1's frequency takes 17 % to 1 % of its amplitude; the metrics
    divide by the filter's gain, 1 / (1 + (f / fc)^4), and read mode 1's amplitude within 0.3 %."""
    k = 5.666
    t = np.arange(0, 4 * 2 * math.pi / k, 1 / FS)
    m = residual_metrics(t, -k * k * 1e-3 * np.cos(k * t + 0.3), k, mode1_cutoff_hz=ratio * k / (2 * math.pi))
    assert m.amplitude_mm == pytest.approx(1.0, rel=3e-3)
    assert m.mode1_cutoff_hz == ratio * k / (2 * math.pi) and m.higher_rms_accel < 1e-3


def test_the_mode_1_filter_needs_more_than_16_samples_and_a_cut_off_below_0_45_of_the_rate():
    k = 5.666
    t = np.arange(0, 2 * 2 * math.pi / k, 1 / FS)
    a = -k * k * 1e-3 * np.cos(k * t)
    edge = 0.45 / float(np.median(np.diff(t)))
    assert math.isnan(residual_metrics(t, a, k, mode1_cutoff_hz=edge).mode1_cutoff_hz)
    below = np.nextafter(edge, 0.0)
    assert residual_metrics(t, a, k, mode1_cutoff_hz=below).mode1_cutoff_hz == below
    assert math.isnan(residual_metrics(t[:16], a[:16], k, mode1_cutoff_hz=100.0).mode1_cutoff_hz)
    assert residual_metrics(t[:17], a[:17], k, mode1_cutoff_hz=100.0).mode1_cutoff_hz == 100.0


def test_the_spectrum_peak_at_its_edges_and_of_a_faint_tone():
    t = np.arange(3000) / FS
    f = 2.0137  # between the bins
    for amp in (1e-4, 1.0):  # the interpolation is of the logarithms, whatever the scale
        assert spectrum_peak(t, amp * np.sin(2 * math.pi * f * t)) == pytest.approx(2 * math.pi * f, rel=1e-3)
    assert spectrum_peak(t[:100], np.array([1.0, -1.0] * 50)) == pytest.approx(math.pi * FS, rel=1e-12)  # Nyquist
    assert spectrum_peak(t[:100], np.full(100, 3.0)) == 0.0
    hump = np.sin(math.pi * t / t[-1])  # half a period: its mean taken out, the peak is not at 0
    assert spectrum_peak(t, hump) > 0.2


def test_a_streaming_filter_started_by_one_sample_carries_its_state():
    sos = butter_lowpass(4, 20.0, FS)
    x = np.r_[1.0, np.zeros(200)]
    whole = StreamingFilter(sos).process(x)
    f = StreamingFilter(sos)
    first = f.process(x[:1])
    assert first.tolist() == pytest.approx([1.0]) and first.dtype == float
    np.testing.assert_allclose(np.r_[first, f.process(x[1:])], whole, rtol=0, atol=1e-15)
    assert f.process([]).size == 0


def test_a_sample_rate_below_1_hz_is_allowed():
    sos = butter_lowpass(2, 0.1, 0.8)
    np.testing.assert_allclose(sos, sps.butter(2, 0.1, fs=0.8, output="sos"))


def test_a_streaming_filter_reset_starts_again_from_its_next_sample():
    x = np.r_[np.ones(50), np.zeros(50)]
    f = StreamingFilter(butter_lowpass(4, 20.0, 1500.0))
    f.process(x)
    f.reset()
    np.testing.assert_array_equal(f.process(x), StreamingFilter(butter_lowpass(4, 20.0, 1500.0)).process(x))
