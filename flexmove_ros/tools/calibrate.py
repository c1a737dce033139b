"""``flexmove calibrate``: measure the carried object's k and zeta with identification moves.

Runs against the live nodes: asks the planner for a few moves back and forth whose timing is
deliberately *not* tied to the period (the sine profile with a non-integer n excites the first mode),
records the accelerometer, fits a damped sinusoid to each free oscillation with the monitor's own
identification, and writes a planner parameter snippet only when the fits agree.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import window as post_move
from ..core.calibration import CalibrationResult, combine
from ..core.signal import NAN_ID, Identification, StreamingFilter, butter_lowpass, sample_rate
from ..core.units import AXES, NS, fmt_point, stamp_ns
from ..io.config import ROBOT_KEYS, robot_from_params
from ..io.imu_cdr import ImuWire
from ..io.move_info import MoveInfo, end_of, move_name, values_of
from .client import NodeClient


class CalibrationError(RuntimeError):
    pass


MAX_REDONE = 2  # identification moves made again because the stream did not follow the plan
DISTURBED_REST_S = 1.0  # s waited after such a move: the drive's return to where it held, and its servos' settling


def where_it_ended(record: MoveInfo | None, start, goal) -> np.ndarray:
    """Where a move from ``start`` to ``goal`` left the robot: at ``goal``, or, when its record says it
    was stopped (or ended held), ``distance_m`` along its direction."""
    if record is None or not record.stopped or not math.isfinite(record.distance_m):
        return np.asarray(goal, dtype=float)
    if record.distance_m == 0.0:
        return np.asarray(start, dtype=float)
    return np.asarray(start, dtype=float) + record.distance_m * np.asarray(record.direction, dtype=float)


def disturbed(record: MoveInfo | None) -> str | None:
    """Why a move's swing is not the plan's (its stream stalled beyond the look-ahead, or it was
    stopped: the robot held and jumped, which rings the higher modes too), from its latest
    ``planned_move`` record; None when it went as planned (or nothing says otherwise)."""
    if record is None:
        return None
    if record.stopped:
        return "the move was stopped"
    if record.stalled_s > 0:
        return f"the stream stalled {record.stalled_s * 1e3:.0f} ms beyond its look-ahead"
    return None


@dataclass(frozen=True)
class CalibrationSettings:
    """The identification moves (axis, travel, count, the sine's non-integer n), the window fitted after
    each, the nodes' names, what the fits must agree to, and how long a real object may take to settle."""

    axis: str = "x"
    travel: float = 0.2
    moves: int = 4
    periods: float = 2.5
    window_periods: float = 4.0
    out: object = None
    planner: str = "planner"
    accelerometer: str = "accelerometer"
    max_k_spread: float = 0.005
    min_r2: float = 0.9
    settle_s: float = 60.0
    quiet: bool = False


class _Calibration:
    """A calibration against the live nodes: its tap on /accel, the planner's records, one step per
    identification move, the planner's parameters put back at the end."""

    def __init__(self, settings: CalibrationSettings):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticStatus
        from sensor_msgs.msg import Imu

        from ..nodes import qos
        from ..nodes.tap import RawTap

        s = self.s = settings
        self.out = Path(s.out or time.strftime("flexmove_calibration/%Y%m%d-%H%M%S"))
        qos.deep_queues()  # its tap takes /accel at 1.5 kHz
        rclpy.init()
        self.node = rclpy.create_node("flexmove_calibrate")
        self.tap = RawTap("flexmove_calibrate_tap")
        self.samples: list = []
        self.axis = AXES[s.axis]
        self.tap.subscribe(Imu, "/accel", qos.KHZ, self._on_accel)
        self.records: dict[str, MoveInfo] = {}  # each move's planned_move record: its k, its end
        self.node.create_subscription(DiagnosticStatus, "/planned_move", self._on_record, qos.RECORDS)
        self.client = NodeClient(self.node, error=CalibrationError)
        self.fits: list[Identification] = []
        self.windows: list = []
        self.saved = None
        self.redone = 0

    def _on_accel(self, _topic, data, _info) -> None:
        ns, acc, _ = ImuWire.decode(data)
        self.samples.append((ns, acc[self.axis]))

    def _on_record(self, status) -> None:
        try:
            self.records[status.name] = MoveInfo.from_values(values_of(status))
        except ValueError:
            pass

    def say(self, text="") -> None:
        if not self.s.quiet:
            print(text, flush=True)

    def start(self) -> None:
        """The planner's parameters saved, where the robot is, and the planner set to stream sines."""
        s, client = self.s, self.client
        self.saved = client.get_params(
            s.planner, ["profile", "periods", "natural_frequency", "auto_execute", "home", "joint_names"]
        )
        self.k_guess = float(self.saved["natural_frequency"])
        self.simulated = _is_simulated(client, s.accelerometer)
        self.position = _current_position(
            self.node,
            client.spin_until,
            robot_from_params(client.get_params(s.planner, ROBOT_KEYS)),
            np.array(self.saved["home"], dtype=float),
            list(self.saved["joint_names"]),
        )
        self.direction = np.zeros(3)
        self.direction[self.axis] = 1.0
        self.origin = np.array(self.position, dtype=float)  # the line's ends: here, and travel along the axis
        self.say(
            f"flexmove calibrate: {s.moves} moves of {s.travel:g} m along {s.axis} (sine n = {s.periods:g}, not "
            f"tied to the period on purpose), starting from k = {self.k_guess:.5g} rad/s; "
            + ("simulated plant: reset between moves" if self.simulated else "waiting for the object to settle")
        )
        client.set_params(s.planner, profile="sine", auto_execute=True)

    def move(self, i: int) -> None:
        """Identification move ``i``: from rest, planned with the current guess of k, its free swing
        fitted; a valid fit's k is the next guess."""
        s, client = self.s, self.client
        if self.simulated:
            seed = client.get_params(s.accelerometer, ["sim.seed"])["sim.seed"]
            client.set_params(s.accelerometer, **{"sim.seed": int(seed)})  # any sim.* change resets the plant
        else:
            _wait_settled(self.samples, client.spin_until, s.settle_s)
        client.set_params(s.planner, periods=float(s.periods), natural_frequency=float(self.k_guess))
        # to the end of the line further from where the robot is: the other end, or after a move that
        # ended held part-way, still at least half the travel
        ends = (self.origin, self.origin + s.travel * self.direction)
        goal = max(ends, key=lambda end: float(np.linalg.norm(end - self.position)))
        start = self.position
        resp = client.plan_move(goal, f"move {i + 1} to {fmt_point(goal)} m", service="/plan_move", say=self.say)
        name = move_name(stamp_ns(resp.plan.poses[0].header.stamp))
        k_move, records = self.k_guess, self.records
        try:  # the move's own record (a stalled stream republishes it with its real end)
            client.spin_until(lambda: name in records and time.time_ns() > records[name].end_ns + 300_000_000, 60.0, "")
            k_move = records[name].natural_frequency
        except CalibrationError:
            self.say(
                f"  move {i + 1}: no planned_move record from the planner; using its path and k = {self.k_guess:.5g}"
            )
        end_ns = end_of(records.get(name), stamp_ns(resp.plan.poses[-1].header.stamp))
        self.position = where_it_ended(records.get(name), start, goal)
        why = disturbed(records.get(name))
        if why is not None:
            if self.redone >= MAX_REDONE:
                raise CalibrationError(f"move {i + 1}: {why}, in {self.redone + 1} moves: this machine is too busy")
            self.redone += 1
            self.say(f"  move {i + 1}: {why}; its swing is not the plan's, moved again")
            # the stream's last message took the drive back to where it held: its servos come to rest
            # before the next move (and, simulated, before the plant is reset, or they ring it again)
            rest = time.monotonic() + DISTURBED_REST_S
            client.spin_until(lambda: time.monotonic() > rest, DISTURBED_REST_S + 5.0, "")
            return
        fit = self._fit(i, end_ns, k_move)
        if fit.valid:
            self.k_guess = fit.natural_frequency
        self.fits.append(fit)

    def _fit(self, i: int, end_ns: int, k_move: float) -> Identification:
        """The damped sinusoid fitted to the filtered swing in the window after the move (NAN_ID if none)."""
        w_from, w_to = post_move.window_bounds(end_ns, k_move, window_periods=self.s.window_periods)
        self.client.spin_until(lambda: time.time_ns() > w_to + 1.5 * NS, 120.0, f"move {i + 1} to settle")
        allt, alla = _window(self.samples, end_ns - 3 * NS, w_to)
        fs = sample_rate(allt)
        result = None
        if math.isfinite(fs):
            filt = StreamingFilter(butter_lowpass(4, min(20.0, 0.45 * fs), fs)).process(alla)
            result = post_move.evaluate(allt, filt, w_from, w_to, fs, natural_frequency=k_move, min_r2=self.s.min_r2)
        if result is None or result.metrics is None:
            self.say(f"  move {i + 1}: " + (result.problem if result else "no accelerometer samples in the window"))
            return NAN_ID
        fit = result.metrics.identification
        sel = (allt >= w_from) & (allt <= w_to)
        self.windows.append((allt[sel] - end_ns, filt[sel], fit))
        self.say(
            f"  move {i + 1}: k = {fit.natural_frequency:.5g} rad/s, zeta = {fit.damping_ratio:.4g}, "
            f"R^2 = {fit.r2:.4f}, amplitude {fit.amplitude:.3g} m/s^2"
            if fit.valid
            else f"  move {i + 1}: no valid fit (R^2 = {fit.r2:.3f}, signal not above the noise)"
        )
        return fit

    def close(self) -> None:
        """The planner's parameters as they were; the tap and the node gone."""
        import rclpy

        if self.saved is not None:
            try:
                self.client.set_params(
                    self.s.planner,
                    profile=self.saved["profile"],
                    periods=float(self.saved["periods"]),
                    natural_frequency=float(self.saved["natural_frequency"]),
                    auto_execute=bool(self.saved["auto_execute"]),
                )
            except CalibrationError:
                pass
        self.tap.close()
        self.node.destroy_node()
        rclpy.try_shutdown()

    def finish(self) -> tuple[CalibrationResult, Path]:
        """The fits combined, plotted and, when they agree, written as a planner parameter file."""
        s, out = self.s, self.out
        result = combine(self.fits, max_k_spread=s.max_k_spread, min_r2=s.min_r2)
        out.mkdir(parents=True, exist_ok=True)
        from .plots import plot_fits

        plot_fits(out / "fits.png", self.windows)
        self.say(summary(result))
        if not result.trusted:
            raise CalibrationError(f"not writing a result: {result.reason} (fits plotted in {out / 'fits.png'})")
        path = out / "calibration.yaml"
        path.write_text(snippet(result, s.planner), encoding="utf-8")
        self.say(f"wrote {path} (use: planner --ros-args --params-file {path}) and {out / 'fits.png'}")
        return result, out


def run(**settings) -> tuple[CalibrationResult, Path]:
    """A calibration (``CalibrationSettings``) against the live nodes: its result and folder;
    CalibrationError when it cannot go on or its fits do not agree."""
    cal = _Calibration(CalibrationSettings(**settings))
    try:
        cal.start()
        i = 0
        while len(cal.fits) < cal.s.moves:  # a disturbed move is made again (MAX_REDONE at most)
            cal.move(i)
            i += 1
    finally:
        cal.close()
    return cal.finish()


def _current_position(node, spin_until, robot, home, joint_names):
    """Where the robot is (its joint_states), else where the last planned move ended (the planner's
    latched planned_trajectory), else home."""
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from ..nodes import qos

    states = []
    sub = node.create_subscription(JointState, "/joint_states", states.append, 10)
    try:
        spin_until(lambda: bool(states), 1.5, "")
    except CalibrationError:
        pass
    node.destroy_subscription(sub)
    if states:
        try:
            rho = [states[-1].position[list(states[-1].name).index(n)] for n in joint_names]
            p = robot.forward(np.array(rho, dtype=float))
            if np.all(np.isfinite(p)):
                return p
        except (ValueError, IndexError):
            pass
    got = []
    sub = node.create_subscription(JointTrajectory, "/planned_trajectory", got.append, qos.TRAJECTORY)
    try:
        spin_until(lambda: bool(got), 1.5, "")
    except CalibrationError:
        pass
    node.destroy_subscription(sub)
    if got and got[-1].points:
        p = robot.forward(np.array(list(got[-1].points[-1].positions), dtype=float))
        if np.all(np.isfinite(p)):
            return p
    return home


def _is_simulated(client, accelerometer) -> bool:
    try:
        return client.get_param(accelerometer, "source", wait=5.0) == "simulated"
    except CalibrationError:
        return False


def _window(samples, t0: int, t1: int):
    """The samples stamped in ``[t0, t1]``, from a snapshot: the tap's thread goes on appending."""
    samples = list.__getitem__(samples, slice(None))  # one atomic copy, whatever arrives meanwhile
    if not samples:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    t = np.fromiter((s[0] for s in samples), dtype=np.int64, count=len(samples))
    a = np.fromiter((s[1] for s in samples), dtype=float, count=len(samples))
    sel = (t >= t0) & (t <= t1)
    return t[sel], a[sel]


def _wait_settled(samples, spin_until, timeout: float) -> None:
    """Until the last two seconds swing no more than three times the quietest second seen."""

    def quiet():
        now = time.time_ns()
        _, a = _window(samples, now - 2 * NS, now)
        _, ref = _window(samples, now - 30 * NS, now)
        if a.size < 100 or ref.size < 100:
            return False
        floor = min(np.std(c) for c in np.array_split(ref, max(1, ref.size // 1500)))
        return np.std(a) <= 3 * floor + 1e-4

    spin_until(quiet, timeout, "the object to settle (still swinging)")


def summary(result: CalibrationResult) -> str:
    if math.isnan(result.natural_frequency):
        return f"calibration: {result.reason}"
    return (
        f"calibration: k = {result.natural_frequency:.6g} rad/s ({result.natural_frequency / (2 * math.pi):.5g} "
        f"Hz) ± {100 * result.k_spread:.3f} %, zeta = {result.damping_ratio:.4g} ± {100 * result.zeta_spread:.1f} %,"
        f" {result.valid}/{result.total} valid fits, worst R^2 {result.min_r2:.4f}"
        + ("" if result.trusted else f" — NOT TRUSTED: {result.reason}")
    )


def snippet(result: CalibrationResult, node: str = "planner") -> str:
    return (
        f"# flexmove calibrate: {result.valid} fits, k spread {100 * result.k_spread:.3f} %, "
        f"worst R^2 {result.min_r2:.4f}\n"
        f"{node}:\n  ros__parameters:\n"
        f"    natural_frequency: {result.natural_frequency:.6g}\n"
        f"    damping_ratio: {result.damping_ratio:.4g}\n"
    )
