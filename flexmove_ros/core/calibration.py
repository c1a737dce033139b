"""Frequency and damping of the carried object from several free oscillations, and whether to trust
them; the bounded update rule of the planner's ``auto_tune`` (pure Python)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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


def combine(fits: list[Identification], max_k_spread: float = 0.005, min_r2: float = 0.9,
            min_valid: int = 2) -> CalibrationResult:
    """Mean k and zeta over the fits, trusted only when enough fits are valid, each fits well and
    they agree: relative spread of k at most ``max_k_spread``."""
    good = [f for f in fits if f.valid and math.isfinite(f.natural_frequency)]
    r2 = min((f.r2 for f in good), default=float("nan"))
    if len(good) < min_valid:
        return CalibrationResult(float("nan"), float("nan"), float("nan"), float("nan"), len(good), len(fits), r2,
                                 False, f"only {len(good)} of {len(fits)} moves gave a valid fit "
                                        f"(need {min_valid}): the oscillation was not above the noise")
    k = np.array([f.natural_frequency for f in good])
    z = np.array([f.damping_ratio for f in good])
    k_spread = float(np.std(k, ddof=1) / np.mean(k))
    z_spread = float(np.std(z, ddof=1) / np.mean(z)) if np.mean(z) > 0 else float("inf")
    reason = ""
    if r2 < min_r2:
        reason = f"a fit's quality R^2 = {r2:.3f} is below {min_r2:g}"
    elif k_spread > max_k_spread:
        reason = f"the fits disagree: k spreads by {100 * k_spread:.2f} % (more than {100 * max_k_spread:g} %)"
    return CalibrationResult(float(np.mean(k)), float(np.mean(z)), k_spread, z_spread, len(good), len(fits), r2,
                             not reason, reason)


def bounded_step(current: float, target: float, max_step: float, floor: float = 0.0) -> float:
    """``current`` moved towards ``target`` by at most ``max_step`` of ``max(|current|, floor)``."""
    limit = max_step * max(abs(current), floor)
    return current + float(np.clip(target - current, -limit, limit))
