import time

import numpy as np
import pytest

from flexmove_ros.core.deadlines import SPIN_S, DeadlineClock, LatenessStats, StallGuard, TickLog, wake_spin


def test_wait_reaches_each_deadline_and_catches_up_when_late():
    clock = DeadlineClock(time.perf_counter() + 0.01, 1000.0)
    first, late = clock.wait(0)  # tick 0, or a later one when this process was descheduled on the way
    assert first >= 0 and 0 <= late < clock.period and time.perf_counter() >= clock.deadline(0)
    time.sleep(0.0105)  # miss about ten ticks
    tick, late = clock.wait(first + 1)
    assert tick >= first + 10 and 0 <= late < clock.period


def test_without_a_spin_a_wait_still_never_returns_before_its_deadline():
    clock = DeadlineClock(time.perf_counter() + 0.005, 1000.0, spin_s=0.0)
    for i in range(20):
        tick, late = clock.wait(i)
        assert tick >= i and late >= 0.0 and time.perf_counter() >= clock.deadline(tick)


def test_a_stream_spins_only_when_each_message_is_the_drives_only_setpoint():
    assert wake_spin(0) == SPIN_S > 0.0
    assert wake_spin(1) == wake_spin(15) == 0.0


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


def test_stall_guard_catches_up_in_bounded_steps_and_ends_a_long_stall():
    g = StallGuard(max_skip=2, max_stall_ticks=100)
    assert g.choose(5, 5) == 5 and g.choose(6, 8) == 8  # on time; two behind: skipped at once
    # 51 behind: no jump, at most 2 beyond the next one each tick, until caught up
    i, due, published = 9, 60, []
    while True:
        got = g.choose(i, due)
        published.append(got)
        i, due = got + 1, due + 1
        if got == due - 1:
            break
    assert np.max(np.diff([8] + published)) == 3 and g.stalls == [(9, 51)] and not g.ended
    assert published[-1] == due - 1 and len(published) < 30  # caught up: on time again
    assert g.choose(i, i + 101) == i and g.ended  # more than max_stall behind: the move ends
    # a stream published through it never steps by more than 1 + max_skip setpoints and keeps up
    rng = np.random.default_rng(2)
    g = StallGuard(max_skip=2, max_stall_ticks=10**9)
    published, i, wall = [], 0, 0
    for _ in range(20000):
        wall += 1 + int(rng.choice([0, 0, 0, 1, 2, 4, 30], p=[0.6, 0.2, 0.1, 0.05, 0.02, 0.02, 0.01]))
        got = g.choose(i, wall)
        published.append(got)
        i = got + 1
    steps = np.diff(published)
    assert steps.max() <= 3 and steps.min() == 1
    assert wall - published[-1] < 200  # it keeps up with the clock


def test_a_stall_that_deepens_while_catching_up_counts_its_deepest_lag():
    """A loop that falls 3 ticks behind, then keeps waking later than it catches up (a busy machine):
    the stall is one, and its size is how far behind it got, not where it began (reported as 2 ms,
    a 54 ms stall had been called "within the look-ahead: the robot followed the plan")."""
    g = StallGuard(max_skip=2, max_stall_ticks=1000)
    i, due = 10, 13  # 3 behind
    lags = []
    for _ in range(30):  # each tick wakes 4 ticks later, and catches up 3
        got = g.choose(i, due)
        lags.append(due - i)
        i, due = got + 1, due + 4
    assert len(g.stalls) == 1 and g.stalls[0] == (10, max(lags)) and max(lags) > 30
    # caught up, then behind again: a second stall, counted apart
    g.choose(i, i)
    g.choose(i + 1, i + 6)
    assert len(g.stalls) == 2 and g.stalls[1] == (i + 1, 5)


def test_a_clock_needs_a_positive_finite_rate():
    assert DeadlineClock(0.0, 0.5).period == 2.0  # any rate above 0, however slow
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError) as err:
            DeadlineClock(0.0, bad)
        assert str(err.value) == f"rate_hz must be > 0, got {bad!r}"


def test_the_current_tick_is_the_last_one_due():
    clock = DeadlineClock(1000.0, 1500.0)
    for i in (0, 1, 3, 7, 1499, 1500, 123457):
        due = clock.deadline(i)
        assert clock.current_tick(due) == i  # at its deadline, a tick is current (rounding forgiven)
        assert clock.current_tick(due + 0.5 * clock.period) == i
    assert clock.current_tick(999.0) == 0  # before the first tick
    now = DeadlineClock(time.perf_counter() - 10.0, 10.0)
    assert 100 <= now.current_tick() <= 101  # no time given: the process's perf_counter


