"""A move request -> a checked, sampled Cartesian and joint trajectory.

A move runs along the straight line from ``start`` to ``goal`` (m); a scalar profile ``s(t)``,
``0 <= s <= |goal - start|``, says how far along it the platform is.  The platform's velocity and
acceleration are ``d s_dot`` and ``d s_ddot`` (``d`` the unit direction); the actuators' follow exactly
from the Orthoglide's path derivatives, ``rho' s_dot`` and ``rho'' s_dot^2 + rho' s_ddot``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from . import checks
from .orthoglide import Orthoglide, Violation
from .profiles import DampedSineProfile, SineProfile, TooManyPeriods, minimal_periods
from .rigid import RigidProfile


class PlanningError(ValueError):
    """A move that cannot be planned; the message says why."""


class PeriodsCapped(PlanningError):
    """``plan_sine``: the smallest n within the Cartesian limits is beyond the ``max_periods`` asked."""


class TooMuchWork(PlanningError):
    """A request refused before it is planned: its move would be longer, or need more samples, than
    the bounds allow (``max_duration``, ``MAX_SAMPLES``)."""


@dataclass(frozen=True)
class Limits:
    """Cartesian limits of the platform and per-actuator limits (SI units)."""

    max_velocity: float  # m/s
    max_acceleration: float  # m/s^2
    max_jerk: float  # m/s^3
    actuator_max_velocity: float  # m/s
    actuator_max_acceleration: float  # m/s^2

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"limit {name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class Trajectory:
    """A move sampled at ``rate_hz``: times (N), platform and actuator positions, velocities and
    accelerations (N x 3), and the scalar profile that produced it."""

    profile: object
    start: np.ndarray
    goal: np.ndarray
    rate_hz: float
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    joint_position: np.ndarray
    joint_velocity: np.ndarray
    joint_acceleration: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.profile.duration)

    def actuator_peaks(self) -> tuple[np.ndarray, np.ndarray]:
        """Peak |velocity| and |acceleration| of each actuator over the samples."""
        return np.max(np.abs(self.joint_velocity), axis=0), np.max(np.abs(self.joint_acceleration), axis=0)


MAX_SAMPLES = 200_000  # samples of one move (2.2 min at 1.5 kHz): beyond, a plan is refused before it is sampled


def sample_count(duration: float, rate_hz: float) -> int:
    """Ticks of a move of ``duration`` s at ``rate_hz``; ``PlanningError`` beyond ``MAX_SAMPLES``, so
    that no request, however odd its numbers, makes a plan allocate without bound."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
    if not (math.isfinite(duration) and duration >= 0):
        raise PlanningError(f"the move's duration {duration!r} s is not a finite number")
    count = math.ceil(duration * rate_hz - 1e-9)
    if count + 1 > MAX_SAMPLES:
        raise TooMuchWork(
            f"a move of {duration:.4g} s at {rate_hz:g} Hz would take {count + 1:.3g} samples, more than {MAX_SAMPLES}"
        )
    return count


def tick_times(duration: float, rate_hz: float) -> np.ndarray:
    """Control ticks 0, 1/rate, ... up to the first tick at or after ``duration``."""
    return np.arange(sample_count(duration, rate_hz) + 1) / rate_hz


