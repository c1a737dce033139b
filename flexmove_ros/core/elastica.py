"""The beam at large deflection: an inextensible elastica with the foreshortening inertia of the beam
and of the tip mass, its deflection spanned by the first linear mode shapes (a Ritz model).

The tip's lateral deflection (relative to the base, along the flexible axis) is ``sum q_i``; at arc
length ``s`` the deflection is ``w = sum q_i W_i(s)``, ``W_i`` mode ``i``'s shape with ``W_i(l) = 1``
(``beam.Mode``).  The beam does not stretch, so its slope is ``sin(theta) = w'``, its curvature
``w'' / sqrt(1 - w'^2)``, and each point is pulled back along the beam by
``a(s) = int_0^s (1 - sqrt(1 - w'^2))``.  Lagrange's equations of the kinetic energy (lateral, the axial
motion ``a'`` of the beam and of the tip mass, and the tip's rotation) and the bending energy, the base
moving along the flexible axis with acceleration ``u``, are ``Elastica``'s.  At small ``q`` they are the
linear modes exactly; at the 150 mm the fastest moves reach, the foreshortening inertia slows the swing,
the curvature stiffens it, and the higher shapes, though they move a thousandth as much, carry much of
the inertia.  Gravity is left out (the bending plane is taken horizontal), and so is torsion.
"""

from __future__ import annotations

import math

import numpy as np

from .beam import CantileverBeam

MAX_SLOPE = 0.9  # sin(theta) at the steepest point of the beam, the model's reach (held there beyond)
MAX_STEP_S = 1.5e-3  # s, the longest RK4 step of an Elastica: mode 3 (402 rad/s on the paper's beam) at w h = 0.6


def root_stress(beam: CantileverBeam, curvature) -> np.ndarray:
    """Bending stress (Pa) at the surface for a root curvature (1/m): ``E (t / 2) kappa``."""
    return beam.youngs_modulus * 0.5 * beam.thickness * np.abs(np.asarray(curvature, dtype=float))


MAX_SHAPES = 3  # shapes an Elastica takes at most: a fourth (800 rad/s on the paper's beam) would halve its step
NODES = 16  # Gauss-Legendre points along the beam: the Ritz integrals to 1e-6 of a 801-point trapezoid


def gauss_cumulative(length: float, nodes: int) -> tuple:
    """``(x, w, Q)``: Gauss-Legendre points and weights on ``[0, length]`` and the matrix whose row ``i``
    integrates a function sampled at the points from 0 to ``x_i`` (its interpolating polynomial)."""
    leg = np.polynomial.legendre
    xi, wi = leg.leggauss(nodes)
    inv = np.linalg.inv(leg.legvander(xi, nodes - 1))  # each column: a Lagrange basis function's coefficients
    q = np.array([leg.legval(xi, leg.legint(inv[:, j], lbnd=-1.0)) for j in range(nodes)]).T
    return 0.5 * length * (xi + 1.0), 0.5 * length * wi, 0.5 * length * q


