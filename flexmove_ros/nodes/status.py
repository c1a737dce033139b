"""``diagnostic_msgs`` built and read in one place: every node's ``/diagnostics``, the planner's
``planned_move`` records and the monitor's ``residual_oscillation`` reports, and the tools that read
them (demo, calibrate, bench).  Reading one (``values_of``, ``level_of``) needs no ROS and lives in
``io.move_info``.

A status's values are plain ``{key: text}`` here; numbers are written by ``number``.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

OK, WARN, ERROR = 0, 1, 2  # levels as ints here (a DiagnosticStatus holds them as one byte)


def status(name: str, hardware_id: str, level, message: str, values: dict | None = None) -> DiagnosticStatus:
    """A DiagnosticStatus of ``level`` (an int, or the message's own byte) whose values are ``values``'
    items, each written with ``str``."""
    if not isinstance(level, (bytes, bytearray)):
        level = bytes([int(level)])
    return DiagnosticStatus(
        name=name,
        hardware_id=hardware_id,
        level=level,
        message=message,
        values=[KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()],
    )


def array(node, statuses) -> DiagnosticArray:
    """A ``/diagnostics`` message of ``statuses``, stamped with the node's clock."""
    return DiagnosticArray(header=Header(stamp=node.get_clock().now().to_msg()), status=list(statuses))


def number(value, scale: float = 1.0) -> str:
    """A value as a status text: ints as they are, floats to 6 significant digits, ``nan`` for None
    and for what is not finite."""
    if value is None:
        return "nan"
    if isinstance(value, int) or (hasattr(value, "dtype") and getattr(value.dtype, "kind", "") in "iu"):
        return str(int(value))
    value = float(value) * scale
    return f"{value:.6g}" if math.isfinite(value) else "nan"


def move_record(info, hardware_id: str) -> DiagnosticStatus:
    """The ``planned_move`` record of a move (an ``io.move_info.MoveInfo``)."""
    return status(
        info.name,
        hardware_id,
        OK,
        f"{info.profile}, {info.duration_s:.4f} s, k = "
        f"{info.natural_frequency:.6g} rad/s" + (" (stopped)" if info.stopped else ""),
        info.to_values(),
    )
