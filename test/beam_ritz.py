"""An independent large-deflection model for the tests: the inextensible elastica of the beam with its
tip mass (and inertia), its deflection spanned by the first N linear mode shapes (a Ritz model), the
integrals by the trapezoid rule on the mode shapes' own grid (every ``every``-th of ``beam.Mode.x``),
the cumulative ones by the same rule summed along it, integrated by scipy's DOP853 at tight tolerances.
The same equations as ``core.elastica.Elastica`` (Lagrange's, of the energies below), a different
quadrature and integrator; ``energy`` gives the kinetic and bending energies themselves, so that the
equations can be checked against their conservation.  Damping is modal (``damping_ratio`` for every mode)."""

import math

import numpy as np
from scipy.integrate import solve_ivp

from flexmove_ros.core.beam import simpson_weights


def cumulative_trapezoid(f, x):
    """The trapezoid rule's running integral of ``f`` along its last axis over ``x``, 0 at ``x[0]``."""
    steps = 0.5 * (f[..., 1:] + f[..., :-1]) * np.diff(x)
    out = np.zeros(f.shape)
    np.cumsum(steps, axis=-1, out=out[..., 1:])
    return out


class Ritz:
    def __init__(self, beam, shapes=3, damping_ratio=0.0, every=40):
        modes = beam.modes(shapes)
        self.modes, self.n, self.beam = modes, shapes, beam
        self.x = modes[0].x[::every]
        self.w = simpson_weights(self.x)
        self.W = np.array([m.shape[::every] for m in modes])
        self.S = np.array([m.slope[::every] for m in modes])
        self.C = np.array([m.curvature[::every] for m in modes])
        self.mu, self.ei, self.M, self.J = beam.mass_per_length, beam.bending_stiffness, beam.tip_mass, beam.tip_inertia
        self.M0 = (self.W * (self.mu * self.w)) @ self.W.T + self.M + self.J * np.outer(self.S[:, -1], self.S[:, -1])
        self.P = self.W @ (self.mu * self.w) + self.M
        self.frequencies = np.array([m.frequency for m in modes])
        self.damping = 2 * damping_ratio * self.frequencies * np.diag(self.M0)
        self.zeta = damping_ratio

    def _axial(self, q):
        wp = q @ self.S
        c = np.sqrt(1 - wp**2)
        return wp, c, cumulative_trapezoid(wp * self.S / c, self.x)

    def mass(self, q, axial=None):
        _, c, a = self._axial(q) if axial is None else axial
        m = self.M0 + self.mu * (a * self.w) @ a.T + self.M * np.outer(a[:, -1], a[:, -1])
        r = self.S[:, -1] / c[-1]
        return m + self.J * (np.outer(r, r) - np.outer(self.S[:, -1], self.S[:, -1]))

    def energy(self, q, qd):
        """``(kinetic, bending)`` (J) relative to the base, from the shape itself: the lateral and axial
        motion of every point and of the tip mass, the tip's rotation, and ``EI / 2 int kappa^2``."""
        wp, c, _ = self._axial(q)
        lateral = qd @ self.W
        axial = cumulative_trapezoid((qd @ self.S) * wp / c, self.x)  # d/dt of the pull-back
        rotation = (qd @ self.S[:, -1]) / c[-1]  # d/dt asin(w'(l))
        tip_lateral = qd.sum()
        kinetic = 0.5 * (
            self.mu * np.trapezoid(lateral**2 + axial**2, self.x)
            + self.M * (tip_lateral**2 + axial[-1] ** 2)
            + self.J * rotation**2
        )
        bending = 0.5 * self.ei * np.trapezoid(((q @ self.C) / c) ** 2, self.x)
        return kinetic, bending

    def rhs(self, t, y, uf):
        n = self.n
        q, qd = y[:n], y[n:]
        wp, c, a = axial = self._axial(q)
        sd = qd @ self.S
        h = cumulative_trapezoid(sd * sd / c**3, self.x)
        m = self.mass(q, axial)
        r = self.S[:, -1] / c[-1]
        quad = self.mu * (a * self.w) @ h + self.M * a[:, -1] * h[-1] + self.J * r * sd[-1] ** 2 * wp[-1] / c[-1] ** 3
        wpp = q @ self.C
        dk = self.C / c + wpp * wp * self.S / c**3
        dv = self.ei * (dk * self.w) @ (wpp / c)
        f = -self.P * uf(t) - dv - self.damping * qd - quad
        return np.r_[qd, np.linalg.solve(m, f)]

    def run(self, t, u, initial=None, rtol=1e-8):
        """The end state ``(q, q')`` after the base acceleration ``u(t)`` (linear between samples)."""
        uf = lambda s: np.interp(s, t, u)
        y0 = np.zeros(2 * self.n) if initial is None else np.asarray(initial, dtype=float)
        sol = solve_ivp(
            self.rhs, (t[0], t[-1]), y0, args=(uf,), method="DOP853", rtol=rtol, atol=rtol * 1e-3, max_step=2e-3
        )
        return sol.y[: self.n, -1], sol.y[self.n :, -1]

    def amplitudes(self, q, qd):
        """Each mode's free-swing amplitude (m) from the end state (the swing is small by then: linear)."""
        k, z = self.frequencies, self.zeta
        return np.hypot(q, (qd + z * k * q) / (k * math.sqrt(1 - z * z)))
