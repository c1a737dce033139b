"""Rest-to-rest motion profiles along a scalar travel ``s`` from 0 to ``distance``.

Every profile exposes ``distance`` (m), ``duration`` (s) and ``sample(t) -> (s, v, a)`` vectorised
over a numpy array of times, holding the end states outside ``[0, duration]``.

``SineProfile`` is the skew-symmetric optimal translational motion of Varminska & Chablat:

    u(t) = L p^2 / (2 pi) sin(p t),   0 <= t <= t1 = 2 pi / p,   p = k / n

For an integer ``n >= 2`` the moment conditions  int u cos(kt) dt = int u sin(kt) dt = 0  hold, so an
undamped object of natural frequency ``k`` is left at rest when the move ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import checks
from .checks import positive
from .residual import free_amplitude

TWO_PI = 2.0 * math.pi


class TooManyPeriods(ValueError):
    """The smallest n within the limits is beyond ``max_periods``, the cap it was searched up to."""


def _held(t, duration: float, distance: float, s, v, a):
    """``(s, v, a)`` of a move sampled at ``t``, at rest before 0 and at ``distance`` from ``duration`` on."""
    after = t >= duration
    rest = after | (t <= 0.0)
    return np.where(after, distance, s), np.where(rest, 0.0, v), np.where(rest, 0.0, a)


@dataclass(frozen=True)
class SineProfile:
    """The paper's profile for travel ``distance`` (m), natural frequency ``k`` (rad/s), ``periods`` n.

    ``periods`` may be any real number >= 2: an integer cancels the residual oscillation, a
    non-integer is allowed on purpose for comparison ("regardless of the natural period") runs.
    """

    distance: float
    natural_frequency: float
    periods: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "distance", positive("distance", self.distance, "m"))
        object.__setattr__(self, "natural_frequency", checks.natural_frequency(self.natural_frequency))
        object.__setattr__(self, "periods", checks.periods(self.periods, choose=False))

    @property
    def p(self) -> float:
        """Angular frequency of the acceleration law, k / n (rad/s)."""
        return self.natural_frequency / self.periods

    @property
    def amplitude(self) -> float:
        """Acceleration amplitude L p^2 / (2 pi) (m/s^2)."""
        return self.distance * self.p**2 / TWO_PI

    @property
    def duration(self) -> float:
        """t1 = 2 pi n / k (s)."""
        return TWO_PI * self.periods / self.natural_frequency

    @property
    def peak_velocity(self) -> float:
        return self.distance * self.p / math.pi

    @property
    def peak_acceleration(self) -> float:
        return self.amplitude

    @property
    def peak_jerk(self) -> float:
        return self.distance * self.p**3 / TWO_PI

    @property
    def is_period_tied(self) -> bool:
        """True when n is an integer, i.e. the residual of a matched object is cancelled."""
        return float(self.periods).is_integer()

    def sample(self, t):
        """Displacement, velocity and acceleration at times ``t`` (paper eq. 4)."""
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, 0.0, self.duration)
        phase = self.p * tc
        gain = self.distance / TWO_PI
        s = gain * (phase - np.sin(phase))
        v = gain * self.p * (1.0 - np.cos(phase))
        a = gain * self.p**2 * np.sin(phase)
        return _held(t, self.duration, self.distance, s, v, a=a)

    def jerk(self, t):
        t = np.asarray(t, dtype=float)
        inside = (t >= 0.0) & (t <= self.duration)
        return np.where(inside, self.peak_jerk * np.cos(self.p * t), 0.0)

    def residual(self, true_frequency: float, damping_ratio: float = 0.0) -> float:
        """Residual amplitude (m) left on an object of ``true_frequency`` (rad/s), in closed form."""
        x, v = _sine_response(self, np.array([self.duration]), true_frequency, damping_ratio)
        return free_amplitude(float(x[0]), float(v[0]), true_frequency, damping_ratio)


def _sine_response(profile: SineProfile, t, w: float, zeta: float):
    """Exact relative state (x, x') during the move for x'' + 2 zeta w x' + w^2 x = -A sin(p t).

    ``t`` is clipped to [0, t1].  Particular solution C sin + D cos, homogeneous part fitted to rest.
    """
    w = checks.natural_frequency(w, "true_frequency")
    zeta = checks.damping_ratio(zeta)
    a_amp, p = profile.amplitude, profile.p
    t = np.clip(np.asarray(t, dtype=float), 0.0, profile.duration)
    wd = w * math.sqrt(1.0 - zeta * zeta)
    det = (w * w - p * p) ** 2 + (2.0 * zeta * w * p) ** 2
    if det <= (1e-12 * w * w) ** 2:
        # undamped resonance (w == p): x = A t cos(pt) / (2p) - A sin(pt) / (2p^2)
        x = a_amp * t * np.cos(p * t) / (2.0 * p) - a_amp * np.sin(p * t) / (2.0 * p * p)
        v = -0.5 * a_amp * t * np.sin(p * t)
        return x, v
    c = -a_amp * (w * w - p * p) / det
    d = 2.0 * zeta * w * p * a_amp / det
    e = -d
    f = (zeta * w * e - p * c) / wd
    decay = np.exp(-zeta * w * t)
    cos_d, sin_d = np.cos(wd * t), np.sin(wd * t)
    x = c * np.sin(p * t) + d * np.cos(p * t) + decay * (e * cos_d + f * sin_d)
    v = p * (c * np.cos(p * t) - d * np.sin(p * t)) + decay * (
        (wd * f - zeta * w * e) * cos_d - (wd * e + zeta * w * f) * sin_d
    )
    return x, v


def relative_motion(profile: SineProfile, t, true_frequency: float, damping_ratio: float = 0.0):
    """Relative displacement, velocity and acceleration ``(x_r, v_r, a_r)`` of the object at ``t``.

    During the move this is the closed-form solution (the paper's, for ``true_frequency == k`` and no
    damping; the general forced solution otherwise); after it the free oscillation that is left.
    The object is at rest before ``t = 0``.
    """
    t = np.asarray(t, dtype=float)
    w, zeta = float(true_frequency), float(damping_ratio)
    x, v = _sine_response(profile, t, w, zeta)
    t1 = profile.duration
    after = t > t1
    if np.any(after):
        x1, v1 = _sine_response(profile, np.array([t1]), w, zeta)
        x1, v1 = float(x1[0]), float(v1[0])
        wd = w * math.sqrt(1.0 - zeta * zeta)
        tau = t - t1
        decay = np.exp(-zeta * w * tau)
        b = (v1 + zeta * w * x1) / wd
        xf = decay * (x1 * np.cos(wd * tau) + b * np.sin(wd * tau))
        vf = decay * ((wd * b - zeta * w * x1) * np.cos(wd * tau) - (wd * x1 + zeta * w * b) * np.sin(wd * tau))
        x = np.where(after, xf, x)
        v = np.where(after, vf, v)
    before = t < 0.0
    x = np.where(before, 0.0, x)
    v = np.where(before, 0.0, v)
    _, _, u = profile.sample(t)
    a = -u - 2.0 * zeta * w * v - w * w * x
    return x, v, a


@dataclass(frozen=True)
class DampedSineProfile(SineProfile):
    """The paper's profile corrected for a damped object: the same duration 2 pi n / k (integer n),
    and a residual of exactly zero on the damped mode at k.

    Two small terms at the resonant harmonic n are added to ``A sin(pt)``:
    ``b (sin(n p t) - sin(p t) / n)`` and ``c (cos(n p t) - cos((n + 1) p t))``.  Each keeps
    ``u(0) = u(t1) = 0``, ``int u = 0`` and ``int (t1 - t) u = 0``, so the move still ends at rest after
    ``distance``.  With lam = -zeta k + i k sqrt(1 - zeta^2), the damped moment condition
    ``int exp(lam (t1 - t)) u dt = 0`` is, for ``sin(w t)`` and ``cos(w t)`` with ``w`` a multiple of
    p, ``(exp(lam t1) - 1)`` times ``w / (lam^2 + w^2)`` and ``lam / (lam^2 + w^2)``; its real and
    imaginary parts give b and c.  Being resonant with k, the harmonic n moves the moment far with a
    small coefficient (of order zeta).  zeta = 0, or a non-integer n, gives the paper's profile exactly.
    """

    damping_ratio: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        zeta = checks.damping_ratio(self.damping_ratio)
        object.__setattr__(self, "damping_ratio", zeta)
        # (harmonic j, coefficient) of each sin(j p t) and each cos(j p t) of the acceleration
        sines, cosines = [(1, self.distance * self.p**2 / TWO_PI)], []
        if zeta > 0 and self.is_period_tied:
            k, p, n = self.natural_frequency, self.p, int(self.periods)
            lam = complex(-zeta * k, k * math.sqrt(1.0 - zeta * zeta))

            # the moments of sin and cos(j p t), without the common factor (exp(lam t1) - 1)
            def sine_moment(j):
                return j * p / (lam * lam + (j * p) ** 2)

            def cosine_moment(j):
                return lam / (lam * lam + (j * p) ** 2)

            basis = [sine_moment(n) - sine_moment(1) / n, cosine_moment(n) - cosine_moment(n + 1)]
            rhs = -sines[0][1] * sine_moment(1)
            b, c = np.linalg.solve(
                np.array([[z.real for z in basis], [z.imag for z in basis]]), np.array([rhs.real, rhs.imag])
            )
            sines = [(1, sines[0][1] - float(b) / n), (n, float(b))]
            cosines = [(n, float(c)), (n + 1, -float(c))]
        object.__setattr__(self, "sines", tuple(sines))
        object.__setattr__(self, "cosines", tuple(cosines))
        # the peaks, sampled finely (the correction moves them a little off the paper's closed forms)
        t = np.linspace(0.0, self.duration, 4097)
        _, v, a = self.sample(t)
        object.__setattr__(
            self, "_peaks", (float(np.max(np.abs(v))), float(np.max(np.abs(a))), float(np.max(np.abs(self.jerk(t)))))
        )

    @property
    def peak_velocity(self) -> float:
        return self._peaks[0]

    @property
    def peak_acceleration(self) -> float:
        return self._peaks[1]

    @property
    def peak_jerk(self) -> float:
        return self._peaks[2]

    def sample(self, t):
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, 0.0, self.duration)
        s = np.zeros_like(tc)
        v = np.zeros_like(tc)
        a = np.zeros_like(tc)
        for j, c in self.sines:
            w = j * self.p
            a = a + c * np.sin(w * tc)
            v = v + c * (1.0 - np.cos(w * tc)) / w
            s = s + c * (tc / w - np.sin(w * tc) / (w * w))
        for j, c in self.cosines:
            w = j * self.p
            a = a + c * np.cos(w * tc)
            v = v + c * np.sin(w * tc) / w
            s = s + c * (1.0 - np.cos(w * tc)) / (w * w)
        return _held(t, self.duration, self.distance, s, v, a=a)

    def jerk(self, t):
        t = np.asarray(t, dtype=float)
        inside = (t >= 0.0) & (t <= self.duration)
        total = np.zeros_like(t)
        for j, c in self.sines:
            total = total + c * j * self.p * np.cos(j * self.p * t)
        for j, c in self.cosines:
            total = total - c * j * self.p * np.sin(j * self.p * t)
        return np.where(inside, total, 0.0)

    def residual(self, true_frequency: float, damping_ratio: float = 0.0) -> float:
        """Residual amplitude (m) on an object of ``true_frequency`` and ``damping_ratio``: exact for
        the profile sampled at 20 kHz and taken as linear between the samples."""
        from .residual import residual_vibration

        t = np.linspace(0.0, self.duration, max(2, math.ceil(self.duration * 20000)) + 1)
        return residual_vibration(self.sample(t)[2], t, true_frequency, damping_ratio)


def minimal_periods(
    distance: float,
    natural_frequency: float,
    max_velocity: float,
    max_acceleration: float,
    max_jerk: float | None = None,
    max_periods: int = 10_000,
) -> int:
    """The smallest integer n >= 2 whose ``SineProfile`` respects every given limit.

    Peaks fall as 1/n, 1/n^2, 1/n^3, so the answer is found from the bounds and then confirmed on the
    profile itself; ``ValueError`` when a limit is not a positive number, ``TooManyPeriods`` when n
    would exceed ``max_periods``.
    """
    distance = positive("distance", distance, "m")
    k = checks.natural_frequency(natural_frequency)
    limits = {
        "peak_velocity": positive("max_velocity", max_velocity, "m/s"),
        "peak_acceleration": positive("max_acceleration", max_acceleration, "m/s^2"),
    }
    if max_jerk is not None:
        limits["peak_jerk"] = positive("max_jerk", max_jerk, "m/s^3")
    # n >= L k / (pi vmax), n^2 >= L k^2 / (2 pi amax), n^3 >= L k^3 / (2 pi jmax)
    bounds = [
        distance * k / (math.pi * limits["peak_velocity"]),
        math.sqrt(distance * k * k / (TWO_PI * limits["peak_acceleration"])),
    ]
    if max_jerk is not None:
        bounds.append((distance * k**3 / (TWO_PI * limits["peak_jerk"])) ** (1.0 / 3.0))
    estimate = max(bounds)
    if not math.isfinite(estimate) or estimate > max_periods:
        raise TooManyPeriods(f"no n <= {max_periods} respects the limits (needs n >= {estimate:.4g}); raise the limits")
    n = max(2, math.ceil(estimate) - 1)

    def fits(n: int) -> bool:
        prof = SineProfile(distance, k, n)
        return all(getattr(prof, name) <= limit for name, limit in limits.items())

    while n > 2 and fits(n - 1):
        n -= 1
    while not fits(n):
        n += 1
        if n > max_periods:
            raise TooManyPeriods(f"no n <= {max_periods} respects the limits; raise the limits")
    return n
