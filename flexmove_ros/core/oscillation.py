"""The object's oscillation state, estimated from its tip accelerometer: a Kalman filter on the single
mode.

The relative tip coordinate ``x`` along the flexible axis obeys ``x'' + 2 zeta k x' + k^2 x = -u``
(``u``: the base acceleration along that axis, known from the planned motion); the accelerometer reads
the tip's absolute acceleration ``y = u + x'' = -(k^2 x + 2 zeta k x') + b + noise``, where ``b`` is a
slowly wandering bias.  The filter's state is ``(x, x', b)``; between samples ``u`` goes linearly
(the plant's exact first-order-hold step, ``plant.SingleModePlant``), and what the base really did
beyond the plan (a servo's lag, a stalled stream) is process noise on ``u``.

``state_at(t)`` predicts the free swing ahead (``u = 0``): what a move planned now starts from.
``consistency`` is the mean normalised innovation over the last samples (about 1 when the model
holds): far above it, the estimate has diverged and must not be used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .checks import positive
from .plant import SingleModePlant
from .residual import free_amplitude, free_state
from .units import stamps_ns

CONSISTENCY_SAMPLES = 256  # the innovations the consistency is the mean of


@dataclass(frozen=True)
class Estimate:
    """The relative state at ``t`` (s): displacement ``x`` (m), velocity ``v`` (m/s), their standard
    deviations, and the filter's consistency (mean normalised innovation, ~1 when the model holds)."""

    t: float
    x: float
    v: float
    x_std: float
    v_std: float
    consistency: float
    natural_frequency: float
    damping_ratio: float

    @property
    def amplitude(self) -> float:
        """Envelope of the free swing from this state (m)."""
        return free_amplitude(self.x, self.v, self.natural_frequency, self.damping_ratio)

    def state_at(self, t: float) -> tuple[float, float]:
        """The free swing's state at a later time ``t`` (s): no base motion meanwhile."""
        x, v = free_state((self.x, self.v), t - self.t, [self.natural_frequency], self.damping_ratio)
        return float(x[0]), float(v[0])


