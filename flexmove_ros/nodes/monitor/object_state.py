"""The monitor's estimate of the object's oscillation state (``core.oscillation``), fed with the raw
tip samples and the planned base motion, published as ``object_state``.

``object_state`` (``sensor_msgs/JointState``): one joint named after the robot axis of the monitor's
``sensor_direction`` (x, y or z), ``position`` the tip's displacement relative to the platform (m),
``velocity`` its rate (m/s), ``effort`` the position's standard deviation (m), stamped with the time
of the estimate.  It is published only while the estimate holds: samples fresh, the filter's
consistency within ``estimate.max_consistency``.  So a stale or diverged estimate never reaches a
planner.
"""

from __future__ import annotations

import math

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from ...core import checks
from ...core.oscillation import (
    NOISE_SAMPLES,
    KnownInput,
    OscillationEstimator,
    white_noise_std,
)
from ...core.simulation import platform_motion
from ...core.units import NS, axis_name
from ...io.config import ROBOT_KEYS, robot_from_params
from .. import convert, params
from ..params import Spec

EVERY = 3  # the estimate takes every third raw sample (500 Hz from the FA101's 1.5 kHz)

TABLE = (
    Spec("estimate.rate_hz", float, "rate of object_state (Hz)", 1.0, 1000.0, read_only=True),
    Spec(
        "estimate.accel_noise_std",
        float,
        "the accelerometer's white noise for the estimate (m/s^2); 0 = measured from the first second of raw samples",
        0.0,
        100.0,
        read_only=True,
    ),
    Spec(
        "estimate.input_noise_std",
        float,
        "how far the base's acceleration may stray from the plan at rest (m/s^2)",
        0.0,
        100.0,
        read_only=True,
    ),
    Spec(
        "estimate.input_noise_ratio",
        float,
        "and, beyond that, this fraction of the planned acceleration (a servo lags its setpoints)",
        0.0,
        10.0,
        read_only=True,
    ),
    Spec(
        "estimate.damping_ratio",
        float,
        "damping ratio until a planned_move record gives the object's",
        *checks.DAMPING_RATIO,
    ),
    Spec(
        "estimate.max_consistency",
        float,
        "mean normalised innovation above which the estimate has diverged (about 1 when the model holds)",
        1.0,
        1e6,
    ),
)


