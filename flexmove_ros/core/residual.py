"""Residual oscillation of a single-mode flexible object driven through its base.

The object's relative coordinate ``x`` (tip displacement relative to the base) obeys

    x'' + 2 zeta k x' + k^2 x = -u(t)

where ``u`` is the base (robot) acceleration, ``k`` the natural frequency in rad/s and ``zeta`` the
damping ratio.  After ``u`` ends the object swings freely; the amplitude of that free swing is the
*residual vibration* of the move.
"""

from __future__ import annotations

import math

import numpy as np

from . import checks


def _check_oscillator(natural_frequency: float, damping_ratio: float) -> None:
    checks.natural_frequency(natural_frequency)
    checks.damping_ratio(damping_ratio)


def _check_samples(accel, t):
    u = np.asarray(accel, dtype=float).ravel()
    t = np.asarray(t, dtype=float).ravel()
    if u.shape != t.shape:
        raise ValueError(f"accel and t must have the same length, got {u.size} and {t.size}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(t))):
        raise ValueError("accel and t must be finite")
    if u.size >= 2 and np.any(np.diff(t) <= 0.0):
        raise ValueError("t must be strictly increasing")
    return u, t


def _end_states(u, t, k, zeta):
    """Relative states at t[-1] for the natural frequencies ``k`` (array), one damping ratio.

    On each segment the Duhamel integral of a linear function against the impulse response is
    evaluated in closed form: with lam = -zeta k + i wd and F(tau) = exp(lam (T - tau)), |F| <= 1,
    sum [ -F u / lam - slope F / lam^2 ]_a^b over the segments, whose first part telescopes.
    """
    k = np.asarray(k, dtype=float)[:, None]
    wd = k * math.sqrt(1.0 - zeta * zeta)
    lam = -zeta * k + 1j * wd
    h = np.diff(t)
    big_t = t[-1]
    slope = np.diff(u) / h
    f_start = np.exp(lam * (big_t - t[:-1]))
    boundary = (np.exp(lam * (big_t - t[0])) * u[0] - u[-1]) / lam
    # F(b) - F(a) = F(a) (exp(-lam h) - 1), with expm1 for accuracy on short segments
    ramp = -np.sum(slope * f_start * np.expm1(-lam * h), axis=1, keepdims=True) / (lam * lam)
    integral = boundary + ramp
    # impulse response of x to the forcing -u: -exp(-zeta k s) sin(wd s) / wd = Im(-exp(lam s) / wd)
    x = np.imag(-integral / wd)[:, 0]
    v = np.imag(-lam * integral / wd)[:, 0]
    return x, v


def end_state(accel, t, natural_frequency: float, damping_ratio: float = 0.0) -> tuple[float, float]:
    """Relative state ``(x, x')`` at the last sample time, starting from rest at ``t[0]``.

    ``accel`` is taken as piecewise linear between its samples (first-order hold); the result is the
    exact solution for that input, not a quadrature.
    """
    _check_oscillator(natural_frequency, damping_ratio)
    u, t = _check_samples(accel, t)
    if u.size < 2:
        return 0.0, 0.0
    x, v = _end_states(u, t, [natural_frequency], damping_ratio)
    return float(x[0]), float(v[0])


def residual_band(accel, t, frequencies, damping_ratio: float = 0.0) -> np.ndarray:
    """``residual_vibration`` at each of the natural ``frequencies`` (rad/s) at once."""
    freqs = np.atleast_1d(np.asarray(frequencies, dtype=float))
    for k in freqs:
        _check_oscillator(float(k), damping_ratio)
    u, t = _check_samples(accel, t)
    if u.size < 2:
        return np.zeros(freqs.size)
    x, v = _end_states(u, t, freqs, damping_ratio)
    wd = freqs * math.sqrt(1.0 - damping_ratio**2)
    return np.hypot(x, (v + damping_ratio * freqs * x) / wd)


def free_amplitude(x: float, v: float, natural_frequency: float, damping_ratio: float = 0.0) -> float:
    """Amplitude (envelope at the start) of the free oscillation from the relative state ``(x, v)``."""
    _check_oscillator(natural_frequency, damping_ratio)
    k, zeta = natural_frequency, damping_ratio
    wd = k * math.sqrt(1.0 - zeta * zeta)
    return math.hypot(x, (v + zeta * k * x) / wd)


def residual_vibration(accel, t, natural_frequency: float, damping_ratio: float = 0.0) -> float:
    """Amplitude (m) of the relative oscillation left once the base acceleration ``accel(t)`` ends.

    ``accel`` (m/s^2) is sampled at the strictly increasing times ``t`` (s) and taken as piecewise
    linear between samples; the object starts at rest.  The result is the envelope amplitude of the
    free oscillation at ``t[-1]`` (for a damped object it decays from there as exp(-zeta k t)).
    """
    x, v = end_state(accel, t, natural_frequency, damping_ratio)
    return free_amplitude(x, v, natural_frequency, damping_ratio)


def free_swing(initial, duration: float, frequencies, damping_ratio: float) -> np.ndarray:
    """The Duhamel integral ``z(k)`` that the relative state ``initial = (x0, v0)`` at 0 contributes
    at ``duration`` by swinging freely (the form of ``residual_weights``: the residual is ``|z| / wd``)."""
    k = np.asarray(frequencies, dtype=float)
    x0, v0 = (float(a) for a in initial)
    wd = k * math.sqrt(1.0 - damping_ratio**2)
    return (-(v0 + damping_ratio * k * x0) - 1j * wd * x0) * free_factor(k, damping_ratio, duration)


def free_factor(frequencies, damping_ratio: float, duration: float) -> np.ndarray:
    """``exp(lam duration)``, ``lam = -zeta k + i wd``: what a free swing's Duhamel term (the form of
    ``residual_weights``) is multiplied by over ``duration``."""
    k = np.asarray(frequencies, dtype=float)
    return np.exp((-damping_ratio * k + 1j * k * math.sqrt(1.0 - damping_ratio**2)) * duration)


def free_state(initial, duration: float, frequencies, damping_ratio: float):
    """``(x, v)`` (arrays over ``frequencies``) the relative state ``initial`` swings freely to in
    ``duration``."""
    k = np.asarray(frequencies, dtype=float)
    wd = k * math.sqrt(1.0 - damping_ratio**2)
    z = free_swing(initial, duration, k, damping_ratio)
    return -z.imag / wd, (damping_ratio * k * z.imag - wd * z.real) / wd


def band_residual(accel, t, frequencies, damping_ratio: float, initial=None) -> np.ndarray:
    """The free swing's amplitude after the sampled base acceleration ``accel(t)`` (linear between
    samples) at each of ``frequencies``, the object starting from the relative state ``initial``
    (None: at rest): exact, as ``residual.residual_band``."""
    if initial is None:
        return residual_band(accel, t, frequencies, damping_ratio)
    k = np.asarray(frequencies, dtype=float)
    t = np.asarray(t, dtype=float)
    x, v = _end_states(np.asarray(accel, dtype=float), t - t[0], k, damping_ratio)
    x0, v0 = free_state(initial, float(t[-1] - t[0]), k, damping_ratio)
    x, v = x + x0, v + v0
    wd = k * math.sqrt(1.0 - damping_ratio**2)
    return np.hypot(x, (v + damping_ratio * k * x) / wd)
