"""What a move was planned with, as the planner publishes it once per move (``planned_move``).

The record travels as the key/value pairs of a ``diagnostic_msgs/DiagnosticStatus`` named
``move <sec>.<nanosec>`` (the move's start stamp), so that every node, ``ros2 topic echo`` and bags
can read it with standard interfaces.  The monitor evaluates each move with the k it was planned
with, the report and calibrate read the same record from a bag or live.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.units import NS, fmt_point


def values_of(status) -> dict:
    """A ``DiagnosticStatus``'s values as ``{key: text}`` (an rclpy message, or one read from a bag)."""
    return {kv.key: kv.value for kv in status.values}


def level_of(value) -> int:
    """A DiagnosticStatus level as an int (rclpy gives its byte field as bytes)."""
    return value[0] if isinstance(value, (bytes, bytearray)) else int(value)


def level_name(value) -> str:
    """OK, WARN, ERROR or STALE."""
    return {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}.get(level_of(value), "?")


def move_id(start_ns: int) -> str:
    """``<sec>.<nanosec>`` of a move's start stamp: how every node names a move."""
    start_ns = int(start_ns)
    return f"{start_ns // NS}.{start_ns % NS:09d}"


def move_name(start_ns: int) -> str:
    """The name of a move's records (``planned_move``, ``residual_oscillation``)."""
    return f"move {move_id(start_ns)}"


@dataclass(frozen=True)
class MoveInfo:
    start_ns: int  # the first setpoint's time (system clock)
    duration_s: float
    natural_frequency: float  # rad/s, the k the move was planned with
    damping_ratio: float
    profile: str
    periods: str = ""  # n of a sine profile, "" otherwise
    distance_m: float = float("nan")
    direction: tuple = (float("nan"),) * 3  # unit vector of the straight line, robot frame
    peak_acceleration: float = float("nan")  # m/s^2, largest |base acceleration| along the line
    setpoints: int = 0  # how many setpoints the move streams
    rate_hz: float = float("nan")
    stopped: bool = False  # republished after a stop: duration is the shortened one
    stalled_s: float = 0.0  # republished after the stream stalled: duration includes this much delay
    extra: dict = field(default_factory=dict)  # anything else the planner says of the move

    @property
    def name(self) -> str:
        return move_name(self.start_ns)

    @property
    def end_ns(self) -> int:
        return self.start_ns + round(self.duration_s * NS)

    def to_values(self) -> dict:
        values = {
            "move_start": move_id(self.start_ns),
            "duration_s": f"{self.duration_s:.9g}",
            "natural_frequency": f"{self.natural_frequency:.9g}",
            "damping_ratio": f"{self.damping_ratio:.9g}",
            "profile": self.profile,
            "periods": self.periods,
            "distance_m": f"{self.distance_m:.9g}",
            "direction": " ".join(f"{x:.9g}" for x in self.direction),
            "peak_acceleration": f"{self.peak_acceleration:.9g}",
            "setpoints": str(int(self.setpoints)),
            "rate_hz": f"{self.rate_hz:.9g}",
            "stopped": str(bool(self.stopped)).lower(),
            "stalled_s": f"{self.stalled_s:.9g}",
        }
        values.update({k: str(v) for k, v in self.extra.items() if k not in values})
        return values

    @classmethod
    def from_values(cls, values: dict) -> MoveInfo:
        """The record of a ``planned_move`` status's values; ``ValueError`` if it is not one."""
        try:
            sec, nsec = values["move_start"].split(".")
            start = int(sec) * NS + int(nsec)
            k = float(values["natural_frequency"])
            duration = float(values["duration_s"])
            direction = tuple(float(x) for x in values.get("direction", "nan nan nan").split())
            info = cls(
                start_ns=start,
                duration_s=duration,
                natural_frequency=k,
                damping_ratio=float(values.get("damping_ratio", "nan")),
                profile=values.get("profile", ""),
                periods=values.get("periods", ""),
                distance_m=float(values.get("distance_m", "nan")),
                direction=direction if len(direction) == 3 else (float("nan"),) * 3,
                peak_acceleration=float(values.get("peak_acceleration", "nan")),
                setpoints=int(values.get("setpoints", "0")),
                rate_hz=float(values.get("rate_hz", "nan")),
                stopped=values.get("stopped", "false") == "true",
                stalled_s=float(values.get("stalled_s", "0")),
            )
        except (KeyError, ValueError, AttributeError) as exc:
            raise ValueError(f"not a planned_move record: {exc}") from None
        if not (math.isfinite(k) and k > 0 and math.isfinite(duration) and duration >= 0):
            raise ValueError(f"not a planned_move record: k {k!r}, duration {duration!r}")
        return info


def end_of(record: MoveInfo | None, planned_end_ns: int) -> int:
    """When a move ended (int ns): at its latest ``planned_move`` record's end (a stopped move, or one
    whose stream stalled, is republished with its real end), else where its plan ends.  The one rule of
    the monitor, the session report and calibration."""
    return record.end_ns if record is not None else int(planned_end_ns)


def record_of(values) -> MoveInfo | None:
    """The record of a ``planned_move`` status's values, or None where there is none or it is not one."""
    try:
        return MoveInfo.from_values(values) if values else None
    except ValueError:
        return None


def record(traj, start_ns: int, info: dict, stopped: bool = False, stalled_s: float = 0.0) -> MoveInfo:
    """The record of a sampled move (``core.planning.Trajectory``) streamed from ``start_ns``, planned
    with ``info`` (the plan's own description: profile, k, ...)."""
    line = np.asarray(traj.goal, dtype=float) - np.asarray(traj.start, dtype=float)
    length = float(np.linalg.norm(line))
    direction = line / length if length > 0 else np.full(3, np.nan)
    peak = float(np.max(np.abs(traj.acceleration @ direction))) if length > 0 else 0.0
    return MoveInfo(
        start_ns=int(start_ns),
        duration_s=float(traj.t[-1] - traj.t[0]),
        natural_frequency=float(info.get("natural_frequency", "nan")),
        damping_ratio=float(info.get("damping_ratio", "nan")),
        profile=info.get("profile", ""),
        periods=info.get("periods", ""),
        distance_m=length,
        direction=tuple(direction.tolist()),
        peak_acceleration=peak,
        setpoints=int(traj.t.size),
        rate_hz=float(traj.rate_hz),
        stopped=bool(stopped),
        stalled_s=float(stalled_s),
        extra={k: info[k] for k in ("start_state",) if k in info},
    )


def describe(traj, info: dict) -> str:
    """One line of a planned move: profile, duration, setpoints, start -> goal, worst-case residual."""
    name = info["profile"] + (f" n = {info['periods']}" if info.get("periods") else "")
    text = (
        f"{name}, {traj.profile.duration:.4f} s, {traj.t.size} setpoints, "
        f"{fmt_point(traj.start)} -> {fmt_point(traj.goal)} m"
    )
    if "worst_residual_mm" in info:
        text += (
            f", worst-case residual {info['worst_residual_mm']} mm over k = {info['band']} "
            f"(tolerance {info['tolerance_mm']} mm)"
        )
    return text
