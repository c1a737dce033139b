"""Uniform cantilever (Euler-Bernoulli) beam with a point mass at its free end.

The first bending mode's ``beta l`` is the smallest positive root of the exact frequency equation

    1 + cos(bl) cosh(bl) + (M / m_b) bl (cos(bl) sinh(bl) - sin(bl) cosh(bl)) = 0

with ``m_b`` the beam's own mass and ``M`` the tip mass; then ``k = (bl)^2 sqrt(EI / (mu l^4))`` rad/s,
``mu`` the mass per length.  Without tip mass ``bl = 1.8751``; for a heavy tip mass ``k`` tends to
``sqrt(3 EI / (M l^3))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.optimize import brentq

STEEL_DENSITY = 7850.0  # kg/m^3
STEEL_YOUNGS_MODULUS = 2.1e11  # Pa


def frequency_equation(bl: float, mass_ratio: float) -> float:
    """Left-hand side of the cantilever-with-tip-mass frequency equation at ``bl``."""
    c, s, ch, sh = math.cos(bl), math.sin(bl), math.cosh(bl), math.sinh(bl)
    return 1.0 + c * ch + mass_ratio * bl * (c * sh - s * ch)


@dataclass(frozen=True)
class CantileverBeam:
    """Beam of rectangular section: ``length``, ``width``, ``thickness`` (m), ``youngs_modulus`` (Pa),
    ``density`` (kg/m^3) and ``tip_mass`` (kg).  Defaults: the paper's steel beam."""

    length: float = 0.305
    width: float = 0.013
    thickness: float = 0.5e-3
    youngs_modulus: float = STEEL_YOUNGS_MODULUS
    density: float = STEEL_DENSITY
    tip_mass: float = 0.0

    def __post_init__(self) -> None:
        for name in ("length", "width", "thickness", "youngs_modulus", "density"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(self.tip_mass) and self.tip_mass >= 0):
            raise ValueError(f"tip_mass must be a finite number >= 0 kg, got {self.tip_mass!r}")

    @property
    def bending_stiffness(self) -> float:
        """EI (N m^2) of the rectangular section bending about its thin axis."""
        return self.youngs_modulus * self.width * self.thickness**3 / 12.0

    @property
    def mass_per_length(self) -> float:
        return self.density * self.width * self.thickness

    @property
    def beam_mass(self) -> float:
        return self.mass_per_length * self.length

    @property
    def beta_l(self) -> float:
        """Smallest positive root of the frequency equation (the only one in (0, pi))."""
        ratio = self.tip_mass / self.beam_mass
        return brentq(frequency_equation, 1e-9, math.pi, args=(ratio,), xtol=1e-15, rtol=1e-15, maxiter=200)

    @property
    def natural_frequency(self) -> float:
        """First natural frequency k (rad/s)."""
        return self.beta_l**2 * math.sqrt(self.bending_stiffness / (self.mass_per_length * self.length**4))

    @property
    def stiffness(self) -> float:
        """Equivalent single-mode stiffness at the tip, the static tip stiffness 3 EI / l^3 (N/m)."""
        return 3.0 * self.bending_stiffness / self.length**3

    @property
    def effective_mass(self) -> float:
        """Mass (kg) that with ``stiffness`` gives the first natural frequency: stiffness / k^2."""
        return self.stiffness / self.natural_frequency**2
