"""The first bending mode at large deflection: an inextensible elastica with the tip mass's
foreshortening inertia, reduced to the linear mode's shape.

The tip's lateral deflection (relative to the base, along the flexible axis) is ``q``; at arc length
``s`` the deflection is ``w = q W(s)``, ``W`` mode 1's shape with ``W(l) = 1`` (``beam.Mode``).  The
beam does not stretch, so its slope is ``sin(theta) = w'``, its curvature ``w'' / sqrt(1 - w'^2)``, and
each point is pulled back along the beam by ``a(s) = int_0^s (1 - sqrt(1 - w'^2))``.  Lagrange's
equation of the kinetic energy (lateral, the axial motion ``a'`` of the beam and of the tip mass, and
the tip's rotation) and the bending energy, the base moving along the flexible axis with acceleration
``u``:

    m(q) q'' + m'(q) q'^2 / 2 + V'(q) + c q' = -P u

with ``P = int mu W + M`` (so that ``P / m(0)`` is the tip participation), ``c = 2 zeta k m(0)``.  At
small ``q`` this is the linear mode exactly (``m(0)`` the modal mass, ``V''(0) = m(0) k^2``); at the
150 mm the fastest moves reach, the foreshortening inertia slows the swing and the curvature stiffens
it.  ``m``, ``m'`` and ``V'`` are fitted as polynomials in ``q^2`` once, so a step costs a few
microseconds.  Gravity is left out (the bending plane is taken horizontal), and so is torsion.
"""

from __future__ import annotations

import numpy as np

from .beam import CantileverBeam, Mode, simpson_weights

MAX_SLOPE = 0.9  # sin(theta) at the steepest point of the shape, the model's reach
DEGREE = 14  # of the fits in (q / q_max)^2


