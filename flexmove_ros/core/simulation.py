"""A virtual Orthoglide carrying a flexible object with an accelerometer on its tip.

The rig is driven as a real robot is, by actuator setpoints.  Each actuator is a position servo
(``servo.ServoAxes``) that tracks the latest setpoint it received and holds it when none arrives.
The platform's motion comes from the actuators' actual positions and velocities through the forward
kinematics.  The object's plant (one linear mode, or a beam's modes, ``RigConfig.plant``) is driven by
the platform's acceleration along the object's flexible axis, and the tip is read through the sensor
model (noise, bias, ADC quantisation).

Between two output samples ``h`` apart, the plant sees the base acceleration that varies linearly
over the interval and moves the base exactly as the servo did: the same change of velocity and the
same change of position along the flexible axis (``u0 + u1 = 2 dv/h``,
``u0/3 + u1/6 = (dp - v0 h)/h^2``).  The plant's response to an interval depends on the
acceleration's moments; the first two are exact, so the error is of order ``(k h)^2`` (about 1e-5
at 1.5 kHz for k = 6 rad/s) however sharp the servo's transients between samples.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .beam import CantileverBeam
from .elastica import MAX_SHAPES, Elastica
from .lookahead import held_setpoints, pad
from .orthoglide import Orthoglide
from .plant import BeamPlant, SingleModePlant
from .sensor import SensorModel
from .servo import ServoAxes
from .units import stamps_ns

DEFAULT_SERVO_BANDWIDTH_HZ = 50.0


def _setpoint_arrays(n: int, positions, velocities, accelerations):
    """(n, 3) positions, velocities and accelerations (None: zeros); ValueError when they differ in length."""
    pos = np.asarray(positions, dtype=float).reshape(-1, 3)
    vel = np.zeros((n, 3)) if velocities is None else np.asarray(velocities, dtype=float).reshape(-1, 3)
    acc = np.zeros((n, 3)) if accelerations is None else np.asarray(accelerations, dtype=float).reshape(-1, 3)
    if not (pos.shape[0] == vel.shape[0] == acc.shape[0] == n):
        raise ValueError("setpoint times, positions, velocities and accelerations differ in length")
    return pos, vel, acc


@dataclass(frozen=True)
class RigConfig:
    natural_frequency: float  # rad/s, the object's true k
    damping_ratio: float = 0.005
    direction: tuple = (1.0, 0.0, 0.0)  # the object's flexible axis (unit vector)
    noise_std: float = 0.0  # m/s^2, white
    bias: float = 0.0  # m/s^2
    quantize: bool = False  # through the ADC model
    seed: int = 0
    servo_bandwidth_hz: float = DEFAULT_SERVO_BANDWIDTH_HZ  # -3 dB of each actuator's position loop
    feed_forward: bool = False  # the setpoints' velocities and accelerations feed the loops too
    # the beam on the rig: None, the single linear mode of natural_frequency with a tip participation of
    # 1; otherwise its first ``modes`` bending modes (natural_frequency is then the beam's own), the first
    # three of them at large deflection (``elastica.Elastica``) when ``large_deflection``
    beam: CantileverBeam | None = None
    modes: int = 3
    large_deflection: bool = True

    def plant(self):
        """The plant this configuration describes."""
        if self.beam is None:
            return SingleModePlant(self.natural_frequency, self.damping_ratio)
        modes = self.beam.modes(self.modes)
        large = Elastica(self.beam, min(self.modes, MAX_SHAPES), self.damping_ratio) if self.large_deflection else None
        return BeamPlant(modes, self.damping_ratio, large)

    def describe(self) -> str:
        """One line of what the rig carries."""
        if self.beam is None:
            return f"k = {self.natural_frequency:.5g} rad/s, zeta = {self.damping_ratio:g}, one linear mode"
        freqs = ", ".join(f"{m.frequency:.4g}" for m in self.beam.modes(self.modes))
        return (
            f"k = {self.natural_frequency:.5g} rad/s, zeta = {self.damping_ratio:g}, the beam's {self.modes} "
            f"mode{'s' if self.modes > 1 else ''} ({freqs} rad/s)"
            + (f", the first {min(self.modes, MAX_SHAPES)} at large deflection" if self.large_deflection else "")
        )


def platform_motion(robot: Orthoglide, rho, rho_dot, rho_ddot):
    """Platform position, velocity and acceleration (N x 3) from actuator ones.

    ``p = forward(rho)``, ``p' = J^-1 rho'``, ``p'' = J^-1 (rho'' - p'^T H p')``, where the last term is
    the curvature of the legs, ``d^2 rho / ds^2`` along the direction ``p'`` (``path_derivatives``).
    """
    p, pd = platform_velocity(robot, rho, rho_dot)
    jac = robot.jacobian(p)
    _, _, curvature = robot.path_derivatives(p, pd)
    pdd = np.linalg.solve(jac, (np.asarray(rho_ddot, dtype=float) - curvature)[..., None])[..., 0]
    return p, pd, pdd


def platform_velocity(robot: Orthoglide, rho, rho_dot):
    """Platform position and velocity (N x 3) from actuator ones: ``forward(rho)``, ``J^-1 rho'``."""
    p = robot.forward(np.asarray(rho, dtype=float))
    pd = np.linalg.solve(robot.jacobian(p), np.asarray(rho_dot, dtype=float)[..., None])[..., 0]
    return p, pd


