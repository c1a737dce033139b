"""Choosing the fastest move whose residual stays within a tolerance over a band of frequencies.

The user states how sure they are of k (``uncertainty``: the true k may lie anywhere in k(1 +- u))
and how much residual they accept; the candidates are the paper's sine profile for n = n_min, n_min
+ 1, ..., and every input shaper applied to the time-optimal rigid move, at full and at reduced
acceleration and jerk (a gentler base move leaves less for the shaper to cancel).  Each candidate's
worst case is its residual (``residual_vibration``, with the configured damping) maximised over the
band sampled densely; the fastest within the tolerance that the robot can also follow wins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import checks
from .orthoglide import Orthoglide
from .planning import (
    Limits,
    PlanningError,
    Trajectory,
    check_endpoints,
    check_trajectory,
    line_of,
    plan_sine,
    rigid_on_line,
    sample_count,
    sample_line,
)
from .profiles import SineProfile
from .residual import residual_band
from .rigid import RigidProfile, ShapedProfile
from .shapers import SHAPERS, residual_ratio

BAND_SAMPLES = 81
SCREEN_RATE_HZ = 500.0  # sampling of a candidate's acceleration for its residual over the band
SCALES = tuple(float(f"{0.7**i:.3g}") for i in range(18))  # 1 ... 0.0023 of acceleration and jerk
EXTRA_SINE_PERIODS = 14


def band(natural_frequency: float, uncertainty: float, count: int = BAND_SAMPLES) -> np.ndarray:
    uncertainty = checks.fraction("frequency_uncertainty", uncertainty)
    return natural_frequency * np.linspace(1 - uncertainty, 1 + uncertainty, count if uncertainty else 1)


def worst_residual(profile, frequencies, damping_ratio: float = 0.0, rate_hz: float = SCREEN_RATE_HZ) -> float:
    """Largest residual (m) of a scalar ``profile`` over ``frequencies`` (rad/s)."""
    if isinstance(profile, SineProfile):
        return max(profile.residual(float(k), damping_ratio) for k in frequencies)
    n = max(8, sample_count(profile.duration, rate_hz))
    t = np.linspace(0.0, profile.duration, n + 1)
    return float(np.max(residual_band(profile.sample(t)[2], t, frequencies, damping_ratio)))


@dataclass
class Candidate:
    name: str
    profile: object
    worst_residual: float  # m, over the band
    feasible: bool = False  # within the tolerance
    chosen: bool = False
    note: str = ""

    @property
    def duration(self) -> float:
        return float(self.profile.duration)

    @property
    def peak_acceleration(self) -> float:
        if isinstance(self.profile, SineProfile):
            return self.profile.peak_acceleration
        t = np.linspace(0.0, self.profile.duration, 2000)
        return float(np.max(np.abs(self.profile.sample(t)[2])))


@dataclass
class Choice:
    trajectory: Trajectory
    candidate: Candidate
    candidates: list = field(default_factory=list)

    def shortest_sine(self) -> Candidate | None:
        """The quickest integer-n sine profile that meets the same bound (the paper's answer)."""
        sines = [c for c in self.candidates if c.feasible and isinstance(c.profile, SineProfile)]
        return min(sines, key=lambda c: c.duration) if sines else None


def _shaped(length, limits: Limits, scale: float, shaper, k, zeta):
    base = RigidProfile.move(length, limits.max_velocity, scale * limits.max_acceleration, scale * limits.max_jerk)
    amps, times = SHAPERS[shaper](k / (2 * math.pi), zeta)
    return ShapedProfile(base, amps, times, name=shaper)


def plan_shaped(
    robot: Orthoglide,
    limits: Limits,
    start,
    goal,
    natural_frequency: float,
    shaper: str,
    damping_ratio: float = 0.0,
    scale: float = 1.0,
    rate_hz: float = 1500.0,
) -> Trajectory:
    """The time-optimal rigid move convolved with ``shaper`` tuned to k and the damping, along the line,
    within the Cartesian limits (acceleration and jerk times ``scale``) and the actuator limits."""
    if shaper not in SHAPERS:
        raise PlanningError(f"unknown shaper {shaper!r}; one of {', '.join(SHAPERS)}")
    start, goal, length = line_of(start, goal)
    check_endpoints(robot, start, goal)
    k = float(natural_frequency)
    if not (math.isfinite(k) and k > 0):
        raise PlanningError(f"natural_frequency must be > 0 rad/s, got {natural_frequency!r}")

    def make(s):
        return _shaped(
            length,
            Limits(**{**limits.__dict__, "max_velocity": s * limits.max_velocity}),
            scale * s,
            shaper,
            k,
            zeta=damping_ratio,
        )

    return rigid_on_line(robot, limits, start, goal, make, rate_hz=rate_hz)


def screen(
    length: float,
    limits: Limits,
    natural_frequency: float,
    damping_ratio: float,
    uncertainty: float,
    tolerance_m: float,
    n_min: int | None,
    max_duration: float = math.inf,
) -> list[Candidate]:
    """Every candidate's worst-case residual over the band, from its scalar profile alone; a candidate
    longer than ``max_duration`` (s) is not evaluated (infinite residual, and a note saying why)."""
    k = float(natural_frequency)
    freqs = band(k, uncertainty)
    out = []

    def too_long(name, prof) -> bool:
        if prof.duration <= max_duration:
            return False
        out.append(Candidate(name, prof, math.inf, note=f"{prof.duration:.4g} s, longer than max_duration"))
        return True

    for n in () if n_min is None else range(n_min, n_min + EXTRA_SINE_PERIODS + 1):
        prof = SineProfile(length, k, n)
        if not too_long(f"sine n={n}", prof):
            out.append(Candidate(f"sine n={n}", prof, worst_residual(prof, freqs, damping_ratio)))
    for s in SCALES:
        # superposition: a shaped move leaves the shaper's residual ratio times the base move's
        base = RigidProfile.move(length, limits.max_velocity, s * limits.max_acceleration, s * limits.max_jerk)
        shapers = {shaper: design(k / (2 * math.pi), damping_ratio) for shaper, design in SHAPERS.items()}
        names = {shaper: shaper if s == 1.0 else f"{shaper} a,j x{s:g}" for shaper in SHAPERS}
        shapers = {
            shaper: (amps, times)
            for shaper, (amps, times) in shapers.items()
            if not too_long(names[shaper], ShapedProfile(base, amps, times, name=shaper))
        }
        if not shapers:
            continue
        n = max(8, sample_count(base.duration, SCREEN_RATE_HZ))
        t = np.linspace(0.0, base.duration, n + 1)
        base_res = residual_band(base.sample(t)[2], t, freqs, damping_ratio)
        for shaper, (amps, times) in shapers.items():
            ratio = residual_ratio(amps, times, freqs / (2 * math.pi), damping_ratio)
            out.append(
                Candidate(names[shaper], ShapedProfile(base, amps, times, name=shaper), float(np.max(base_res * ratio)))
            )
    for c in out:
        c.feasible = c.worst_residual <= tolerance_m
    return out


def plan_auto(
    robot: Orthoglide,
    limits: Limits,
    start,
    goal,
    natural_frequency: float,
    damping_ratio: float,
    uncertainty: float,
    tolerance_m: float,
    rate_hz: float = 1500.0,
    max_duration: float = 60.0,
    flex=None,
) -> Choice:
    """The fastest candidate whose worst-case residual over k(1 +- uncertainty) is within
    ``tolerance_m``, that lasts at most ``max_duration`` s and that the robot can follow;
    ``PlanningError`` saying why when none is.  ``flex`` (``optimal.Flexibility``): a candidate must
    also hold on the object's participation, higher modes and large deflection (``optimal.verify``)."""
    start, goal, length = line_of(start, goal)
    check_endpoints(robot, start, goal)
    if not (math.isfinite(tolerance_m) and tolerance_m > 0):
        raise PlanningError(f"residual tolerance must be > 0, got {tolerance_m!r}")
    try:
        freqs = band(float(natural_frequency), uncertainty)
    except ValueError as exc:
        raise PlanningError(str(exc)) from None
    n_min = _smallest_sine(robot, limits, start, goal, natural_frequency, rate_hz=rate_hz, max_duration=max_duration)
    cands = screen(
        length,
        limits,
        natural_frequency,
        damping_ratio,
        uncertainty,
        tolerance_m=tolerance_m,
        n_min=n_min,
        max_duration=max_duration,
    )
    robust = {"k": natural_frequency, "zeta": damping_ratio, "tolerance_m": tolerance_m}
    for cand in sorted((c for c in cands if c.feasible), key=lambda c: c.duration):
        traj = _followed(cand, robot, limits, (start, goal), freqs=freqs, rate_hz=rate_hz, **robust)
        if traj is None:
            continue
        if flex is not None and (problem := _beam_problem(traj, start, goal, uncertainty, flex, **robust)):
            cand.feasible, cand.note = False, problem
            continue
        cand.chosen = True
        return Choice(traj, cand, cands)
    best = min(cands, key=lambda c: c.worst_residual)
    raise PlanningError(
        f"no candidate keeps the residual within {tolerance_m * 1e3:g} mm over k = {natural_frequency:.4g} rad/s "
        f"± {100 * uncertainty:g} %; the best is {best.name} with {best.worst_residual * 1e3:.3g} mm"
    )


def _smallest_sine(robot, limits, start, goal, k: float, *, rate_hz: float, max_duration: float) -> int | None:
    """The sine's smallest n within the limits and ``max_duration``; None when there is none (the
    shaped candidates remain)."""
    try:
        return int(
            plan_sine(
                robot,
                limits,
                start,
                goal,
                k,
                periods=0.0,
                rate_hz=rate_hz,
                max_periods=max(2, int(max_duration * k / (2 * math.pi))),
            ).profile.periods
        )
    except PlanningError:
        return None


def _followed(cand, robot, limits, line, *, k, zeta, freqs, tolerance_m, rate_hz):
    """The candidate's move sampled along ``line`` (start, goal) for the robot; None, with its note
    saying why, when the robot cannot follow it, or when a shaped move slowed for the actuators is no
    longer within the tolerance over ``freqs``."""
    start, goal = line
    if isinstance(cand.profile, SineProfile):
        traj = sample_line(robot, start, goal, cand.profile, rate_hz)
        violation = check_trajectory(robot, limits, traj)
        if violation is not None:
            cand.note = str(violation)
            return None
        return traj
    try:
        traj = plan_shaped(
            robot,
            limits,
            start,
            goal,
            k,
            shaper=cand.profile.name,
            damping_ratio=zeta,
            scale=_scale_of(cand.name),
            rate_hz=rate_hz,
        )
    except PlanningError as exc:
        cand.note = str(exc)
        return None
    if traj.profile.duration > cand.duration * (1 + 1e-9):  # slowed for the actuators
        cand.profile = traj.profile
        cand.worst_residual = worst_residual(traj.profile, freqs, zeta)
        if cand.worst_residual > tolerance_m:
            cand.feasible = False
            cand.note = "slowed for the actuator limits, then above the tolerance"
            return None
    return traj


def _beam_problem(traj, start, goal, uncertainty, flex, *, k, zeta, tolerance_m) -> str | None:
    """Why a candidate does not hold on the real object (``optimal.verify``), or None."""
    from .optimal import VERIFY_BAND, Robustness, verify

    spec = Robustness(float(k), float(zeta), float(uncertainty), float(tolerance_m))
    d = (goal - start) / np.linalg.norm(goal - start)
    found = verify(traj.acceleration @ d, traj.t, spec, band(k, uncertainty, VERIFY_BAND), flex)
    if found["worst"] <= spec.allowed:
        return None
    return f"on the object's modes and large deflection it leaves {found['worst'] * 1e3:.3g} mm (as mode 1)"


def _scale_of(name: str) -> float:
    return float(name.rsplit("x", 1)[1]) if " a,j x" in name else 1.0
