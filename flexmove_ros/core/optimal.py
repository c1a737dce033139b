"""The time-optimal robust move: the shortest rest-to-rest move along a line whose residual
oscillation stays within a tolerance for every natural frequency of a band, within the limits.

The base acceleration ``u`` is piecewise linear on knots ``h`` apart (``KnotProfile``), so that
everything the move must satisfy is linear in the knot values:

- rest to rest: ``u = 0`` at both ends, ``v(T) = 0``, ``s(T) = L``;
- Cartesian limits: ``|u| <= a_max`` at the knots, ``|u_{i+1} - u_i| <= j_max h``, and, with a margin
  of the quadratic's bulge ``j_max h^2 / 32``, ``0 <= v <= v_max`` at the knots and half-way between
  them, and ``u_1 >= 0 >= u_{n-1}``: the move never backs up, nor exceeds ``v_max`` between knots;
- actuator limits along the line, bounded conservatively: with ``g1 = max |d rho / ds|`` and
  ``g2 = max |d^2 rho / ds^2|`` over the line, ``v <= v_act / g1`` and ``g1 |u| + g2 v_max v <= a_act``
  (``v^2 <= v_max v``); the sampled move is checked exactly afterwards;
- the residual: for the damped single mode ``x'' + 2 zeta k x' + k^2 x = -u``, the free swing left
  at ``T`` has amplitude ``|z(k)| / wd`` where ``z(k) = sum_i c_i(k) u_i`` is the closed-form Duhamel
  integral of the piecewise-linear ``u`` (``residual._end_states``).  ``|z| <= r`` at a grid of
  frequencies across the band is imposed as a regular polygon inside the circle of radius ``r``.

For a given duration this is a linear feasibility problem (scipy's HiGHS); the shortest feasible
duration is found by bisection between the rigid time-optimal move (a lower bound: the residual only
adds constraints) and a feasible one.  The result is verified afterwards on the sampled trajectory
with the exact residual over a fine grid of the band, never taken from the solver; if the check
fails the tolerance given to the solver is tightened and the search repeated.

On a real beam (``Flexibility``, ``beam_flexibility``) the same program also takes mode 1's tip
participation (its rows scaled by it), bounds each higher mode below the monitor's filter over
``frequency (1 +- HIGHER_BAND)`` (rows of its residual acceleration, read as mode 1 would be), and is
corrected for large deflection: the move found is simulated on the beam's ``elastica.Elastica`` (its
first three shapes) at the program's frequencies, and what it adds to the end states beyond the linear
modes is fed back (``Correction``): first as a fixed shift, to find the duration it needs, then to first
order in the knots (a Newton step within a trust region, the derivatives from a batch of simulations
with each knot pushed), until the large-deflection residuals over the band, verified on the sampled
move, are within LARGE_MARGIN of the tolerance (``verify``).  At large deflection mode 1's swing drives
the higher modes, and that swing differs across mode 1's band: the higher modes are bounded, and
verified, on the beam with every frequency scaled across the band too (``SCALED_ROWS``), each scaled
beam with derivatives of its own.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass

import numpy as np

from . import residual

KNOT_S = 0.02  # s, knot spacing of the planned move's acceleration
MAX_KNOTS = 6600  # intervals of one linear program (132 s on KNOT_S): beyond, a search step is refused unsolved
SEARCH_KNOT_S = 0.04  # s, the knots of the duration search (within 0.7 % of the durations 20 ms knots give, in
# half the time); the move found is solved again on KNOT_S knots, a refinement of the search's
POLYGON = 8  # sides of the polygon standing in for the residual's circle
EXACT_TOLERANCE = 1e-5  # m: the residual at k when the frequency is known exactly
MAX_SOLVE_S = 2.0  # s: a plan's search ends (refused) beyond this


class OptimalError(ValueError):
    """No robust move within the limits (or the search ran out of time); the message says why."""


class SearchTimeout(OptimalError):
    """The search ran out of its CPU time before it found a robust move."""


@dataclass(frozen=True)
class Robustness:
    natural_frequency: float  # rad/s, the nominal k
    damping_ratio: float = 0.0
    uncertainty: float = 0.05  # the true k lies in k (1 +- this)
    tolerance: float = 1e-3  # m, largest residual allowed over the band

    def grid(self, count: int) -> np.ndarray:
        k, u = self.natural_frequency, self.uncertainty
        return np.array([k]) if u == 0 else np.linspace(k * (1 - u), k * (1 + u), count)

    @property
    def allowed(self) -> float:
        return min(self.tolerance, EXACT_TOLERANCE) if self.uncertainty == 0 else self.tolerance


HIGHER_BAND = 0.10  # a higher mode's frequency is bounded over +- this
HIGHER_FLOOR = 1e-4  # m of mode 1 that a higher mode's residual may read as at the least (exact k: 0.1 mm)
HIGHER_MARGIN = 0.95  # of a higher mode's bound the program keeps to: between its grid points it leaks up to 3 %
HIGHER_DENSITY = 12  # grid points of a higher mode's band per 2 pi / T (its residual's period in frequency)
# At large deflection mode 1's swing drives the higher modes, and it differs across mode 1's band: the beam
# with every frequency scaled to each point of the program's band has its higher modes bounded too, each
# over +- SCALED_BAND of its own frequency, their derivatives taken on the beams scaled to these points of
# the band (in units of its half-width) and interpolated between them
SCALED_ROWS = (-1.0, -0.5, 0.5, 1.0)
SCALED_BAND = 0.02
LARGE_MARGIN = 0.975  # of the tolerance a move may leave on the large-deflection model: its three shapes are
# within 0.03 % of five on the paper's move (the tests' model), so the margin is for how a robot follows the stream
LARGE_ATTEMPTS = 48  # Newton steps (or stretches) of a plan corrected for large deflection


@dataclass(frozen=True)
class Flexibility:
    """What a plan knows of the object beyond its first mode's k (the default: nothing, one linear mode
    of participation 1).  ``participation``: mode 1's tip participation; ``higher``: ``(frequency rad/s,
    tip participation)`` of the higher modes whose residual is bounded (those the monitor's filter lets
    through), each over ``frequency (1 +- higher_band)``, so that what it leaves reads as at most the
    tolerance of mode 1 (``HIGHER_FLOOR`` at the least); ``large``: an ``elastica.Elastica`` of the beam
    (its first shapes at large deflection, the first mode's k the plan's), on which the move is corrected
    and verified."""

    participation: float = 1.0
    higher: tuple = ()
    higher_band: float = HIGHER_BAND
    large: object = None


RIGID_MODE = Flexibility()
# s: a plan's search on a beam (higher modes, a large-deflection correction) ends beyond this; the paper's
# +-5 % move takes about 30 s, the hardest here (0.9 k, 0.41 m) 55 s
LARGE_SOLVE_S = 120.0


def beam_flexibility(
    beam, modes: int, large_deflection: bool, bound_below: float, natural_frequency: float, damping_ratio: float
) -> Flexibility:
    """What a plan knows of ``beam`` (``core.beam.CantileverBeam``): its first ``modes`` modes (0: none,
    ``RIGID_MODE``), mode 1's participation, the higher modes below ``bound_below`` (rad/s) bounded, and
    its first ``modes`` shapes at large deflection (``elastica.Elastica``) scaled to ``natural_frequency``
    (the plan's k, which may be calibrated rather than the beam model's)."""
    if modes <= 0:
        return RIGID_MODE
    from .elastica import MAX_SHAPES, Elastica

    found = beam.modes(int(modes))
    scale = natural_frequency / found[0].frequency
    higher = tuple((m.frequency, m.tip_participation) for m in found[1:] if m.frequency < bound_below)
    large = None
    if large_deflection:
        large = Elastica(beam, min(int(modes), MAX_SHAPES), damping_ratio).scaled(scale)
    return Flexibility(found[0].tip_participation, higher, large=large)


@dataclass(frozen=True)
class Correction:
    """What large deflection adds to a move's end state beyond the linear modes, from the move on
    ``knots`` (None: the move is not known knot by knot).  ``mode1``: the Duhamel term over
    ``lp_frequencies`` (complex, ``end_shift``'s form); ``times`` and ``inputs`` (steps x higher modes):
    the higher modes' equivalent inputs (``elastica.Elastica.equivalent_input``) on the nominal beam.
    With ``mode1_jac`` (complex, a knot each) and ``inputs_jac`` (steps x higher modes x knots), how
    they change with each knot's acceleration beyond the linear modes: the linear program then takes the
    move's large deflection to first order (a Newton step) rather than as a fixed shift.  ``scaled``:
    ``(factor, Correction)`` of the beam with every frequency ``factor`` times the nominal's (its higher
    modes' inputs and their derivatives; ``SCALED_ROWS``)."""

    mode1: np.ndarray
    times: np.ndarray | None = None
    inputs: np.ndarray | None = None
    knots: np.ndarray | None = None
    mode1_jac: np.ndarray | None = None
    inputs_jac: np.ndarray | None = None
    scaled: tuple = ()

    def _has(self, index: int) -> bool:
        return self.inputs is not None and index < self.inputs.shape[1]

    def _linear_in(self, n: int) -> bool:
        return self.knots is not None and self.mode1_jac is not None and self.knots.size == n + 1

    def higher(self, index: int, frequencies, damping_ratio: float, end: float | None = None) -> np.ndarray:
        """The Duhamel term (complex, per frequency) higher mode ``index`` (0: mode 2) is shifted by at
        ``end`` (s; None: the recorded move's end), swinging freely after the recorded end."""
        k = np.asarray(frequencies, dtype=float)
        if not self._has(index):
            return np.zeros(k.size, dtype=complex)
        z = input_weights(self.times, k, damping_ratio) @ self.inputs[:, index]
        if end is None or end == self.times[-1]:
            return z
        return z * residual.free_factor(k, damping_ratio, end - self.times[-1])

    def lp_mode1(self, n: int) -> tuple:
        """``(weights, shift)`` of mode 1 for a program on ``n`` knot intervals: the Duhamel term large
        deflection adds is ``weights . u + shift`` (weights None: a fixed shift)."""
        if not self._linear_in(n):
            return None, self.mode1
        return self.mode1_jac, self.mode1 - self.mode1_jac @ self.knots

    def lp_higher(self, index: int, n: int, h: float, frequencies, damping_ratio: float) -> tuple:
        """``(weights, shift)`` of higher mode ``index`` over ``frequencies`` at the end of a move of ``n h``
        s, as ``lp_mode1``: the recorded inputs as they were, swinging freely after their end (a fixed
        shift for a move of another length), the derivatives the nominal beam's (evenly spaced steps)."""
        if not self._has(index):
            return None, np.zeros(np.size(frequencies), dtype=complex)
        shift = self.higher(index, frequencies, damping_ratio, end=float(self.times[0] + n * h))
        if self.knots is None or self.inputs_jac is None or self.knots.size != n + 1:
            return None, shift
        times = np.linspace(self.times[0], self.times[0] + n * h, self.times.size)
        jac = input_weights(times, frequencies, damping_ratio) @ self.inputs_jac[:, index, :]
        return jac, shift - jac @ self.knots


class KnotProfile:
    """A scalar move whose acceleration is piecewise linear on knots ``h`` apart; ``sample(t)``
    gives (s, v, a) exactly (piecewise cubic, quadratic, linear), the end state held after."""

    name = "optimal"

    def __init__(self, h: float, accel, distance: float | None = None):
        """``distance``: the length the knots cover up to rounding, held exactly at the end."""
        a = np.asarray(accel, dtype=float)
        self.h, self.knots = float(h), a
        self.duration = self.h * (a.size - 1)
        h = self.h
        self._v = np.concatenate([[0.0], np.cumsum(h * (a[:-1] + a[1:]) / 2)])
        self._s = np.concatenate([[0.0], np.cumsum(h * self._v[:-1] + h * h * (2 * a[:-1] + a[1:]) / 6)])
        self.distance = float(self._s[-1]) if distance is None else float(distance)
        self.worst_residual = math.nan  # m over the band, once verified on a sampled move

    def sample(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = self.knots.size - 1
        i = np.clip(np.floor(t / self.h).astype(np.int64), 0, n - 1)
        tau = np.clip(t, 0.0, self.duration) - i * self.h
        a0 = self.knots[i]
        slope = (self.knots[i + 1] - a0) / self.h
        a = a0 + slope * tau
        v = self._v[i] + a0 * tau + slope * tau**2 / 2
        s = self._s[i] + self._v[i] * tau + a0 * tau**2 / 2 + slope * tau**3 / 6
        after = t >= self.duration
        s[after], v[after], a[after] = self.distance, 0.0, 0.0
        return s, v, a


def residual_weights(n: int, h: float, frequencies, damping_ratio: float) -> np.ndarray:
    """``c`` (len(frequencies) x n+1, complex): the Duhamel integral ``z(k) = c(k) . u`` at
    ``T = n h`` of the piecewise-linear ``u`` on the knots; the residual is ``|z| / wd``."""
    k = np.asarray(frequencies, dtype=float)[:, None]
    wd = k * math.sqrt(1.0 - damping_ratio**2)
    lam = -damping_ratio * k + 1j * wd
    t = np.arange(n + 1) * h
    f = np.exp(lam * (t[-1] - t))  # F_j
    e = np.expm1(-lam * h)
    ramp = -e / (h * lam * lam)  # times (u_{j+1} - u_j) F_j, summed over the segments
    c = np.zeros((k.shape[0], n + 1), dtype=complex)
    c[:, 1:] += ramp * f[:, :-1]  # u_{j+1} of segment j
    c[:, :-1] -= ramp * f[:, :-1]  # u_j of segment j
    c[:, 0] += f[:, 0] / lam[:, 0]  # boundary terms (u_0 = u_n = 0 in a rest-to-rest move)
    c[:, -1] -= 1.0 / lam[:, 0]
    return c


def input_weights(times, frequencies, damping_ratio: float) -> np.ndarray:
    """``c`` (len(frequencies) x len(times), complex): the Duhamel integral ``z(k) = c(k) . e`` at
    ``times[-1]`` (``residual_weights``' form) of a smooth input ``e`` known at ``times``, by the
    trapezoidal rule.  For the equivalent inputs of large deflection: an oscillator's end state is their
    Fourier transform at its frequency, which the rule takes to second order in the product, where
    integrating the line between the samples exactly loses ``(w h)^2 / 12`` of the input's component at
    ``w`` (on mode 2's 125 rad/s and 1.4 ms steps, 0.3 % of an input that nearly cancels the base's own
    forcing: 10 % of the residual left)."""
    k = np.asarray(frequencies, dtype=float)[:, None]
    t = np.asarray(times, dtype=float)
    lam = -damping_ratio * k + 1j * k * math.sqrt(1.0 - damping_ratio**2)
    dt = np.diff(t)
    width = np.r_[dt, 0.0] / 2 + np.r_[0.0, dt] / 2
    return np.exp(lam * (t[-1] - t)) * width


def _forward_knots(length: float, duration: float, j_max: float) -> int:
    """Knot intervals enough for a move that never backs up to last ``duration``: between knots its
    speed is held at least the bulge ``j_max h^2 / 32`` (below), so over the move that floor must cover
    well within ``length`` (a quarter of it), or a short move would be out of the limits at every
    duration beyond a few of its knots."""
    if length <= 0.0 or not math.isfinite(j_max):
        return 0
    return math.ceil(duration / math.sqrt(8.0 * length / (j_max * duration)))


def _least_residual(
    length: float,
    duration: float,
    v_max: float,
    a_max: float,
    j_max: float,
    actuator,
    spec: Robustness,
    knot_s: float,
    knots: int | None = None,
    initial=None,
    reverse: bool = False,
    flex: Flexibility = RIGID_MODE,
    extra=None,
    trust: float | None = None,
    within: float | None = None,
):
    """``(r, h, u)``: of the moves of ``duration`` within the limits, one whose largest residual
    over the band's grid (in the polygon's measure) is least, ``r`` (m); None if none is within the
    limits at all.  ``knots``: how many intervals (default: ``knot_s`` apart at most); ``initial``:
    the object's relative state ``(x, v)`` at the start (None: at rest); ``reverse``: the move may go
    back along the line (a motion that returns where it started); ``extra``: a ``Correction``, what large
    deflection adds to the end state; ``trust``: with a ``Correction`` taken to first order, how far (m/s^2)
    a knot's acceleration may move from its move's; ``within``: with such a ``Correction``, the move
    nearest its own (least sum of the knots' changes) whose residual is within this (m), rather than the
    least residual (None when there is none).

    Variables: the knot accelerations ``u``, velocities ``v`` (2 (n+1)) and ``r``, the velocities
    linked by the exact trapezoid ``v_{i+1} = v_i + h (u_i + u_{i+1}) / 2``, so that every constraint
    but the end position and the residual is banded."""
    from scipy.optimize import linprog
    from scipy.sparse import bmat, csr_matrix, diags, eye

    n = knots or max(4, math.ceil(duration / knot_s - 1e-9), 0 if reverse else _forward_knots(length, duration, j_max))
    if n > MAX_KNOTS:
        raise OptimalError(
            f"a move of {duration:.4g} s on {duration / n * 1e3:.3g} ms knots needs {n} knots, more than {MAX_KNOTS}"
        )
    h = duration / n
    m = n + 1
    g1, g2, v_act, a_act = actuator
    # v is quadratic between knots, its curvature the jerk: beyond the knots and mid-points it
    # bulges by at most j_max h^2 / 32
    bulge = j_max * h * h / 32
    v_top = min(v_max, v_act / g1) - bulge
    zero = csr_matrix((n, m))
    step = diags([np.full(n, -1.0), np.full(n, 1.0)], [0, 1], shape=(n, m))  # x_{i+1} - x_i
    pair = diags([np.full(n, 0.5), np.full(n, 0.5)], [0, 1], shape=(n, m))  # (x_i + x_{i+1}) / 2
    # equalities: the trapezoid links, v_n = 0 (a bound), s_n = L
    link = bmat([[-h * pair, step]])
    pos = np.concatenate(
        [h * h / 6 * (2 * np.r_[np.ones(n), 0.0] + np.r_[0.0, np.ones(n)]), h * np.r_[np.ones(n), 0.0]]
    )
    a_eq = bmat([[link, csr_matrix((n, 1))], [csr_matrix(pos[None, :]), csr_matrix((1, 1))]]).tocsr()
    b_eq = np.r_[np.zeros(n), length]
    # inequalities: jerk, mid-interval velocity, actuator acceleration, residual polygon
    mid_u = diags([np.full(n, 3 * h / 8), np.full(n, h / 8)], [0, 1], shape=(n, m))
    mid_v = diags([np.ones(n)], [0], shape=(n, m))
    none = csr_matrix((n, 1))
    blocks = [[step, zero, none], [-step, zero, none], [mid_u, mid_v, none], [-mid_u, -mid_v, none]]
    rhs = [np.full(n, j_max * h), np.full(n, j_max * h), np.full(n, v_top), np.full(n, v_top if reverse else -bulge)]
    if g2 > 0 or g1 * a_max > a_act:  # g1 |u| + g2 v_top v <= a_act at the knots
        for sign in (1.0, -1.0):
            blocks.append([sign * g1 * eye(m), g2 * v_top * eye(m), csr_matrix((m, 1))])
            rhs.append(np.full(m, a_act))
            if reverse:  # |v| rather than v
                blocks.append([sign * g1 * eye(m), -g2 * v_top * eye(m), csr_matrix((m, 1))])
                rhs.append(np.full(m, a_act))
    freqs = lp_frequencies(spec)
    c = residual_weights(n, h, freqs, spec.damping_ratio)
    wd = freqs * math.sqrt(1.0 - spec.damping_ratio**2)
    theta = 2 * math.pi * np.arange(POLYGON) / POLYGON
    c = flex.participation * c
    z0 = np.zeros(freqs.size) if initial is None else residual.free_swing(initial, n * h, freqs, spec.damping_ratio)
    if extra is not None:
        jac, add = extra.lp_mode1(n)
        c, z0 = (c if jac is None else c + jac[None, :]), z0 + add
    # Re(e^{-i th} z(k)) / wd(k) <= r cos(pi / P): the residual (|z| / wd) within r at each k
    poly = np.vstack([np.real(np.exp(-1j * th) * c) / wd[:, None] for th in theta])
    hi_rows = _higher_rows(n, h, spec, flex, theta, extra)
    shift = np.concatenate([np.real(np.exp(-1j * th) * z0) / wd for th in theta])  # moved to the right side
    if hi_rows is not None:  # the higher modes start at rest, shifted by what large deflection adds
        poly, shift = np.vstack([poly, hi_rows[0]]), np.concatenate([shift, hi_rows[1]])
    scale = 1.0 / (max(length, 1e-3) * duration)  # rows of order 1
    blocks.append(
        [
            csr_matrix(poly * scale),
            csr_matrix((poly.shape[0], m)),
            csr_matrix(np.full((poly.shape[0], 1), -math.cos(math.pi / POLYGON) * scale)),
        ]
    )
    rhs.append(-shift * scale)
    a_ub = bmat(blocks).tocsr()
    bounds = np.vstack([np.tile([-a_max, a_max], (m, 1)), np.tile([0.0, v_top], (m, 1)), [[0.0, np.inf]]])
    # never backing up: v is the quadratic through its knot and mid values, within the bulge of the
    # line through them, so interior knots (like the mid-points) keep v >= bulge; on the end intervals
    # v grows from rest as u_1 t^2 / 2h (and ends as -u_{n-1} t^2 / 2h), so u_1 >= 0 >= u_{n-1}
    if reverse:
        bounds[m : 2 * m, 0] = -v_top
    else:
        bounds[m + 1 : 2 * m - 1, 0] = bulge
        bounds[1, 0], bounds[n - 1, 1] = 0.0, 0.0
    if trust is not None and extra is not None and extra._linear_in(n):  # a Newton step's trust region
        bounds[:m, 0] = np.maximum(bounds[:m, 0], np.minimum(extra.knots - trust, bounds[:m, 1]))
        bounds[:m, 1] = np.minimum(bounds[:m, 1], np.maximum(extra.knots + trust, bounds[:m, 0]))
    bounds[0] = bounds[n] = 0.0  # u at rest at both ends
    bounds[m] = bounds[2 * m - 1] = 0.0  # v at rest at both ends
    cost = np.zeros(2 * m + 1)
    cost[-1] = 1.0
    b_ub = np.concatenate(rhs)
    if within is not None and extra is not None and extra._linear_in(n):
        # the least change: d_i >= |u_i - u0_i|, sum d least, r <= within
        eye_m, zeros_m = eye(m), csr_matrix((m, m + 1))
        a_ub = bmat([[a_ub, None], [bmat([[eye_m, zeros_m]]), -eye_m], [bmat([[-eye_m, zeros_m]]), -eye_m]]).tocsr()
        b_ub = np.concatenate([b_ub, extra.knots, -extra.knots])
        a_eq = bmat([[a_eq, csr_matrix((a_eq.shape[0], m))]]).tocsr()
        bounds = np.vstack([bounds, np.tile([0.0, np.inf], (m, 1))])
        bounds[2 * m, 1] = within
        cost = np.r_[np.zeros(2 * m + 1), np.ones(m)]
    # dual simplex without presolve: on these small banded problems presolve saves nothing (about 10 %
    # faster without it)
    res = linprog(
        cost,
        A_ub=a_ub,
        b_ub=b_ub,
        A_eq=a_eq,
        b_eq=b_eq,
        bounds=bounds,
        method="highs-ds",
        options={"presolve": False},
    )
    if res.status != 0:
        return None
    u = res.x[:m].copy()
    u[0] = u[-1] = 0.0
    return float(res.x[2 * m]), h, u


def lp_frequencies(spec: Robustness) -> np.ndarray:
    """The band's frequencies at which the linear program bounds mode 1's residual."""
    return spec.grid(max(9, math.ceil(40 * spec.uncertainty) + 1))


def end_shift(state, frequencies, damping_ratio: float) -> np.ndarray:
    """The Duhamel term (complex, ``residual_weights``' form) of a relative state ``(x, v)`` (arrays over
    ``frequencies``) at the end of a move: its residual is ``|z| / wd``."""
    k = np.asarray(frequencies, dtype=float)
    x, v = (np.asarray(a, dtype=float) for a in state)
    wd = k * math.sqrt(1.0 - damping_ratio**2)
    return -(v + damping_ratio * k * x) - 1j * wd * x


def _higher_allowed(spec: Robustness) -> float:
    """m of mode 1 a higher mode's residual may read as."""
    return max(spec.allowed, HIGHER_FLOOR)


def higher_grid(frequency: float, band: float, duration: float, density: float = HIGHER_DENSITY) -> np.ndarray:
    """Frequencies across ``frequency (1 +- band)``, ``density`` per 2 pi / duration."""
    span = 2.0 * band * frequency
    return np.linspace(
        frequency * (1 - band), frequency * (1 + band), max(9, math.ceil(span * duration / (2 * math.pi) * density) + 1)
    )


def _higher_rows(n: int, h: float, spec: Robustness, flex: Flexibility, theta, extra=None) -> tuple | None:
    """``(rows, shift)``: polygon rows bounding each higher mode's residual acceleration
    ``|g z + z_e| w^2 / wd`` by what the residual ``r`` of mode 1 reads (``r k^2``), scaled by
    ``spec.allowed / _higher_allowed``; ``z_e`` what large deflection adds (``extra``, a ``Correction``),
    moved to the right side as ``shift``: on the nominal beam over ``frequency (1 +- flex.higher_band)``,
    and on each of ``extra.scaled``'s beams over ``factor frequency (1 +- SCALED_BAND)``."""
    if not flex.higher:
        return None
    beams = [(1.0, flex.higher_band, extra)]
    if extra is not None:
        beams += [(factor, SCALED_BAND, corr) for factor, corr in extra.scaled]
    rows, shift = [], []
    for factor, band, corr in beams:
        for index, (w, g) in enumerate(flex.higher):
            more = _mode_rows(n, h, spec, w * factor, g, band, theta, corr, index)
            rows.append(more[0])
            shift.append(more[1])
    return np.vstack(rows), np.concatenate(shift)


def _mode_rows(n: int, h: float, spec: Robustness, w: float, g: float, band: float, theta, corr, index: int) -> tuple:
    """``_higher_rows``' rows of one higher mode (``index``, frequency ``w``, participation ``g``) over
    ``w (1 +- band)``, ``corr`` what large deflection adds to it (None: nothing)."""
    k = spec.natural_frequency
    grid = higher_grid(w, band, n * h)
    c = residual_weights(n, h, grid, spec.damping_ratio)
    wd = grid * math.sqrt(1.0 - spec.damping_ratio**2)
    weight = abs(g) * grid**2 / (wd * k * k) * spec.allowed / _higher_allowed(spec) / HIGHER_MARGIN
    ze = np.zeros(grid.size)
    if corr is not None:
        jac, ze = corr.lp_higher(index, n, h, grid, spec.damping_ratio)
        c, ze = (c if jac is None else c + jac / g), ze / g
    rows = np.vstack([np.real(np.exp(-1j * th) * c) * weight[:, None] for th in theta])
    return rows, np.concatenate([np.real(np.exp(-1j * th) * ze) * weight for th in theta])


def higher_residuals(
    accel, t, flex: Flexibility, damping_ratio: float, density: float = 4 * HIGHER_DENSITY, correction=None
) -> list:
    """The largest residual acceleration (m/s^2) each higher mode of ``flex`` is left with over its band
    by the sampled base acceleration (exact, on a grid ``density`` per 2 pi / duration), with what large
    deflection adds (``correction``, a ``Correction``; None: nothing)."""
    out = []
    for index, (w, g) in enumerate(flex.higher):
        grid = higher_grid(w, flex.higher_band, float(t[-1] - t[0]), density)
        wd = grid * math.sqrt(1.0 - damping_ratio**2)
        x, v = residual._end_states(np.asarray(accel, dtype=float), np.asarray(t, dtype=float), grid, damping_ratio)
        z = g * end_shift((x, v), grid, damping_ratio)
        if correction is not None:
            z = z + correction.higher(index, grid, damping_ratio, float(t[-1]))
        out.append(float(np.max(grid**2 * np.abs(z) / wd)))
    return out


def mode1_residuals(accel, t, frequencies, damping_ratio: float, participation: float, initial=None) -> np.ndarray:
    """Mode 1's residual (m) over ``frequencies``: the move's swing times its participation, plus the
    free swing of the state ``initial`` (None: at rest)."""
    freqs = np.asarray(frequencies, dtype=float)
    x, v = residual._end_states(np.asarray(accel, dtype=float), np.asarray(t, dtype=float), freqs, damping_ratio)
    x, v = participation * x, participation * v
    if initial is not None:
        fx, fv = residual.free_state(initial, float(t[-1] - t[0]), freqs, damping_ratio)
        x, v = x + fx, v + fv
    return np.array([residual.free_amplitude(a, b, k, damping_ratio) for a, b, k in zip(x, v, freqs)])


def large_residuals(accel, t, flex: Flexibility, frequencies, initial=None) -> tuple:
    """``(residual m of mode 1 at each of frequencies, the elastica.Swing)`` at large deflection, the
    beam's model scaled to each frequency (its ``natural_frequency`` the nominal), the equivalent inputs
    recorded."""
    large = flex.large
    k = np.asarray(frequencies, dtype=float)
    swing = large.simulate(accel, t, initial, factors=k / large.natural_frequency, record=True)
    wd = k * math.sqrt(1.0 - large.damping_ratio**2)
    x, v = swing.q[:, 0], swing.v[:, 0]
    return np.hypot(x, (v + large.damping_ratio * k * x) / wd), swing


def scaled_rows(frequencies, natural_frequency: float) -> list:
    """Indices of ``frequencies`` (mode 1's band, evenly spaced) nearest ``SCALED_ROWS``: the beams,
    every frequency scaled, on which the higher modes' derivatives are taken (none for one frequency)."""
    k = np.asarray(frequencies, dtype=float)
    if k.size < 3:
        return []
    half = 0.5 * (k[-1] - k[0])
    picked = {int(np.argmin(np.abs(k - (0.5 * (k[0] + k[-1]) + a * half)))) for a in SCALED_ROWS}
    nominal = int(np.argmin(np.abs(k - natural_frequency)))
    return sorted(picked - {nominal})


def _nominal_correction(swing, frequencies, natural_frequency: float, mode1=None) -> Correction:
    """A ``Correction`` of the ``swing`` whose first rows are the beam at each of ``frequencies`` for
    mode 1: the higher modes' inputs those of the row nearest the nominal, whose higher modes are bounded
    over ``Flexibility.higher_band`` (the scaled beams' are ``Correction.scaled``, each with derivatives
    of its own: another row's inputs would not be consistent with the nominal beam's derivatives)."""
    frequencies = np.asarray(frequencies, dtype=float)
    mode1 = np.zeros(frequencies.size, dtype=complex) if mode1 is None else mode1
    if swing.inputs is None or swing.inputs.shape[2] < 2:
        return Correction(mode1)
    row = int(np.argmin(np.abs(frequencies - natural_frequency)))
    return Correction(mode1, swing.times, swing.inputs[:, row, 1:])


def shortest_robust_move(
    length: float,
    v_max: float,
    a_max: float,
    j_max: float,
    spec: Robustness,
    lower_bound: float,
    actuator=(1.0, 0.0, math.inf, math.inf),
    knot_s: float = KNOT_S,
    resolution: float = 0.002,
    max_solve_s: float = MAX_SOLVE_S,
    allowed: float | None = None,
    search_knot_s: float = SEARCH_KNOT_S,
    initial=None,
    reverse: bool = False,
    max_duration: float = 600.0,
    flex: Flexibility = RIGID_MODE,
    extra=None,
    guess: float | None = None,
) -> KnotProfile:
    """The shortest ``KnotProfile`` over ``length`` (m) within the limits whose residual over the
    band's grid the solver keeps within ``allowed`` (default ``spec.allowed``; verified on the sampled
    move by ``planning.plan_optimal``, not here).  ``lower_bound``: a duration no robust move can beat
    (the rigid time-optimal one); ``actuator``: ``(g1, g2, v_act, a_act)``; the search stops within
    ``resolution`` of the shortest duration (regula falsi on the log of the least residual, which
    falls as the duration grows), on knots ``search_knot_s`` apart; the shortest duration found is
    then solved on ``knot_s`` knots that refine the search's (each search interval split evenly), which
    can only lower the least residual, and kept when it stays within the limits and ``allowed``.
    ``initial`` and ``reverse``: as for ``_least_residual`` (a longer move can always be the shorter
    one and a rest, so the least residual still falls as the duration grows).  ``guess``: a duration
    the shortest is likely near (the last of a series of searches), bracketed first."""
    deadline = time.thread_time() + max_solve_s
    allowed = spec.allowed if allowed is None else allowed
    # a higher mode (its period a few knots) is bounded only on the move's own knots: on the search's,
    # twice as far apart, the bound costs 3 % more duration
    split = 1 if flex.higher else max(1, round(search_knot_s / knot_s))
    search = knot_s * split

    def excess(duration):
        """log(least residual / allowed) (inf when no move of that duration is within the limits)."""
        if time.thread_time() > deadline:
            raise SearchTimeout(_timed_out(max_solve_s))
        got = _least_residual(
            length,
            duration,
            v_max,
            a_max,
            j_max,
            actuator=actuator,
            spec=spec,
            knot_s=search,
            initial=initial,
            reverse=reverse,
            flex=flex,
            extra=extra,
        )
        if got is None:
            return math.inf, None
        # floored at 1 % of allowed: an exact zero (frequency known exactly) would pin the secant to
        # this end and leave the search crawling
        return math.log(max(got[0], 0.01 * allowed) / allowed), got[1:]

    # the rigid bound is not evaluated (no robust move is shorter); one natural period more is a
    # first guess of a robust duration, grown until it is one
    lo, f_lo = max(lower_bound, 4 * search), math.inf
    if lo > max_duration:
        raise OptimalError(
            f"within the limits the move takes at least {lo:.4g} s, longer than max_duration {max_duration:g} s"
        )
    hi = min(lo + 2 * math.pi / spec.natural_frequency, max_duration)
    if initial is None and length * abs(flex.participation) <= allowed:
        # a travel within the tolerance: a move that never backs up leaves about its length at most
        # (|int v e^(ikt) dt| <= int |v| dt), so one just above the rigid bound is likely robust already
        hi = min(1.1 * lo, max_duration)
    if guess is not None and guess > lo:
        hi = min(guess * 1.01, max_duration)
    f_hi, best = excess(hi)
    if guess is not None and f_hi <= 0 and guess * 0.97 > lo:
        f_near, near = excess(guess * 0.97)
        if f_near <= 0:
            hi, f_hi, best = guess * 0.97, f_near, near
        else:
            lo, f_lo = guess * 0.97, f_near
    while f_hi > 0:
        if hi >= max_duration:
            raise OptimalError(
                f"no move within the limits and max_duration {max_duration:g} s keeps the residual "
                "within the tolerance over the band"
            )
        lo, f_lo = hi, f_hi
        hi = min(hi * 1.6, max_duration)
        f_hi, best = excess(hi)
    side = 0
    while hi - lo > resolution * hi:
        if math.isfinite(f_lo):  # regula falsi (Illinois); while the low end is out of the limits, a step
            mid = hi - f_hi * (hi - lo) / (f_hi - f_lo)
            mid = min(max(mid, lo + 0.05 * (hi - lo)), hi - 0.05 * (hi - lo))
        else:
            mid = lo + 0.75 * (hi - lo)  # towards hi: a robust move is seldom far below the first guess
        f_mid, got = excess(mid)
        if f_mid <= 0:
            hi, f_hi, best = mid, f_mid, got
            if side == -1:
                f_lo *= 0.5
            side = -1
        else:
            lo, f_lo = mid, f_mid
            if side == 1:
                f_hi *= 0.5
            side = 1
    h, u = best
    if split > 1:
        fine = _least_residual(
            length,
            hi,
            v_max,
            a_max,
            j_max,
            actuator=actuator,
            spec=spec,
            knot_s=knot_s,
            knots=split * (u.size - 1),
            initial=initial,
            reverse=reverse,
            flex=flex,
            extra=extra,
        )
        if fine is not None and fine[0] <= allowed:
            h, u = fine[1:]
    return _knot_profile(h, u, length)


def _timed_out(max_solve_s: float) -> str:
    return (
        f"no optimal move found within {max_solve_s:g} s of search (CPU time of the planning thread: a busy "
        "machine does not shorten it)"
    )


def _knot_profile(h: float, u, length: float) -> KnotProfile:
    """The solver's knots as a move over ``length`` (0: a motion that returns, its hair of an end offset
    held as it is; otherwise the solver's own tolerance leaves the end a hair off: scaled onto the
    exact length)."""
    if length == 0.0:
        return KnotProfile(h, u, distance=0.0)
    return KnotProfile(h, u * (length / KnotProfile(h, u).distance), distance=length)


VERIFY_BAND = 81  # frequencies across the band at which the sampled move's residual is verified
ATTEMPTS = 4  # searches, each with the solver's tolerance tightened by what the last one missed


def plan_optimal(
    robot,
    limits,
    start,
    goal,
    natural_frequency: float,
    damping_ratio: float,
    uncertainty: float,
    tolerance_m: float,
    rate_hz: float = 1500.0,
    max_solve_s: float | None = None,
    initial=None,
    direction=None,
    max_duration: float = 600.0,
    flex: Flexibility = RIGID_MODE,
    max_deflection: float = math.inf,
    max_stress: float = math.inf,
):
    """The time-optimal robust move along ``start -> goal`` (a ``planning.Trajectory`` whose profile is
    a ``KnotProfile``), sampled at ``rate_hz`` and checked like every plan; its residual over
    k (1 +- uncertainty) is verified on the samples (``residual_band`` at ``VERIFY_BAND`` frequencies)
    and stored in ``profile.worst_residual``.  ``PlanningError`` says why when there is none.

    ``initial``: the object's relative state ``(x, v)`` (m, m/s) along its flexible axis ``direction``
    (unit vector, default the line's) when the move starts (None: at rest); the move ends at rest
    whatever it started with (``_initial_along``).  ``max_duration``: no move longer (s) is searched.
    ``flex``: participation, higher modes and large deflection (``Flexibility``); the residuals found
    are in ``profile.residuals``; with a large-deflection model, a move whose tip swings beyond
    ``max_deflection`` (m) or whose root stress passes ``max_stress`` (Pa) is refused.
    ``max_solve_s``: None is MAX_SOLVE_S, LARGE_SOLVE_S with higher modes or a large-deflection model."""
    from .planning import check_endpoints, line_of, sample_line
    from .rigid import RigidProfile

    start, goal, length = line_of(start, goal)
    check_endpoints(robot, start, goal)
    d = (goal - start) / length
    initial = _initial_along(initial, d, direction)
    spec, freqs, budget = planned_for(flex, natural_frequency, damping_ratio, uncertainty, tolerance_m, max_solve_s)
    traj = search_and_verify(
        robot,
        limits,
        spec,
        freqs,
        lambda profile: sample_line(robot, start, goal, profile, rate_hz),
        length=length,
        lower=RigidProfile.move(length, limits.max_velocity, limits.max_acceleration, limits.max_jerk).duration,
        actuator=actuator_bounds(robot, limits, start + np.outer(np.linspace(0.0, length, 201), d), d),
        max_solve_s=budget,
        initial=initial,
        reverse=False,
        d=d,
        max_duration=max_duration,
        flex=flex,
    )
    _check_swing(traj.profile.residuals, flex, max_deflection, max_stress)
    return traj


def planned_for(flex, natural_frequency, damping_ratio, uncertainty, tolerance_m, max_solve_s) -> tuple:
    """``(spec, freqs, budget)`` a plan for ``flex`` is searched with (``robustness``): corrected for
    large deflection, to LARGE_MARGIN of the tolerance; ``max_solve_s`` None is MAX_SOLVE_S,
    LARGE_SOLVE_S with higher modes or a large-deflection model."""
    large = flex.large is not None
    spec, freqs = robustness(
        natural_frequency, damping_ratio, uncertainty, tolerance_m * (LARGE_MARGIN if large else 1.0)
    )
    budget = max_solve_s if max_solve_s is not None else (LARGE_SOLVE_S if large or flex.higher else MAX_SOLVE_S)
    return spec, freqs, budget


def _initial_along(initial, d, direction):
    """The object's starting state ``(x, v)`` as the move along ``d`` drives it: divided by the move's
    component along the flexible axis ``direction`` (None: the line's own); None stays None.
    PlanningError when the move is too far across that axis (component under 0.2) to cancel anything."""
    from .planning import PlanningError

    if initial is None:
        return None
    axis = d if direction is None else np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    coupling = float(d @ axis)
    if abs(coupling) < 0.2:
        raise PlanningError(
            f"optimal: the move is across the object's flexible axis (its component along it "
            f"{coupling:.2f}): it cannot cancel the oscillation"
        )
    return (float(initial[0]) / coupling, float(initial[1]) / coupling)


def _check_swing(found: dict, flex: Flexibility, max_deflection: float, max_stress: float) -> None:
    """PlanningError when the move's tip swing or root stress (large-deflection model) is beyond its limit."""
    from .elastica import root_stress
    from .planning import PlanningError

    if flex.large is None:
        return
    peak = found["peak_deflection"]
    stress = float(root_stress(flex.large.beam, found["peak_root_curvature"]))
    found["peak_root_stress"] = stress
    if peak > max_deflection:
        raise PlanningError(
            f"optimal: the object's tip would swing {peak * 1e3:.3g} mm from the platform during the "
            f"move, beyond beam.max_deflection_mm {max_deflection * 1e3:g}"
        )
    if stress > max_stress:
        raise PlanningError(
            f"optimal: the beam's root would see {stress / 1e6:.3g} MPa during the move, beyond "
            f"beam.max_stress_mpa {max_stress / 1e6:g}"
        )


def robustness(natural_frequency, damping_ratio, uncertainty, tolerance_m) -> tuple:
    """``(Robustness, the VERIFY_BAND frequencies it is verified at)``; PlanningError when they are not
    a problem (a tolerance <= 0, k or the band out of range)."""
    from .autoselect import band
    from .planning import PlanningError

    if not (math.isfinite(tolerance_m) and tolerance_m > 0):
        raise PlanningError(f"residual tolerance must be > 0, got {tolerance_m!r}")
    try:
        spec = Robustness(float(natural_frequency), float(damping_ratio), float(uncertainty), float(tolerance_m))
        return spec, band(spec.natural_frequency, spec.uncertainty, VERIFY_BAND)
    except ValueError as exc:
        raise PlanningError(str(exc)) from None


def actuator_bounds(robot, limits, line, d) -> tuple:
    """``(g1, g2, v_act, a_act)`` of the actuators over the points ``line`` moving along ``d``."""
    _, d1, d2 = robot.path_derivatives(line, d)
    return (
        float(np.max(np.abs(d1))),
        float(np.max(np.abs(d2))),
        limits.actuator_max_velocity,
        limits.actuator_max_acceleration,
    )


def search_and_verify(
    robot,
    limits,
    spec,
    freqs,
    sample,
    *,
    length,
    lower,
    actuator,
    max_solve_s,
    initial,
    reverse,
    d,
    max_duration: float = 600.0,
    flex: Flexibility = RIGID_MODE,
):
    """The shortest move the search finds, sampled by ``sample(profile)``, checked, and its residuals
    verified over ``freqs`` (``verify``); the solver's tolerance tightened by what a miss missed,
    ATTEMPTS times.  With ``flex.large``, that move is then corrected for large deflection: simulated on
    the large-deflection mode at the program's frequencies, the end state it leaves beyond the linear
    mode is fed back to the program (``extra``), searched once for the duration it needs, then solved
    again at that duration and knots (a new search each time would jump between knot counts and never
    settle), longer by 0.3 % steps when it cannot be, LARGE_ATTEMPTS times."""
    from .planning import PlanningError, check_trajectory

    deadline = time.thread_time() + max_solve_s
    limits_args = (limits.max_velocity, limits.max_acceleration, limits.max_jerk)

    def search(allowed, extra=None, guess=None):
        try:
            return shortest_robust_move(
                length,
                *limits_args,
                spec,
                lower,
                actuator,
                max_solve_s=max(0.0, deadline - time.thread_time()),
                allowed=allowed,
                initial=initial,
                reverse=reverse,
                max_duration=max_duration,
                flex=flex,
                extra=extra,
                guess=guess,
            )
        except SearchTimeout:  # the whole budget is spent, not what was left of it for this search
            raise PlanningError(f"optimal: {_timed_out(max_solve_s)}") from None
        except OptimalError as exc:
            raise PlanningError(f"optimal: {exc}") from None

    def judge(profile, on_knots, model=flex):
        traj = sample(profile)
        violation = check_trajectory(robot, limits, traj)
        if violation is not None:
            raise PlanningError(f"optimal: {violation}")
        u = traj.acceleration @ d
        # large deflection is simulated on the move's knots while it is being corrected, on its samples
        # when it is judged: the acceleration is linear between knots, so the two differ by the sampling
        knots = (profile.knots, np.arange(profile.knots.size) * profile.h)
        found = verify(u, traj.t, spec, freqs, model, initial=initial, knots=knots if on_knots else None)
        profile.worst_residual, profile.residuals = found["worst"], found
        return traj, found, knots

    allowed = spec.allowed
    linear_modes = dataclasses.replace(flex, large=None)  # what these searches are judged by
    for _ in range(ATTEMPTS):
        profile = search(allowed)
        traj, found, knots = judge(profile, False, linear_modes)
        linear = max(found["linear"], found["linear_higher_equivalent"])
        if linear <= spec.allowed:
            break
        allowed *= 0.97 * spec.allowed / linear
    else:
        _refuse(found, spec, flex, ATTEMPTS)
    if flex.large is None:
        return traj
    traj, found, knots = judge(profile, True)  # the last one, at large deflection on its knots
    lp_freqs = lp_frequencies(spec)
    # first, the duration mode 1's correction needs, taken as a fixed shift of its end state (a higher
    # mode's, fixed, would mislead: at large deflection the base pushes it many times harder than its
    # participation says, which only the derivatives below know)
    extra = Correction(_large_excess(*knots, spec, flex, lp_freqs, initial, found).mode1)
    profile = search(allowed, extra, profile.duration)
    duration, knot_count = profile.duration, profile.knots.size - 1
    traj, found, knots = judge(profile, True)
    best, trust, stalled = (traj, found, knots, profile), TRUST_START, False
    target, sampled_best = spec.allowed, None  # what the move must leave on its knots; the best judged on samples
    # the scaled beams' derivatives cost four times the nominal's: after a step that helped they are taken
    # again (chord steps, each with its move's own inputs), CHORD_STEPS times, at the same knot spacing
    chord, chord_t, chords, helped = None, None, 0, False
    # then Newton steps at that knot count, each within a trust region around the best move so far
    for _ in range(LARGE_ATTEMPTS):
        traj, found, knots, profile = best
        if found["worst"] <= spec.allowed and sampled_best is not best:  # each such best once
            sampled_best = best
            traj, sampled, _ = judge(profile, False)
            if sampled["worst"] <= spec.allowed:
                return traj
            # the samples a hair above the knots: the knots' target lower by as much, the aim below it
            target = min(target, 0.99 * found["worst"] * spec.allowed / sampled["worst"])
            allowed *= 0.97 * spec.allowed / sampled["worst"]
        if time.thread_time() > deadline:
            raise PlanningError(
                f"optimal: no move corrected for large deflection within {max_solve_s:g} s "
                "of search (CPU time of the planning thread)"
            )
        same = chord is not None and np.array_equal(chord_t, knots[1])
        again = same and (np.array_equal(chord.knots, knots[0]) or (helped and chords < CHORD_STEPS))
        extra = _large_excess(
            *knots, spec, flex, lp_freqs, initial, found, jacobian=True, scaled_from=chord if again else None
        )
        if again:
            chords += not np.array_equal(chord.knots, knots[0])
        else:
            chord, chord_t, chords = extra, knots[1], 0
        lp = functools.partial(
            _least_residual,
            length,
            duration,
            *limits_args,
            actuator=actuator,
            spec=spec,
            knot_s=KNOT_S,
            knots=knot_count,
            initial=initial,
            reverse=reverse,
            flex=flex,
            extra=extra,
        )
        # the move of this duration with the least residual, large deflection to first order: beyond the
        # tolerance (or stalled), the move is too short (stretched a little, and the derivatives taken
        # again there); otherwise the move nearest the last one that is within the target (a small step,
        # where the first order holds), or the best within the trust region
        near = found["worst"] < NEAR * spec.allowed  # where the first order can tell what a duration allows
        got = lp() if near else None
        if stalled or (near and (got is None or got[0] > target)):
            if duration * 1.003 > max_duration:
                raise PlanningError(
                    f"optimal: no move within max_duration {max_duration:g} s is corrected for large deflection"
                )
            duration *= 1.003
            stretched = _knot_profile(duration / knot_count, profile.knots, length)
            best, trust, stalled = (*judge(stretched, True), stretched), TRUST_START, False
            continue
        aim = STEP_TARGET * allowed
        # near, the free program's least residual says whether any move of this duration is within the aim
        reachable = not near or got[0] <= aim
        got = (
            (lp(within=aim, trust=trust) if near and reachable else None)
            or lp(trust=trust)
            or (lp(within=aim) if reachable else None)
            or got
            or lp()
        )
        if got is None:
            _refuse(found, spec, flex, ATTEMPTS + LARGE_ATTEMPTS)
        step = _knot_profile(got[1], got[2], length)
        judged = judge(step, True)
        # a step that did not help much, from a program that did not expect it to reach the tolerance
        # either: this duration is too short for the steps the first order holds for
        stalled = judged[1]["worst"] >= 0.95 * best[1]["worst"] and got[0] > target
        helped = judged[1]["worst"] < best[1]["worst"]
        if helped:
            best, trust = (*judged, step), min(2.0 * trust, TRUST_MAX)
        else:
            trust *= 0.5  # the first order did not hold that far
    if sampled_best is not best:  # what its samples leave, as the refusal says
        traj, sampled, _ = judge(best[3], False)
        if sampled["worst"] <= spec.allowed:
            return traj
    _refuse(sampled, spec, flex, ATTEMPTS + LARGE_ATTEMPTS)


def _refuse(found, spec, flex, tries):
    from .planning import PlanningError

    on_large = flex.large is not None and math.isfinite(found["large"])
    mode1 = found["large"] if on_large else found["linear"]
    what = [f"{mode1 * 1e3:.4g} mm of mode 1" + (" at large deflection" if on_large else "")]
    if flex.higher:
        higher = max(found["higher"] + found.get("higher_across", []))
        what.append(
            f"{higher:.3g} m/s^2 of a higher mode ({_higher_allowed(spec) * 1e3:g} mm of mode 1 "
            f"reads {_higher_allowed(spec) * spec.natural_frequency**2:.3g} m/s^2)"
        )
    raise PlanningError(
        f"optimal: the sampled move leaves {' and '.join(what)} over the band, against "
        f"{spec.allowed * 1e3:g} mm, after {tries} searches"
    )


STEP_TARGET = 0.8  # of the tolerance a Newton step aims the first-order residual at
CHORD_STEPS = 3  # Newton steps after one that pushed the scaled beams' knots that take its derivatives again
NEAR = 3.0  # times the tolerance within which a move is stretched when the first order says it is too short
TRUST_START = 0.25  # m/s^2: a Newton step moves no knot's acceleration further at first ...
TRUST_MAX = 1.0  # ... nor ever further than this (it doubles after a step that helped, halves after one that did not)
JACOBIAN_STEP = 0.05  # m/s^2 a knot's acceleration is moved by to see what large deflection makes of it


def _large_excess(
    u, t, spec, flex, frequencies, initial, found=None, jacobian: bool = False, scaled_from=None
) -> Correction:
    """What large deflection adds (``Correction``) to the move on the knots ``u(t)``: the Duhamel term
    of the end state mode 1 reaches at large deflection minus the linear mode's (the move's swing times
    the participation and the free swing of ``initial``), per frequency, and the higher modes'
    equivalent inputs.  ``found``: a ``verify`` of the same knots, whose simulation is used when its
    band is ``frequencies``.  ``jacobian``: also how both change with each knot (one more row of the
    batched simulation per interior knot, at the nominal k and at each of ``scaled_rows``, whose
    higher modes' inputs and derivatives are the correction's ``scaled``).  ``scaled_from``: a
    ``Correction`` of the same band whose scaled beams' derivatives are taken again (with this move's
    own inputs: a chord step), rather than pushed anew."""
    z = spec.damping_ratio
    frequencies = np.asarray(frequencies, dtype=float)
    k = spec.natural_frequency
    x, v = residual._end_states(u, t, frequencies, z)
    x, v = flex.participation * x, flex.participation * v
    if initial is not None:
        fx, fv = residual.free_state(initial, float(t[-1] - t[0]), frequencies, z)
        x, v = x + fx, v + fv
    band, swing = (None, None) if found is None else found["_swing"]
    reuse = swing is not None and band.shape == frequencies.shape and np.allclose(band, frequencies, rtol=1e-12)
    nominal = int(np.argmin(np.abs(frequencies - k)))
    again = scaled_from is not None and len(scaled_from.scaled) > 0
    scaled = scaled_rows(frequencies, k) if jacobian and flex.higher and not again else []  # pushed there too
    if jacobian:
        n = u.size - 1
        # each interior knot pushed, on the nominal beam and on each scaled one (a block of n - 1 rows each)
        pushed = np.repeat(np.asarray(u, dtype=float)[:, None], n - 1, axis=1)
        pushed[np.arange(1, n), np.arange(n - 1)] += JACOBIAN_STEP
        pushed = np.tile(pushed, (1, 1 + len(scaled)))
        scale = 1.0 / flex.large.natural_frequency
        push_factors = np.repeat(np.r_[k, frequencies[scaled]] * scale, n - 1)
        if reuse:  # the band's rows as verify simulated them, the pushed ones after them
            swing = swing.joined(flex.large.simulate(pushed, t, initial, factors=push_factors, record=True))
        else:
            columns = np.hstack([np.repeat(np.asarray(u, dtype=float)[:, None], frequencies.size, axis=1), pushed])
            factors = np.r_[frequencies * scale, push_factors]
            swing = flex.large.simulate(columns, t, initial, factors=factors, record=True)
    elif not reuse:
        swing = large_residuals(u, t, flex, frequencies, initial)[1]
    b = frequencies.size
    mode1 = end_shift((swing.q[:b, 0] - x, swing.v[:b, 0] - v), frequencies, z)
    if not jacobian:
        return _nominal_correction(swing, frequencies, k, mode1)
    # the nominal rows: how mode 1's Duhamel term and the higher inputs move per unit of each knot,
    # beyond what the linear mode makes of it
    kk = np.array([k])
    base = end_shift((swing.q[nominal, :1], swing.v[nominal, :1]), kk, z)[0]
    moved = end_shift((swing.q[b : b + n - 1, 0], swing.v[b : b + n - 1, 0]), np.full(n - 1, k), z)
    jac = np.zeros(n + 1, dtype=complex)
    jac[1:n] = (moved - base) / JACOBIAN_STEP
    jac -= flex.participation * residual_weights(n, float(t[1] - t[0]), kk, z)[0]
    jac[0] = jac[n] = 0.0  # at rest at both ends
    band = _nominal_correction(swing, frequencies, k, mode1)
    knots = np.asarray(u, dtype=float).copy()

    def inputs_jac(row: int, block: int):
        """The higher inputs' derivatives (steps x higher modes x knots) of band row ``row``, from its
        block of pushed rows."""
        base_inputs = swing.inputs[:, row, 1:]
        out = np.zeros((band.times.size, base_inputs.shape[1], n + 1))
        first = b + block * (n - 1)
        pushed = swing.inputs[:, first : first + n - 1, 1:] - base_inputs[:, None, :]  # steps x knots x modes
        out[:, :, 1:n] = np.transpose(pushed, (0, 2, 1)) / JACOBIAN_STEP
        return out

    if band.inputs is None:
        return dataclasses.replace(band, knots=knots, mode1_jac=jac)
    # every other row of the band: its own inputs, the derivatives interpolated between the rows pushed
    pushed_at = [nominal, *scaled]
    derivatives = {row: inputs_jac(row, i) for i, row in enumerate(pushed_at)}
    at = sorted(pushed_at, key=lambda row: frequencies[row])
    rows = []
    others = [row for row in range(b) if row != nominal] if scaled or again else []
    for i, row in enumerate(others):
        w = frequencies[row]
        if again:
            d = scaled_from.scaled[i][1].inputs_jac
        else:
            j = next((j for j in range(1, len(at)) if frequencies[at[j]] >= w), len(at) - 1)
            lo, hi = at[j - 1], at[j]
            a = float(np.clip((w - frequencies[lo]) / (frequencies[hi] - frequencies[lo]), 0.0, 1.0))
            d = (1 - a) * derivatives[lo] + a * derivatives[hi]
        corr = Correction(np.zeros(1, dtype=complex), band.times, swing.inputs[:, row, 1:], knots, None, d)
        rows.append((float(w / k), corr))
    return dataclasses.replace(band, knots=knots, mode1_jac=jac, inputs_jac=derivatives[nominal], scaled=tuple(rows))


def verify(u, t, spec: Robustness, freqs, flex: Flexibility = RIGID_MODE, initial=None, knots=None) -> dict:
    """The residuals a move with the base acceleration ``u(t)`` along the flexible axis leaves, each
    from the sampled move, never the solver: ``linear`` (mode 1, m, worst over ``freqs``), ``higher``
    (m/s^2 per higher mode over its band), ``higher_equivalent`` (the worst of them as m of mode 1,
    scaled to mode 1's tolerance), ``large`` (mode 1 at large deflection over the band, m; NaN without a
    model), ``peak_deflection`` (m, large-deflection model; NaN without) and ``worst`` (what the move is
    judged by; with a large-deflection model, the higher modes' residuals include what it adds).
    ``higher_across`` (m/s^2 per higher mode, with a large-deflection model: the worst over the beams of
    mode 1's band with every frequency scaled, each over ``SCALED_BAND`` of its own frequency; a higher
    mode's forcing at large deflection is mode 1's swing, which differs across the band).
    ``knots``: ``(accelerations, times)`` of the move's knots, on which large deflection is simulated
    instead of the samples."""
    linear = float(np.max(mode1_residuals(u, t, freqs, spec.damping_ratio, flex.participation, initial=initial)))
    k = spec.natural_frequency
    large, peak, curvature, swing, band, correction = math.nan, math.nan, math.nan, None, None, None
    if flex.large is not None:
        band = np.linspace(freqs[0], freqs[-1], 9) if len(freqs) > 1 else np.asarray(freqs, dtype=float)
        values, swing = (
            large_residuals(u, t, flex, band, initial)
            if knots is None
            else large_residuals(*knots, flex, band, initial)
        )
        large = float(np.max(values))
        peak, curvature = float(np.max(swing.peak_deflection)), float(np.max(swing.peak_root_curvature))
        correction = _nominal_correction(swing, band, k)
    higher = higher_residuals(u, t, flex, spec.damping_ratio, correction=correction)
    across = []
    if correction is not None and correction.inputs is not None and band.size > 1:
        per_beam = [
            higher_residuals(
                u,
                t,
                dataclasses.replace(
                    flex, higher=tuple((w * f / k, g) for w, g in flex.higher), higher_band=SCALED_BAND
                ),
                spec.damping_ratio,
                correction=Correction(correction.mode1, swing.times, swing.inputs[:, row, 1:]),
            )
            for row, f in enumerate(band)
        ]
        across = [float(a) for a in np.max(per_beam, axis=0)]
    equivalent = max(higher + across, default=0.0) / (k * k) * spec.allowed / _higher_allowed(spec)
    linear_higher = higher if correction is None else higher_residuals(u, t, flex, spec.damping_ratio)
    worst = max(linear if flex.large is None else large, equivalent)
    return {
        "linear": linear,
        "higher": higher,
        "higher_across": across,
        "higher_equivalent": equivalent,
        "linear_higher_equivalent": max(linear_higher, default=0.0) / (k * k) * spec.allowed / _higher_allowed(spec),
        "large": large,
        "peak_deflection": peak,
        "peak_root_curvature": curvature,
        "worst": worst,
        "_swing": (band, swing),
    }
