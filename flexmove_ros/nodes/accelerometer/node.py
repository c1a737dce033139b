"""The accelerometer node: FA101 samples (UDP, CSV replay or a simulated rig) -> sensor_msgs/Imu."""

from __future__ import annotations

import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import Imu

from ...core.simulation import VirtualRig
from ...core.units import AXES
from ...io import diagnostics as names
from ...io.config import ROBOT_KEYS, default_params, robot_from_params
from ...io.imu_cdr import ImuWire
from .. import params
from .. import qos as qos_profiles  # (a local `qos` names a profile below)
from .. import status as diag
from . import params as ap
from .replay import CsvReplay
from .simulated import SimulatedSource
from .source import FAILURE_SHOWN_S, Counters, Wiring
from .udp import UdpSource

SOURCES = {
    "simulated": lambda wiring, sensor, robot: SimulatedSource(wiring, sensor, robot),
    "udp": lambda wiring, sensor, _robot: UdpSource(wiring, sensor),
    "csv": lambda wiring, sensor, _robot: CsvReplay(wiring, sensor),
}


class AccelerometerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("accelerometer", **kwargs)
        d = default_params("accelerometer", ("orthoglide.yaml", "accelerometer.yaml"))
        params.declare_table(self, d, ap.TABLE)
        params.declare_robot(self, d, read_only=True)
        self._robot = robot_from_params(params.values(self, ROBOT_KEYS))
        started = self._validate([])  # the values it starts with are held to the same rules
        if not started.successful:
            raise ValueError(started.reason)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)

        self._counters = Counters()
        self._sensor = ap.sensor(params.values(self, ap.SENSOR_PARAMS))
        self._axis = AXES[self.get_parameter("axis").value]
        self._frame = self.get_parameter("frame_id").value
        self._wire = ImuWire(self._frame)  # serialized Imu messages, see ImuWire
        self._pub = self.create_publisher(Imu, "accel", qos_profiles.KHZ)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._source = self.get_parameter("source").value
        if self._source not in SOURCES:
            raise ValueError(f"source must be one of {', '.join(ap.SOURCES)}, got {self._source!r}")
        wiring = Wiring(self, self._publish_samples, self._pub.get_subscription_count, self._counters, self._stop)
        self._src = SOURCES[self._source](wiring, self._sensor, self._robot)
        for what, loop in self._src.loops():
            self._spawn(loop, what)
        self.create_timer(float(self.get_parameter("diagnostics_period").value), self._publish_diagnostics)
        self.get_logger().info(
            f"accelerometer ready: source {self._source} {self._src.detail}, "
            f"publishing {self.resolve_topic_name('accel')}"
        )

    # ------------------------------------------------------------------ parameters
    def _validate(self, changes):
        new = params.merged(self, ap.CHECKED, changes)
        why = ap.refusal(new)
        if why is None and any(p.name.startswith("sim.") for p in changes):
            try:
                VirtualRig(self._robot, ap.rig_config(new))
            except (ValueError, TypeError) as exc:
                why = str(exc)
        return params.accept() if why is None else params.refuse(why)

    def _apply(self, changes) -> None:
        names = {p.name for p in changes}
        if names & set(ap.SENSOR_PARAMS):
            self._sensor = ap.sensor(params.values(self, ap.SENSOR_PARAMS))
        if "axis" in names:
            self._axis = AXES[self.get_parameter("axis").value]
        if "frame_id" in names:
            self._frame = self.get_parameter("frame_id").value
            self._wire = ImuWire(self._frame)
        self._src.apply(names, self._sensor)

    # ------------------------------------------------------------------ publishing
    def _publish_samples(self, t_ns, volts) -> None:
        accel = self._sensor.to_accel(volts)
        sat = self._sensor.saturated(volts)
        wire, axis, publish = self._wire, self._axis, self._pub.publish
        vec = [0.0, 0.0, 0.0]
        for ns, a in zip(t_ns.tolist(), accel.tolist()):
            vec[axis] = a
            publish(wire.encode(ns, vec))
        with self._counters.lock:
            self._counters.published += len(accel)
            self._counters.saturated += int(np.count_nonzero(sat))
            self._counters.last_sample_wall = time.monotonic()

    # ------------------------------------------------------------------ common
    def _spawn(self, target, what: str = "") -> None:
        th = threading.Thread(
            target=self._supervised, args=(target,), daemon=True, name=f"accelerometer-{what or self._source}"
        )
        th.start()
        self._threads.append(th)

    def _supervised(self, target) -> None:
        """Run a source loop; if it ever fails, count and log the cause, and start it again."""
        while not self._stop.is_set():
            try:
                target()
                return
            except Exception as exc:  # noqa: BLE001 - no input may silence the sensor for good
                if self._stop.is_set() or not self.context.ok():
                    return  # shutting down: the publishers' context is gone
                cause = f"{type(exc).__name__}: {exc}"
                with self._counters.lock:
                    self._counters.loop_failures += 1
                    self._counters.last_failure = cause
                    self._counters.last_failure_wall = time.monotonic()
                self.get_logger().error(f"the {self._source} loop failed ({cause}); restarting it")
                self._stop.wait(0.1)

    def _publish_diagnostics(self) -> None:
        level, message = self._source_state()
        values = {"source": self._source, **self._counters.as_values(self._src.tracker)}
        level, message = self._src.state(level, message, values)
        status = diag.status(
            names.name(self.get_name(), names.SAMPLES), self.get_fully_qualified_name(), level, message, values
        )
        self._diag_pub.publish(diag.array(self, [status]))

    def _source_state(self) -> tuple:
        """The samples' level and message: stale, saturated, several senders, or a failed source loop."""
        c = self._counters
        stale_after = self.get_parameter("stale_after_s").value
        with c.lock:
            last = c.last_sample_wall
            saturated = c.saturated
        age = None if last is None else time.monotonic() - last
        if age is None or age > stale_after:
            level = diag.ERROR
            message = (
                "stale: no sample yet" if age is None else f"stale: no sample for {age:.2f} s"
            ) + f" (source {self._source})"
        elif saturated:
            level, message = diag.WARN, f"{saturated} saturated samples (source {self._source})"
        elif self._src.tracker.senders > 1:
            level, message = (
                diag.WARN,
                (
                    f"{self._src.tracker.senders} senders send to this port (source {self._source}); "
                    "name one in udp.allowed_sender"
                ),
            )
        else:
            level, message = diag.OK, f"source {self._source}"
        with c.lock:
            failures, failure, when = c.loop_failures, c.last_failure, c.last_failure_wall
        if time.monotonic() - when < FAILURE_SHOWN_S:  # the source loop failed and was restarted
            level, message = diag.ERROR, f"{message}; the {self._source} loop failed {failures} times, last: {failure}"
        return level, message

    def close(self) -> None:
        self._stop.set()
        for th in self._threads:
            th.join(timeout=2.0)
        if hasattr(self, "_src"):
            self._src.close()


def main(args=None) -> None:
    params.run_node(AccelerometerNode, "accelerometer", args)


if __name__ == "__main__":
    main()