def _prepared(config: RigConfig) -> tuple:
    """``(unit direction, plant at rest)`` of a rig configuration; ValueError when it is not one."""
    d = np.asarray(config.direction, dtype=float)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
        raise ValueError(f"direction must be a non-zero 3-vector, got {config.direction!r}")
    if not (math.isfinite(config.noise_std) and config.noise_std >= 0):
        raise ValueError(f"noise_std must be >= 0, got {config.noise_std!r}")
    return d / np.linalg.norm(d), config.plant()


class VirtualRig:
    """Send it setpoints (``command``), ask it for samples on any time grid (``samples``).

    Setpoints take effect at the times given with them (for a robot on the network: when they
    arrive).  A batch of setpoints replaces every queued setpoint at or after its first time, as a
    new trajectory replaces the rest of the old one in a trajectory controller.  A setpoint whose
    time has already been simulated takes effect at once and is counted in ``late``.
    """

    def __init__(self, robot: Orthoglide, config: RigConfig, sensor: SensorModel | None = None, home=None):
        """``home``: the platform position (m) the actuators hold at start-up; None: the drive is
        engaged by its first setpoint, at rest where it points."""
        self.robot = robot
        self._queue: deque = deque()  # (t_ns, r, v, a), increasing t
        self._last_ns: int | None = None
        self._last_pb: float | None = None  # base position along the flexible axis at the last sample
        self._last_vb = 0.0  # and its velocity: the platform's motion goes on through a reconfigure
        self.received = 0  # setpoints accepted
        self.rejected = 0  # setpoints refused (not finite, or outside the robot's reach)
        self.late = 0  # setpoints that arrived after their time had been simulated
        self._move_starts: deque = deque(maxlen=16)  # the starts of the planned moves added (add_move)
        self.servo: ServoAxes | None = None
        self._ahead: tuple | None = None  # (servo copy, its time ns) for actuators_at
        self._changes: list = []  # (t_ns, what _install takes) of reconfigure_at not yet simulated, in time order
        self.reconfigure(config, sensor)
        if home is not None:
            rho = robot.inverse(np.asarray(home, dtype=float))
            if not np.all(np.isfinite(rho)):
                raise ValueError(f"home {list(home)} is out of the robot's reach")
            self.servo.reset(rho)

    def reconfigure(self, config: RigConfig, sensor: SensorModel | None = None) -> None:
        """A new object (or sensor, or servo tuning) on the rig, at rest; the actuators stay where they are."""
        self._install(config, sensor, *_prepared(config))

    def reconfigure_at(self, t_ns: int, config: RigConfig, sensor: SensorModel | None = None) -> None:
        """``reconfigure`` at the time ``t_ns``: the samples up to it are simulated with what the rig
        carries now, the rest with the new object (at once if ``t_ns`` has been simulated already).
        Checked now: a configuration ``reconfigure`` refuses raises ValueError here."""
        change = (config, sensor, *_prepared(config))
        if int(t_ns) <= self.simulated_until():
            self._install(*change)
            return
        self._changes.append((int(t_ns), change))
        self._changes.sort(key=lambda c: c[0])

    def _install(self, config: RigConfig, sensor, direction, plant) -> None:
        servo = ServoAxes(config.servo_bandwidth_hz, config.feed_forward)
        old = self.servo
        if old is not None and old.engaged:
            servo.reset(old.position)
            servo.command(old.setpoint)
        self.config, self.plant, self.direction, self.servo = config, plant, direction, servo
        self._ahead = None
        self.sensor = sensor or SensorModel()
        self._rng = np.random.default_rng(config.seed)

    def command(self, t_ns, positions, velocities=None, accelerations=None) -> int:
        """Setpoints (N x 3 actuator positions, optionally velocities and accelerations) taking effect
        at the increasing times ``t_ns``; returns how many were accepted."""
        t_ns = np.asarray(t_ns, dtype=np.int64).reshape(-1)
        n = t_ns.size
        pos, vel, acc = _setpoint_arrays(n, positions, velocities, accelerations)
        if n == 0:
            return 0
        ok = self._reachable(pos, vel, acc)
        self.rejected += int(n - np.count_nonzero(ok))
        if not np.all(ok):
            t_ns, pos, vel, acc = t_ns[ok], pos[ok], vel[ok], acc[ok]
        if t_ns.size == 0:
            return 0
        self.late += int(np.count_nonzero(t_ns <= self.simulated_until()))
        self._enqueue(t_ns, pos, vel, acc)
        self.received += t_ns.size
        return t_ns.size

    def follow(self, arrived_ns, messages) -> int:
        """Trajectory messages of the stream, in the order they arrived (``arrived_ns``), each
        ``(stamp_ns, offsets_ns (n,), positions (n, 3), velocities, accelerations)`` (None: zeros):
        ``follow_batch`` of them padded (``lookahead.pad``)."""
        return self.follow_batch(arrived_ns, *pad(list(messages)))

    def follow_batch(self, arrived_ns, stamps_ns, offsets_ns, counts, positions, velocities, accelerations) -> int:
        """A padded batch of K stream messages in the order they arrived (``lookahead``): the drive
        follows each from its arrival through its look-ahead points until the next
        (``lookahead.held_setpoints``).  A message with no point, or any point not finite or out of
        reach, is refused whole; returns how many were accepted (``received`` and ``late`` count
        messages)."""
        arrived = np.asarray(arrived_ns, dtype=np.int64).reshape(-1)
        k_total = arrived.size
        if k_total == 0:
            return 0
        counts = np.asarray(counts).reshape(-1)
        pos, vel, acc = (
            np.asarray(a, dtype=float).reshape(k_total, -1, 3) for a in (positions, velocities, accelerations)
        )
        valid = np.arange(pos.shape[1])[None, :] < counts[:, None]
        ok_points = self._reachable(pos[valid], vel[valid], acc[valid])
        bad = np.zeros((k_total, pos.shape[1]), dtype=bool)
        bad[valid] = ~ok_points
        ok = (counts > 0) & ~bad.any(axis=1)
        self.rejected += int(k_total - np.count_nonzero(ok))
        if not np.any(ok):
            return 0
        if not np.all(ok):
            arrived, counts, pos, vel, acc = arrived[ok], counts[ok], pos[ok], vel[ok], acc[ok]
            stamps_ns, offsets_ns = np.asarray(stamps_ns)[ok], np.asarray(offsets_ns)[ok]
        self.late += int(np.count_nonzero(arrived <= self.simulated_until()))
        t_ns, p, v, a = held_setpoints(arrived, stamps_ns, offsets_ns, counts, pos, velocities=vel, accelerations=acc)
        self._enqueue(t_ns, p, v, a)
        self.received += int(arrived.size)
        return int(arrived.size)

    def _reachable(self, pos, vel, acc) -> np.ndarray:
        """Per setpoint: finite, and a position the robot can be at."""
        with np.errstate(invalid="ignore"):
            ok = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(vel), axis=1) & np.all(np.isfinite(acc), axis=1)
            ok &= np.all(np.isfinite(self.robot.forward(np.where(ok[:, None], pos, 0.0))), axis=1)
        return ok

    def _enqueue(self, t_ns, pos, vel, acc) -> None:
        """Queue accepted setpoints, replacing every queued one at or after the first's time."""
        first = int(t_ns[0])
        if self._ahead is not None and first <= self._ahead[1]:
            self._ahead = None  # it looked ahead through setpoints this batch replaces
        while self._queue and self._queue[-1][0] >= first:
            self._queue.pop()
        now = self.simulated_until()
        t_list = np.maximum(t_ns, now + 1).tolist()
        for t, r, v, a in zip(t_list, pos.tolist(), vel.tolist(), acc.tolist()):
            self._queue.append((t, r, v, a))

    def add_move(self, start_ns: int, t, rho, rho_dot, rho_ddot) -> int:
        """A whole planned move as setpoints at ``start_ns + t`` (t in s); returns how many were
        queued.  What has been simulated already happened without it: a new move's setpoints whose
        time had passed count in ``late``.  A move republished with the same start (after a stop)
        replaces what is left of it, and is not counted again."""
        t_ns = stamps_ns(start_ns, t)
        ahead = t_ns > self.simulated_until()
        if int(start_ns) not in self._move_starts:
            self._move_starts.append(int(start_ns))
            self.late += int(np.count_nonzero(~ahead))
        if not np.any(ahead):
            return 0
        return self.command(
            t_ns[ahead], np.asarray(rho)[ahead], np.asarray(rho_dot)[ahead], np.asarray(rho_ddot)[ahead]
        )

    @property
    def actual_positions(self) -> np.ndarray | None:
        """The actuators' actual positions (m), None before the first setpoint."""
        return self.servo.position.copy() if self.servo.engaged else None

    def actuators_at(self, t_ns: int):
        """The actuators' positions and velocities (m, m/s) at ``t_ns``, from the setpoints queued so
        far, without moving the simulation on (what a drive reports now, while the simulation runs
        behind the clock); None before the drive is engaged.  Incremental: a copy of the servo is
        kept ahead and moved on through the setpoints queued since, unless a batch replaced some it
        had used or the simulation has passed it."""
        t_ns = int(t_ns)
        now = self.simulated_until()
        ahead = self._ahead
        if ahead is None or ahead[1] < now or ahead[1] > t_ns:
            if self._last_ns is None and not self.servo.engaged and not self._queue:
                return None
            ahead = (self.servo.copy(), self._last_ns)
        servo, at = ahead
        new = []
        for entry in reversed(self._queue):
            if at is not None and entry[0] <= at:
                break
            new.append(entry)
        for t, r, v, a in reversed(new):
            if t > t_ns:
                break
            if at is not None:  # (before any sample the drive holds still: time starts at its first setpoint)
                servo.advance(t - at)
            servo.command(r, v, a)
            at = t
        if not servo.engaged:
            return None
        if at is not None:
            servo.advance(t_ns - at)
        self._ahead = (servo, t_ns)
        return servo.position, servo.velocity

    def simulated_until(self) -> int:
        """Time (ns) of the last sample produced; commands before it come too late to count."""
        return self._last_ns if self._last_ns is not None else -(2**62)

    def _actuators(self, t_ns: np.ndarray):
        """Servo positions and velocities (N x 3) at the sample times, applying queued setpoints on
        the way; rows before the drive is engaged are NaN."""
        servo, queue = self.servo, self._queue
        nan3 = [math.nan] * 3
        rho, rho_dot = [], []
        now = self._last_ns
        for tg in t_ns.tolist():
            while queue and queue[0][0] <= tg:
                t, r, v, a = queue.popleft()
                if now is not None:
                    servo.advance(t - now)
                servo.command(r, v, a)
                now = t
            if now is not None:
                servo.advance(tg - now)
            now = tg
            if servo.engaged:
                p, v = servo.state()
                rho.append(p)
                rho_dot.append(v)
            else:
                rho.append(nan3)
                rho_dot.append(nan3)
        return np.array(rho, dtype=float).reshape(-1, 3), np.array(rho_dot, dtype=float).reshape(-1, 3)

    def samples(self, t_ns):
        """Tip accelerometer readings at the increasing times ``t_ns`` (int ns), continuing from the
        previous call, each ``reconfigure_at`` taking effect after the samples up to its time.  Returns
        ``(accel m/s^2 as the sensor reports it, volts, true tip accel)``."""
        t_ns = np.asarray(t_ns, dtype=np.int64)
        parts = []
        while self._changes and t_ns.size and self._changes[0][0] <= t_ns[-1]:
            at, change = self._changes.pop(0)
            if t_ns[0] <= at:
                parts.append(self._samples(t_ns[t_ns <= at]))
            self._install(*change)
            t_ns = t_ns[t_ns > at]
        if not parts:
            return self._samples(t_ns)
        if t_ns.size:
            parts.append(self._samples(t_ns))
        return tuple(np.concatenate(columns) for columns in zip(*parts))

    def _samples(self, t_ns):
        rho, rho_dot = self._actuators(t_ns)
        engaged = np.all(np.isfinite(rho), axis=1)
        # base position and velocity along the flexible axis (NaN position: the drive not engaged yet)
        pb = np.full(t_ns.size, np.nan if self._last_pb is None else self._last_pb)
        vb = np.zeros(t_ns.size)
        if np.any(engaged):
            p, pd = platform_velocity(self.robot, rho[engaged], rho_dot[engaged])
            pb[engaged], vb[engaged] = p @ self.direction, pd @ self.direction
            if self._last_pb is None:  # engaged now: at rest there
                self._last_pb = float(pb[engaged][0])
            pb[~engaged] = self._last_pb
        true = np.empty(t_ns.size)
        prev_ns, prev_pb, prev_vb = self._last_ns, self._last_pb, self._last_vb
        for i in range(t_ns.size):
            if prev_ns is not None and prev_pb is not None and not math.isnan(pb[i]):
                h = (int(t_ns[i]) - prev_ns) * 1e-9
                if h > 0:
                    dv = (vb[i] - prev_vb) / h
                    dp = (pb[i] - prev_pb - prev_vb * h) / (h * h)
                    self.plant.step(6.0 * dp - 2.0 * dv, 4.0 * dv - 6.0 * dp, h)
            true[i] = self.plant.tip_acceleration()
            prev_ns, prev_vb = int(t_ns[i]), float(vb[i])
            prev_pb = None if math.isnan(pb[i]) else float(pb[i])
        self._last_ns, self._last_pb, self._last_vb = prev_ns, prev_pb, prev_vb
        cfg = self.config
        measured = true + cfg.bias
        if cfg.noise_std > 0:
            measured = measured + self._rng.normal(0.0, cfg.noise_std, t_ns.size)
        volts = self.sensor.to_volts(measured)
        if cfg.quantize:
            volts = self.sensor.quantize(volts)
            measured = self.sensor.to_accel(volts)
        return measured, volts, true

    def reset(self) -> None:
        """The object at rest again (a new experiment); the actuators stay where they are."""
        self.plant.reset()
