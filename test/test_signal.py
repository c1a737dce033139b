import math

import numpy as np
import pytest
from scipy import signal as sps

from flexmove_ros.core.signal import (
    StreamingFilter,
    butter_lowpass,
    identify_free_oscillation,
    residual_metrics,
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
    from flexmove_ros.core.signal import sample_rate

    t = np.arange(0, 3000) * 666_667  # 1.5 kHz in ns
    t_lossy = np.delete(t, [10, 11, 500])  # a few lost, one late
    t_lossy[100] += 400_000
    assert sample_rate(t) == pytest.approx(1e9 / 666_667, rel=1e-12)
    assert sample_rate(t_lossy) == pytest.approx(1e9 / 666_667, rel=1e-12)
    assert math.isnan(sample_rate(t[:1])) and math.isnan(sample_rate([5, 5, 5]))
