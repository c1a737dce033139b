"""``trajectory_msgs/JointTrajectory`` to and from its serialized (CDR) form, without ROS.

The simulated rig takes the 1.5 kHz setpoint stream in serialized form (raw subscription); rclpy's
own deserialization costs about 45 us a message, this about a tenth of that.  The planner publishes
its whole moves (``planned_trajectory``) and the stream its setpoints as bytes built here with numpy
(``encode``): building thousands of rclpy message objects costs far more.  ``test_convert`` checks
both directions against rclpy's serialization.

CDR (XCDR1, as rmw sends it): a 4-byte encapsulation header, then the fields in order, each
primitive aligned to its size relative to the start of the payload; a string is a uint32 length
(with its NUL) and its bytes; a sequence a uint32 count and its elements.
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass

import numpy as np

from ..core.units import NS, stamps_ns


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
    __slots__ = ("data", "order", "pos")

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
        text = self.data[self.pos : end - 1].decode("utf-8", "replace")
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


def _point_dtype(m: int, padded: bool) -> np.dtype:
    """One point of m joints (positions, velocities, accelerations, no effort, time_from_start)
    starting at a payload offset that is 4 mod 8 (``padded``: 0 mod 8, so the positions' doubles
    need 4 bytes of padding after their count).  Padding bytes are left zero."""
    first = 8 if padded else 4
    names = ["pc", "p", "vc", "v", "ac", "a", "ec", "sec", "nsec"]
    formats = ["<u4", ("<f8", (m,)), "<u4", ("<f8", (m,)), "<u4", ("<f8", (m,)), "<u4", "<i4", "<u4"]
    d = 8 * m
    offsets = [
        0,
        first,
        first + d,
        first + d + 8,
        first + 2 * d + 8,
        first + 2 * d + 16,
        first + 3 * d + 16,
        first + 3 * d + 20,
        first + 3 * d + 24,
    ]
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": first + 3 * d + 28})


def _string(out: bytearray, text: str) -> None:
    out += b"\0" * ((-(len(out) - 4)) % 4)
    raw = text.encode("utf-8") + b"\0"
    out += struct.pack("<I", len(raw)) + raw


def encode(
    stamp_ns: int, joint_names, time_from_start_ns, positions, velocities, accelerations, frame_id: str = ""
) -> bytes:
    """A serialized JointTrajectory (little-endian CDR) of n points of m joints: ``time_from_start_ns``
    (n,) int, ``positions``/``velocities``/``accelerations`` (n, m); effort empty."""
    pos = np.asarray(positions, dtype=np.float64)
    n, m = pos.shape
    tfs = np.asarray(time_from_start_ns, dtype=np.int64).reshape(n)
    out = bytearray(b"\x00\x01\x00\x00")
    stamp_ns = int(stamp_ns)
    out += struct.pack("<iI", stamp_ns // NS, stamp_ns % NS)
    _string(out, frame_id)
    out += b"\0" * ((-(len(out) - 4)) % 4)
    out += struct.pack("<I", len(joint_names))
    for name in joint_names:
        _string(out, name)
    out += b"\0" * ((-(len(out) - 4)) % 4)
    out += struct.pack("<I", n)
    if n == 0:
        return bytes(out)
    head = np.zeros(1, dtype=_point_dtype(m, padded=(len(out) - 4) % 8 == 0))
    rest = np.zeros(n - 1, dtype=_point_dtype(m, padded=False))  # every later point starts at 4 mod 8
    for arr, sl in ((head, slice(0, 1)), (rest, slice(1, n))):
        arr["pc"] = arr["vc"] = arr["ac"] = m
        arr["p"], arr["v"], arr["a"] = (
            pos[sl],
            np.asarray(velocities, dtype=np.float64)[sl],
            np.asarray(accelerations, dtype=np.float64)[sl],
        )
        arr["sec"], arr["nsec"] = tfs[sl] // NS, tfs[sl] % NS
    return bytes(out) + head.tobytes() + rest.tobytes()


class SetpointWire:
    """The stream's JointTrajectory messages as bytes: the setpoint of one tick, optionally followed by
    later ones of the move (``time_from_start`` k / rate for the setpoint k ticks on; the next few,
    then sparser: ``core.lookahead.LookAhead``), which a drive follows while the stream is late.  One
    template per layout of ticks, with the stamp and the points' positions, velocities and
    accelerations written in place (a few us, against tens for an rclpy message)."""

    def __init__(self, joint_names, rate_hz: float = 1.0, frame_id: str = ""):
        self.names, self.m, self.frame_id = list(joint_names), len(joint_names), frame_id
        self.rate_hz = float(rate_hz)
        self._templates: dict = {}

    def _template(self, ticks: tuple):
        t = self._templates.get(ticks)
        if t is None:
            m, n = self.m, len(ticks)
            zeros = np.zeros((n, m))
            offsets = np.round(np.asarray(ticks, dtype=float) * (NS / self.rate_hz)).astype(np.int64)
            raw = encode(0, self.names, offsets, zeros, zeros, accelerations=zeros, frame_id=self.frame_id)
            head = len(
                encode(0, self.names, [], np.zeros((0, m)), zeros[:0], accelerations=zeros[:0], frame_id=self.frame_id)
            )
            first = _point_dtype(m, padded=(head - 4) % 8 == 0)
            t = self._templates[ticks] = (raw, head, first, _point_dtype(m, padded=False))
        return t

    def encode(self, stamp_ns: int, positions, velocities, accelerations, ticks=None) -> bytes:
        """One message of n points: ``positions``/``velocities``/``accelerations`` (n, m) or (m,), the
        points ``ticks`` (n ints, the first 0) ticks after the stamp; None: 0, 1, ..., n - 1."""
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, self.m)
        n = pos.shape[0]
        ticks = tuple(range(n)) if ticks is None else tuple(ticks)
        if len(ticks) != n:
            raise ValueError(f"{n} points at {len(ticks)} ticks")
        raw, head, first, rest = self._template(ticks)
        buf = bytearray(raw)
        struct.pack_into("<iI", buf, 4, stamp_ns // NS, stamp_ns % NS)
        a = np.frombuffer(buf, dtype=first, count=1, offset=head)
        vel = np.asarray(velocities, dtype=np.float64).reshape(n, self.m)
        acc = np.asarray(accelerations, dtype=np.float64).reshape(n, self.m)
        a["p"], a["v"], a["a"] = pos[:1], vel[:1], acc[:1]
        if n > 1:
            b = np.frombuffer(buf, dtype=rest, count=n - 1, offset=head + first.itemsize)
            b["p"], b["v"], b["a"] = pos[1:], vel[1:], acc[1:]
        return bytes(buf)


@dataclass(frozen=True)
class Setpoints:
    """JointTrajectory messages as arrays: for each of G messages of n points of m joints its stamp
    (G,), its points' offsets from it (G, n) and their positions, velocities and accelerations
    (G, n, m; a field every point leaves empty is None).  ``decode_setpoints`` gives one message
    (G = 1), ``decode_batch`` runs of messages of one layout."""

    joint_names: tuple
    stamps_ns: np.ndarray
    offsets_ns: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None
    accelerations: np.ndarray | None

    @property
    def stamp_ns(self) -> int:
        return int(self.stamps_ns[0])


def _header(data: bytes) -> tuple[tuple, int, int]:
    """(joint names, point count, where the points start) of a serialized JointTrajectory."""
    try:
        c = _Cursor(data)
        c.take("iI", 8, 4)
        c.string()
        names = tuple(c.string() for _ in range(c.count(5)))
        n = c.count(20)
    except struct.error as exc:
        raise TrajectoryDecodeError(str(exc)) from None
    return names, n, c.pos


@functools.lru_cache(maxsize=256)
def _message_dtype(m: int, n: int, head: int, size: int) -> np.dtype | None:
    """A whole little-endian message of ``size`` bytes whose n points (the layout ``encode`` writes)
    start at ``head``; None when they would not fit."""
    first, rest = _point_dtype(m, padded=(head - 4) % 8 == 0), _point_dtype(m, padded=False)
    if n < 1 or m < 1 or head + first.itemsize + (n - 1) * rest.itemsize > size:
        return None
    names, formats, offsets = ["sec", "nsec", "head"], ["<i4", "<u4", first], [4, 8, head]
    if n > 1:
        names.append("rest")
        formats.append((rest, (n - 1,)))
        offsets.append(head + first.itemsize)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": size})


def _uniform(joined: bytes, count: int, dtype: np.dtype, names: tuple) -> Setpoints | None:
    """``count`` messages of one layout (``joined``, each ``dtype.itemsize`` bytes) read at once; None
    when their points are not all m positions, velocities and accelerations with no effort."""
    arr = np.frombuffer(joined, dtype=dtype, count=count)
    m = len(names)
    head = arr["head"]
    rest = arr["rest"] if "rest" in dtype.names else None
    for part in (head, rest):
        if part is None:
            continue
        if not (
            np.all(part["pc"] == m) and np.all(part["vc"] == m) and np.all(part["ac"] == m) and not part["ec"].any()
        ):
            return None

    def column(key, scale=None):
        a = head[key][:, None] if rest is None else np.concatenate([head[key][:, None], rest[key]], axis=1)
        return a.astype(np.int64) if scale is None else a

    offsets = column("sec") * NS + column("nsec")
    return Setpoints(
        names,
        arr["sec"].astype(np.int64) * NS + arr["nsec"],
        offsets,
        column("p", 1),
        column("v", 1),
        accelerations=column("a", 1),
    )


def decode_setpoints(data: bytes) -> Setpoints:
    """One stream message as arrays (G = 1), read in one go where its points have the layout ``encode``
    writes (every point m positions, velocities and accelerations, no effort), else through ``decode``.
    Raises ``TrajectoryDecodeError`` for anything malformed, or points of uneven length."""
    data = bytes(data)
    names, n, head = _header(data)
    if data[:2] == b"\x00\x01":
        dtype = _message_dtype(len(names), n, head, len(data))  # rclpy may leave bytes after the points
        got = None if dtype is None else _uniform(data, 1, dtype, names)
        if got is not None:
            return got
    return _general(data, names)


def decode_batch(datas) -> tuple[list, list]:
    """Stream messages as they came, read a run at a time: consecutive messages of one layout (the
    same length and header after the stamp, as the stream sends them) in one numpy read.  Returns
    ``(runs, malformed)``: ``runs`` a list of ``(indices, Setpoints)`` in order, ``malformed`` the
    indices of messages that could not be read."""
    runs, malformed = [], []
    i, total = 0, len(datas)
    while i < total:
        data = bytes(datas[i])
        try:
            names, n, head = _header(data)
        except TrajectoryDecodeError:
            malformed.append(i)
            i += 1
            continue
        j = i + 1
        key = data[12:head]
        while j < total and len(datas[j]) == len(data) and datas[j][:2] == data[:2] and datas[j][12:head] == key:
            j += 1
        dtype = _message_dtype(len(names), n, head, len(data)) if data[:2] == b"\x00\x01" else None
        got = None if dtype is None else _uniform(b"".join(bytes(d) for d in datas[i:j]), j - i, dtype, names)
        if got is not None:
            runs.append((list(range(i, j)), got))
        else:  # another layout: one at a time
            for k in range(i, j):
                try:
                    runs.append(([k], decode_setpoints(datas[k])))
                except TrajectoryDecodeError:
                    malformed.append(k)
        i = j
    return runs, malformed


def _general(data: bytes, names: tuple) -> Setpoints:
    """Any serialized JointTrajectory through ``decode``, as arrays of one message."""
    m = len(names)
    msg = decode(data)

    def field(values, name):
        if all(len(v) == 0 for v in values):
            return None
        if any(len(v) != m for v in values):
            raise TrajectoryDecodeError(f"points with {name} not one per joint")
        return np.array(values, dtype=float).reshape(1, -1, m)

    pos = field([p.positions for p in msg.points], "positions")
    if pos is None:
        pos = np.zeros((1, 0, m))
    return Setpoints(
        names,
        np.array([msg.stamp_ns], dtype=np.int64),
        np.array([[p.time_from_start_ns for p in msg.points]], dtype=np.int64).reshape(1, -1),
        pos,
        field([p.velocities for p in msg.points], "velocities"),
        accelerations=field([p.accelerations for p in msg.points], "accelerations"),
    )


def encode_move(start_ns: int, joint_names, traj) -> bytes:
    """A sampled move (``core.planning.Trajectory``) as a serialized JointTrajectory from ``start_ns``:
    one point per sample, the actuators' positions, velocities and accelerations."""
    offsets = stamps_ns(0, traj.t, traj.t[0])
    return encode(
        start_ns, joint_names, offsets, traj.joint_position, traj.joint_velocity, accelerations=traj.joint_acceleration
    )
