"""A virtual Orthoglide carrying a flexible object with an accelerometer on its tip.

The rig follows commanded actuator trajectories exactly, maps them to platform motion by the forward
kinematics, drives the single-mode plant with the platform's acceleration along the object's
flexible axis, and reads the tip through the sensor model (noise, bias, ADC quantisation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .orthoglide import Orthoglide
from .plant import SingleModePlant
from .sensor import SensorModel

NS = 1_000_000_000


@dataclass(frozen=True)
class RigConfig:
    natural_frequency: float  # rad/s, the object's true k
    damping_ratio: float = 0.005
    direction: tuple = (1.0, 0.0, 0.0)  # the object's flexible axis (unit vector)
    noise_std: float = 0.0  # m/s^2, white
    bias: float = 0.0  # m/s^2
    quantize: bool = False  # through the ADC model
    seed: int = 0


def platform_motion(robot: Orthoglide, rho, rho_dot, rho_ddot):
    """Platform position, velocity and acceleration (N x 3) from actuator ones.

    ``p = forward(rho)``, ``p' = J^-1 rho'``, ``p'' = J^-1 (rho'' - p'^T H p')``, where the last term is
    the curvature of the legs, ``d^2 rho / ds^2`` along the direction ``p'`` (``path_derivatives``).
    """
    p = robot.forward(rho)
    jac = robot.jacobian(p)
    pd = np.linalg.solve(jac, np.asarray(rho_dot, dtype=float)[..., None])[..., 0]
    _, _, curvature = robot.path_derivatives(p, pd)
    pdd = np.linalg.solve(jac, (np.asarray(rho_ddot, dtype=float) - curvature)[..., None])[..., 0]
    return p, pd, pdd


class VirtualRig:
    """Feed it moves (``add_move``), ask it for samples on any time grid (``samples``)."""

    def __init__(self, robot: Orthoglide, config: RigConfig, sensor: SensorModel | None = None):
        self.robot = robot
        self._moves: list[tuple[int, np.ndarray, np.ndarray]] = []  # (start_ns, t_ns, platform accel N x 3)
        self._last_ns: int | None = None
        self.reconfigure(config, sensor)

    def reconfigure(self, config: RigConfig, sensor: SensorModel | None = None) -> None:
        """A new object (or sensor) on the rig, at rest; the commanded moves are kept."""
        d = np.asarray(config.direction, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
            raise ValueError(f"direction must be a non-zero 3-vector, got {config.direction!r}")
        if not (math.isfinite(config.noise_std) and config.noise_std >= 0):
            raise ValueError(f"noise_std must be >= 0, got {config.noise_std!r}")
        plant = SingleModePlant(config.natural_frequency, config.damping_ratio)
        self.config, self.plant, self.direction = config, plant, d / np.linalg.norm(d)
        self.sensor = sensor or SensorModel()
        self._rng = np.random.default_rng(config.seed)
        self._last_u = 0.0

    def add_move(self, start_ns: int, t, rho, rho_dot, rho_ddot) -> None:
        """A commanded move: sample times ``t`` (s, from ``start_ns``) and actuator states (N x 3).
        A move with the start stamp of a known one replaces it (a stopped move is republished)."""
        _, _, pdd = platform_motion(self.robot, np.asarray(rho, dtype=float), rho_dot, rho_ddot)
        t_ns = int(start_ns) + np.round(np.asarray(t, dtype=float) * NS).astype(np.int64)
        self._moves = [m for m in self._moves if m[0] != int(start_ns)]
        self._moves.append((int(start_ns), t_ns, pdd))
        self._moves.sort(key=lambda m: m[0])

    def base_acceleration(self, t_ns) -> np.ndarray:
        """Base acceleration along the flexible axis at ``t_ns`` (piecewise linear in each move, 0 at rest)."""
        t_ns = np.asarray(t_ns, dtype=np.int64)
        u = np.zeros(t_ns.shape)
        for _, mt, pdd in self._moves:
            inside = (t_ns >= mt[0]) & (t_ns <= mt[-1])
            if np.any(inside):
                u[inside] = np.interp((t_ns[inside] - mt[0]).astype(float), (mt - mt[0]).astype(float),
                                      pdd @ self.direction)
        return u

    def simulated_until(self) -> int:
        """Time (ns) of the last sample produced; commands before it come too late to count."""
        return self._last_ns if self._last_ns is not None else -(2**62)

    def forget_before(self, t_ns: int) -> None:
        self._moves = [m for m in self._moves if m[1][-1] >= t_ns]

    def samples(self, t_ns):
        """Tip accelerometer readings at the increasing times ``t_ns`` (int ns), continuing from the
        previous call.  Returns ``(accel m/s^2 as the sensor reports it, volts, true tip accel)``."""
        t_ns = np.asarray(t_ns, dtype=np.int64)
        u = self.base_acceleration(t_ns)
        true = np.empty(t_ns.size)
        prev_ns, prev_u = self._last_ns, self._last_u
        for i in range(t_ns.size):
            if prev_ns is not None:
                h = (int(t_ns[i]) - prev_ns) * 1e-9
                if h > 0:
                    self.plant.step(prev_u, u[i], h)
            true[i] = self.plant.tip_acceleration()
            prev_ns, prev_u = int(t_ns[i]), float(u[i])
        self._last_ns, self._last_u = prev_ns, prev_u
        cfg = self.config
        measured = true + cfg.bias
        if cfg.noise_std > 0:
            measured = measured + self._rng.normal(0.0, cfg.noise_std, t_ns.size)
        volts = self.sensor.to_volts(measured)
        if cfg.quantize:
            volts = self.sensor.quantize(volts)
            measured = self.sensor.to_accel(volts)
        if t_ns.size:
            self.forget_before(int(t_ns[-1]))
        return measured, volts, true

    def reset(self) -> None:
        """The object at rest again (a new experiment); commanded moves are kept."""
        self.plant.reset()
