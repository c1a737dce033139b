"""The monitor node: Butterworth-filtered tip acceleration and residual-oscillation metrics per move."""

from __future__ import annotations

import math
import struct
import threading
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import Imu
from trajectory_msgs.msg import JointTrajectory

from ...core import checks, window
from ...core.signal import SampleRing, StreamingFilter, butter_lowpass, sample_rate
from ...core.timecheck import plausible, why_not
from ...core.units import AXES, NS
from ...io import diagnostics as names
from ...io.config import default_params
from ...io.imu_cdr import ImuWire
from ...io.move_info import MoveInfo, end_of, move_name, values_of
from .. import convert, params, qos
from .. import status as diag
from ..tap import RawTap, SequenceGaps
from . import params as mp
from .object_state import ObjectState

BATCH_PERIOD_S = 0.02  # filtering runs on batches this often (the tap's thread, while samples arrive)
BUFFER_S = 120.0  # filtered history kept for evaluation
FILTER_SETTLE_S = 0.25  # samples needed before a window for the streaming filter to have settled


@dataclass
class Move:
    start_ns: int
    end_ns: int
    received_wall: float
    rig_missed: int = 0  # the simulated robot's missed setpoints (lost + late) when the move was announced

    @property
    def name(self) -> str:
        return move_name(self.start_ns)


