"""Input shapers: each a small pure function of the vibration frequency (Hz) and damping ratio that
returns the impulse amplitudes ``A`` (summing to 1) and times ``T`` (s).

Singer & Seering's ZV and ZVD, the modified ZV (MZV), and the extra-insensitive EI and 2-hump EI
designed for a 5 % vibration tolerance, in the forms Klipper uses.  Convolving a motion with a
shaper delays it by the shaper's duration (0.5, 0.75, 1, 1 and 1.5 damped periods).
"""

from __future__ import annotations

import math

import numpy as np

from . import checks

VIBRATION_TOLERANCE = 0.05  # residual allowed at the design frequency by the EI family


def _base(frequency_hz: float, damping_ratio: float, spacing: float = 1.0):
    if not (math.isfinite(frequency_hz) and frequency_hz > 0):
        raise ValueError(f"shaper frequency must be > 0 Hz, got {frequency_hz!r}")
    damping_ratio = checks.damping_ratio(damping_ratio)
    df = math.sqrt(1.0 - damping_ratio**2)
    k = math.exp(-spacing * damping_ratio * math.pi / df)
    t_d = 1.0 / (frequency_hz * df)  # damped period
    return k, t_d


def _normalised(a, t):
    a = np.asarray(a, dtype=float)
    return a / a.sum(), np.asarray(t, dtype=float)


def zv(frequency_hz: float, damping_ratio: float = 0.0):
    k, t_d = _base(frequency_hz, damping_ratio)
    return _normalised([1.0, k], [0.0, 0.5 * t_d])


def mzv(frequency_hz: float, damping_ratio: float = 0.0):
    k, t_d = _base(frequency_hz, damping_ratio, spacing=0.75)
    a1 = 1.0 - 1.0 / math.sqrt(2.0)
    a2 = (math.sqrt(2.0) - 1.0) * k
    a3 = a1 * k * k
    return _normalised([a1, a2, a3], [0.0, 0.375 * t_d, 0.75 * t_d])


def zvd(frequency_hz: float, damping_ratio: float = 0.0):
    k, t_d = _base(frequency_hz, damping_ratio)
    return _normalised([1.0, 2.0 * k, k * k], [0.0, 0.5 * t_d, t_d])


def ei(frequency_hz: float, damping_ratio: float = 0.0, v_tol: float = VIBRATION_TOLERANCE):
    k, t_d = _base(frequency_hz, damping_ratio)
    a1 = 0.25 * (1.0 + v_tol)
    a2 = 0.5 * (1.0 - v_tol) * k
    a3 = a1 * k * k
    return _normalised([a1, a2, a3], [0.0, 0.5 * t_d, t_d])


def two_hump_ei(frequency_hz: float, damping_ratio: float = 0.0, v_tol: float = VIBRATION_TOLERANCE):
    k, t_d = _base(frequency_hz, damping_ratio)
    v2 = v_tol**2
    x = (v2 * (math.sqrt(1.0 - v2) + 1.0)) ** (1.0 / 3.0)
    a1 = (3.0 * x * x + 2.0 * x + 3.0 * v2) / (16.0 * x)
    a2 = (0.5 - a1) * k
    a3 = a2 * k
    a4 = a1 * k**3
    return _normalised([a1, a2, a3, a4], [0.0, 0.5 * t_d, t_d, 1.5 * t_d])


SHAPERS = {"zv": zv, "mzv": mzv, "zvd": zvd, "ei": ei, "2hump_ei": two_hump_ei}


def residual_ratio(amplitudes, times, frequency_hz, damping_ratio: float = 0.0):
    """Residual vibration of the shaper's impulses relative to one unit impulse, at ``frequency_hz``
    (scalar or array): the percentage-vibration curve of Singer & Seering."""
    a, t = np.asarray(amplitudes, dtype=float), np.asarray(times, dtype=float)
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    w = 2 * math.pi * f[:, None]
    wd = w * math.sqrt(1 - damping_ratio**2)
    decay = np.exp(damping_ratio * w * (t - t[-1]))
    c = np.sum(a * decay * np.cos(wd * t), axis=1)
    s = np.sum(a * decay * np.sin(wd * t), axis=1)
    out = np.hypot(c, s)
    return out if np.ndim(frequency_hz) else float(out[0])