class Elastica:
    """The beam at large deflection, several shapes at once: the inextensible elastica of
    the module's, its deflection spanned by the first ``shapes`` linear mode shapes, Lagrange's equations
    in full:

        M(q) q'' + G(q, q') + dV/dq + C q' = -P u

    ``M = M0 + int mu A A^T + M_tip A(l) A(l)^T + J (R R^T - W'(l) W'(l)^T)``, ``A_i(s) = int_0^s w' W_i' / c``
    the axial pull-back per unit of ``q_i`` (``c = sqrt(1 - w'^2)``), ``R = W'(l) / c(l)``; the velocity
    terms ``G = int mu A H + M_tip A(l) H(l) + J R w'(l)'^2 w'(l) / c(l)^3`` with ``H = int w''^2 / c^3``
    (``H(s) = int_0^s (w')'^2 / c^3``); the bending force ``EI int kappa dkappa/dq``, ``kappa = w'' / c``;
    ``C`` modal (every mode at ``damping_ratio``).  At small ``q`` each ``q_i`` is mode ``i``'s share of the
    tip's deflection (``beam.Mode``), exactly.  The higher shapes move very little (1e-3 of ``q_1``) but
    carry much of the swing's inertia: with mode 1's shape alone the paper's exact-k move ends 1.6 mm
    off.  The integrals are Gauss-Legendre quadrature on NODES points (the cumulative ones through the
    interpolating polynomial), so an evaluation costs some 20 numpy operations, about 50 us; a batch of
    stiffness ``factors`` (frequencies times ``factor``) is evaluated at once."""

    def __init__(self, beam: CantileverBeam, shapes: int = 3, damping_ratio: float = 0.0, nodes: int = NODES):
        if not (isinstance(shapes, int) and 1 <= shapes <= MAX_SHAPES):
            raise ValueError(f"shapes must be an integer in 1..{MAX_SHAPES}, got {shapes!r}")
        modes = beam.modes(int(shapes))
        x, w, cum = gauss_cumulative(beam.length, nodes)
        shape, slope, curv = (np.array(a) for a in zip(*(m.at(np.r_[x, beam.length]) for m in modes)))
        self.beam, self.modes, self.damping_ratio, self.shapes = beam, modes, float(damping_ratio), len(modes)
        self._s, self._c, self._sl = slope[:, :-1].copy(), curv[:, :-1].copy(), slope[:, -1].copy()
        mu, self._tip, self._j = beam.mass_per_length, beam.tip_mass, beam.tip_inertia
        self._cum = np.hstack([cum.T, w[:, None]])  # the cumulative integrals at the points, then at the tip
        self._mw = np.r_[mu * w, self._tip]
        shape = shape[:, :-1]
        self._m0 = (shape * (mu * w)) @ shape.T + self._tip + self._j * np.outer(self._sl, self._sl)
        self.load = shape @ (mu * w) + self._tip  # P
        self.participations = self.load / np.diag(self._m0)
        self._w, self._ei = w, beam.bending_stiffness
        self._own = np.array([m.frequency for m in modes])
        self._root = np.array([float(m.at(np.zeros(1))[2][0]) for m in modes])  # W_i''(0)
        self._slope_max = MAX_SLOPE
        self.scale = 1.0
        self.beyond = 0  # evaluations where the slope passed MAX_SLOPE (held there)
        self.set_factors((1.0,))

    @property
    def frequencies(self) -> np.ndarray:
        """The modes' natural frequencies (rad/s) at small deflection."""
        return self._own * self.scale

    @property
    def natural_frequency(self) -> float:
        return float(self._own[0] * self.scale)

    @property
    def participation(self) -> float:
        """Mode 1's tip participation."""
        return float(self.participations[0])

    def scaled(self, factor: float) -> Elastica:
        """The same beam with every frequency ``factor`` times this one's (its stiffness times ``factor^2``)."""
        import copy

        other = copy.copy(self)
        other.scale = self.scale * float(factor)
        other.beyond = 0
        other.set_factors((1.0,))
        return other

    def set_factors(self, factors) -> None:
        """Evaluate a batch: row ``b`` of a state is the beam with its frequencies ``factors[b]`` times these."""
        f = np.atleast_1d(np.asarray(factors, dtype=float)) * self.scale
        self._factors = f / self.scale
        self._eiw = (self._ei * f * f)[:, None] * self._w[None, :]
        self._damp = 2.0 * self.damping_ratio * f[:, None] * (self._own * np.diag(self._m0))[None, :]
        self._omega2 = (f[:, None] * self._own[None, :]) ** 2
        self._damp_rate = 2.0 * self.damping_ratio * f[:, None] * self._own[None, :]

    def accel(self, q: np.ndarray, v: np.ndarray, u) -> np.ndarray:
        """``q''`` (B x shapes) at the states ``q``, ``v`` (B x shapes, one row per factor) and base
        acceleration ``u`` (one, or B x 1)."""
        if q.shape == (1, 3) and not self._j and self._factors.size == 1:
            return self._accel_one(q[0], v[0], float(np.asarray(u).reshape(-1)[0]))[None, :]
        s, c = self._s, self._c
        wp, wpp, ic, ic3 = self._slopes(q)
        a = (s * (wp * ic)[:, None, :]) @ self._cum
        am = a * self._mw
        sd = v @ s
        hh = (sd * sd * ic3) @ self._cum
        kap = wpp * ic * self._eiw
        f = -self.load * u - self._damp * v - (am @ hh[:, :, None])[:, :, 0] - (ic * kap) @ c.T
        f -= (wpp * wp * ic3 * kap) @ s.T
        m = self._m0 + am @ a.transpose(0, 2, 1)
        if self._j:
            wl = q @ self._sl
            icl = 1.0 / np.sqrt(np.maximum(1.0 - wl * wl, 1.0 - self._slope_max**2))
            r = self._sl * icl[:, None]
            m = m + self._j * (r[:, :, None] * r[:, None, :] - np.outer(self._sl, self._sl))
            sdl = v @ self._sl
            f -= self._j * r * (sdl * sdl * wl * icl**3)[:, None]
        return np.linalg.solve(m, f[:, :, None])[:, :, 0]

    def _slopes(self, q) -> tuple:
        """``(w', w'', 1 / c, 1 / c^3)`` at the quadrature points, ``c = sqrt(1 - w'^2)`` held at
        MAX_SLOPE (and counted in ``beyond``) where the slope passes it."""
        wp, wpp = q @ self._s, q @ self._c
        c2 = 1.0 - wp * wp
        if c2.min() < 1.0 - self._slope_max**2:
            self.beyond += 1
            c2 = np.maximum(c2, 1.0 - self._slope_max**2)
        ic = 1.0 / np.sqrt(c2)
        return wp, wpp, ic, ic / c2

    def _accel_one(self, q, v, u: float) -> np.ndarray:
        """``accel`` of one row of three shapes without tip inertia (the rig's), the 3 x 3 system solved
        on floats: 40 rather than 65 us."""
        s, c = self._s, self._c
        wp, wpp, ic, ic3 = self._slopes(q)
        a = (s * (wp * ic)) @ self._cum
        am = a * self._mw
        sd = v @ s
        kap = wpp * ic * self._eiw[0]
        f0, f1, f2 = (
            -self.load * u
            - self._damp[0] * v
            - am @ ((sd * sd * ic3) @ self._cum)
            - c @ (ic * kap)
            - s @ (wpp * wp * ic3 * kap)
        ).tolist()
        (b00, b01, b02), (_, b11, b12), (_, _, b22) = (self._m0 + am @ a.T).tolist()
        c00, c01, c02 = b11 * b22 - b12 * b12, b02 * b12 - b01 * b22, b01 * b12 - b02 * b11
        c11, c12, c22 = b00 * b22 - b02 * b02, b01 * b02 - b00 * b12, b00 * b11 - b01 * b01
        det = b00 * c00 + b01 * c01 + b02 * c02
        return np.array(
            [
                (c00 * f0 + c01 * f1 + c02 * f2) / det,
                (c01 * f0 + c11 * f1 + c12 * f2) / det,
                (c02 * f0 + c12 * f1 + c22 * f2) / det,
            ]
        )

    def step(self, q, v, u0, u1, h: float, a1=None) -> tuple:
        """``(q, v)`` after ``h`` s of a base acceleration going linearly from ``u0`` to ``u1`` (RK4);
        ``a1``: ``q''`` at the start, if known."""
        acc, um = self.accel, 0.5 * (u0 + u1)
        a1 = acc(q, v, u0) if a1 is None else a1
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
        a2 = acc(q2, v2, um)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = acc(q3, v3, um)
        q4, v4 = q + h * v3, v + h * a3
        a4 = acc(q4, v4, u1)
        return q + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4), v + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)

    def equivalent_input(self, q, v, u, acc=None) -> np.ndarray:
        """What each shape's motion adds to the base acceleration it is driven by beyond its linear mode:
        ``e`` with ``q_i'' + 2 zeta w_i q_i' + w_i^2 q_i = -(g_i u + e_i)`` (B x shapes); ``acc``: ``q''``
        at that state, if known."""
        acc = self.accel(q, v, u) if acc is None else acc
        return -(acc + self._damp_rate * v + self._omega2 * q) - self.participations * u

    def simulate(self, u, t, initial=None, max_step: float = MAX_STEP_S, factors=(1.0,), record: bool = False):
        """Run the base acceleration ``u(t)`` (linear between its samples; a column per row, or one for
        all) from ``initial`` (mode 1's ``(q, q')``, the others at rest; None: at rest), by RK4 steps of at
        most ``max_step`` s, for each of ``factors`` at once (a row each).  A ``Swing``: the end state, the
        largest tip deflection and root curvature on the way, and with ``record`` the equivalent inputs
        (``equivalent_input``) at every step."""
        self.set_factors(factors)
        rows = self._factors.size
        q, v = np.zeros((rows, self.shapes)), np.zeros((rows, self.shapes))
        if initial is not None:
            q[:, 0], v[:, 0] = float(initial[0]), float(initial[1])
        u = np.asarray(u, dtype=float)
        u = np.broadcast_to(u.reshape(u.shape[0], -1), (u.shape[0], rows))[:, :, None]  # steps x rows x 1
        t = np.asarray(t, dtype=float).tolist()
        peak, curv = np.abs(q.sum(axis=1)), np.abs(q @ self._root)
        times, inputs = [], []
        acc = self.accel
        for i in range(1, len(t)):
            m = max(1, math.ceil((t[i] - t[i - 1]) / max_step - 1e-9))
            h, du = (t[i] - t[i - 1]) / m, (u[i] - u[i - 1]) / m
            for j in range(m):
                u0 = u[i - 1] + j * du
                a1 = acc(q, v, u0)
                if record:
                    times.append(t[i - 1] + j * h)
                    inputs.append(self.equivalent_input(q, v, u0, a1))
                q, v = self.step(q, v, u0, u0 + du, h, a1)
                np.maximum(peak, np.abs(q.sum(axis=1)), out=peak)
                np.maximum(curv, np.abs(q @ self._root), out=curv)
        if record:
            times.append(t[-1])
            inputs.append(self.equivalent_input(q, v, u[-1]))
        self.set_factors((1.0,))
        return Swing(q, v, peak, curv, np.array(times) if record else None, np.array(inputs) if record else None)


class Swing:
    """What a move does to an ``Elastica``, per factor (rows): ``q``, ``v`` at the end (B x shapes),
    ``peak_deflection`` (m, the tip from the platform), ``peak_root_curvature`` (1/m); when recorded,
    ``times`` and ``inputs`` (steps x B x shapes, ``Elastica.equivalent_input``)."""

    def __init__(self, q, v, peak, curvature, times=None, inputs=None):
        self.q, self.v, self.peak_deflection, self.peak_root_curvature = q, v, peak, curvature
        self.times, self.inputs = times, inputs

    def joined(self, other: Swing) -> Swing:
        """This swing's rows, then ``other``'s (the same move's steps: recorded both, or neither)."""
        if (self.times is None) != (other.times is None) or (
            self.times is not None and not np.array_equal(self.times, other.times)
        ):
            raise ValueError("swings of different steps cannot be joined")
        inputs = None if self.inputs is None else np.concatenate([self.inputs, other.inputs], axis=1)
        return Swing(
            *(
                np.concatenate([a, b])
                for a, b in zip(
                    (self.q, self.v, self.peak_deflection, self.peak_root_curvature),
                    (other.q, other.v, other.peak_deflection, other.peak_root_curvature),
                )
            ),
            self.times,
            inputs,
        )
