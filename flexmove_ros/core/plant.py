"""Exact discrete single-mode plant: a flexible object driven through its base.

Relative coordinate ``x`` (tip relative to base) with ``x'' + 2 zeta k x' + k^2 x = -u``; the tip's
absolute acceleration, what an accelerometer on it reads, is ``u + x'' = -(k^2 x + 2 zeta k x')``.
Each step is the exact solution for a base acceleration that is linear over the step (first-order
hold), from the matrix exponential of the system augmented with the input and its slope.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from .units import positive


class SingleModePlant:
    def __init__(self, natural_frequency: float, damping_ratio: float = 0.0):
        k, zeta = positive("natural_frequency", natural_frequency, "rad/s"), float(damping_ratio)
        if not (math.isfinite(zeta) and 0 <= zeta < 1):
            raise ValueError(f"damping_ratio must lie in [0, 1), got {damping_ratio!r}")
        self.natural_frequency, self.damping_ratio = k, zeta
        self._a = np.array([[0.0, 1.0], [-k * k, -2.0 * zeta * k]])
        self._cache: dict = {}
        self.reset()

    def reset(self) -> None:
        """Back to rest."""
        self.state = np.zeros(2)

    def _step_matrices(self, h: float):
        key = round(h * 1e12)
        mats = self._cache.get(key)
        if mats is None:
            m = np.zeros((4, 4))
            m[:2, :2] = self._a
            m[1, 2] = -1.0  # input u enters x'' with a minus sign
            m[2, 3] = 1.0  # u' = slope
            e = expm(m * h)
            mats = (e[:2, :2].copy(), e[:2, 2].copy(), e[:2, 3].copy())
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = mats
        return mats

    def step(self, u0: float, u1: float, h: float) -> np.ndarray:
        """Advance by ``h`` s with the base acceleration going linearly from ``u0`` to ``u1``."""
        phi, g0, g1 = self._step_matrices(h)
        self.state = phi @ self.state + g0 * u0 + g1 * ((u1 - u0) / h)
        return self.state

    def tip_acceleration(self, state=None) -> float:
        """Absolute acceleration of the tip, -(k^2 x + 2 zeta k x')."""
        x, v = self.state if state is None else state
        k, zeta = self.natural_frequency, self.damping_ratio
        return -(k * k * x + 2.0 * zeta * k * v)

    def simulate(self, u, h: float):
        """Run over uniformly sampled ``u`` (the first sample is the input at the current state);
        returns the states (N x 2) and tip accelerations (N) at every sample, the first one included."""
        u = np.asarray(u, dtype=float)
        phi, g0, g1 = self._step_matrices(h)
        states = np.empty((u.size, 2))
        states[0] = self.state
        s = self.state
        for i in range(1, u.size):
            s = phi @ s + g0 * u[i - 1] + g1 * ((u[i] - u[i - 1]) / h)
            states[i] = s
        self.state = s
        k, zeta = self.natural_frequency, self.damping_ratio
        return states, -(k * k * states[:, 0] + 2.0 * zeta * k * states[:, 1])
