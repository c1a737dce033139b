"""Accelerometer signal processing: Butterworth filtering, free-oscillation identification and
residual-oscillation metrics (pure numpy/scipy, the same code online and offline).

Model: after a move the object swings freely as a single damped mode, so the tip's absolute
acceleration is ``a = x''`` with ``x = X exp(-zeta k t) cos(wd t + phi)``; its envelope is exactly
``k^2`` times that of the relative displacement, which is therefore ``x = -a / k^2`` (neglecting
the phase shift of order zeta).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal as sps
from scipy.optimize import least_squares


def sample_rate(t_ns) -> float:
    """The rate (Hz) of samples stamped ``t_ns`` (int ns), from their median spacing: robust to a few
    late or lost ones; NaN with fewer than two samples or no positive spacing."""
    t_ns = np.asarray(t_ns)
    if t_ns.size < 2:
        return math.nan
    step = float(np.median(np.diff(t_ns)))
    return 1e9 / step if step > 0 else math.nan


def butter_lowpass(order: int, cutoff_hz: float, fs_hz: float) -> np.ndarray:
    """Second-order sections of a Butterworth low-pass."""
    if not (isinstance(order, (int, np.integer)) and 1 <= order <= 16):
        raise ValueError(f"filter order must be an integer in 1..16, got {order!r}")
    if not (math.isfinite(fs_hz) and fs_hz > 0):
        raise ValueError(f"sample rate must be > 0 Hz, got {fs_hz!r}")
    if not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < fs_hz / 2):
        raise ValueError(f"cutoff_hz must lie in (0, {fs_hz / 2:g}) Hz for {fs_hz:g} Hz sampling, got {cutoff_hz!r}")
    return sps.butter(int(order), cutoff_hz, fs=fs_hz, output="sos")  # a low-pass: scipy's default btype


class StreamingFilter:
    """Causal SOS filter whose state carries over between batches (``scipy.signal.sosfilt`` with
    ``zi``); the state starts at the steady state of the first sample, so a bias does not ring."""

    def __init__(self, sos: np.ndarray):
        self.sos = np.asarray(sos, dtype=float)
        self._zi = None

    def reset(self) -> None:
        self._zi = None

    def process(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            return x.copy()
        if self._zi is None:
            self._zi = sps.sosfilt_zi(self.sos) * x[0]
        y, self._zi = sps.sosfilt(self.sos, x, zi=self._zi)
        return y


def zero_phase(x, fs_hz: float, order: int = 4, cutoff_hz: float = 20.0) -> np.ndarray:
    """Zero-phase (forward-backward) Butterworth low-pass, as in the paper's figures."""
    x = np.asarray(x, dtype=float)
    sos = butter_lowpass(order, cutoff_hz, fs_hz)
    padlen = min(3 * (2 * len(sos) + 1), max(0, x.size - 1))
    return sps.sosfiltfilt(sos, x, padlen=padlen)


@dataclass(frozen=True)
class Identification:
    """A damped sinusoid fitted to a free oscillation: ``natural_frequency`` k (rad/s),
    ``damping_ratio``, acceleration ``amplitude`` at the window's start, fit quality ``r2`` and the
    residual noise ``noise_std``; ``valid`` False (k and zeta NaN) when the signal is not above noise."""

    natural_frequency: float
    damping_ratio: float
    amplitude: float
    r2: float
    noise_std: float
    valid: bool
    params: tuple = ()  # (a, b, s, w, c, t0) of the fitted curve (empty when not fitted)

    def curve(self, t) -> np.ndarray:
        """The fitted damped sinusoid, its offset ``c`` left out, at the times ``t`` (s)."""
        a, b, s, w, _, t0 = self.params
        tt = np.asarray(t, dtype=float) - t0
        return np.exp(-s * tt) * (a * np.cos(w * tt) + b * np.sin(w * tt))


NAN_ID = Identification(math.nan, math.nan, math.nan, math.nan, math.nan, valid=False)


