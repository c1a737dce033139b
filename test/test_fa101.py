import math
import struct

import numpy as np
import pytest

from flexmove_ros.io import fa101


def test_round_trip():
    volts = np.array([0.1, -0.2, 3.5], dtype=np.float32)
    pkt = fa101.decode(fa101.encode(7, 1_700_000_000_000_000_000, 666_667, volts))
    assert pkt.sequence == 7 and pkt.t0_ns == 1_700_000_000_000_000_000 and pkt.period_ns == 666_667
    assert np.array_equal(pkt.volts, volts)
    assert pkt.times_ns().tolist() == [1_700_000_000_000_000_000 + i * 666_667 for i in range(3)]


def _header(magic=fa101.MAGIC, version=1, count=2, seq=1, t0=0, period=1000):
    return struct.pack("<4sBBHIQI", magic, version, 0, count, seq, t0, period)


@pytest.mark.parametrize(
    "data,kind",
    [
        (b"FA1D\x01", "truncated"),
        (_header() + b"\x00" * 4, "count"),  # says 2, carries 1
        (_header(count=1) + b"\x00" * 8, "count"),  # says 1, carries 2
        (_header(magic=b"XXXX") + b"\x00" * 8, "magic"),
        (_header(version=2) + b"\x00" * 8, "version"),
        (_header(period=0) + b"\x00" * 8, "period"),
        (_header(count=0), "count"),
        (_header() + struct.pack("<ff", 1.0, math.nan), "nonfinite"),
        (_header(count=2000) + b"\x00" * 8000, "oversized"),
    ],
)
def test_malformed_rejected_with_kind(data, kind):
    with pytest.raises(fa101.DatagramError) as exc:
        fa101.decode(data)
    assert exc.value.kind == kind


def test_sequence_tracker_gaps_and_out_of_order():
    tr = fa101.SequenceTracker()
    mk = lambda s: fa101.Packet(s, 0, 1, np.zeros(1, np.float32))
    assert tr.accept(mk(10)) and tr.accept(mk(11))
    assert tr.accept(mk(14)) and tr.gaps == 2
    assert not tr.accept(mk(12)) and not tr.accept(mk(14))
    assert tr.accept(mk(15)) and tr.gaps == 2
    wrap = fa101.SequenceTracker()
    assert wrap.accept(mk(0xFFFFFFFF)) and wrap.accept(mk(0)) and wrap.gaps == 0


def test_read_csv(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("time [s],volts\n0.0,0.1\n0.001,0.2\n\n0.002,0.3\n")
    t, v, unit = fa101.read_csv(p)
    assert unit == "V" and t.tolist() == [0.0, 0.001, 0.002] and v.tolist() == [0.1, 0.2, 0.3]
    p.write_text("t,accel [m/s^2]\n0,1\n1,2\n")
    assert fa101.read_csv(p)[2] == "m/s^2"
    for bad in ("t,foo\n0,1\n", "t,volts\n0,1\n0,2\n", "t,volts\n0,x\n", "t,volts\n"):
        p.write_text(bad)
        with pytest.raises(ValueError):
            fa101.read_csv(p)


def test_every_header_field_at_its_extremes_decodes_or_is_malformed():
    """The receive path's contract: a datagram decodes, with sample times a ROS stamp can hold, or
    raises DatagramError; nothing else, whatever the header says."""
    import itertools
    import struct

    from flexmove_ros.io.fa101 import HEADER, MAX_TIME_NS, DatagramError, Packet, decode

    u8, u16, u32, u64 = (
        (0, 1, 2, 255),
        (0, 1, 2, 1024, 1025, 65535),
        (0, 1, 2**31, 2**32 - 1),
        (0, 1, MAX_TIME_NS, MAX_TIME_NS + 1, 3 * 10**18, 2**63 - 1, 2**64 - 1),
    )
    decoded = refused = 0
    for version, flags, count, seq, t0, period in itertools.product(
        (1, 0, 255), u8[:2], u16, u32[:2] + u32[3:], u64, u32
    ):
        for n in {max(0, min(count, 1024)), 3}:
            data = HEADER.pack(b"FA1D", version, flags, count, seq, t0, period) + struct.pack(f"<{n}f", *([0.1] * n))
            try:
                p = decode(data)
            except DatagramError:
                refused += 1
                continue
            assert isinstance(p, Packet)
            times = p.times_ns()
            assert times[-1] <= MAX_TIME_NS and times.dtype == np.int64 and np.all(np.diff(times) > 0)
            decoded += 1
    assert decoded > 100 and refused > 1000


def test_a_sender_that_restarts_starts_a_new_session():
    from flexmove_ros.io.fa101 import REORDER_WINDOW, Packet, SequenceTracker

    def pkt(seq):
        return Packet(seq, 10**18, 1000, np.zeros(1, dtype=np.float32))

    tr = SequenceTracker()
    assert all(tr.accept(pkt(s)) for s in range(1000))
    assert not tr.accept(pkt(999)) and not tr.accept(pkt(1000 - REORDER_WINDOW))  # a duplicate, a late one
    assert tr.accept(pkt(0)) and tr.restarts == 1  # far behind: the sender started over
    assert all(tr.accept(pkt(s)) for s in range(1, 50)) and tr.gaps == 0
    assert tr.accept(pkt(60)) and tr.gaps == 10  # a gap in the new session
    # wrap-around is still in order, not a restart
    tr = SequenceTracker()
    assert tr.accept(pkt(2**32 - 1)) and tr.accept(pkt(0)) and tr.restarts == 0


def test_a_sender_restarting_within_the_reorder_window_loses_nothing():
    from flexmove_ros.io.fa101 import Packet, SequenceTracker

    pkt = lambda seq, t0: Packet(seq, t0, 1000, np.zeros(10, dtype=np.float32))
    tr = SequenceTracker()
    assert all(tr.accept(pkt(s, 10**18 + s * 10_000)) for s in range(30))
    assert not tr.accept(pkt(29, 10**18 + 29 * 10_000))  # the same datagram again: a duplicate
    # started over at 0, later in time: a new session, nothing of it dropped
    assert all(tr.accept(pkt(s, 10**18 + (100 + s) * 10_000)) for s in range(30)) and tr.restarts == 1


def test_each_sender_has_a_session_of_its_own():
    from flexmove_ros.io.fa101 import Packet, Sessions

    pkt = lambda seq, t0: Packet(seq, t0, 1000, np.zeros(10, dtype=np.float32))
    s = Sessions()
    good, other, stray = ("10.0.0.1", 5000), ("10.0.0.2", 5000), ("10.0.0.1", 6000)
    kept = 0
    for i in range(750):
        kept += s.accept(good, pkt(i, 10**18 + i * 10_000))[0]
        s.accept(other, pkt(10_000 + i, 10**18 + i * 10_000))  # a second valid sender, its own numbers
        if i == 100:
            assert s.accept(stray, pkt(i + 40, 10**18 + i * 10_000)) == (True, True)  # one stray datagram
    assert kept == 750 and s.gaps == 0 and s.senders == 3


def test_allowed_sender_names_an_address_and_optionally_a_port():
    from flexmove_ros.io.fa101 import sender_rule

    assert sender_rule("") == ("", None) and sender_rule("127.0.0.1") == ("127.0.0.1", None)
    assert sender_rule("10.0.0.7:5601") == ("10.0.0.7", 5601) and sender_rule("::1") == ("::1", None)
    for bad in ("not an address", "10.0.0.7:0", "10.0.0.7:70000", "10.0.0.7:x"):
        with pytest.raises(ValueError):
            sender_rule(bad)
