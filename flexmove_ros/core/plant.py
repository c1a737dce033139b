"""Exact discrete single-mode plant: a flexible object driven through its base.

Relative coordinate ``x`` (tip relative to base) with ``x'' + 2 zeta k x' + k^2 x = -u``; the tip's
absolute acceleration, what an accelerometer on it reads, is ``u + x'' = -(k^2 x + 2 zeta k x')``.
Each step is the exact solution for a base acceleration that is linear over the step (first-order
hold), from the matrix exponential of the system augmented with the input and its slope.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from . import checks


class SingleModePlant:
    def __init__(self, natural_frequency: float, damping_ratio: float = 0.0):
        k, zeta = checks.natural_frequency(natural_frequency), checks.damping_ratio(damping_ratio)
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


LINEAR_BELOW = 2e-3  # m: a large-deflection beam whose mode 1 swings less than this is stepped as its linear limit
SMALL_INPUT = 0.05  # m/s^2: ... while the base accelerates less than this
FREE_BELOW = 2e-2  # m: ... and, swinging freely (the base at rest: FREE_INPUT), below this (20 mm reads 1e-4 of
FREE_INPUT = 1e-3  # m/s^2  its amplitude differently over 3 periods, and ends 10 um off: test_elastica),
FREE_JERK = 1.0  # m/s^3      the base's acceleration neither above this nor changing faster (not passing through 0)


class LinearModes:
    """Linear modes ``y_i'' + 2 zeta w_i y_i' + w_i^2 y_i = -g_i u``, each ``(frequency w_i rad/s, tip
    participation g_i)``, stepped exactly (``SingleModePlant``'s first-order hold) on plain floats: their
    states are lists ``[y, y']`` the caller holds."""

    def __init__(self, pairs, damping_ratio: float):
        self._plants = [SingleModePlant(w, damping_ratio) for w, _ in pairs]
        self._gains = [float(g) for _, g in pairs]
        self.gain_sum = sum(self._gains)
        self._read = [(w * w, 2.0 * damping_ratio * w) for w, _ in pairs]  # y'' + g u = -(w^2 y + 2 zeta w y')
        self._cache: dict = {}

    def _matrices(self, h: float) -> list:
        key = round(h * 1e12)
        mats = self._cache.get(key)
        if mats is None:
            mats = []
            for plant, g in zip(self._plants, self._gains):
                p, a, b = plant._step_matrices(h)
                mats.append(
                    tuple(
                        float(x) for x in (p[0, 0], p[0, 1], p[1, 0], p[1, 1], g * a[0], g * a[1], g * b[0], g * b[1])
                    )
                )
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = mats
        return mats

    def step(self, states, u0: float, u1: float, h: float) -> None:
        """Advance each ``[y, y']`` of ``states`` in place by ``h`` s, the base acceleration going
        linearly from ``u0`` to ``u1``."""
        slope = (u1 - u0) / h
        for y, (p00, p01, p10, p11, a0, a1, b0, b1) in zip(states, self._matrices(h)):
            x, v = y
            y[0] = p00 * x + p01 * v + a0 * u0 + b0 * slope
            y[1] = p10 * x + p11 * v + a1 * u0 + b1 * slope

    def restoring(self, states) -> float:
        """``sum_i (w_i^2 y_i + 2 zeta w_i y_i')``: the modes' relative accelerations are
        ``-(g_i u + that term)``."""
        return sum(w2 * y[0] + c * y[1] for (w2, c), y in zip(self._read, states))


class BeamPlant:
    """Several bending modes driven through the base, each ``y_i'' + 2 zeta w_i y_i' + w_i^2 y_i =
    -g_i u`` (``beam.Mode``: frequency ``w_i``, tip participation ``g_i``), the first ones optionally at
    large deflection (``elastica.Elastica``: its shapes stand for as many modes, stepped by RK4 on the
    same first-order hold).  The tip's deflection relative to the base is the sum of the modes'; the
    accelerometer on it reads its absolute acceleration ``u + sum y_i''``.  The same interface as
    ``SingleModePlant``; one mode with ``g = 1`` and no large deflection is that plant exactly.  A linear
    step is plain Python on floats (a few microseconds); an elastica's step some 160-250 us, taken only while
    the base moves or mode 1 swings more than LINEAR_BELOW (FREE_BELOW with the base at rest; below,
    its linear limit)."""

    def __init__(self, modes, damping_ratio: float = 0.0, large=None):
        """``modes``: ``(frequency rad/s, tip participation)`` pairs, or ``beam.Mode``s; ``large``: an
        ``Elastica`` standing for the first ``large.shapes`` of them."""
        pairs = [
            (float(m.frequency), float(m.tip_participation)) if hasattr(m, "frequency") else (float(m[0]), float(m[1]))
            for m in modes
        ]
        if not pairs:
            raise ValueError("a beam plant needs at least one mode")
        zeta = float(damping_ratio)
        self.large = large
        self._shapes = shapes = 0 if large is None else large.shapes
        if shapes > len(pairs):
            raise ValueError(f"an elastica of {shapes} shapes stands for more modes than the {len(pairs)} given")
        self._linear = LinearModes(pairs[shapes:], zeta)
        self.frequencies = np.array([w for w, _ in pairs])
        self.participations = np.array([g for _, g in pairs])
        self.natural_frequency, self.damping_ratio = pairs[0][0], zeta
        self._small = None
        if large is not None:
            # below LINEAR_BELOW of mode 1's swing the elastica is stepped as its linear modes, exactly
            self._shapes_linear = LinearModes(list(zip(large.frequencies, large.participations)), zeta)
            w1 = float(large.frequencies[0])
            self._small = (LINEAR_BELOW**2, (LINEAR_BELOW * w1) ** 2, FREE_BELOW**2, (FREE_BELOW * w1) ** 2)
        self.reset()

    def reset(self) -> None:
        self._y = [[0.0, 0.0] for _ in range(self.frequencies.size - self._shapes)]  # (y, y') of each linear mode
        if self.large is not None:
            self.q = np.zeros((1, self.large.shapes))  # the elastica's coordinates and rates
            self.qd = np.zeros((1, self.large.shapes))
        self._u = 0.0
        self._stepped_linear = None  # which branch the last step took (the reading follows it)
        self._read_at = None  # (q, qd, u, q'') of the elastica's last reading

    @property
    def modal(self) -> np.ndarray:
        """(y, y') of each mode (rows): the elastica's coordinates first."""
        rows = [] if self.large is None else list(zip(self.q[0], self.qd[0]))
        return np.array(rows + [tuple(y) for y in self._y], dtype=float).reshape(-1, 2)

    @property
    def state(self) -> np.ndarray:
        """``(x, x')``: the tip's deflection relative to the base and its rate, over every mode."""
        x, v = sum(y[0] for y in self._y), sum(y[1] for y in self._y)
        if self.large is not None:
            x, v = x + float(self.q.sum()), v + float(self.qd.sum())
        return np.array([x, v])

    def _is_small(self, u0: float, u1: float, h: float = 1.0) -> bool:
        q, qd, u = float(self.q[0, 0]), float(self.qd[0, 0]), abs(u0) + abs(u1)
        near, far, free_near, free_far = self._small
        if u < FREE_INPUT and abs(u1 - u0) < FREE_JERK * h:
            return q * q < free_near and qd * qd < free_far
        return q * q < near and qd * qd < far and u < SMALL_INPUT

    def step(self, u0: float, u1: float, h: float) -> None:
        """Advance by ``h`` s with the base acceleration going linearly from ``u0`` to ``u1`` (the
        state is ``state``; not returned, to keep a step cheap)."""
        u0, u1 = float(u0), float(u1)
        self._linear.step(self._y, u0, u1, h)
        if self.large is not None:
            self._stepped_linear = self._is_small(u0, u1, h)
            if self._stepped_linear:
                # a swing of a few cm at most, freely or nearly (the rig at rest, or ringing down): the
                # nonlinear terms are (q / q_max)^2 ~ 1e-2 of it, and the linear step costs a fiftieth
                ys = [[float(a), float(b)] for a, b in zip(self.q[0], self.qd[0])]
                self._shapes_linear.step(ys, u0, u1, h)
                self.q = np.array([[y[0] for y in ys]])
                self.qd = np.array([[y[1] for y in ys]])
            else:
                read = self._read_at
                a1 = (
                    read[3] if read is not None and read[0] is self.q and read[1] is self.qd and read[2] == u0 else None
                )
                self.q, self.qd = self.large.step(self.q, self.qd, u0, u1, h, a1)
        self._u = u1

    def tip_acceleration(self, state=None) -> float:
        """Absolute acceleration of the tip, ``u + sum y_i''``."""
        acc = self._u * (1.0 - self._linear.gain_sum) - self._linear.restoring(self._y)
        if self.large is not None:
            linear = self._stepped_linear
            if linear is None:  # not stepped yet: by the input it starts with
                linear = self._is_small(self._u, self._u)
            if linear:
                lin = self._shapes_linear
                acc -= lin.gain_sum * self._u + lin.restoring(zip(self.q[0], self.qd[0]))
            else:
                # q'' at this state: the next step's first stage when its input starts where this one is
                a = self.large.accel(self.q, self.qd, self._u)
                self._read_at = (self.q, self.qd, self._u, a)
                acc += float(a.sum())
        return float(acc)

    def simulate(self, u, h: float):
        """As ``SingleModePlant.simulate``: the states (N x 2, over every mode) and tip accelerations."""
        u = np.asarray(u, dtype=float)
        states, tip = np.empty((u.size, 2)), np.empty(u.size)
        self._u = float(u[0]) if u.size else 0.0
        states[0], tip[0] = self.state, self.tip_acceleration()
        for i in range(1, u.size):
            self.step(float(u[i - 1]), float(u[i]), h)
            states[i], tip[i] = self.state, self.tip_acceleration()
        return states, tip
