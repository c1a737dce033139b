"""FA101 samples on the wire and on disk: the UDP datagram format and CSV files.

Datagram (little endian), 24-byte header then ``count`` float32 samples in volts:

    offset  size  field
    0       4     magic        b"FA1D"
    4       1     version      1
    5       1     flags        0 (reserved)
    6       2     count        number of samples, 1..MAX_SAMPLES
    8       4     sequence     uint32, +1 per datagram
    12      8     t0_ns        uint64, time of the first sample, ns since the Unix epoch
    20      4     period_ns    uint32, sample period, > 0
    24      4*count  volts     float32

A datagram of any other size, magic, version or count, with a zero period, a non-finite sample or
sample times that a ROS stamp cannot hold (seconds beyond int32, i.e. past 2038-01-19) is rejected
whole.  Every field at every value decodes or raises ``DatagramError``; nothing else.
"""

from __future__ import annotations

import csv
import math
import struct
from dataclasses import dataclass

import numpy as np

from ..core.units import NS

MAGIC = b"FA1D"
VERSION = 1
HEADER = struct.Struct("<4sBBHIQI")
MAX_SAMPLES = 1024
MAX_DATAGRAM = HEADER.size + 4 * MAX_SAMPLES
MAX_TIME_NS = (2**31 - 1) * NS  # the last second a builtin_interfaces/Time (int32 sec) holds
REORDER_WINDOW = 64  # a sequence this far behind the last one is a late duplicate; further: a new session


