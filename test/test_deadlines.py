import time

import numpy as np
import pytest

from flexmove_ros.core.deadlines import DeadlineClock, LatenessStats, StallGuard, TickLog


def test_wait_reaches_each_deadline_and_catches_up_when_late():
    clock = DeadlineClock(time.perf_counter() + 0.01, 1000.0)
    tick, late = clock.wait(0)
    assert tick == 0 and late >= 0 and time.perf_counter() >= clock.deadline(0)
    time.sleep(0.0105)  # miss about ten ticks
    tick, late = clock.wait(1)
    assert tick >= 10 and 0 <= late < clock.period


def test_stats_count_skipped_ticks_and_rate():
    st = LatenessStats()
    ticks = np.array([0, 1, 2, 5, 6, 9])
    st.add(ticks[:3], [1e-5, 2e-5, 3e-5], [0.0, 0.001, 0.002])
    st.add(ticks[3:], [4e-5, 5e-5, 6e-5], [0.005, 0.006, 0.009])
    s = st.summary()
    assert s["published"] == 6 and s["overruns"] == 4
    assert s["stalls"] == 2 and s["longest_stall"] == 2  # ticks 3-4 and 7-8
    assert s["rate_hz"] == pytest.approx(5 / 0.009)
    assert s["lateness_max"] == pytest.approx(6e-5)


def test_a_stall_across_chunks_and_at_the_start_counts_once():
    st = LatenessStats()
    st.add([3, 4], [0.0, 0.0], [0.0, 0.001])  # ticks 0-2 missed before the first publish
    st.add([10], [0.0], [0.007])  # 5-9 missed, across the chunk boundary
    s = st.summary()
    assert (s["overruns"], s["stalls"], s["longest_stall"]) == (8, 2, 5)


def test_ticklog_grows_and_hands_out_chunks():
    log = TickLog(2)
    for i in range(5):
        log.add(i, i * 1e-6, i * 1e-3)
    t1, l1, _ = log.take()
    log.add(7, 0.0, 0.007)
    t2, _, _ = log.take()
    assert t1.tolist() == [0, 1, 2, 3, 4] and t2.tolist() == [7]
    assert l1[3] == pytest.approx(3e-6)


def test_stall_guard_skips_a_little_shifts_a_stall_and_ends_a_long_one():
    g = StallGuard(max_skip=2, max_stall_ticks=100)
    assert g.choose(5, 5) == 5 and g.choose(6, 8) == 8  # on time; two skipped, allowed
    assert g.choose(9, 60) == 9  # 51 late: no jump, resume at 9, the rest 51 ticks later
    assert g.shift == 51 and g.stalls == [(9, 51)] and not g.ended
    assert g.choose(10, 10) == 10  # in the shifted numbering it is on time again
    assert g.choose(11, 70) == 11 and g.shift == 110 and g.ended  # 51 + 59 > 100: the move ends
    # a stream published through it never steps by more than 1 + max_skip setpoints
    rng = np.random.default_rng(2)
    g = StallGuard(max_skip=3, max_stall_ticks=10**9)
    published, i = [], 0
    for _ in range(5000):
        lateness = int(rng.choice([0, 0, 0, 1, 2, 4, 30, 700], p=[.5, .2, .1, .08, .05, .04, .02, .01]))
        got = g.choose(i, i + lateness)
        published.append(got)
        i = got + 1
    assert np.max(np.diff(published)) <= 4 and np.min(np.diff(published)) == 1
