"""Conventions shared by every layer: nanoseconds per second, and the names of the axes."""

NS = 1_000_000_000  # ns in a second: times are int ns on the system clock, durations float s
AXES = {"x": 0, "y": 1, "z": 2}  # an axis name -> its index in a position (x, y, z)


def stamp_ns(stamp) -> int:
    """Nanoseconds of a builtin_interfaces Time or Duration (anything with ``sec`` and ``nanosec``)."""
    return int(stamp.sec) * NS + int(stamp.nanosec)
