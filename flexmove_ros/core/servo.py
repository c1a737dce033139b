"""Position-controlled actuators: a critically damped tracking loop per axis.

A position-controlled drive obeys the position setpoint it last received and holds it until the next
one (zero-order hold).  Each axis is modelled as the linear, critically damped second-order loop

    rho'' = w^2 (r - rho) + 2 w (v_ff - rho') + a_ff

with ``r`` the held position setpoint and, when feed-forward is on, ``v_ff`` and ``a_ff`` the held
velocity and acceleration of the same setpoint (otherwise both 0, so the loop sees positions only).
Without feed-forward the loop is ``w^2 / (s + w)^2``; its -3 dB frequency is
``w sqrt(sqrt(2) - 1) / (2 pi)``, which is what ``bandwidth_hz`` names.  Being linear and
time-invariant, the loop keeps a spectral zero of the commanded motion: a move that leaves an object
at rest when followed perfectly still does when followed through the servo.

Between two setpoints the inputs are constant, so every step is exact: the critically damped loop's
matrix exponential has a closed form (``transition``), for any step length.
"""

from __future__ import annotations

import math

import numpy as np

# -3 dB frequency of w^2/(s+w)^2 as a fraction of w
_BANDWIDTH_PER_W = math.sqrt(math.sqrt(2.0) - 1.0)


def loop_frequency(bandwidth_hz: float) -> float:
    """The loop's ``w`` (rad/s) for a -3 dB bandwidth in Hz."""
    f = float(bandwidth_hz)
    if not (math.isfinite(f) and f > 0):
        raise ValueError(f"servo bandwidth must be > 0 Hz, got {bandwidth_hz!r}")
    return 2.0 * math.pi * f / _BANDWIDTH_PER_W


class ServoAxes:
    """``n`` identical position servos, each a critically damped loop of the given bandwidth.

    ``position``/``velocity`` are the actuators' actual states; ``command`` sets the held setpoint;
    ``advance(h)`` moves time on by ``h`` s exactly; ``acceleration`` is the loop's current output.
    """

    def __init__(self, bandwidth_hz: float, feed_forward: bool = False, n: int = 3):
        self.bandwidth_hz = float(bandwidth_hz)
        self.w = loop_frequency(bandwidth_hz)
        self.feed_forward = bool(feed_forward)
        self.n = int(n)
        w = self.w
        # state (rho, rho'), input c = w^2 r + 2 w v_ff + a_ff entering rho''.  The state is kept in
        # plain floats: the rig steps it thousands of times a second, a few axes at a time, where
        # numpy's per-call cost is most of the work
        self.a = np.array([[0.0, 1.0], [-w * w, -2.0 * w]])
        self._p = [0.0] * self.n
        self._v = [0.0] * self.n
        self._c = [0.0] * self.n
        self._r = [0.0] * self.n
        self.engaged = False  # False until the first setpoint: the drive holds where it is

    def copy(self) -> ServoAxes:
        """An independent servo in the same state (to look ahead without moving this one)."""
        other = ServoAxes(self.bandwidth_hz, self.feed_forward, self.n)
        other._p, other._v, other._c, other._r = list(self._p), list(self._v), list(self._c), list(self._r)
        other.engaged = self.engaged
        return other

    def reset(self, position) -> None:
        """At rest at ``position``, holding it."""
        p = [float(x) for x in np.asarray(position, dtype=float).reshape(self.n)]
        self._p, self._v, self._r = p, [0.0] * self.n, list(p)
        w2 = self.w * self.w
        self._c = [w2 * x for x in p]
        self.engaged = True

    def command(self, position, velocity=None, acceleration=None) -> None:
        """Hold this setpoint from now on (the first one engages the drive, at rest, where it points)."""
        r = [float(x) for x in position]
        if len(r) != self.n:
            raise ValueError(f"a setpoint of {self.n} positions, got {len(r)}")
        if not self.engaged:
            self.reset(r)
        w = self.w
        w2 = w * w
        c = [w2 * x for x in r]
        if self.feed_forward:
            if velocity is not None:
                c = [ci + 2.0 * w * float(vi) for ci, vi in zip(c, velocity)]
            if acceleration is not None:
                c = [ci + float(ai) for ci, ai in zip(c, acceleration)]
        self._r, self._c = r, c

    @property
    def setpoint(self) -> np.ndarray:
        return np.array(self._r)

    def transition(self, h: float):
        """``(phi, gamma)`` of one step of ``h`` s: state' = phi state + gamma c, in closed form.

        For the critically damped loop ``e^(A h) = e^(-w h) [[1 + w h, h], [-w^2 h, 1 - w h]]`` and the
        constant input enters through ``gamma = [(1 - e^(-w h)(1 + w h)) / w^2, h e^(-w h)]``.
        """
        w = self.w
        wh = w * h
        e = math.exp(-wh)
        phi = np.array([[e * (1.0 + wh), e * h], [-w * w * h * e, e * (1.0 - wh)]])
        gamma = np.array([(1.0 - e * (1.0 + wh)) / (w * w), h * e])
        return phi, gamma

    def advance(self, h_ns: int) -> None:
        """Move on by ``h_ns`` nanoseconds with the held setpoint (exact, ``transition`` written out)."""
        if h_ns <= 0 or not self.engaged:
            return
        h = h_ns * 1e-9
        w = self.w
        wh = w * h
        e = math.exp(-wh)
        a00, a01, a10, a11 = e * (1.0 + wh), e * h, -w * w * h * e, e * (1.0 - wh)
        g0, g1 = (1.0 - e * (1.0 + wh)) / (w * w), h * e
        p, v, c = self._p, self._v, self._c
        self._p = [a00 * pi + a01 * vi + g0 * ci for pi, vi, ci in zip(p, v, c)]
        self._v = [a10 * pi + a11 * vi + g1 * ci for pi, vi, ci in zip(p, v, c)]

    @property
    def position(self) -> np.ndarray:
        return np.array(self._p)

    @property
    def velocity(self) -> np.ndarray:
        return np.array(self._v)

    @property
    def acceleration(self) -> np.ndarray:
        w = self.w
        return np.array([c - w * w * p - 2.0 * w * v for p, v, c in zip(self._p, self._v, self._c)])

    def state(self) -> tuple[list, list]:
        """Positions and velocities as plain lists (no copy into numpy)."""
        return self._p, self._v