class OscillationEstimator:
    """Kalman filter of ``(x, x', bias)`` from tip accelerations; see the module's docstring.

    ``accel_noise_std`` (m/s^2): the sensor's white noise; ``input_noise_std`` (m/s^2) plus
    ``input_noise_ratio`` times ``|u|``: how far the base's real acceleration may stray from the known
    ``u`` (a servo lags its setpoints, most where they change fastest); ``bias_walk`` (m/s^2 per
    sqrt(s))."""

    def __init__(
        self,
        natural_frequency: float,
        damping_ratio: float,
        accel_noise_std: float,
        input_noise_std: float = 0.05,
        bias_walk: float = 1e-3,
        initial_std: float = 0.05,
        input_noise_ratio: float = 0.2,
    ):
        self._plant = SingleModePlant(natural_frequency, damping_ratio)
        self.k, self.zeta = self._plant.natural_frequency, self._plant.damping_ratio
        self.r = positive("accel_noise_std", accel_noise_std, "m/s^2") ** 2
        self.q_u, self.q_ratio = float(input_noise_std), float(input_noise_ratio)
        self.q_b = float(bias_walk) ** 2
        self.s = np.zeros(3)
        self.p = np.diag([initial_std**2, (initial_std * self.k) ** 2, 1.0])
        self.h_row = np.array([-self.k * self.k, -2.0 * self.zeta * self.k, 1.0])
        self.t: float | None = None
        self._u_last = 0.0
        self._nis: list[float] = []

    def _step(self, h: float, u0: float, u1: float) -> None:
        phi2, g0, g1 = self._plant._step_matrices(h)
        phi = np.eye(3)
        phi[:2, :2] = phi2
        self.s[:2] = phi2 @ self.s[:2] + g0 * u0 + g1 * ((u1 - u0) / h)
        g = np.r_[g0, 0.0]  # a constant input error over the step enters as g0 does
        q = self.q_u + self.q_ratio * max(abs(u0), abs(u1))
        self.p = phi @ self.p @ phi.T + q * q * np.outer(g, g)
        self.p[2, 2] += self.q_b * h

    def update(self, t, accel, u=None) -> None:
        """Take samples at strictly increasing times ``t`` (s) of the tip acceleration ``accel``
        (m/s^2) with the base's known acceleration ``u`` along the axis at those times (0 if None)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        y = np.atleast_1d(np.asarray(accel, dtype=float))
        u = np.zeros_like(t) if u is None else np.atleast_1d(np.asarray(u, dtype=float))
        hr = self.h_row
        for ti, yi, ui in zip(t.tolist(), y.tolist(), u.tolist()):
            if not (math.isfinite(ti) and math.isfinite(yi) and math.isfinite(ui)):
                continue
            if self.t is not None:
                h = ti - self.t
                if h <= 0.0:
                    continue
                self._step(h, self._u_last, ui)
            self.t, self._u_last = ti, ui
            # the tip reads y = u + x'': -(k^2 x + 2 zeta k x') + b, with the input itself cancelled
            innov = yi - hr @ self.s
            ph = self.p @ hr
            var = hr @ ph + self.r
            gain = ph / var
            self.s = self.s + gain * innov
            self.p = self.p - np.outer(gain, ph)
            self._nis.append(innov * innov / var)
        if len(self._nis) > 4 * CONSISTENCY_SAMPLES:
            del self._nis[:-CONSISTENCY_SAMPLES]

    @property
    def consistency(self) -> float:
        recent = self._nis[-CONSISTENCY_SAMPLES:]
        return float(np.mean(recent)) if recent else math.inf

    def estimate(self) -> Estimate | None:
        """The latest estimate, None before the first sample."""
        if self.t is None:
            return None
        return Estimate(
            self.t,
            float(self.s[0]),
            float(self.s[1]),
            math.sqrt(max(self.p[0, 0], 0.0)),
            math.sqrt(max(self.p[1, 1], 0.0)),
            consistency=self.consistency,
            natural_frequency=self.k,
            damping_ratio=self.zeta,
        )


class KnownInput:
    """The base's planned acceleration along the object's axis, move by move: ``add(start_ns, t, u)``
    (a move's sample times from its start, s, and accelerations, m/s^2; a move added again with the
    same start replaces itself), ``at(t_ns)``: linear between samples, 0 outside every move."""

    def __init__(self, keep: int = 16):
        self._moves: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._keep = keep

    def add(self, start_ns: int, t, u) -> None:
        t = np.asarray(t, dtype=float)
        self._moves[int(start_ns)] = (stamps_ns(start_ns, t), np.asarray(u, dtype=float))
        while len(self._moves) > self._keep:
            del self._moves[min(self._moves)]

    def at(self, t_ns) -> np.ndarray:
        t_ns = np.asarray(t_ns, dtype=np.int64)
        out = np.zeros(t_ns.shape)
        for stamps, u in self._moves.values():
            inside = (t_ns >= stamps[0]) & (t_ns <= stamps[-1])
            if np.any(inside):
                out[inside] = np.interp((t_ns[inside] - stamps[0]).astype(float), (stamps - stamps[0]).astype(float), u)
        return out


NOISE_SAMPLES = 1500  # raw samples the sensor's white noise is measured from (1 s of the FA101)


def white_noise_std(samples) -> float:
    """The white noise (std, the samples' unit) of evenly spaced samples of a slow signal: from the
    median absolute second difference (std sqrt(6) sigma for white noise; a mode far below the sample
    rate adds (w h)^2 of its amplitude, 7e-3 for the paper's mode 2 at 1.5 kHz), robust to outliers."""
    a = np.asarray(samples, dtype=float)
    if a.size < 8:
        raise ValueError(f"at least 8 samples needed to measure the noise, got {a.size}")
    d2 = np.diff(a, 2)
    return float(np.median(np.abs(d2 - np.median(d2))) / 0.6744897501960817 / math.sqrt(6.0))
