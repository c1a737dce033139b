"""Frequency and damping of the carried object from several free oscillations, and whether to trust
them; the bounded update rule of the planner's ``auto_tune`` (pure Python)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import checks
from .signal import Identification


@dataclass(frozen=True)
class CalibrationResult:
    natural_frequency: float  # rad/s, mean of the valid fits
    damping_ratio: float
    k_spread: float  # relative standard deviation of k over the valid fits
    zeta_spread: float
    valid: int
    total: int
    min_r2: float
    trusted: bool
    reason: str  # why not trusted ("" when trusted)


def combine(
    fits: list[Identification], max_k_spread: float = 0.005, min_r2: float = 0.9, min_valid: int = 2
) -> CalibrationResult:
    """Mean k and zeta over the fits, trusted only when enough fits are valid, each fits well and
    they agree: relative spread of k at most ``max_k_spread``."""
    good = [f for f in fits if f.valid and math.isfinite(f.natural_frequency)]
    r2 = min((f.r2 for f in good), default=math.nan)
    if len(good) < min_valid:
        return CalibrationResult(
            math.nan,
            math.nan,
            math.nan,
            math.nan,
            len(good),
            total=len(fits),
            min_r2=r2,
            trusted=False,
            reason=f"only {len(good)} of {len(fits)} moves gave a valid fit "
            f"(need {min_valid}): the oscillation was not above the noise",
        )
    k = np.array([f.natural_frequency for f in good])
    z = np.array([f.damping_ratio for f in good])
    k_spread = float(np.std(k, ddof=1) / np.mean(k))
    z_spread = float(np.std(z, ddof=1) / np.mean(z)) if np.mean(z) > 0 else math.inf
    reason = ""
    if r2 < min_r2:
        reason = f"a fit's quality R^2 = {r2:.3f} is below {min_r2:g}"
    elif k_spread > max_k_spread:
        reason = f"the fits disagree: k spreads by {100 * k_spread:.2f} % (more than {100 * max_k_spread:g} %)"
    return CalibrationResult(
        float(np.mean(k)),
        float(np.mean(z)),
        k_spread,
        z_spread,
        len(good),
        total=len(fits),
        min_r2=r2,
        trusted=not reason,
        reason=reason,
    )


def bounded_step(current: float, target: float, max_step: float, floor: float = 0.0) -> float:
    """``current`` moved towards ``target`` by at most ``max_step`` of ``max(|current|, floor)``."""
    limit = max_step * max(abs(current), floor)
    return current + float(np.clip(target - current, -limit, limit))


@dataclass(frozen=True)
class Evidence:
    """What the monitor identified after one move: what ``auto_tune`` may step towards."""

    natural_frequency: float  # rad/s
    damping_ratio: float  # nan when not identified
    r2: float
    amplitude_mm: float


def tuning_evidence(
    values: dict, is_error: bool, message: str, min_fit_quality: float, min_amplitude_mm: float
) -> Evidence | str:
    """The evidence in a monitor report (``residual_oscillation`` values as text), or why there is
    none worth acting on."""

    def number(key: str) -> float:
        try:
            return float(values[key])
        except (KeyError, TypeError, ValueError):
            return math.nan

    freq, zeta, r2, amp = (number(k) for k in ("frequency_hz", "damping_ratio", "fit_r2", "amplitude_mm"))
    if is_error:
        return f"the monitor reports an error ({message})"
    if not (math.isfinite(freq) and freq > 0):
        return "the frequency was not identified (residual below the noise)"
    if not (math.isfinite(r2) and r2 >= min_fit_quality):
        return f"the fit's quality R^2 = {r2:.3f} is too low"
    if not (math.isfinite(amp) and amp >= min_amplitude_mm):
        return f"the residual ±{amp:.3g} mm is too small to identify from"
    return Evidence(2 * math.pi * freq, zeta, r2, amp)


def tuned(k: float, zeta: float, evidence: Evidence, max_step: float) -> tuple[float, float]:
    """k and zeta stepped towards the evidence, each by at most ``max_step`` of its value (zeta's
    step at least ``max_step`` of 0.01, so that it can leave 0; it stays in [0, 0.99])."""
    k_new = bounded_step(k, evidence.natural_frequency, max_step)
    z_new = zeta
    if math.isfinite(evidence.damping_ratio):
        z_new = min(max(0.0, bounded_step(zeta, evidence.damping_ratio, max_step, floor=0.01)), checks.DAMPING_RATIO[1])
    return k_new, z_new