class ObjectState:
    """Part of the monitor node: ``samples`` takes each raw batch, ``planned`` each planned move."""

    def __init__(self, node, defaults: dict, natural_frequency: float):
        self._node = node
        params.declare_table(node, defaults, TABLE)
        params.declare_robot(node, defaults, read_only=True)
        self._robot = robot_from_params(params.values(node, ROBOT_KEYS))
        self._input = KnownInput()
        self._model = (float(natural_frequency), float(self._p("estimate.damping_ratio")))
        self._filter: OscillationEstimator | None = None
        self._epoch: int | None = None  # ns: the estimator's time 0
        self._last_sample_wall = -math.inf
        self._pub = node.create_publisher(JointState, "object_state", 10)
        self._period = 1.0 / self._p("estimate.rate_hz")
        self._next_wall = -math.inf
        # the sensor's white noise: the parameter's, or measured from the first raw samples
        fixed = float(self._p("estimate.accel_noise_std"))
        self._noise = fixed if fixed > 0 else None
        self._noise_samples: list = []

    def _p(self, name):
        return self._node.get_parameter(name).value

    def direction(self) -> np.ndarray:
        d = np.asarray(self._p("sensor_direction"), dtype=float)
        return d / np.linalg.norm(d)

    def model(self, natural_frequency: float, damping_ratio: float) -> None:
        """The object's k and zeta (a move's record): the filter follows them, keeping its state."""
        if not (math.isfinite(natural_frequency) and natural_frequency > 0):
            return
        z = damping_ratio if math.isfinite(damping_ratio) and 0 <= damping_ratio < 1 else self._model[1]
        if (natural_frequency, z) != self._model:
            self._model = (float(natural_frequency), float(z))
            old, self._filter = self._filter, None
            if old is not None:
                self._make()
                self._filter.s, self._filter.p, self._filter.t = old.s.copy(), old.p.copy(), old.t

    def planned(self, msg) -> None:
        """A planned_trajectory: the base's acceleration along the object's axis, a known input."""
        if not msg.points:
            return
        t, rho, rhod, rhodd = convert.trajectory_arrays(msg)
        _, _, pdd = platform_motion(self._robot, rho, rhod, rhodd)
        self._input.add(convert.to_ns(msg.header.stamp), t, pdd @ self.direction())

    def _make(self) -> None:
        k, z = self._model
        self._filter = OscillationEstimator(
            k,
            z,
            self._noise,
            self._p("estimate.input_noise_std"),
            input_noise_ratio=self._p("estimate.input_noise_ratio"),
        )

    def samples(self, t_ns, accel, wall: float) -> None:
        """A batch of raw tip accelerations (along the sensor's axis) at the stamps ``t_ns``."""
        if self._noise is None:
            self._noise_samples.extend(np.asarray(accel, dtype=float).tolist())
            self._last_sample_wall = wall
            if len(self._noise_samples) < NOISE_SAMPLES:
                return
            # no smaller than a 16-bit ADC step of the FA101's +-5 g over 10 V (a noiseless simulation)
            self._noise = max(white_noise_std(self._noise_samples), 1e-4)
            self._noise_samples = []
            self._node.get_logger().info(
                f"object_state: the accelerometer's white noise is {self._noise:.3g} m/s^2 "
                f"(measured from the first {NOISE_SAMPLES} samples; "
                "estimate.accel_noise_std sets it instead)"
            )
        if self._filter is None:
            self._make()
        if self._epoch is None:
            self._epoch = int(t_ns[0])
        # every EVERY-th sample: ample for a mode of a few Hz, and a third of the monitor's time
        t_ns, accel = np.asarray(t_ns)[::EVERY], np.asarray(accel)[::EVERY]
        self._filter.update((t_ns - self._epoch) * 1e-9, accel, self._input.at(t_ns))
        self._last_sample_wall = wall

    def current(self, now_wall: float, stale_s: float):
        """The estimate and why it may not be used (None when it may)."""
        est = None if self._filter is None else self._filter.estimate()
        if est is None:
            return None, (
                "measuring the accelerometer's noise"
                if self._noise is None and self._noise_samples
                else "no sample yet"
            )
        if now_wall - self._last_sample_wall > stale_s:
            return est, f"no sample for {now_wall - self._last_sample_wall:.2f} s"
        if not est.consistency <= self._p("estimate.max_consistency"):
            return est, (
                f"diverged: consistency {est.consistency:.3g} above {self._p('estimate.max_consistency'):g} "
                "(the object is not what the model says)"
            )
        return est, None

    def publish_due(self, now_wall: float) -> None:
        """Publish the estimate if a period of ``estimate.rate_hz`` has passed (the monitor calls this
        after each batch of samples: no timer of its own wakes the node)."""
        if now_wall < self._next_wall:
            return
        self._next_wall = max(self._next_wall + self._period, now_wall - self._period)
        self._publish(now_wall)

    def _publish(self, now_wall: float) -> None:
        est, why = self.current(now_wall, self._p("stale_after_s"))
        name = axis_name(self._p("sensor_direction"))
        if why is not None or name is None:
            return
        stamp = self._epoch + round(est.t * NS)
        self._pub.publish(
            JointState(
                header=Header(stamp=convert.stamp(stamp)),
                name=[name],
                position=[est.x],
                velocity=[est.v],
                effort=[est.x_std],
            )
        )

    def values(self, now_wall: float) -> dict:
        """Diagnostics of the estimate."""
        est, why = self.current(now_wall, self._p("stale_after_s"))
        if est is None:
            return {"estimate": why}
        return {
            "estimate": why or "ok",
            "accel_noise_std": f"{self._noise:.3g}",
            "amplitude_mm": f"{est.amplitude * 1e3:.4g}",
            "x_std_mm": f"{est.x_std * 1e3:.3g}",
            "v_std_mm_s": f"{est.v_std * 1e3:.3g}",
            "consistency": f"{est.consistency:.3g}",
            "k_estimate": f"{est.natural_frequency:.6g}",
        }
