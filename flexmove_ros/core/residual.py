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


def _check_oscillator(natural_frequency: float, damping_ratio: float) -> None:
    if not (math.isfinite(natural_frequency) and natural_frequency > 0.0):
        raise ValueError(f"natural_frequency must be a finite number > 0 rad/s, got {natural_frequency!r}")
    if not (math.isfinite(damping_ratio) and 0.0 <= damping_ratio < 1.0):
        raise ValueError(f"damping_ratio must lie in [0, 1), got {damping_ratio!r}")


def end_state(accel, t, natural_frequency: float, damping_ratio: float = 0.0) -> tuple[float, float]:
    """Relative state ``(x, x')`` at the last sample time, starting from rest at ``t[0]``.

    ``accel`` is taken as piecewise linear between its samples (first-order hold); the result is the
    exact solution for that input, not a quadrature: on each segment the Duhamel integral of a linear
    function against the oscillator's impulse response is evaluated in closed form.
    """
    _check_oscillator(natural_frequency, damping_ratio)
    u = np.asarray(accel, dtype=float).ravel()
    t = np.asarray(t, dtype=float).ravel()
    if u.shape != t.shape:
        raise ValueError(f"accel and t must have the same length, got {u.size} and {t.size}")
    if u.size < 2:
        return 0.0, 0.0
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(t))):
        raise ValueError("accel and t must be finite")
    h = np.diff(t)
    if np.any(h <= 0.0):
        raise ValueError("t must be strictly increasing")

    k, zeta = natural_frequency, damping_ratio
    wd = k * math.sqrt(1.0 - zeta * zeta)
    lam = complex(-zeta * k, wd)
    big_t = t[-1]
    # F(tau) = exp(lam (T - tau)); |F| <= 1 since Re(lam) <= 0 and tau <= T.
    f_start = np.exp(lam * (big_t - t[:-1]))
    slope = np.diff(u) / h
    # integral over [t0, T] of F(tau) u(tau) dtau, u piecewise linear, summed by segments:
    #   sum [ -F u / lam - slope F / lam^2 ]_a^b ; the first part telescopes.
    boundary = (np.exp(lam * (big_t - t[0])) * u[0] - u[-1]) / lam
    # F(b) - F(a) = F(a) (exp(-lam h) - 1), with expm1 for accuracy on short segments.
    ramp = -np.sum(slope * f_start * np.expm1(-lam * h)) / (lam * lam)
    integral = boundary + ramp
    # impulse response of x to the forcing -u: -exp(-zeta k s) sin(wd s) / wd = Im(-exp(lam s) / wd)
    x = float(np.imag(-integral / wd))
    v = float(np.imag(-lam * integral / wd))
    return x, v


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