class DatagramError(ValueError):
    """A datagram that is not a valid FA101 packet; ``kind`` names the reason for counters."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class Packet:
    sequence: int
    t0_ns: int
    period_ns: int
    volts: np.ndarray  # float32

    def times_ns(self) -> np.ndarray:
        return self.t0_ns + self.period_ns * np.arange(self.volts.size, dtype=np.int64)


def encode(sequence: int, t0_ns: int, period_ns: int, volts) -> bytes:
    v = np.asarray(volts, dtype="<f4").ravel()
    if not 1 <= v.size <= MAX_SAMPLES:
        raise ValueError(f"a datagram holds 1..{MAX_SAMPLES} samples, got {v.size}")
    if period_ns <= 0:
        raise ValueError("period_ns must be > 0")
    return HEADER.pack(MAGIC, VERSION, 0, v.size, sequence & 0xFFFFFFFF, int(t0_ns), int(period_ns)) + v.tobytes()


def decode(data: bytes) -> Packet:
    """The packet in ``data``, or ``DatagramError`` with ``kind`` one of: truncated, oversized,
    magic, version, count, period, nonfinite."""
    if len(data) < HEADER.size:
        raise DatagramError("truncated", f"datagram of {len(data)} bytes is shorter than the header")
    if len(data) > MAX_DATAGRAM:
        raise DatagramError("oversized", f"datagram of {len(data)} bytes exceeds {MAX_DATAGRAM}")
    magic, version, _flags, count, seq, t0_ns, period_ns = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise DatagramError("magic", f"bad magic {magic!r}")
    if version != VERSION:
        raise DatagramError("version", f"unsupported version {version}")
    if not 1 <= count <= MAX_SAMPLES or len(data) != HEADER.size + 4 * count:
        raise DatagramError("count", f"count {count} does not match the {len(data) - HEADER.size} payload bytes")
    if period_ns == 0:
        raise DatagramError("period", "sample period is zero")
    last_ns = t0_ns + period_ns * (count - 1)  # Python ints: no overflow
    if last_ns > MAX_TIME_NS:
        raise DatagramError("time", f"sample times up to {last_ns} ns are beyond what a ROS stamp holds")
    volts = np.frombuffer(data, dtype="<f4", count=count, offset=HEADER.size)
    if not np.all(np.isfinite(volts)):
        raise DatagramError("nonfinite", "a sample is NaN or infinite")
    return Packet(seq, t0_ns, period_ns, volts)


class SequenceTracker:
    """Classifies packets by sequence number: in order, after a gap (kept), a duplicate or a small
    reorder (dropped), or far behind the last one: a sender that restarted, which starts a new
    session (kept, counted in ``restarts``) instead of being locked out until it catches up."""

    def __init__(self, reorder_window: int = REORDER_WINDOW):
        self.expected: int | None = None
        self.gaps = 0  # datagrams missing between accepted ones
        self.restarts = 0
        self.reorder_window = int(reorder_window)
        self.newest_ns: int | None = None  # the last sample time of the newest datagram accepted

    def accept(self, packet: Packet) -> bool:
        if self.expected is not None:
            ahead = (packet.sequence - self.expected) & 0xFFFFFFFF
            if ahead >= 0x80000000:  # behind what was already accepted
                behind = 0x100000000 - ahead  # 1 = the last accepted one again
                # a duplicate or a reordered datagram is no newer than what was accepted; one behind in
                # number but newer in time is the sender started over
                if behind <= self.reorder_window and (self.newest_ns is None or packet.t0_ns <= self.newest_ns):
                    return False
                self.restarts += 1
            else:
                self.gaps += ahead
        self.expected = (packet.sequence + 1) & 0xFFFFFFFF
        last = packet.t0_ns + packet.period_ns * max(packet.volts.size - 1, 0)
        self.newest_ns = last if self.newest_ns is None else max(self.newest_ns, last)
        return True


class Sessions:
    """One ``SequenceTracker`` per sender, keyed by (address, port): a second sender, a stray datagram
    or a restarted one never disturbs another's sequence.  ``accept`` says whether to keep the
    datagram and whether its sender is new; ``gaps`` and ``restarts`` add up every session."""

    MAX_SENDERS = 64  # beyond, the least recently heard sender is forgotten

    def __init__(self, reorder_window: int = REORDER_WINDOW):
        self.reorder_window = int(reorder_window)
        self._trackers: dict = {}  # (address, port) -> SequenceTracker, most recently heard last

    def accept(self, sender: tuple, packet: Packet) -> tuple[bool, bool]:
        tracker = self._trackers.pop(sender, None)
        new = tracker is None
        if new:
            tracker = SequenceTracker(self.reorder_window)
            while len(self._trackers) >= self.MAX_SENDERS:
                self._trackers.pop(next(iter(self._trackers)))
        self._trackers[sender] = tracker
        return tracker.accept(packet), new

    @property
    def senders(self) -> int:
        return len(self._trackers)

    @property
    def gaps(self) -> int:
        return sum(t.gaps for t in self._trackers.values())

    @property
    def restarts(self) -> int:
        return sum(t.restarts for t in self._trackers.values())


def sender_rule(text: str) -> tuple[str, int | None]:
    """``udp.allowed_sender`` as (address, port or None): '' (any), 'ADDRESS' or 'ADDRESS:PORT';
    ValueError saying why for anything else."""
    import ipaddress

    text = str(text).strip()
    if not text:
        return "", None
    host, sep, port = text.rpartition(":") if text.count(":") == 1 else (text, "", "")
    try:
        ipaddress.ip_address(host)
    except ValueError:
        raise ValueError(f"udp.allowed_sender must be an IP address or ADDRESS:PORT (or ''), got {text!r}") from None
    if not sep:
        return host, None
    if not (port.isdigit() and 1 <= int(port) <= 65535):
        raise ValueError(f"udp.allowed_sender's port must be 1..65535, got {port!r}")
    return host, int(port)


def read_csv(path):
    """``(t s, values, unit)`` from a CSV file with a header line: time in the first column, volts
    (a header naming ``volt`` or ``V``) or m/s^2 (``accel`` or ``m/s``) in the second."""
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        try:
            header = next(reader)
        except StopIteration:
            raise ValueError(f"{path}: empty file") from None
        if len(header) < 2:
            raise ValueError(f"{path}: need a time and a value column, header is {header}")
        name = header[1].strip().lower()
        if "volt" in name or name in ("v", "[v]", "u_v"):
            unit = "V"
        elif "acc" in name or "m/s" in name:
            unit = "m/s^2"
        else:
            raise ValueError(f"{path}: column {header[1]!r} is neither volts nor m/s^2")
        t, values = [], []
        for line, row in enumerate(reader, start=2):
            if not row or not "".join(row).strip():
                continue
            try:
                ti, vi = float(row[0]), float(row[1])
            except (ValueError, IndexError):
                raise ValueError(f"{path}:{line}: not two numbers: {row}") from None
            if not (math.isfinite(ti) and math.isfinite(vi)):
                raise ValueError(f"{path}:{line}: not finite: {row}")
            t.append(ti)
            values.append(vi)
    t = np.array(t)
    if t.size == 0:
        raise ValueError(f"{path}: no samples")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"{path}: time must increase strictly")
    return t, np.array(values), unit


def send_stream(
    sock,
    address,
    t0_ns: int,
    period_ns: int,
    volts,
    per_datagram: int = 15,
    sequence: int = 0,
    pace: bool = True,
    stop=None,
) -> int:
    """Send ``volts`` as consecutive datagrams of ``per_datagram`` samples to ``address``.

    With ``pace`` each datagram leaves when its last sample is due (``t0_ns`` on the system clock),
    as a data-acquisition computer would send it.  Returns the next sequence number.
    """
    import time

    volts = np.asarray(volts, dtype=np.float32)
    per_datagram = max(1, min(int(per_datagram), MAX_SAMPLES))
    for i in range(0, volts.size, per_datagram):
        if stop is not None and stop():
            break
        chunk = volts[i : i + per_datagram]
        first_ns = t0_ns + i * period_ns
        if pace:
            due = first_ns + (chunk.size - 1) * period_ns
            delay = (due - time.time_ns()) * 1e-9
            if delay > 0:
                time.sleep(delay)
        sock.sendto(encode(sequence, first_ns, period_ns, chunk), address)
        sequence = (sequence + 1) & 0xFFFFFFFF
    return sequence
