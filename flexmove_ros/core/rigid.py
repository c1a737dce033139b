"""Rest-to-rest motion of a rigid body: ruckig's time-optimal jerk-limited move (and stop), and that
move convolved with an input shaper's impulses.  Both expose ``distance``, ``duration`` and
``sample(t) -> (s, v, a)`` like the profiles of ``core.profiles``."""

from __future__ import annotations

import numpy as np

from .checks import positive


class RigidProfile:
    """Time-optimal jerk-limited motion (ruckig) that ignores the object's flexibility.

    ``RigidProfile.move(distance, vmax, amax, jmax)`` goes rest to rest over ``distance``;
    ``RigidProfile.stop(s, v, a, vmax, amax, jmax)`` brings the state ``(s, v, a)`` to rest as soon as
    the limits allow.  ``sample(t)`` holds the end state outside ``[0, duration]``; ``distance`` is
    the final ``s``.
    """

    def __init__(self, start_state, target, max_velocity, max_acceleration, max_jerk, stop=False):
        from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory

        inp = InputParameter(1)
        if stop:
            inp.control_interface = ControlInterface.Velocity
        s0, v0, a0 = (float(x) for x in start_state)
        inp.current_position, inp.current_velocity, inp.current_acceleration = [s0], [v0], [a0]
        inp.target_position = [float(target)]
        inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
        inp.max_velocity = [positive("max_velocity", max_velocity, "m/s")]
        inp.max_acceleration = [positive("max_acceleration", max_acceleration, "m/s^2")]
        inp.max_jerk = [positive("max_jerk", max_jerk, "m/s^3")]
        self._traj = Trajectory(1)
        result = Ruckig(1).calculate(inp, self._traj)
        if result not in (Result.Working, Result.Finished):
            raise ValueError(f"ruckig could not compute the move: {result}")
        self.duration = float(self._traj.duration)
        self.max_velocity, self.max_acceleration, self.max_jerk = (
            inp.max_velocity[0],
            inp.max_acceleration[0],
            inp.max_jerk[0],
        )
        end = self._traj.at_time(self.duration)
        self.distance = float(target) if not stop else float(end[0][0])

    @classmethod
    def move(cls, distance, max_velocity, max_acceleration, max_jerk) -> RigidProfile:
        return cls((0.0, 0.0, 0.0), positive("distance", distance, "m"), max_velocity, max_acceleration, max_jerk)

    @classmethod
    def stop(cls, s, v, a, max_velocity, max_acceleration, max_jerk) -> RigidProfile:
        return cls((s, v, a), s, max(max_velocity, abs(v)), max(max_acceleration, abs(a)), max_jerk, stop=True)

    def sample(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((3, t.size))
        at = self._traj.at_time
        for i, ti in enumerate(np.clip(t, 0.0, self.duration)):
            p, v, a = at(float(ti))
            out[0, i], out[1, i], out[2, i] = p[0], v[0], a[0]
        end = t >= self.duration
        out[0, end] = self.distance
        out[1:, end] = 0.0
        return out[0], out[1], out[2]


class ShapedProfile:
    """A scalar move convolved with an input shaper's impulses ``(A, T)``: ``s(t) = sum A_i
    s0(t - T_i)``.  With ``A_i >= 0`` summing to 1, the shaped velocity, acceleration and jerk stay
    within the base move's limits; the move lasts the shaper's duration longer."""

    def __init__(self, base, amplitudes, times, name: str = "shaped"):
        self.base = base
        self.amplitudes = np.asarray(amplitudes, dtype=float)
        self.times = np.asarray(times, dtype=float)
        if np.any(self.amplitudes < 0) or not np.isclose(self.amplitudes.sum(), 1.0):
            raise ValueError("shaper amplitudes must be >= 0 and sum to 1")
        self.name = name
        self.distance = float(base.distance)
        self.duration = float(base.duration + self.times[-1])

    def sample(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = np.zeros(t.size)
        v = np.zeros(t.size)
        a = np.zeros(t.size)
        for amp, delay in zip(self.amplitudes, self.times):
            si, vi, ai = self.base.sample(t - delay)
            si = np.where(t - delay < 0, 0.0, si)
            s += amp * si
            v += amp * np.where(t - delay < 0, 0.0, vi)
            a += amp * np.where(t - delay < 0, 0.0, ai)
        after = t >= self.duration
        s[after] = self.distance
        v[after] = 0.0
        a[after] = 0.0
        return s, v, a
