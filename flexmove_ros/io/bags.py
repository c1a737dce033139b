"""rosbag2 bags through rosbags: writing (MCAP) and reading (MCAP or sqlite3, ours or ``ros2 bag``'s).

A bag cut short by a crash (an MCAP file without its footer and no ``metadata.yaml``) is still
read up to its last complete record; anything else unreadable raises ``BagError`` with one line.

Every write goes through one lock (rosbags' ``Writer`` is not thread-safe: a connection added while
another thread writes a message corrupts the chunk being built), and log times never go backwards
(a message received before the last one written is logged at that one's time), so the records of
a bag cut short are in time order and every reader can take them linearly.
"""

from __future__ import annotations

import shutil
import struct
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path

MCAP_MAGIC = b"\x89MCAP0\r\n"


class BagError(RuntimeError):
    """A path that is not a readable bag, or a bag without what is asked of it."""


@dataclass(frozen=True)
class QosSpec:
    """Offered QoS of a recorded topic, with rclpy's enum values (1 = keep last / reliable / transient local)."""

    history: int = 1
    depth: int = 10
    reliability: int = 1
    durability: int = 2
    liveliness: int = 1


def _rosbags_qos(q: QosSpec):
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)
    return Qos(
        history=QosHistory(q.history),
        depth=q.depth,
        reliability=QosReliability(q.reliability),
        durability=QosDurability(q.durability),
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness(q.liveliness),
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )


class BagWriter:
    """A rosbag2 bag in MCAP (version 9, as Jazzy's ``ros2 bag`` writes) of serialized messages."""

    def __init__(self, path):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} exists already; choose a new bag folder")
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._lock = threading.Lock()  # every use of self._writer holds it
        self._connections: dict[str, object] = {}
        self._last_ns = 0
        self.counts: dict[str, int] = {}
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, qos: list | tuple = ()) -> None:
        """``msgtype`` as ``pkg/msg/Type``; ``qos``: the publishers' offered ``QosSpec``s."""
        with self._lock:
            if topic in self._connections:
                return
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=self._typestore, offered_qos_profiles=[_rosbags_qos(q) for q in qos]
            )
            self.counts[topic] = 0

    def has_topic(self, topic: str) -> bool:
        with self._lock:
            return topic in self._connections

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """One message, logged at ``timestamp_ns`` or, if that is earlier, at the last log time."""
        with self._lock:
            if self.closed:
                raise BagError(f"{self.path}: the bag is closed")
            t = max(int(timestamp_ns), self._last_ns)
            self._writer.write(self._connections[topic], t, data)
            self._last_ns = t
            self.counts[topic] += 1

    def close(self) -> None:
        with self._lock:
            if not self.closed:
                self.closed = True
                self._writer.close()


# ------------------------------------------------------------------------------------------ reading
def _last_complete_record(data: bytes) -> int:
    """Offset just past the last complete top-level MCAP record of a file cut short."""
    pos = len(MCAP_MAGIC)
    end = pos
    while pos + 9 <= len(data):
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        nxt = pos + 9 + length
        if nxt > len(data):
            break
        if data[pos] == 0x02:  # a footer: the file is complete after all
            return nxt
        end = pos = nxt
    return end


def recover_mcap(path: Path, out: Path) -> int:
    """Copy an MCAP file cut short into ``out``, closed after its last complete record with an
    empty footer; returns the bytes kept."""
    data = path.read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise BagError(f"{path}: not an MCAP file")
    keep = _last_complete_record(data)
    if keep <= len(MCAP_MAGIC):
        raise BagError(f"{path}: truncated before its first record")
    footer = bytes([0x02]) + struct.pack("<Q", 20) + struct.pack("<QQI", 0, 0, 0)
    out.write_bytes(data[:keep] + footer + MCAP_MAGIC)
    return keep


@dataclass
class Message:
    topic: str
    msgtype: str
    timestamp: int  # ns, when it was recorded
    data: bytes  # CDR