def spectrum_peak(t, y) -> float:
    """Angular frequency (rad/s) of the largest spectral peak of ``y`` (Hann window, 8x zero padding,
    parabolic interpolation); the mean is removed first."""
    y = np.asarray(y, dtype=float) - np.mean(y)
    dt = float(np.median(np.diff(t)))
    n = 8 * int(2 ** math.ceil(math.log2(max(y.size, 2))))
    spec = np.abs(np.fft.rfft(y * np.hanning(y.size), n))
    spec[0] = 0.0
    i = int(np.argmax(spec))
    if 0 < i < spec.size - 1:
        a, b, c = np.log(spec[i - 1 : i + 2] + 1e-300)
        i = i + 0.5 * (a - c) / (a - 2 * b + c)
    return 2 * math.pi * i / (n * dt)


def identify_free_oscillation(t, y, min_r2: float = 0.8, min_snr: float = 3.0) -> Identification:
    """Fit ``y(t) = exp(-s t') (A cos(w t') + B sin(w t')) + c`` (t' from the first sample), seeded by
    the spectrum's peak; works on a few periods of noisy data."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size < 16 or t.size != y.size or not np.all(np.isfinite(y)):
        return NAN_ID
    tt = t - t[0]
    span = tt[-1]
    if span <= 0:
        return NAN_ID
    w0 = spectrum_peak(t, y)
    if not (w0 > 2 * math.pi / span):  # less than one period in the window
        return NAN_ID

    def model(p):
        a, b, s, w, c = p
        e = np.exp(-s * tt)
        return e * (a * np.cos(w * tt) + b * np.sin(w * tt)) + c

    basis = np.column_stack([np.cos(w0 * tt), np.sin(w0 * tt), np.ones_like(tt)])
    (a0, b0, c0), *_ = np.linalg.lstsq(basis, y, rcond=None)
    try:
        fit = least_squares(
            lambda p: model(p) - y,
            [a0, b0, 0.0, w0, c0],
            bounds=([-np.inf, -np.inf, -0.5 * w0, 0.5 * w0, -np.inf], [np.inf, np.inf, 0.5 * w0, 2.0 * w0, np.inf]),
            x_scale="jac",
            max_nfev=200,
        )
    except (ValueError, np.linalg.LinAlgError):
        return NAN_ID
    a, b, s, w, c = fit.x
    res = fit.fun
    ss_tot = float(np.sum((y - np.mean(y)) ** 2))
    r2 = 1.0 - float(np.sum(res**2)) / ss_tot if ss_tot > 0 else 0.0
    noise = float(np.std(res))
    amplitude = math.hypot(a, b)
    k = math.hypot(s, w)
    zeta = s / k  # k >= w > 0: the fit's bounds keep w above half the spectrum's peak
    valid = bool(r2 >= min_r2 and amplitude >= min_snr * noise and fit.success)
    params = (float(a), float(b), float(s), float(w), float(c), float(t[0]))
    if not valid:
        return Identification(math.nan, math.nan, amplitude, r2, noise, valid=False, params=params)
    return Identification(k, zeta, amplitude, r2, noise, valid=True, params=params)


@dataclass(frozen=True)
class ResidualMetrics:
    amplitude_mm: float  # half peak-to-peak of the tip's relative displacement
    peak_to_peak_mm: float
    rms_accel: float  # m/s^2, about the window's mean
    frequency_hz: float  # identified natural frequency (NaN when not identified)
    damping_ratio: float  # identified (NaN when not identified)
    k_used: float  # rad/s, identified or the fallback
    samples: int
    identification: Identification
    mode1_cutoff_hz: float = math.nan  # the zero-phase low-pass that kept mode 1 alone (NaN: none)
    higher_rms_accel: float = math.nan  # m/s^2 rms of what it took out: the higher modes (and noise)

    def as_dict(self) -> dict:
        return {
            "amplitude_mm": self.amplitude_mm,
            "peak_to_peak_mm": self.peak_to_peak_mm,
            "rms_accel": self.rms_accel,
            "frequency_hz": self.frequency_hz,
            "damping_ratio": self.damping_ratio,
            "k_used": self.k_used,
            "samples": self.samples,
            "fit_r2": self.identification.r2,
            "mode1_cutoff_hz": self.mode1_cutoff_hz,
            "higher_rms_accel": self.higher_rms_accel,
        }


def mode1_only(t, accel, cutoff_hz: float) -> np.ndarray:
    """The window's samples through a zero-phase Butterworth low-pass at ``cutoff_hz`` (2nd order each
    way), padded by three of its time constants with the window mirrored (an odd extension would keep a
    higher mode's value at each end): a mode far above the cut-off taken out, mode 1 as it was."""
    t = np.asarray(t, dtype=float)
    a = np.asarray(accel, dtype=float)
    fs = 1.0 / float(np.median(np.diff(t)))
    sos = sps.butter(2, cutoff_hz, fs=fs, output="sos")
    return sps.sosfiltfilt(sos, a, padtype="even", padlen=min(a.size - 1, int(3 * fs / cutoff_hz)))


def residual_metrics(
    t, accel, fallback_frequency: float, min_r2: float = 0.8, mode1_cutoff_hz: float | None = None
) -> ResidualMetrics:
    """Metrics of the free oscillation in a window of (filtered) tip acceleration samples;
    ``mode1_cutoff_hz``: first keep mode 1 alone (``mode1_only``, when below half the sample rate)."""
    t = np.asarray(t, dtype=float)
    a = np.asarray(accel, dtype=float)
    if a.size == 0:
        raise ValueError("no samples in the window")
    cutoff, higher, curve = math.nan, math.nan, None
    if mode1_cutoff_hz and a.size > 16 and mode1_cutoff_hz < 0.45 / float(np.median(np.diff(t))):
        # the filter's own gain on mode 1 (2nd order each way: 1 / (1 + (f / fc)^4)) taken back
        gain = 1.0 / (1.0 + (float(fallback_frequency) / (2 * math.pi * mode1_cutoff_hz)) ** 4)
        kept = mode1_only(t, a, mode1_cutoff_hz) / gain
        cutoff, higher = float(mode1_cutoff_hz), float(np.sqrt(np.mean((a - kept) ** 2)))
        # the filter's ends are not clean (a higher mode mirrored at each end): mode 1 is fitted inside them
        # and its fitted curve read over the whole window
        inner = (t >= t[0] + 1.0 / cutoff) & (t <= t[-1] - 1.0 / cutoff)
        if np.count_nonzero(inner) > 16:
            inside = identify_free_oscillation(t[inner], kept[inner], min_r2=min_r2)
            if inside.valid:
                curve = inside.curve(t)
        a = kept
    ident = identify_free_oscillation(t, a, min_r2=min_r2)
    k = ident.natural_frequency if ident.valid else float(fallback_frequency)
    if not (math.isfinite(k) and k > 0):
        raise ValueError(f"no usable natural frequency (fallback {fallback_frequency!r})")
    centred = a - np.mean(a) if curve is None else curve
    # the tip's swing relative to the base is -centred / k^2: its peak-to-peak is the acceleration's over k^2
    p2p = float(np.max(centred) - np.min(centred)) / (k * k)
    return ResidualMetrics(
        amplitude_mm=0.5 * p2p * 1e3,
        peak_to_peak_mm=p2p * 1e3,
        rms_accel=float(np.sqrt(np.mean(centred**2))),
        frequency_hz=ident.natural_frequency / (2 * math.pi) if ident.valid else math.nan,
        damping_ratio=ident.damping_ratio if ident.valid else math.nan,
        k_used=k,
        samples=int(a.size),
        identification=ident,
        mode1_cutoff_hz=cutoff,
        higher_rms_accel=higher,
    )


class SampleRing:
    """Fixed-size history of (stamp ns, raw, filtered) samples."""

    def __init__(self, capacity: int):
        self.t = np.zeros(capacity, dtype=np.int64)
        self.raw = np.zeros(capacity)
        self.filt = np.zeros(capacity)
        self.n = 0  # total ever written

    def extend(self, t, raw, filt) -> None:
        cap = self.t.size
        idx = (self.n + np.arange(min(t.size, cap))) % cap
        self.t[idx], self.raw[idx], self.filt[idx] = t[-cap:], raw[-cap:], filt[-cap:]
        self.n += idx.size

    def window(self, t_from: int, t_to: int):
        """Samples with ``t_from <= t <= t_to``, in time order."""
        cap = self.t.size
        count = min(self.n, cap)
        order = (self.n - count + np.arange(count)) % cap
        t = self.t[order]
        sel = (t >= t_from) & (t <= t_to)
        return t[sel], self.raw[order][sel], self.filt[order][sel]

    def last_stamp(self) -> int | None:
        return int(self.t[(self.n - 1) % self.t.size]) if self.n else None
