import time

import numpy as np
import pytest

from flexmove_ros.core.deadlines import DeadlineClock, LatenessStats, TickLog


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