class BagReader:
    """Messages of a bag folder (or of one ``.mcap``/``.db3`` file in it), deserialized on demand."""

    def __init__(self, path):
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        self.warning: str | None = None
        self._tmp: str | None = None
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        if not self.path.exists():
            raise BagError(f"{self.path}: no such file or folder")
        folder = self.path if self.path.is_dir() else self.path.parent
        if (folder / "metadata.yaml").is_file():
            self._open_rosbag2(folder)
        else:
            self._open_bare(folder)

    def _open_rosbag2(self, folder: Path) -> None:
        from rosbags.rosbag2 import Reader

        self.file = next(iter(sorted(folder.glob("*.mcap")) or sorted(folder.glob("*.db3"))), None)
        try:
            self._reader = Reader(folder)
            self._reader.open()
        except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds for damaged bags
            raise BagError(f"{folder}: not a readable rosbag2 bag ({_one_line(exc)})") from None
        self.topics = {c.topic: c.msgtype for c in self._reader.connections}
        self._iter = lambda topics: (
            (c.topic, c.msgtype, t, d)
            for c, t, d in self._reader.messages(
                connections=[c for c in self._reader.connections if topics is None or c.topic in topics]
            )
        )

    def _open_bare(self, folder: Path) -> None:
        """A folder whose metadata.yaml is missing: a bag cut short while being recorded."""
        from rosbags.rosbag2.storage_mcap import McapReader

        files = sorted(folder.glob("*.mcap")) if self.path.is_dir() else [self.path]
        if not files or files[0].suffix != ".mcap":
            raise BagError(f"{self.path}: not a bag (no metadata.yaml and no .mcap file)")
        src = files[0]
        self._tmp = tempfile.mkdtemp(prefix="flexmove-recovered-")
        fixed = Path(self._tmp) / src.name
        data = src.read_bytes()
        complete = data.endswith(MCAP_MAGIC) and len(data) > 2 * len(MCAP_MAGIC)
        if complete:
            shutil.copyfile(src, fixed)
        else:
            kept = recover_mcap(src, fixed)
            self.warning = (
                f"{src} was cut short (no footer, no metadata.yaml): reading the "
                f"{kept} of {len(data)} bytes up to its last complete record"
            )
        self.file = fixed
        try:
            self._reader = McapReader(fixed)
            self._reader.open()
        except Exception as exc:  # noqa: BLE001 - whatever the reader raised, it is reported as a damaged file
            raise BagError(f"{src}: not a readable MCAP bag ({_one_line(exc)})") from None
        self.topics = {c.topic: c.msgtype for c in self._reader.connections}
        self._iter = lambda topics: (
            (c.topic, c.msgtype, t, d)
            for c, t, d in self._reader.messages(
                [c for c in self._reader.connections if topics is None or c.topic in topics]
            )
        )

    def written_counts(self) -> dict[str, int] | None:
        """Messages per topic as the writer counted them, read from ``metadata.yaml`` itself; None for a
        bag cut short (no metadata.yaml).  BagError when the file is there but does not say."""
        import yaml

        folder = self.path if self.path.is_dir() else self.path.parent
        meta = folder / "metadata.yaml"
        if self.warning is not None or not meta.is_file():
            return None
        try:
            info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
            counts: dict[str, int] = {}
            for entry in info["topics_with_message_count"]:
                topic = entry["topic_metadata"]["name"]
                counts[topic] = counts.get(topic, 0) + int(entry["message_count"])
        except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
            raise BagError(f"{meta}: does not say how many messages each topic holds ({_one_line(exc)})") from None
        return counts

    def messages(self, topics=None):
        """``Message``s in recorded order, of ``topics`` (all when None)."""
        try:
            for topic, msgtype, t, data in self._iter(None if topics is None else set(topics)):
                yield Message(topic, msgtype, t, bytes(data))
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001 - whatever the reader raised, it is reported as a damaged file
            raise BagError(f"{self.path}: damaged while reading ({_one_line(exc)})") from None

    def deserialize(self, msg: Message):
        return self._typestore.deserialize_cdr(msg.data, msg.msgtype)

    def close(self) -> None:
        try:
            self._reader.close()
        finally:
            if self._tmp:
                shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def mcap_counts(path) -> dict[str, int]:
    """Messages per topic of an MCAP file read linearly by the MCAP project's own reader (``mcap``),
    every CRC checked where the writer wrote one (rosbags writes none: 0 means none; ``ros2 bag
    record`` does); log times must not go backwards.  ``BagError`` when it cannot."""
    from mcap.reader import NonSeekingReader

    counts: dict[str, int] = {}
    last = None
    try:
        with open(path, "rb") as fh:
            for _schema, channel, message in NonSeekingReader(fh, validate_crcs=True).iter_messages(
                log_time_order=False
            ):
                if last is not None and message.log_time < last:
                    raise BagError(f"{path}: log times go backwards ({message.log_time} after {last})")
                last = message.log_time
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001 - the mcap reader raises several kinds for damaged files
        raise BagError(f"{path}: the mcap reader cannot read it ({_one_line(exc)})") from None
    return counts


