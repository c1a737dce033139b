"""Conventions shared by every layer: nanoseconds per second, the names of the axes, how a position is
written, which axis a direction is along (the checks of a value: ``core.checks``)."""

import numpy as np

NS = 1_000_000_000  # ns in a second: times are int ns on the system clock, durations float s
AXES = {"x": 0, "y": 1, "z": 2}  # an axis name -> its index in a position (x, y, z)


def stamps_ns(start_ns: int, t, t0: float = 0.0) -> np.ndarray:
    """Absolute times (ns, int64) of samples at times ``t`` (s) of a move whose time ``t0`` is
    ``start_ns``: the one rule from seconds to ns for a vector of times."""
    return int(start_ns) + np.round((np.asarray(t, dtype=float) - t0) * NS).astype(np.int64)


def stamp_ns(stamp) -> int:
    """Nanoseconds of a builtin_interfaces Time or Duration (anything with ``sec`` and ``nanosec``)."""
    return int(stamp.sec) * NS + int(stamp.nanosec)


def fmt_point(v) -> str:
    """A position for a message: ``(x, y, z)`` to 4 significant digits."""
    return "(" + ", ".join(f"{float(x):.4g}" for x in v) + ")"


def axis_name(direction) -> str | None:
    """``x``, ``y`` or ``z`` when ``direction`` is along one robot axis, else None."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    i = int(np.argmax(np.abs(d)))
    return "xyz"[i] if abs(d[i]) > 1 - 1e-9 else None
