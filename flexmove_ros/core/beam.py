"""Uniform cantilever (Euler-Bernoulli) beam with a point mass at its free end.

``CantileverBeam.modes(n)`` gives its first ``n`` bending modes (``Mode``): frequency, tip
participation and modal mass, also with a rotary inertia ``tip_inertia`` (kg m^2) at the tip.  A mode
shape is ``W(x) = cosh bx - cos bx - s (sinh bx - sin bx)`` (clamped root), scaled to ``W(l) = 1``;
the free end carries the tip mass ``M`` and inertia ``J``:

    EI W''(l) = J w^2 W'(l),    EI W'''(l) = -M w^2 W(l),    w^2 = b^4 EI / mu.

Driven through its base by the acceleration ``u``, mode ``i``'s share ``y_i`` of the tip's deflection
(relative to the base) obeys ``y_i" + 2 zeta w_i y_i' + w_i^2 y_i = -g_i u`` with the tip
participation ``g_i = W_i(l) (int mu W_i + M W_i(l)) / m_i`` and the modal mass
``m_i = int mu W_i^2 + M W_i(l)^2 + J W_i'(l)^2``.  Without tip mass, ``b l`` = 1.8751, 4.6941,
7.8548 and ``g`` = 1.566, -0.868, 0.509; over all modes the ``g_i`` sum to 1.

The first bending mode's ``beta l`` is the smallest positive root of the exact frequency equation

    1 + cos(bl) cosh(bl) + (M / m_b) bl (cos(bl) sinh(bl) - sin(bl) cosh(bl)) = 0

with ``m_b`` the beam's own mass and ``M`` the tip mass; then ``k = (bl)^2 sqrt(EI / (mu l^4))`` rad/s,
``mu`` the mass per length.  Without tip mass ``bl = 1.8751``; for a heavy tip mass ``k`` tends to
``sqrt(3 EI / (M l^3))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
    tip_inertia: float = 0.0  # kg m^2, the tip mass's rotary inertia about its centre

    def __post_init__(self) -> None:
        for name in ("length", "width", "thickness", "youngs_modulus", "density"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(self.tip_mass) and self.tip_mass >= 0):
            raise ValueError(f"tip_mass must be a finite number >= 0 kg, got {self.tip_mass!r}")
        if not (math.isfinite(self.tip_inertia) and self.tip_inertia >= 0):
            raise ValueError(f"tip_inertia must be a finite number >= 0 kg m^2, got {self.tip_inertia!r}")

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
        from scipy.optimize import brentq  # here: a node that never asks for a mode starts 0.3 s sooner

        return brentq(frequency_equation, 1e-9, math.pi, args=(ratio,), xtol=1e-15, rtol=1e-15, maxiter=200)

    @property
    def natural_frequency(self) -> float:
        """First natural frequency k (rad/s)."""
        if self.tip_inertia > 0:
            return self.modes(1)[0].frequency
        return self.beta_l**2 * math.sqrt(self.bending_stiffness / (self.mass_per_length * self.length**4))

    def _end_matrix(self, bl: float) -> np.ndarray:
        """The two free-end conditions on the coefficients of ``cosh - cos`` and ``sinh - sin`` at
        ``b l = bl``, each row scaled to order 1; singular at a mode."""
        l, mu = self.length, self.mass_per_length
        b = bl / l
        c, s, ch, sh = math.cos(bl), math.sin(bl), math.cosh(bl), math.sinh(bl)
        # A = ch - c and B = sh - s at the tip: values and derivatives over powers of b
        a0, a1, a2, a3 = ch - c, sh + s, ch + c, sh - s
        b0, b1, b2, b3 = sh - s, ch - c, sh + s, ch + c
        jr = self.tip_inertia * b**3 / mu  # J w^2 / (EI b), the condition divided by b^2
        mr = self.tip_mass * b / mu  # M w^2 / (EI b^3)
        m = np.array([[a2 - jr * a1, b2 - jr * b1], [a3 + mr * a0, b3 + mr * b0]])
        return m / ch

    def _determinant(self, bl: float) -> float:
        m = self._end_matrix(bl)
        return float(m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0])

    def modes(self, count: int = 3) -> list:
        """The first ``count`` bending modes (``Mode``), in rising frequency."""
        from scipy.optimize import brentq

        if not (isinstance(count, int) and 1 <= count <= 12):
            raise ValueError(f"count must be an integer in 1..12, got {count!r}")
        roots, step, x = [], 0.01, 0.01
        f0 = self._determinant(x)
        while len(roots) < count:
            f1 = self._determinant(x + step)
            if f0 * f1 < 0:
                roots.append(brentq(self._determinant, x, x + step, xtol=1e-14, rtol=1e-15, maxiter=200))
            x, f0 = x + step, f1
        return [self._mode(bl) for bl in roots]

    def _mode(self, bl: float) -> Mode:
        l, mu, ei = self.length, self.mass_per_length, self.bending_stiffness
        m = self._end_matrix(bl)
        # sigma, the coefficient of -(sinh - sin), from the better-conditioned of the two conditions
        row = 0 if abs(m[0, 1]) > abs(m[1, 1]) else 1
        sigma = m[row, 0] / m[row, 1]
        x = np.linspace(0.0, l, 4001)
        shape, slope, curvature = _shape(bl / l, sigma, x)
        tip = shape[-1]
        shape, slope, curvature = shape / tip, slope / tip, curvature / tip
        w = simpson_weights(x)
        modal = mu * float(w @ shape**2) + self.tip_mass + self.tip_inertia * slope[-1] ** 2
        load = mu * float(w @ shape) + self.tip_mass
        frequency = (bl / l) ** 2 * math.sqrt(ei / mu)
        return Mode(
            frequency=frequency,
            tip_participation=load / modal,
            modal_mass=modal,
            beta_l=bl,
            tip_slope=float(slope[-1]),
            x=x,
            shape=shape,
            slope=slope,
            curvature=curvature,
            sigma=float(sigma),
            scale=float(tip),
        )

    @property
    def stiffness(self) -> float:
        """Equivalent single-mode stiffness at the tip, the static tip stiffness 3 EI / l^3 (N/m)."""
        return 3.0 * self.bending_stiffness / self.length**3

    @property
    def effective_mass(self) -> float:
        """Mass (kg) that with ``stiffness`` gives the first natural frequency: stiffness / k^2."""
        return self.stiffness / self.natural_frequency**2


@dataclass(frozen=True, eq=False)
class Mode:
    """One bending mode, its shape scaled to 1 at the tip: ``frequency`` (rad/s), ``tip_participation``
    (the tip's share ``g`` of a base acceleration), ``modal_mass`` (kg), ``beta_l``, ``tip_slope``
    (W'(l), 1/m), and the shape, slope and curvature sampled at ``x`` (m from the root)."""

    frequency: float
    tip_participation: float
    modal_mass: float
    beta_l: float
    tip_slope: float
    x: np.ndarray
    shape: np.ndarray
    slope: np.ndarray
    curvature: np.ndarray
    sigma: float = 0.0  # the shape's coefficient of -(sinh - sin) before scaling (``_shape``)
    scale: float = 1.0  # what the unscaled shape is divided by (its value at the tip)

    def at(self, x) -> tuple:
        """``(W, W', W'')`` at the points ``x`` (m from the root), from the closed form."""
        shape, slope, curvature = _shape(self.beta_l / float(self.x[-1]), self.sigma, np.asarray(x, dtype=float))
        return shape / self.scale, slope / self.scale, curvature / self.scale

    @property
    def stiffness(self) -> float:
        """Modal stiffness (N/m at the tip): modal mass times frequency squared."""
        return self.modal_mass * self.frequency**2


def _shape(b: float, sigma: float, x: np.ndarray):
    """``W``, ``W'`` and ``W''`` of ``cosh bx - cos bx - sigma (sinh bx - sin bx)`` at ``x``."""
    bx = b * x
    c, s, ch, sh = np.cos(bx), np.sin(bx), np.cosh(bx), np.sinh(bx)
    return ch - c - sigma * (sh - s), b * (sh + s - sigma * (ch - c)), b * b * (ch + c - sigma * (sh + s))


def simpson_weights(x: np.ndarray) -> np.ndarray:
    """Simpson weights on the uniform grid ``x`` (an odd number of points)."""
    h = x[1] - x[0]
    w = np.full(x.size, 2.0)
    w[1::2] = 4.0
    w[0] = w[-1] = 1.0
    return w * h / 3.0
