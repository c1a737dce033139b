"""``trajectory_msgs/JointTrajectory`` decoded from its serialized (CDR) form, without ROS.

The simulated rig takes the 1.5 kHz setpoint stream in serialized form (raw subscription); rclpy's
own deserialization costs about 45 us a message, this about a tenth of that.  ``test_convert``
checks it against rclpy's serialization.

CDR (XCDR1, as rmw sends it): a 4-byte encapsulation header, then the fields in order, each
primitive aligned to its size relative to the start of the payload; a string is a uint32 length
(with its NUL) and its bytes; a sequence a uint32 count and its elements.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

NS = 1_000_000_000


class TrajectoryDecodeError(ValueError):
    """Bytes that are not a serialized JointTrajectory."""


@dataclass(frozen=True)
class TrajectoryPoint:
    positions: tuple
    velocities: tuple
    accelerations: tuple
    effort: tuple
    time_from_start_ns: int


@dataclass(frozen=True)
class DecodedTrajectory:
    stamp_ns: int
    frame_id: str
    joint_names: tuple
    points: tuple


class _Cursor:
    __slots__ = ("data", "pos", "order")

    def __init__(self, data: bytes):
        if len(data) < 4:
            raise TrajectoryDecodeError("shorter than a CDR header")
        self.data = data
        self.pos = 4
        self.order = "<" if data[1] == 1 else ">"

    def _align(self, n: int) -> None:
        self.pos += (-(self.pos - 4)) % n

    def take(self, fmt: str, size: int, align: int):
        self._align(align)
        end = self.pos + size
        if end > len(self.data):
            raise TrajectoryDecodeError("truncated")
        out = struct.unpack_from(self.order + fmt, self.data, self.pos)
        self.pos = end
        return out

    def string(self) -> str:
        (n,) = self.take("I", 4, 4)
        end = self.pos + n
        if n == 0 or end > len(self.data):
            raise TrajectoryDecodeError("bad string")
        text = self.data[self.pos:end - 1].decode("utf-8", "replace")
        self.pos = end
        return text

    def count(self, item_size: int) -> int:
        (n,) = self.take("I", 4, 4)
        if n * item_size > len(self.data) - self.pos:
            raise TrajectoryDecodeError("sequence longer than the message")
        return n

    def doubles(self) -> tuple:
        n = self.count(8)
        return self.take(f"{n}d", 8 * n, 8) if n else ()


def decode(data: bytes) -> DecodedTrajectory:
    """The whole message; raises ``TrajectoryDecodeError`` for anything malformed."""
    try:
        c = _Cursor(bytes(data))
        sec, nanosec = c.take("iI", 8, 4)
        frame_id = c.string()
        names = tuple(c.string() for _ in range(c.count(5)))
        points = []
        for _ in range(c.count(20)):
            pos, vel, acc, eff = c.doubles(), c.doubles(), c.doubles(), c.doubles()
            s, ns = c.take("iI", 8, 4)
            points.append(TrajectoryPoint(pos, vel, acc, eff, s * NS + ns))
    except struct.error as exc:
        raise TrajectoryDecodeError(str(exc)) from None
    return DecodedTrajectory(sec * NS + nanosec, frame_id, names, tuple(points))