class MonitorNode(Node):
    def __init__(self, **kwargs):
        super().__init__("monitor", **kwargs)
        d = default_params("monitor", ("orthoglide.yaml", "monitor.yaml"))
        params.declare_table(self, d, mp.TABLE)
        self._state = ObjectState(self, d, self.get_parameter("natural_frequency").value)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)

        self._axis = AXES[self.get_parameter("axis").value]
        self._frame = ""
        self._wire = ImuWire("")
        self._malformed = 0
        self._pending: list = []  # (stamp ns, value) not yet filtered: filled and emptied by the tap's thread
        self._filter: StreamingFilter | None = None
        self._fs: float | None = None
        self._last_raw_ns: int | None = None
        self._first_ns: int | None = None  # the first sample this monitor kept: it knows nothing before
        self._ring: SampleRing | None = None
        self._moves: dict[int, Move] = {}
        self._lock = threading.RLock()  # the tap's thread processes samples, the executor takes records
        self._gaps = SequenceGaps()  # accel messages lost in transport
        self._implausible = 0  # samples stamped far from this node's clock, dropped (core.timecheck)
        self._losses: list = []  # (stamp ns of the sample after a loss, how many were lost)
        self._rig_missed: dict[str, int] = {}  # per simulated robot (diagnostics name): lost + late setpoints
        self._infos: dict[int, MoveInfo] = {}  # planned_move records by start stamp
        self._done: set[int] = set()
        self._started_ns = time.time_ns()
        reliable = qos.KHZ
        latched = qos.TRAJECTORY
        self._filtered_pub = self.create_publisher(Imu, "accel_filtered", reliable)
        self._status_pub = self.create_publisher(DiagnosticStatus, "residual_oscillation", qos.RECORDS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # raw, drained in batches outside the executor, decoded straight from the bytes (see
        # ImuWire and tap.RawTap): at kHz rates the per-message executor cost dominates
        self._tap = RawTap(self.get_name() + "_tap", self.get_namespace(), BATCH_PERIOD_S, self._process)
        self._tap.subscribe(Imu, self.resolve_topic_name("accel"), reliable, self._on_accel)
        self.create_subscription(JointTrajectory, "planned_trajectory", self._on_planned, latched)
        self.create_subscription(DiagnosticStatus, "planned_move", self._on_move_info, qos.RECORDS)
        # a simulated robot's missed setpoints make the moves they fall in invalid
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 50)
        self.create_timer(1.0, self._evaluate_late)  # windows whose samples never came
        self.create_timer(1.0, self._publish_state_diagnostics)
        self.get_logger().info(
            f"monitor ready: {self.resolve_topic_name('accel')} -> {self.resolve_topic_name('residual_oscillation')}"
        )

    # ------------------------------------------------------------------ parameters
    def _validate(self, changes):
        new = params.merged(self, mp.CHECKED, changes)
        if not new["window_s"] and new["window_periods"] * 2 * math.pi / new["natural_frequency"] > mp.MAX_WINDOW_S:
            return params.refuse(
                f"window_periods {new['window_periods']:g} of k = {new['natural_frequency']:g} rad/s "
                f"last more than {mp.MAX_WINDOW_S:g} s, more than this monitor keeps with a move"
            )
        if why := checks.why_not(checks.axis, new["axis"]):
            return params.refuse(why)
        d = new["sensor_direction"]
        if not (len(d) == 3 and all(math.isfinite(x) for x in d) and any(x != 0 for x in d)):
            return params.refuse(f"sensor_direction must be a non-zero 3-vector, got {list(d)!r}")
        if why := checks.why_not(checks.natural_frequency, new["natural_frequency"]):
            return params.refuse(why)
        if self._fs is not None:
            try:
                butter_lowpass(new["filter.order"], new["filter.cutoff_hz"], self._fs)
            except ValueError as exc:
                return params.refuse(str(exc))
        return params.accept()

    def _apply(self, changes) -> None:
        names = {p.name for p in changes}
        if "axis" in names:
            self._axis = AXES[self.get_parameter("axis").value]
        if names & {"filter.order", "filter.cutoff_hz"}:
            with self._lock:
                self._filter = None  # rebuilt, from the next batch, with the new design

    # ------------------------------------------------------------------ samples
    def _on_accel(self, _topic: str, data: bytes, info: dict) -> None:
        try:
            ns, accel, frame = ImuWire.decode(data)
        except (struct.error, IndexError):
            self._malformed += 1
            return
        lost = self._gaps.add(info)
        if lost:
            self._losses = self._losses[-999:] + [(ns, lost)]
            self.get_logger().error(
                f"{lost} accelerometer samples were lost in transport before {ns} ns", throttle_duration_sec=2.0
            )
        if frame != self._frame:
            self._frame, self._wire = frame, ImuWire(frame)
        self._pending.append((ns, accel[self._axis]))

    def _process(self) -> None:
        """A batch of samples from the tap's thread: filtered, published, estimated; due moves reported."""
        with self._lock:
            self._process_locked()
            self._state.publish_due(time.monotonic())

    def _evaluate_late(self) -> None:
        with self._lock:
            self._evaluate_due()

    def _process_locked(self) -> None:
        batch, self._pending = self._pending, []
        if self._fs is None and len(batch) < 2:  # the sample rate needs two samples
            self._pending = batch
            batch = []
        if batch:
            t = np.fromiter((b[0] for b in batch), dtype=np.int64, count=len(batch))
            x = np.fromiter((b[1] for b in batch), dtype=float, count=len(batch))
            keep = np.isfinite(x)
            sane = plausible(t, time.time_ns())  # a stamp far from the clock never becomes the newest
            if not np.all(sane):
                bad = int(np.count_nonzero(~sane))
                self._implausible += bad
                self.get_logger().warning(
                    f"{bad} accelerometer samples {why_not(int(t[~sane][0]), time.time_ns())}: dropped",
                    throttle_duration_sec=5.0,
                )
                keep &= sane
            if self._last_raw_ns is not None:
                keep &= t > self._last_raw_ns  # drop repeats and reordering
            keep &= np.concatenate([[True], np.diff(t) > 0])
            t, x = t[keep], x[keep]
            if t.size:
                self._filter_and_publish(t, x)
                self._state.samples(t, x, time.monotonic())
        self._evaluate_due()

    def _filter_and_publish(self, t, x) -> None:
        if self._fs is None:
            fs = sample_rate(t)
            if not math.isfinite(fs):
                return
            self._fs = fs
            self._ring = SampleRing(int(BUFFER_S * self._fs) + 1)
            self.get_logger().info(f"accelerometer at {self._fs:.1f} Hz")
        if self._filter is None:
            sos = butter_lowpass(
                self.get_parameter("filter.order").value, self.get_parameter("filter.cutoff_hz").value, self._fs
            )
            self._filter = StreamingFilter(sos)
        y = self._filter.process(x)
        self._ring.extend(t, x, y)
        if self._first_ns is None:
            self._first_ns = int(t[0])
        self._last_raw_ns = int(t[-1])
        wire, axis, publish = self._wire, self._axis, self._filtered_pub.publish
        vec = [0.0, 0.0, 0.0]
        for ns, v in zip(t.tolist(), y.tolist()):
            vec[axis] = v
            publish(wire.encode(ns, vec))

    # ------------------------------------------------------------------ moves
    def _on_planned(self, msg: JointTrajectory) -> None:
        if not msg.points:
            return
        start = convert.to_ns(msg.header.stamp)
        end = start + convert.to_ns(msg.points[-1].time_from_start)
        with self._lock:
            self._state.planned(msg)
            if start in self._done:
                return
            old = self._moves.get(start)  # a republished move replaces its first plan
            missed = old.rig_missed if old is not None else sum(self._rig_missed.values())
            self._moves[start] = Move(start, end, time.monotonic(), missed)

    def _on_move_info(self, status: DiagnosticStatus) -> None:
        try:
            info = MoveInfo.from_values(values_of(status))
        except ValueError as exc:
            self.get_logger().warning(f"planned_move {status.name!r} ignored: {exc}")
            return
        with self._lock:
            self._infos[info.start_ns] = info  # a republished move (after a stop) replaces its record
            self._state.model(info.natural_frequency, info.damping_ratio)
            while len(self._infos) > 1000:
                del self._infos[min(self._infos)]

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            v = values_of(st)
            if "setpoints_lost" in v and "setpoints_late" in v:
                try:
                    missed = (
                        int(v["setpoints_lost"]) + int(v["setpoints_late"]) + int(v.get("setpoints_interleaved", 0))
                    )
                except ValueError:
                    continue
                with self._lock:
                    self._rig_missed[st.name] = missed

    def _move_k(self, move: Move) -> tuple[float, str]:
        """The k the move was planned with, else the parameter; and which it is."""
        info = self._infos.get(move.start_ns)
        if info is not None:
            return info.natural_frequency, "planned_move"
        return self.get_parameter("natural_frequency").value, "parameter"

    def _end_ns(self, move: Move) -> int:
        """The move's end: its latest planned_move record's (a stalled stream ends it later), else its plan's."""
        return end_of(self._infos.get(move.start_ns), move.end_ns)

    def _bounds(self, move: Move) -> tuple[int, int]:
        return window.window_bounds(
            self._end_ns(move),
            self._move_k(move)[0],
            self.get_parameter("window_s").value,
            self.get_parameter("window_periods").value,
        )

    def _evaluate_due(self) -> None:
        if not self._moves:
            return
        last = self._ring.last_stamp() if self._ring is not None else None
        now_ns = time.time_ns()
        stale_ns = round(self.get_parameter("stale_after_s").value * NS)
        for start, move in sorted(self._moves.items()):
            w_from, w_end = self._bounds(move)
            if (last is not None and last >= w_end) or now_ns > w_end + stale_ns:
                del self._moves[start]
                self._done.add(start)
                self._report(move, w_from, w_end)

    def _publish_state_diagnostics(self) -> None:
        with self._lock:
            values = self._state.values(time.monotonic())
            values.update(
                samples_lost=self._gaps.missing,
                samples_received=self._gaps.received,
                samples_implausible=self._implausible,
            )
        level = diag.OK if values["estimate"] == "ok" else diag.WARN
        self._diag_pub.publish(
            diag.array(
                self,
                [
                    diag.status(
                        names.name(self.get_name(), names.OBJECT_STATE),
                        self.get_fully_qualified_name(),
                        level,
                        f"object state: {values['estimate']}",
                        values,
                    )
                ],
            )
        )

    def close(self) -> None:
        self._tap.close()

    def _missed(self, move: Move, t_from: int) -> str | None:
        """Why this monitor cannot judge a move it started too late for (its samples begin after the
        window's start), or None."""
        first = self._first_ns
        if first is not None and first > t_from - round(FILTER_SETTLE_S * NS):
            return (
                f"not evaluated: this monitor's samples begin {(first - t_from) * 1e-9:+.2f} s from the start of "
                "the move's window (the monitor, or the accelerometer, started after the move)"
            )
        if first is None and self._end_ns(move) < self._started_ns:
            return (
                f"not evaluated: the move ended {(self._started_ns - self._end_ns(move)) * 1e-9:.2f} s before this "
                "monitor started"
            )
        return None

    def _overlap(self, move: Move, t_to: int) -> str | None:
        """Why a window that reaches into the next move gives no residual, or None."""
        starts = [s for s in set(self._infos) | set(self._moves) | self._done if move.start_ns < s <= t_to]
        if not starts:
            return None
        nxt = min(starts)
        return (
            f"invalid: the evaluation window overlaps the next move ({move_name(nxt)} starts "
            f"{(nxt - self._end_ns(move)) * 1e-9:.2f} s after this one ended, inside the "
            f"{(t_to - self._end_ns(move)) * 1e-9:.2f} s window): its swing is not this move's residual"
        )

    def _loss_problem(self, move: Move, t, t_to: int) -> str | None:
        """Why the move's result is invalid because something was lost on the way, or None."""
        lost = sum(n for ns, n in self._losses if move.start_ns <= ns <= t_to + 1)
        if lost:
            return f"invalid: {lost} accelerometer samples lost in transport during the move or its window"
        gaps = window.stamp_gaps(t, self._fs or float("nan"))
        if gaps:
            return f"invalid: {gaps} accelerometer samples missing during the move or its window (gaps in their stamps)"
        missed = sum(self._rig_missed.values()) - move.rig_missed
        if missed > 0:
            return (
                f"invalid: the simulated robot missed {missed} setpoints (lost in transport, late, or refused "
                "as two streams interleaved) during the move"
            )
        info = self._infos.get(move.start_ns)
        if info is not None and info.stalled_s > 0:
            return (
                f"invalid: the stream fell {info.stalled_s * 1e3:.0f} ms behind, beyond its look-ahead: the robot "
                "held its setpoint instead of following the plan"
            )
        return None

    def _report(self, move: Move, t_from: int, t_to: int) -> None:
        end_ns = self._end_ns(move)
        duration = (end_ns - move.start_ns) * 1e-9
        k, k_source = self._move_k(move)
        values = {"move_duration_s": duration, "window_s": (t_to - t_from) * 1e-9, "k_planned": k}
        if self._ring is None:
            t = np.zeros(0, dtype=np.int64)
            filt = np.zeros(0)
        else:
            t, _, filt = self._ring.window(min(t_from, move.start_ns), t_to)
        result = window.evaluate(
            t,
            filt,
            t_from,
            t_to,
            self._fs or float("nan"),
            natural_frequency=k,
            min_r2=self.get_parameter("min_fit_quality").value,
            mode1_ratio=self.get_parameter("mode1_ratio").value,
        )
        problem = (
            self._missed(move, t_from)
            or result.problem
            or self._loss_problem(move, t, t_to)
            or self._overlap(move, t_to)
        )
        info = self._infos.get(move.start_ns)
        if problem is None and info is not None:
            expected = window.expected_motion(
                info.peak_acceleration, info.direction, self.get_parameter("sensor_direction").value
            )
            problem, motion = window.motion_problem(t, filt, move.start_ns, end_ns, expected)
            values.update(motion_accel=motion, expected_motion_accel=expected)
        if problem is not None:  # no residual; a move this monitor started too late for is no failure
            level, message = (diag.WARN if problem.startswith("not evaluated") else diag.ERROR), problem
            values.update(samples=result.samples, amplitude_mm=float("nan"))
            self.get_logger().error(f"{move.name}: {problem}")
        else:
            values.update(result.metrics.as_dict())
            level, message = self._verdict(result.metrics)
            self.get_logger().info(f"{move.name} ({duration:.3f} s): {message}")
        status = diag.status(
            move.name,
            self.get_fully_qualified_name(),
            level,
            message,
            {**{k: diag.number(v) for k, v in values.items()}, "k_source": k_source},
        )
        self._status_pub.publish(status)
        self._diag_pub.publish(diag.array(self, [status]))

    def _verdict(self, m) -> tuple:
        """OK or WARN by the threshold, and the message, of a move's residual metrics."""
        threshold = self.get_parameter("threshold_mm").value
        level = diag.OK if m.amplitude_mm <= threshold else diag.WARN
        of = (
            f"mode 1, higher modes {m.higher_rms_accel:.3g} m/s^2 rms apart"
            if math.isfinite(m.mode1_cutoff_hz)
            else "every mode through the filter"
        )
        message = (
            f"residual ±{m.amplitude_mm:.3f} mm ({of}; {'at rest' if level == diag.OK else 'above'} "
            f"threshold {threshold:g} mm), "
            + (
                f"{m.frequency_hz:.4f} Hz, zeta {m.damping_ratio:.4f}"
                if math.isfinite(m.frequency_hz)
                else "frequency not identified (below noise)"
            )
        )
        return level, message


def main(args=None) -> None:
    params.run_node(MonitorNode, "monitor", args)


if __name__ == "__main__":
    main()