class _FakeTime:
    """perf_counter that moves on by ``step`` each time it is read, and sleep that moves it on."""

    def __init__(self, now, step):
        self.now, self.step, self.slept = now, step, []

    def perf_counter(self):
        self.now += self.step
        return self.now - self.step

    def sleep(self, s):
        self.slept.append(s)
        self.now += s


def test_a_wait_sleeps_to_its_spin_then_spins_to_its_deadline_exactly(monkeypatch):
    import flexmove_ros.core.deadlines as deadlines

    fake = _FakeTime(0.0, 2.0**-6)  # binary fractions: the spin lands on the deadline exactly
    monkeypatch.setattr(deadlines, "time", fake)
    clock = DeadlineClock(1.0, 1.0, spin_s=2.0**-3)
    assert clock.wait(0) == (0, 0.0)
    assert fake.slept == [1.0 - 2.0**-3]  # read once at 0: the deadline less the spin
    # already within its spin: no sleep, only the spin
    fake.now = 2.0 - 2.0**-4
    assert clock.wait(1) == (1, 0.0) and fake.slept == [1.0 - 2.0**-3]
    # woken two ticks late: the tick current then, and how late it is
    fake.now = 4.25
    assert clock.wait(2) == (3, 0.25 + 2.0**-6)  # due at 3, read at 4.25 and again one step on


def test_stats_of_one_skipped_tick_and_of_no_stall():
    st = LatenessStats()
    st.add([0, 1, 3], [0.0, 0.0, 0.0], [10.0, 10.001, 10.003])
    s = st.summary()
    assert (s["overruns"], s["stalls"], s["longest_stall"]) == (1, 1, 1)
    assert s["rate_hz"] == pytest.approx(2 / 0.003, rel=1e-9)  # over the span of publish times, not from 0
    calm = LatenessStats()
    calm.add([0, 1], [0.0, 0.0], [5.0, 5.002])
    assert (calm.summary()["stalls"], calm.summary()["longest_stall"]) == (0, 0)
    assert calm.summary()["rate_hz"] == pytest.approx(500.0)


def test_the_summary_of_one_record_and_of_none_has_no_rate():
    import math

    keys = ("lateness_p50", "lateness_p99", "lateness_p999", "lateness_max")
    empty = LatenessStats().summary()
    assert set(empty) == {"published", "overruns", "stalls", "longest_stall", "rate_hz", *keys}
    assert empty["published"] == 0 and all(math.isnan(empty[k]) for k in ("rate_hz", *keys))
    one = LatenessStats()
    one.add([0], [2e-4], [3.0])
    s = one.summary()
    assert math.isnan(s["rate_hz"]) and all(s[k] == pytest.approx(2e-4) for k in keys)


def test_the_lateness_percentiles():
    st = LatenessStats()
    st.add(np.arange(1000), np.arange(1000) * 1e-6, np.arange(1000) * 1e-3)
    s = st.summary()
    assert s["lateness_p50"] == pytest.approx(499.5e-6, rel=1e-12)
    assert s["lateness_p99"] == pytest.approx(989.01e-6, rel=1e-12)
    assert s["lateness_p999"] == pytest.approx(998.001e-6, rel=1e-12)
    assert s["lateness_max"] == pytest.approx(999e-6, rel=1e-12)


def test_ticklog_keeps_ticks_as_integers():
    log = TickLog(4)
    log.add(2**53 + 1, 0.0, 0.0)  # a float would round it
    ticks, _, _ = log.take()
    assert ticks.dtype == np.int64 and int(ticks[0]) == 2**53 + 1
    assert [a.size for a in log.take()] == [0, 0, 0]


def test_a_stall_guard_without_any_stall_allowed_ends_at_the_first_lag():
    guard = StallGuard(max_skip=0, max_stall_ticks=0)
    assert guard.choose(5, 5) == 5 and not guard.ended
    assert guard.choose(6, 7) == 6 and guard.ended and guard.stalls == [(6, 1)]
    negative = StallGuard(max_skip=-3, max_stall_ticks=-1)  # taken as 0
    assert (negative.max_skip, negative.max_stall_ticks) == (0, 0)
