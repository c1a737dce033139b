"""Bags are never corrupted: every write serialized, log times in order, and every bag read back
whole by rosbags and by the MCAP project's own reader."""

import struct
import threading
import time

import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu

from flexmove_ros.io.bags import BagError, BagReader, BagWriter, mcap_counts, recover_mcap, verify_bag

DATA = serialize_message(Imu())


def test_topics_added_while_another_thread_writes_leave_a_readable_bag(tmp_path):
    """rosbags' Writer alone: a connection added during a write corrupts the chunk (6 of 6 bags
    unreadable); through BagWriter every bag reads back whole, with both readers."""
    for trial in range(3):
        out = tmp_path / f"bag{trial}"
        w = BagWriter(out)
        w.add_topic("/accel", "sensor_msgs/msg/Imu")
        stop = threading.Event()

        def writer():
            i = 0
            while not stop.is_set():
                w.write("/accel", 1_000_000_000 + i, DATA)
                i += 1

        th = threading.Thread(target=writer)
        th.start()
        for j in range(30):
            w.add_topic(f"/t{j}", "sensor_msgs/msg/Imu")
            w.write(f"/t{j}", 1_000_000_000, DATA)
            time.sleep(0.005)
        stop.set()
        th.join()
        counts = dict(w.counts)
        w.close()
        assert counts["/accel"] > 1000
        assert verify_bag(out, counts) == counts


def test_log_times_never_go_backwards_and_a_cut_bag_reads_in_order(tmp_path):
    out = tmp_path / "bag"
    w = BagWriter(out)
    w.add_topic("/a", "sensor_msgs/msg/Imu")
    w.add_topic("/b", "sensor_msgs/msg/Imu")
    # two topics drained in batches: their receive stamps interleave out of order
    for i in range(20000):
        w.write("/a" if i % 2 else "/b", 10**9 + (i // 2) * 1000 + (500_000 if i % 2 else 0), DATA)
    counts = dict(w.counts)
    w.close()
    with BagReader(out) as bag:
        stamps = [m.timestamp for m in bag.messages()]
    assert sorted(stamps) == stamps
    assert verify_bag(out, counts) == counts
    # cut as a crash would leave it: no metadata.yaml, no footer
    src = next(out.glob("*.mcap"))
    data = src.read_bytes()
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / src.name).write_bytes(data[: int(len(data) * 0.6)])
    got = verify_bag(cut)
    assert 0 < sum(got.values()) < sum(counts.values())
    fixed = tmp_path / "fixed.mcap"
    recover_mcap(cut / src.name, fixed)
    assert mcap_counts(fixed) == got


def test_verify_bag_says_what_is_wrong(tmp_path):
    out = tmp_path / "bag"
    w = BagWriter(out)
    w.add_topic("/a", "sensor_msgs/msg/Imu")
    for i in range(10):
        w.write("/a", 10**9 + i, DATA)
    w.close()
    with pytest.raises(BagError, match="recorder wrote"):
        verify_bag(out, {"/a": 11})
    with pytest.raises(BagError, match="closed"):
        w.write("/a", 10**9, DATA)
    # a damaged record inside a chunk: the mcap reader skips the rest of that chunk without a word,
    # which is why verify_bag compares both readers and the writer's own counts (rosbags writes no
    # chunk CRCs, 0 meaning none; what the CRC check guards is bags from writers that do)
    import shutil

    damaged = tmp_path / "damaged"
    shutil.copytree(out, damaged)
    src = next(damaged.glob("*.mcap"))
    data = bytearray(src.read_bytes())
    pos = 8
    while data[pos] != 0x06:  # walk the top-level records to the first chunk
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    end = pos + 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    src.write_bytes(bytes(data[:pos] + data[end:]))  # the chunk with the messages is gone
    assert sum(mcap_counts(src).values()) == 0
    with pytest.raises(BagError):
        verify_bag(damaged)


def _cut_bag(tmp_path, n=5000, keep=0.6):
    out = tmp_path / "whole"
    w = BagWriter(out)
    w.add_topic("/a", "sensor_msgs/msg/Imu")
    w.add_topic("/b", "sensor_msgs/msg/Imu")
    for i in range(n):
        w.write("/a" if i % 2 else "/b", 10**9 + i * 1000, DATA)
    w.close()
    src = next(out.glob("*.mcap"))
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / src.name).write_bytes(src.read_bytes()[: int(src.stat().st_size * keep)])
    return cut


def test_a_cut_bag_is_recovered_in_place_into_one_every_tool_reads(tmp_path):
    from mcap.reader import make_reader

    from flexmove_ros.io.bags import is_cut, recover_bag

    cut = _cut_bag(tmp_path)
    assert is_cut(cut)
    # what the mcap tools make of a cut file: one of the several errors its reader raises
    with open(next(cut.glob("*.mcap")), "rb") as fh, pytest.raises(Exception):  # noqa: B017
        list(make_reader(fh).iter_messages())
    readable = verify_bag(cut)  # the package's reader recovers it on the fly
    got = recover_bag(cut)
    assert got == readable and not is_cut(cut) and (cut / "metadata.yaml").is_file()
    assert len(list(cut.glob("*.cut"))) == 1  # the cut file is kept beside it
    mcap_file = next(cut.glob("*.mcap"))
    with open(mcap_file, "rb") as fh:  # the seeking reader (summary, index) takes it now
        reader = make_reader(fh)
        assert sum(s.message_count for s in [reader.get_summary().statistics]) == sum(got.values())
        assert sum(1 for _ in reader.iter_messages()) == sum(got.values())
    assert verify_bag(cut) == got  # and against its metadata.yaml
    with pytest.raises(BagError, match="not a bag cut short"):
        recover_bag(cut)
