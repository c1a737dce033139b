"""One move pipeline: (start, goal, profile name, settings, robot, limits) -> a checked, sampled move.

Every profile is one entry of ``PROFILES``: a function ``(robot, limits, start, goal, settings) ->
Move``.  The planner node, ``flexmove plan``, the demo and the benchmarks all plan through
``plan_move``, so a profile added here is available to each of them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

from .autoselect import plan_auto, plan_shaped
from .optimal import RIGID_MODE, plan_optimal
from .orthoglide import Orthoglide
from .planning import (
    Limits,
    PeriodsCapped,
    PlanningError,
    Trajectory,
    check_duration,
    duration_floor,
    plan_rigid,
    plan_sine,
)
from .profiles import SineProfile
from .shapers import SHAPERS


@dataclass(frozen=True)
class MoveSettings:
    """What a move is planned with (SI units)."""

    natural_frequency: float  # k of the carried object (rad/s)
    periods: float = 0.0  # sine: n, 0 = the smallest integer >= 2 within the limits
    damping_ratio: float = 0.0  # the shapers and auto design for it
    frequency_uncertainty: float = 0.05  # auto: the true k lies in k (1 +- this)
    residual_tolerance: float = 1e-3  # auto: largest residual accepted over that band (m)
    rate_hz: float = 1500.0  # sampling of the move (the control rate)
    max_duration: float = 60.0  # s: a longer move is refused, before any profile allocates for it
    # optimal (and auto): the object's relative state (x m, v m/s) along object_axis when the move
    # starts, so that it ends at rest; None: at rest (what every other profile assumes)
    initial_state: tuple | None = None
    object_axis: tuple | None = None
    # optimal: what the plan knows of the object beyond k (optimal.Flexibility; None: one linear mode of
    # participation 1) and the limits of its swing (m) and root stress (Pa), with a large-deflection model
    flexibility: object = None
    max_deflection: float = math.inf
    max_stress: float = math.inf


@dataclass(frozen=True)
class Move:
    """A planned move and how it was chosen: ``info`` is the text record that travels with it
    (diagnostics, ``planned_move``): profile, periods, natural_frequency, damping_ratio and, for
    auto, worst_residual_mm, band and tolerance_mm."""

    trajectory: Trajectory
    info: dict = field(default_factory=dict)

    @property
    def caveat(self) -> str | None:
        """What the user should know of this move before it runs: a sine move with a non-integer n
        leaves a residual oscillation (how much at the nominal k)."""
        prof = self.trajectory.profile
        if getattr(prof, "is_period_tied", True) is not False:
            return None
        return (
            f"periods = {prof.periods:g} is not an integer: residual oscillation is expected "
            f"({prof.residual(prof.natural_frequency) * 1e3:.3g} mm at the nominal k)"
        )


def _info(profile: str, s: MoveSettings, periods: str = "") -> dict:
    return {
        "profile": profile,
        "periods": periods,
        "natural_frequency": f"{s.natural_frequency:.9g}",
        "damping_ratio": f"{s.damping_ratio:g}",
    }


def _sine(robot, limits, start, goal, s: MoveSettings) -> Move:
    # n periods take 2 pi n / k: beyond max_duration's n the search (and the sampling) stops
    cap = max(2, int(s.max_duration * s.natural_frequency / (2 * math.pi)))
    try:
        traj = plan_sine(
            robot,
            limits,
            start,
            goal,
            s.natural_frequency,
            periods=s.periods,
            rate_hz=s.rate_hz,
            max_periods=cap,
            damping_ratio=s.damping_ratio,
        )
    except PeriodsCapped as exc:
        raise PlanningError(
            f"{exc} or max_duration ({s.max_duration:g} s allows n <= {cap} at k = {s.natural_frequency:g} rad/s)"
        ) from None
    return Move(traj, _info("sine", s, f"{traj.profile.periods:g}"))


def _rigid(robot, limits, start, goal, s: MoveSettings) -> Move:
    return Move(plan_rigid(robot, limits, start, goal, s.rate_hz), _info("rigid", s))


def _shaped(robot, limits, start, goal, s: MoveSettings, *, shaper: str) -> Move:
    """A time-optimal rigid move through the input shaper ``shaper``."""
    traj = plan_shaped(
        robot,
        limits,
        start,
        goal,
        s.natural_frequency,
        shaper=shaper,
        damping_ratio=s.damping_ratio,
        scale=1.0,
        rate_hz=s.rate_hz,
    )
    return Move(traj, _info(shaper, s))


def _robust_info(name: str, s: MoveSettings, periods: str, worst: float) -> dict:
    k, u = s.natural_frequency, s.frequency_uncertainty
    info = _info(name, s, periods)
    info.update(
        worst_residual_mm=f"{worst * 1e3:.4g}",
        band=f"{k * (1 - u):.5g}..{k * (1 + u):.5g} rad/s",
        tolerance_mm=f"{s.residual_tolerance * 1e3:g}",
    )
    return info


def _robust(s: MoveSettings) -> dict:
    """What every robust planner (``plan_optimal``, ``plan_auto``) takes from the settings."""
    return dict(
        damping_ratio=s.damping_ratio,
        uncertainty=s.frequency_uncertainty,
        tolerance_m=s.residual_tolerance,
        rate_hz=s.rate_hz,
        max_duration=s.max_duration,
    )


def _optimal(robot, limits, start, goal, s: MoveSettings) -> Move:
    traj = plan_optimal(
        robot,
        limits,
        start,
        goal,
        s.natural_frequency,
        **_robust(s),
        initial=s.initial_state,
        direction=s.object_axis,
        flex=s.flexibility or RIGID_MODE,
        max_deflection=s.max_deflection,
        max_stress=s.max_stress,
    )
    info = _robust_info("optimal", s, "", traj.profile.worst_residual)
    found = getattr(traj.profile, "residuals", None) or {}
    if s.flexibility is not None and s.flexibility.large is not None:
        info.update(
            linear_residual_mm=f"{found['linear'] * 1e3:.4g}",
            large_residual_mm=f"{found['large'] * 1e3:.4g}",
            peak_deflection_mm=f"{found['peak_deflection'] * 1e3:.4g}",
            peak_root_stress_mpa=f"{found['peak_root_stress'] / 1e6:.4g}",
        )
    if s.flexibility is not None and s.flexibility.higher:
        info["higher_residual_m_s2"] = ", ".join(f"{a:.3g}" for a in found["higher"])
        if found.get("higher_across"):  # the beam with every frequency scaled across mode 1's band
            info["higher_across_band_m_s2"] = ", ".join(f"{a:.3g}" for a in found["higher_across"])
    if s.initial_state is not None:
        info["start_state"] = f"ringing x = {s.initial_state[0] * 1e3:.4g} mm, v = {s.initial_state[1] * 1e3:.4g} mm/s"
    return Move(traj, info)


def _auto(robot, limits, start, goal, s: MoveSettings) -> Move:
    """The fastest qualifying move: the optimal one, or the shortest sine or shaped candidate if
    that is faster (or the optimal search fails).  From a ringing object only the optimal move
    qualifies (the others assume it at rest)."""
    if s.initial_state is not None:
        best = _optimal(robot, limits, start, goal, s)
        return Move(best.trajectory, {**best.info, "profile": "auto: optimal"})
    try:
        best = _optimal(robot, limits, start, goal, s)
    except PlanningError:
        best = None
    try:
        choice = plan_auto(
            robot,
            limits,
            start,
            goal,
            s.natural_frequency,
            **_robust(s),
            flex=s.flexibility,
        )
    except PlanningError:
        if best is None:
            raise
        choice = None
    if choice is not None and (best is None or choice.trajectory.t[-1] < best.trajectory.t[-1]):
        c = choice.candidate
        periods = f"{c.profile.periods:g}" if isinstance(c.profile, SineProfile) else ""
        return Move(choice.trajectory, _robust_info(f"auto: {c.name}", s, periods, c.worst_residual))
    return Move(best.trajectory, {**best.info, "profile": "auto: optimal"})


PROFILES = {
    "sine": _sine,
    "rigid": _rigid,
    **{name: functools.partial(_shaped, shaper=name) for name in SHAPERS},
    "optimal": _optimal,
    "auto": _auto,
}


def plan_move(robot: Orthoglide, limits: Limits, start, goal, profile: str, settings: MoveSettings) -> Move:
    """The move from ``start`` to ``goal`` (m) with the named profile, checked against the robot's
    workspace and every limit; PlanningError (a ValueError) says why when there is none."""
    try:
        plan = PROFILES[profile]
    except KeyError:
        raise PlanningError(f"unknown profile {profile!r}: one of {', '.join(PROFILES)}") from None
    # what the request costs is bounded before any profile sizes a sample grid or a linear program
    check_duration(
        duration_floor(robot, limits, start, goal),
        settings.max_duration,
        "within these limits the move would take at least",
    )
    move = plan(robot, limits, start, goal, settings)
    check_duration(move.trajectory.duration, settings.max_duration)
    return move