def verify_bag(path, expected: dict | None = None, published: dict | None = None) -> dict[str, int]:
    """Read every message of a bag with rosbags and with the mcap reader (CRCs checked); both must
    give the same count per topic, the same as its ``metadata.yaml``, and ``expected`` (e.g. the
    recorder's own counts) where given.  ``published``: ``{topic: n}`` that the publishers say they
    sent while the recorder listened; the bag must hold at least that many of each (it may hold more:
    what was sent before or after the count was taken).  A bag cut short is checked as recovered.
    Returns the counts; ``BagError`` says what is wrong."""
    with BagReader(path) as bag:
        by_rosbags: dict[str, int] = {}
        for msg in bag.messages():
            by_rosbags[msg.topic] = by_rosbags.get(msg.topic, 0) + 1
        if bag.file is None or bag.file.suffix != ".mcap":
            raise BagError(f"{path}: not an MCAP bag")
        by_mcap = mcap_counts(bag.file)
        written = bag.written_counts()
    if by_rosbags != by_mcap:
        raise BagError(f"{path}: rosbags reads {by_rosbags}, the mcap reader {by_mcap}")
    if written is not None and {t: n for t, n in written.items() if n} != by_rosbags:
        raise BagError(f"{path}: holds {by_rosbags}, its metadata.yaml says {written}")
    if expected is not None:
        want = {t: n for t, n in expected.items() if n}
        if by_rosbags != want:
            raise BagError(f"{path}: holds {by_rosbags}, the recorder wrote {want}")
    short = {t: (by_rosbags.get(t, 0), n) for t, n in (published or {}).items() if by_rosbags.get(t, 0) < n}
    if short:
        raise BagError(
            f"{path}: lost messages: "
            + ", ".join(f"{t} holds {have} of {n} published" for t, (have, n) in sorted(short.items()))
        )
    return by_rosbags


def is_cut(path) -> bool:
    """A bag folder cut short while being recorded: an ``.mcap`` file and no ``metadata.yaml``."""
    folder = Path(path)
    return folder.is_dir() and not (folder / "metadata.yaml").exists() and any(folder.glob("*.mcap"))


def recover_bag(path) -> dict[str, int]:
    """Rewrite a bag cut short (``is_cut``) in place as a whole rosbag2 bag: every message up to the
    cut file's last complete record, into a proper MCAP (summary, index, footer) with its
    ``metadata.yaml``, readable by any tool (``mcap``, ``ros2 bag``, rosbags).  The cut file is kept
    beside it as ``<name>.cut``.  Returns the messages per topic; ``BagError`` when it cannot."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    folder = Path(path)
    if not is_cut(folder):
        raise BagError(f"{folder}: not a bag cut short (a folder with an .mcap file and no metadata.yaml)")
    typestore = get_typestore(Stores.ROS2_JAZZY)
    staging = Path(tempfile.mkdtemp(prefix="flexmove-recover-", dir=folder.parent)) / folder.name
    counts: dict[str, int] = {}
    with BagReader(folder) as bag:
        writer = Writer(staging, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        try:
            conns = {}
            for c in bag._reader.connections:
                qos = list(getattr(getattr(c, "ext", None), "offered_qos_profiles", []) or [])
                try:
                    conns[c.topic] = writer.add_connection(
                        c.topic, c.msgtype, typestore=typestore, offered_qos_profiles=qos
                    )
                except Exception:  # noqa: BLE001 - QoS the cut file could not carry: recorded without it
                    conns[c.topic] = writer.add_connection(c.topic, c.msgtype, typestore=typestore)
                counts[c.topic] = 0
            last = 0
            for msg in bag.messages():
                last = max(last, msg.timestamp)
                writer.write(conns[msg.topic], last, msg.data)
                counts[msg.topic] += 1
        finally:
            writer.close()
    for cut in folder.glob("*.mcap"):
        cut.rename(cut.with_suffix(".cut"))
    for f in staging.iterdir():
        shutil.move(str(f), folder / f.name)
    shutil.rmtree(staging.parent, ignore_errors=True)
    return counts


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def find_topic(topics, name: str) -> str | None:
    """The recorded topic that is ``name`` (absolute) or ends in ``/name`` (a namespaced session)."""
    if name in topics:
        return name
    matches = sorted(t for t in topics if t.endswith("/" + name.lstrip("/")))
    return matches[0] if matches else None


__all__ = [
    "BagError",
    "BagReader",
    "BagWriter",
    "QosSpec",
    "find_topic",
    "is_cut",
    "mcap_counts",
    "recover_bag",
    "recover_mcap",
    "verify_bag",
]
