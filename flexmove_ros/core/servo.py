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
        # state (rho, rho'), input c = w^2 r + 2 w v_ff + a_ff entering rho''
        self.a = np.array([[0.0, 1.0], [-w * w, -2.0 * w]])
        self._s = np.zeros((2, self.n))  # rows: position, velocity
        self._c = np.zeros(self.n)
        self.setpoint = np.zeros(self.n)
        self.engaged = False  # False until the first setpoint: the drive holds where it is

    def reset(self, position) -> None:
        """At rest at ``position``, holding it."""
        p = np.asarray(position, dtype=float).reshape(self.n)
        self._s = np.vstack([p, np.zeros(self.n)])
        self.setpoint = p.copy()
        self._c = self.w * self.w * p
        self.engaged = True

    def command(self, position, velocity=None, acceleration=None) -> None:
        """Hold this setpoint from now on (the first one engages the drive, at rest, where it points)."""
        r = np.asarray(position, dtype=float).reshape(self.n)
        if not self.engaged:
            self.reset(r)
        w = self.w
        c = w * w * r
        if self.feed_forward:
            if velocity is not None:
                c = c + 2.0 * w * np.asarray(velocity, dtype=float).reshape(self.n)
            if acceleration is not None:
                c = c + np.asarray(acceleration, dtype=float).reshape(self.n)
        self.setpoint, self._c = r, c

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
        """Move on by ``h_ns`` nanoseconds with the held setpoint (exact)."""
        if h_ns <= 0 or not self.engaged:
            return
        h = h_ns * 1e-9
        w = self.w
        wh = w * h
        e = math.exp(-wh)
        p, v, c = self._s[0], self._s[1], self._c
        g0 = (1.0 - e * (1.0 + wh)) / (w * w)
        self._s = np.array([e * (1.0 + wh) * p + e * h * v + g0 * c,
                            -w * w * h * e * p + e * (1.0 - wh) * v + h * e * c])

    @property
    def position(self) -> np.ndarray:
        return self._s[0]

    @property
    def velocity(self) -> np.ndarray:
        return self._s[1]

    @property
    def acceleration(self) -> np.ndarray:
        w = self.w
        return self._c - w * w * self.position - 2.0 * w * self.velocity
