"""Model of an FA101-type accelerometer read through a +-10 V, 16-bit ADC (pure math)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STANDARD_GRAVITY = 9.80665  # m/s^2


@dataclass(frozen=True)
class SensorModel:
    """``sensitivity_v_per_g`` (V/g), ``offset_v`` (V at 0 g), ``range_g`` (measuring range, +-g),
    ADC rails ``adc_min_v``..``adc_max_v`` with ``adc_bits`` bits."""

    sensitivity_v_per_g: float = 0.5
    offset_v: float = 0.0
    range_g: float = 10.0
    adc_min_v: float = -10.0
    adc_max_v: float = 10.0
    adc_bits: int = 16

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sensitivity_v_per_g) and self.sensitivity_v_per_g != 0):
            raise ValueError(f"sensitivity_v_per_g must be a finite non-zero number, got {self.sensitivity_v_per_g!r}")
        if not math.isfinite(self.offset_v):
            raise ValueError("offset_v must be finite")
        if not (math.isfinite(self.range_g) and self.range_g > 0):
            raise ValueError(f"range_g must be > 0, got {self.range_g!r}")
        if not (self.adc_min_v < self.adc_max_v):
            raise ValueError("adc_min_v must be below adc_max_v")
        if not (1 <= int(self.adc_bits) <= 32):
            raise ValueError("adc_bits must lie in 1..32")

    @property
    def lsb_v(self) -> float:
        return (self.adc_max_v - self.adc_min_v) / (2 ** int(self.adc_bits))

    def to_accel(self, volts):
        """m/s^2 from volts."""
        return (np.asarray(volts, dtype=float) - self.offset_v) / self.sensitivity_v_per_g * STANDARD_GRAVITY

    def to_volts(self, accel):
        return self.offset_v + np.asarray(accel, dtype=float) / STANDARD_GRAVITY * self.sensitivity_v_per_g

    def saturated(self, volts):
        """True where a sample is beyond the sensor's range or at/over the ADC's rails."""
        v = np.asarray(volts, dtype=float)
        beyond_range = np.abs(self.to_accel(v)) > self.range_g * STANDARD_GRAVITY
        at_rails = (v <= self.adc_min_v + 0.5 * self.lsb_v) | (v >= self.adc_max_v - 1.5 * self.lsb_v)
        return beyond_range | at_rails

    def quantize(self, volts):
        """What the ADC reports for ``volts``: clipped to the rails, rounded to the LSB."""
        v = np.clip(np.asarray(volts, dtype=float), self.adc_min_v, self.adc_max_v - self.lsb_v)
        return self.adc_min_v + np.round((v - self.adc_min_v) / self.lsb_v) * self.lsb_v