class LargeDeflectionMode:
    """Mode 1 of ``beam`` at large deflection; ``accel(q, v, u)`` is ``q''``."""

    def __init__(self, beam: CantileverBeam, mode: Mode | None = None, damping_ratio: float = 0.0):
        mode = mode or beam.modes(1)[0]
        self.beam, self.mode, self.damping_ratio = beam, mode, float(damping_ratio)
        self.natural_frequency = mode.frequency
        x, slope, curv = mode.x, mode.slope, mode.curvature
        mu, ei, tip, inertia = beam.mass_per_length, beam.bending_stiffness, beam.tip_mass, beam.tip_inertia
        w = simpson_weights(x)
        self.q_max = float(MAX_SLOPE / np.max(np.abs(slope)))  # m of tip deflection
        self.load = float(mu * (w @ mode.shape) + tip)  # P
        self.mass0 = mode.modal_mass
        self.participation = self.load / self.mass0
        self.damping = float(2.0 * self.damping_ratio * mode.frequency * self.mass0)
        z = np.linspace(0.0, 1.0, 161)
        q = self.q_max * np.sqrt(z)
        masses, forces = [], []
        dx = x[1] - x[0]
        for qi in q:
            root = np.sqrt(1.0 - (qi * slope) ** 2)
            # d a(s) / dq, the axial pull-back per unit of q, a cumulative trapezoid integral
            da = np.concatenate(
                [[0.0], np.cumsum(0.5 * dx * ((qi * slope**2 / root)[1:] + (qi * slope**2 / root)[:-1]))]
            )
            rot = slope[-1] / root[-1]  # d theta_tip / dq
            masses.append(
                mode.modal_mass + mu * float(w @ da**2) + tip * da[-1] ** 2 + inertia * (rot**2 - slope[-1] ** 2)
            )
            # V'(q) / q: EI int W''^2 / (1 - q^2 W'^2) + EI q^2 int W''^2 W'^2 / (1 - q^2 W'^2)^2
            forces.append(
                ei * float(w @ (curv**2 / root**2)) + ei * qi * qi * float(w @ (curv**2 * slope**2 / root**4))
            )
        self._m = np.polynomial.polynomial.polyfit(z, masses, DEGREE)
        self._f = np.polynomial.polynomial.polyfit(z, forces, DEGREE)
        self._dm = np.polynomial.polynomial.polyder(self._m) * (2.0 / self.q_max**2)  # m'(q) = q * this(z)
        self._m_list, self._f_list, self._dm_list = (c[::-1].tolist() for c in (self._m, self._f, self._dm))
        # the linear stiffness the fit gives, held to the mode's exactly (the quadrature's hair)
        self._stiff_scale = float(mode.stiffness / np.polynomial.polynomial.polyval(0.0, self._f))
        self.beyond = 0  # evaluations beyond q_max (held at its edge)

    def scaled(self, factor: float) -> LargeDeflectionMode:
        """The same mode with every frequency ``factor`` times this one's (its stiffness times
        ``factor^2``, the damping ratio kept): a band of natural frequencies around the beam's."""
        import copy

        other = copy.copy(self)
        other.natural_frequency = self.natural_frequency * float(factor)
        other._stiff_scale = self._stiff_scale * float(factor) ** 2
        other.damping = self.damping * float(factor)
        other.beyond = 0
        return other

    def simulate_end(self, u, t, initial=None, substeps: int = 1) -> tuple:
        """``(q, q', peak |q|)``: where the base acceleration ``u(t)``, linear between its samples,
        leaves the mode at ``t[-1]`` from ``initial`` (None: at rest), and its largest deflection on the
        way; ``substeps`` RK4 steps per interval (coarse samples of a piecewise-linear move: its knots)."""
        q, v = (0.0, 0.0) if initial is None else (float(initial[0]), float(initial[1]))
        u, t = np.asarray(u, dtype=float).tolist(), np.asarray(t, dtype=float).tolist()
        peak = abs(q)
        step, m = self.step, int(substeps)
        for i in range(1, len(t)):
            h = (t[i] - t[i - 1]) / m
            du = (u[i] - u[i - 1]) / m
            for j in range(m):
                q, v = step(q, v, u[i - 1] + j * du, u[i - 1] + (j + 1) * du, h)
                peak = max(peak, abs(q))
        return q, v, peak

    def mass(self, q: float) -> float:
        """m(q) (kg)."""
        return _horner(self._m_list, min((q / self.q_max) ** 2, 1.0))

    def restoring(self, q: float) -> float:
        """V'(q) (N)."""
        return q * self._stiff_scale * _horner(self._f_list, min((q / self.q_max) ** 2, 1.0))

    def accel(self, q: float, v: float, u: float) -> float:
        """``q''`` (m/s^2) at deflection ``q``, its rate ``v`` and the base acceleration ``u`` (plain
        floats: the rig evaluates it four times a sample at 1.5 kHz)."""
        z = q * q / (self.q_max * self.q_max)
        if z > 1.0:
            self.beyond += 1
            z = 1.0
        m = f = dm = 0.0
        for c in self._m_list:
            m = m * z + c
        for c in self._f_list:
            f = f * z + c
        for c in self._dm_list:
            dm = dm * z + c
        return -(self.load * u + self.damping * v + q * self._stiff_scale * f + 0.5 * q * dm * v * v) / m

    def step(self, q: float, v: float, u0: float, u1: float, h: float) -> tuple:
        """``(q, v)`` after ``h`` s of a base acceleration going linearly from ``u0`` to ``u1`` (RK4)."""
        acc = self.accel
        q, v, u0, u1, h = float(q), float(v), float(u0), float(u1), float(h)
        um = 0.5 * (u0 + u1)
        k1v = acc(q, v, u0)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * k1v
        k2v = acc(q2, v2, um)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * k2v
        k3v = acc(q3, v3, um)
        q4, v4 = q + h * v3, v + h * k3v
        k4v = acc(q4, v4, u1)
        return (q + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4), v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v))

    def root_curvature(self, q: float) -> float:
        """Curvature (1/m) at the clamped root (slope 0 there)."""
        return q * float(self.mode.curvature[0])


def _horner(coeffs_high_first, z: float) -> float:
    acc = 0.0
    for c in coeffs_high_first:
        acc = acc * z + c
    return acc


def root_stress(beam: CantileverBeam, curvature) -> np.ndarray:
    """Bending stress (Pa) at the surface for a root curvature (1/m): ``E (t / 2) kappa``."""
    return beam.youngs_modulus * 0.5 * beam.thickness * np.abs(np.asarray(curvature, dtype=float))