def as_point(name: str, value) -> np.ndarray:
    """``value`` as a finite 3-vector (m), else PlanningError naming ``name``."""
    arr = np.asarray(value, dtype=float).ravel()
    if arr.shape != (3,):
        raise PlanningError(f"{name} must have 3 coordinates, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise PlanningError(f"{name} is not finite: {arr.tolist()}")
    return arr


def sample_line(robot: Orthoglide, start, goal, profile, rate_hz: float, t0: float = 0.0) -> Trajectory:
    """Sample ``profile`` along the line ``start -> goal`` at ``rate_hz`` (no limit checks).

    ``profile.sample`` gives the distance from ``start``; its final value ``profile.distance`` is
    reached at the last tick, exactly (the goal itself when the profile covers the whole line).
    Sample times run from 0; ``t0`` shifts them (a move that continues another one).
    """
    start, goal, length = line_of(start, goal)
    d = (goal - start) / length
    end = goal if profile.distance == length else start + profile.distance * d
    return on_line(robot, profile, rate_hz, start, d, end=end, t0=t0, goal=goal)


def on_line(robot: Orthoglide, profile, rate_hz: float, origin, d, end, *, t0: float = 0.0, goal=None) -> Trajectory:
    """``profile`` sampled at ``rate_hz`` along the unit direction ``d`` from ``origin`` (its distance
    from there), through the inverse kinematics to the actuators; the last tick holds ``end`` exactly,
    whatever the rounding of the distance; ``goal`` (default ``end``) is the line's end it records.
    The kinematics of every move on a line (``sample_line``, ``settle``), written once."""
    origin, d = np.asarray(origin, dtype=float), np.asarray(d, dtype=float)
    t = tick_times(profile.duration, rate_hz)
    s, v, a = profile.sample(t)
    pos = origin + np.outer(s, d)
    pos[-1] = end
    rho, d1, d2 = robot.path_derivatives(pos, d)
    return Trajectory(
        profile=profile,
        start=origin.copy(),
        goal=np.asarray(end if goal is None else goal, dtype=float).copy(),
        rate_hz=float(rate_hz),
        t=t + t0,
        position=pos,
        velocity=np.outer(v, d),
        acceleration=np.outer(a, d),
        joint_position=rho,
        joint_velocity=d1 * v[:, None],
        joint_acceleration=d2 * (v * v)[:, None] + d1 * a[:, None],
    )


def check_trajectory(robot: Orthoglide, limits: Limits, traj: Trajectory) -> Violation | None:
    """Why the sampled move is not allowed (workspace, strokes, singularity, actuator limits), or None."""
    violation = robot.check(traj.position)
    if violation is not None:
        return Violation(violation.kind, violation.index, f"sample at t = {traj.t[violation.index]:.4f} s: {violation}")
    for peaks, limit, name, unit in (
        (np.abs(traj.joint_velocity), limits.actuator_max_velocity, "velocity", "m/s"),
        (np.abs(traj.joint_acceleration), limits.actuator_max_acceleration, "acceleration", "m/s^2"),
    ):
        over = np.max(peaks, axis=1) > limit
        if np.any(over):
            i = int(np.argmax(over))
            j = int(np.argmax(peaks[i]))
            return Violation(
                "actuator",
                i,
                f"actuator {j} {name} {peaks[i, j]:.4g} {unit} at t = "
                f"{traj.t[i]:.4f} s exceeds actuator_max_{name} {limit:g} {unit}",
            )
    return None


def check_endpoints(robot: Orthoglide, start: np.ndarray, goal: np.ndarray) -> None:
    """PlanningError if the start or the goal is a point the robot may not be at."""
    for name, point in (("start", start), ("goal", goal)):
        violation = robot.check(point)
        if violation is not None:
            raise PlanningError(f"{name}: {violation}")


def plan_sine(
    robot: Orthoglide,
    limits: Limits,
    start,
    goal,
    natural_frequency: float,
    periods: float = 0.0,
    rate_hz: float = 1500.0,
    max_periods: int = 1000,
    damping_ratio: float = 0.0,
) -> Trajectory:
    """The paper's profile along start -> goal.

    ``periods == 0``: the smallest integer n >= 2 within the Cartesian limits and, along the sampled
    path, the actuator limits.  ``periods >= 2``: that n (integer or not), or ``PlanningError``.
    ``damping_ratio > 0`` with an integer n: the profile corrected to leave the damped mode at k at
    rest (``DampedSineProfile``, same duration).
    """
    try:
        zeta, k = checks.damping_ratio(damping_ratio), checks.natural_frequency(natural_frequency)
        periods = checks.periods(periods)
    except ValueError as exc:
        raise PlanningError(str(exc)) from None
    start, goal, length = line_of(start, goal)
    check_endpoints(robot, start, goal)

    def sampled(n):
        """The profile of n periods sampled along the line, its first limit it exceeds (or None), and
        the first violation of the sampled path (or None)."""
        profile = DampedSineProfile(length, k, n, zeta) if zeta > 0 else SineProfile(length, k, n)
        why = _over_limits(profile, limits)
        if why is not None:
            return None, why, None
        traj = sample_line(robot, start, goal, profile, rate_hz)
        return traj, None, check_trajectory(robot, limits, traj)

    if periods:
        traj, why, violation = sampled(periods)
        if why is not None:
            raise PlanningError(why)
        if violation is not None:
            raise PlanningError(f"n = {periods:g}: {violation}")
        return traj
    try:
        n = minimal_periods(
            length, k, limits.max_velocity, limits.max_acceleration, limits.max_jerk, max_periods=max_periods
        )
    except TooManyPeriods as exc:
        raise PeriodsCapped(str(exc)) from None
    except ValueError as exc:
        raise PlanningError(str(exc)) from None
    while True:
        traj, why, violation = sampled(n)
        if why is not None and n < max_periods:  # the correction moved a peak over a limit
            n += 1
            continue
        if why is None and violation is None:
            return traj
        # a workspace, stroke or singularity problem does not go away with a slower move
        if why is not None or violation.kind != "actuator" or n >= max_periods:
            raise PlanningError(why or str(violation))
        n += 1


def _over_limits(profile, limits: Limits) -> str | None:
    """The first Cartesian limit a profile's peaks exceed, said; None within them all."""
    for name, peak, limit in (
        ("velocity", profile.peak_velocity, limits.max_velocity),
        ("acceleration", profile.peak_acceleration, limits.max_acceleration),
        ("jerk", profile.peak_jerk, limits.max_jerk),
    ):
        if peak > limit:
            return f"n = {profile.periods:g} needs peak {name} {peak:.4g}, above the limit {limit:g}"
    return None


def line_of(start, goal) -> tuple[np.ndarray, np.ndarray, float]:
    """``(start, goal, length)`` of a move's line, checked (3 finite coordinates each, not zero long)."""
    start, goal = as_point("start", start), as_point("goal", goal)
    length = float(np.linalg.norm(goal - start))
    if length <= 0.0:
        raise PlanningError("zero-length move: the goal is the start")
    return start, goal, length


def duration_floor(robot: Orthoglide, limits: Limits, start, goal) -> float:
    """A duration (s) no move from ``start`` to ``goal`` within ``limits`` can beat, from each limit
    alone: along the line ``L / v``, ``2 sqrt(L / a)`` and ``(32 L / j)^(1/3)`` (bang-bang jerk), and for
    each actuator's travel ``|d rho| / v`` and ``2 sqrt(|d rho| / a)``.  Closed form, so what a request
    would cost is known before anything is allocated; ``PlanningError`` for endpoints that are not a move."""
    start, goal, length = line_of(start, goal)
    check_endpoints(robot, start, goal)
    travel = float(np.max(np.abs(robot.inverse(goal) - robot.inverse(start))))
    return max(
        length / limits.max_velocity,
        2.0 * math.sqrt(length / limits.max_acceleration),
        (32.0 * length / limits.max_jerk) ** (1.0 / 3.0),
        travel / limits.actuator_max_velocity,
        2.0 * math.sqrt(travel / limits.actuator_max_acceleration),
    )


def check_duration(duration: float, max_duration: float, what: str = "the move would take") -> None:
    """``TooMuchWork`` when ``duration`` exceeds ``max_duration`` (s)."""
    if not duration <= max_duration:
        raise TooMuchWork(f"{what} {duration:.4g} s, longer than max_duration {max_duration:g} s")


def rigid_on_line(robot, limits, start, goal, make_profile, rate_hz, t0=0.0, attempts=20) -> Trajectory:
    """Sample ``make_profile(scale)`` (scalar limits multiplied by ``scale``), lowering the scale until
    the actuator limits hold along the line."""
    scale = 1.0
    for _ in range(attempts):
        traj = sample_line(robot, start, goal, make_profile(scale), rate_hz, t0=t0)
        violation = check_trajectory(robot, limits, traj)
        if violation is None:
            return traj
        if violation.kind != "actuator":
            raise PlanningError(str(violation))
        vpeak, apeak = traj.actuator_peaks()
        ratio = min(
            limits.actuator_max_velocity / float(np.max(vpeak)),
            limits.actuator_max_acceleration / float(np.max(apeak)),
            0.97,
        )
        scale *= max(ratio, 0.5)
    raise PlanningError(f"no rigid move within the actuator limits after {attempts} attempts")


def plan_rigid(robot: Orthoglide, limits: Limits, start, goal, rate_hz: float = 1500.0) -> Trajectory:
    """Time-optimal jerk-limited move along start -> goal (ruckig), within the Cartesian limits and,
    through the path derivatives, the actuator limits; it ignores the object's flexibility."""
    start, goal, length = line_of(start, goal)
    check_endpoints(robot, start, goal)

    def make(scale):
        return RigidProfile.move(
            length, scale * limits.max_velocity, scale * limits.max_acceleration, scale * limits.max_jerk
        )

    return rigid_on_line(robot, limits, start, goal, make, rate_hz=rate_hz)


def plan_stop(robot: Orthoglide, limits: Limits, traj: Trajectory, index: int) -> Trajectory:
    """A smooth jerk-limited stop (ruckig) from the state of ``traj`` at sample ``index`` to rest,
    along the same line; its sample times continue ``traj``'s (its first sample is ``index``'s).

    If the stop cannot keep within the workspace and limits, the rest of ``traj`` itself (a
    rest-to-rest move that is already decelerating) is returned instead.
    """
    index = int(np.clip(index, 0, traj.t.size - 1))
    d = traj.goal - traj.start
    d = d / np.linalg.norm(d)
    s = float(np.dot(traj.position[index] - traj.start, d))
    v = float(np.dot(traj.velocity[index], d))
    a = float(np.dot(traj.acceleration[index], d))

    def make(scale):
        return RigidProfile.stop(
            s, v, a, scale * limits.max_velocity, scale * limits.max_acceleration, max_jerk=scale * limits.max_jerk
        )

    try:
        return rigid_on_line(robot, limits, traj.start, traj.goal, make, rate_hz=traj.rate_hz, t0=traj.t[index])
    except (PlanningError, ValueError):
        return remainder(traj, index)


SAMPLE_FIELDS = (
    "t",
    "position",
    "velocity",
    "acceleration",
    "joint_position",
    "joint_velocity",
    "joint_acceleration",
)  # the per-sample arrays of a Trajectory


def remainder(traj: Trajectory, index: int) -> Trajectory:
    """The samples of ``traj`` from ``index`` on."""
    return Trajectory(**{**traj.__dict__, **{f: getattr(traj, f)[int(index) :] for f in SAMPLE_FIELDS}})


def joined(traj: Trajectory, index: int, tail: Trajectory) -> Trajectory:
    """``traj`` up to (not including) sample ``index``, then ``tail``; it ends where ``tail`` ends."""
    parts = {f: np.concatenate([getattr(traj, f)[:index], getattr(tail, f)]) for f in SAMPLE_FIELDS}
    return Trajectory(**{**traj.__dict__, **parts, "goal": tail.position[-1].copy()})


def held_at(traj: Trajectory, index: int) -> Trajectory:
    """``traj`` up to and including sample ``index``, where it ends holding: that sample's velocity
    and acceleration are zero (a move whose stream ended there)."""
    end = min(int(index), traj.t.size - 1)
    cut = {f: getattr(traj, f)[: end + 1].copy() for f in SAMPLE_FIELDS}
    for f in ("velocity", "acceleration", "joint_velocity", "joint_acceleration"):
        cut[f][-1] = 0.0
    return dataclasses.replace(traj, goal=cut["position"][-1].copy(), **cut)


def path_samples(size: int, rate_hz: float, path_rate_hz: float) -> np.ndarray:
    """Indices of the samples a coarser path keeps: the ones nearest to a ``path_rate_hz`` grid from
    the first, and always the last (the exact end point)."""
    if path_rate_hz >= rate_hz:
        return np.arange(size)
    grid = np.round(np.arange(0.0, (size - 1) / rate_hz, 1.0 / path_rate_hz) * rate_hz).astype(np.int64)
    return np.unique(np.r_[grid[grid < size - 1], size - 1])
