"""``flexmove calibrate``: measure the carried object's k and zeta with identification moves.

Runs against the live nodes: asks the planner for a few moves back and forth whose timing is
deliberately *not* tied to the period (the sine profile with a non-integer n excites the first mode),
records the accelerometer, fits a damped sinusoid to each free oscillation with the monitor's own
identification, and writes a planner parameter snippet only when the fits agree.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..core import window as post_move
from ..core.calibration import CalibrationResult, combine
from ..core.signal import NAN_ID, Identification, StreamingFilter, butter_lowpass, sample_rate
from ..core.units import AXES, NS, stamp_ns
from ..io.config import ROBOT_KEYS, robot_from_params
from ..io.imu_cdr import ImuWire
from ..io.move_info import MoveInfo, end_of, move_name, values_of
from .client import NodeClient, plan_request


class CalibrationError(RuntimeError):
    pass


def run(
    axis: str = "x",
    travel: float = 0.2,
    moves: int = 4,
    periods: float = 2.5,
    window_periods: float = 4.0,
    out=None,
    planner: str = "planner",
    accelerometer: str = "accelerometer",
    max_k_spread: float = 0.005,
    min_r2: float = 0.9,
    settle_s: float = 60.0,
    quiet: bool = False,
):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from nav_msgs.srv import GetPlan
    from sensor_msgs.msg import Imu

    from ..nodes import qos
    from ..nodes.tap import RawTap

    def say(text=""):
        if not quiet:
            print(text, flush=True)

    out = Path(out or time.strftime("flexmove_calibration/%Y%m%d-%H%M%S"))
    qos.deep_queues()  # its tap takes /accel at 1.5 kHz
    rclpy.init()
    node = rclpy.create_node("flexmove_calibrate")
    tap = RawTap("flexmove_calibrate_tap")
    samples: list = []
    axis_i = AXES[axis]

    def on_accel(_topic, data, _info):
        ns, acc, _ = ImuWire.decode(data)
        samples.append((ns, acc[axis_i]))

    tap.subscribe(Imu, "/accel", qos.KHZ, on_accel)
    records: dict[str, MoveInfo] = {}  # each move's planned_move record: the k it was planned with, its end

    def on_record(status):
        try:
            records[status.name] = MoveInfo.from_values(values_of(status))
        except ValueError:
            pass

    node.create_subscription(DiagnosticStatus, "/planned_move", on_record, qos.RECORDS)

    client = NodeClient(node, error=CalibrationError)
    spin_until, call, get, set_ = client.spin_until, client.call, client.get_params, client.set_params

    fits: list[Identification] = []
    windows = []
    saved = None
    try:
        saved = get(planner, ["profile", "periods", "natural_frequency", "auto_execute", "home", "joint_names"])
        k_guess = float(saved["natural_frequency"])
        simulated = _is_simulated(client, accelerometer)
        position = _current_position(
            node,
            spin_until,
            robot_from_params(get(planner, ROBOT_KEYS)),
            np.array(saved["home"], dtype=float),
            list(saved["joint_names"]),
        )
        direction = np.zeros(3)
        direction[axis_i] = 1.0
        say(
            f"flexmove calibrate: {moves} moves of {travel:g} m along {axis} (sine n = {periods:g}, not tied to "
            f"the period on purpose), starting from k = {k_guess:.5g} rad/s; "
            + ("simulated plant: reset between moves" if simulated else "waiting for the object to settle")
        )
        set_(planner, profile="sine", auto_execute=True)
        for i in range(moves):
            if simulated:
                seed = get(accelerometer, ["sim.seed"])["sim.seed"]
                set_(accelerometer, **{"sim.seed": int(seed)})  # any sim.* change resets the plant to rest
            else:
                _wait_settled(samples, spin_until, settle_s)
            set_(planner, periods=float(periods), natural_frequency=float(k_guess))
            sign = 1.0 if i % 2 == 0 else -1.0
            goal = position + sign * travel * direction
            resp = call(GetPlan, "/plan_move", plan_request(goal))
            if not resp.plan.poses:
                raise CalibrationError(
                    f"plan_move refused move {i + 1} to {goal.tolist()} (see the planner's log); "
                    "choose another --travel or --axis"
                )
            first = resp.plan.poses[0].header.stamp
            name = move_name(stamp_ns(first))
            end = resp.plan.poses[-1].header.stamp
            k_move = k_guess
            try:  # the move's own record (a stalled stream republishes it with its real end)
                spin_until(lambda: name in records and time.time_ns() > records[name].end_ns + 300_000_000, 60.0, "")
                k_move = records[name].natural_frequency
            except CalibrationError:
                say(f"  move {i + 1}: no planned_move record from the planner; using its path and k = {k_guess:.5g}")
            end_ns = end_of(records.get(name), stamp_ns(end))
            w_from, w_to = post_move.window_bounds(end_ns, k_move, window_periods=window_periods)
            spin_until(lambda: time.time_ns() > w_to + 1.5 * NS, 120.0, f"move {i + 1} to settle")
            position = goal
            allt, alla = _window(samples, end_ns - 3 * NS, w_to)
            fs = sample_rate(allt)
            result = None
            if math.isfinite(fs):
                filt = StreamingFilter(butter_lowpass(4, min(20.0, 0.45 * fs), fs)).process(alla)
                result = post_move.evaluate(allt, filt, w_from, w_to, fs, k_move, min_r2=min_r2)
            if result is None or result.metrics is None:
                fit = NAN_ID
                say(f"  move {i + 1}: " + (result.problem if result else "no accelerometer samples in the window"))
            else:
                fit = result.metrics.identification
                sel = (allt >= w_from) & (allt <= w_to)
                windows.append((allt[sel] - end_ns, filt[sel], fit))
                say(
                    f"  move {i + 1}: k = {fit.natural_frequency:.5g} rad/s, zeta = {fit.damping_ratio:.4g}, "
                    f"R^2 = {fit.r2:.4f}, amplitude {fit.amplitude:.3g} m/s^2"
                    if fit.valid
                    else f"  move {i + 1}: no valid fit (R^2 = {fit.r2:.3f}, signal not above the noise)"
                )
                if fit.valid:
                    k_guess = fit.natural_frequency
            fits.append(fit)
    finally:
        if saved is not None:
            try:
                set_(
                    planner,
                    profile=saved["profile"],
                    periods=float(saved["periods"]),
                    natural_frequency=float(saved["natural_frequency"]),
                    auto_execute=bool(saved["auto_execute"]),
                )
            except CalibrationError:
                pass
        tap.close()
        node.destroy_node()
        rclpy.try_shutdown()

    result = combine(fits, max_k_spread=max_k_spread, min_r2=min_r2)
    out.mkdir(parents=True, exist_ok=True)
    from .plots import plot_fits

    plot_fits(out / "fits.png", windows)
    say(summary(result))
    if not result.trusted:
        raise CalibrationError(f"not writing a result: {result.reason} (fits plotted in {out / 'fits.png'})")
    path = out / "calibration.yaml"
    path.write_text(snippet(result, planner), encoding="utf-8")
    say(f"wrote {path} (use: planner --ros-args --params-file {path}) and {out / 'fits.png'}")
    return result, out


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
