"""The simulated rig's event time (core.watermark): it never simulates past a setpoint still to come."""

from flexmove_ros.core.watermark import Watermark

MS = 1_000_000
LAG = 500 * MS


def test_idle_runs_the_lag_behind_the_clock():
    w = Watermark(LAG)
    assert w.advance(10_000 * MS, 0.02) == 9_500 * MS
    assert w.advance(10_020 * MS, 0.02) == 9_520 * MS
    assert not w.streaming


def test_an_announced_move_holds_the_watermark_until_its_setpoints_are_in():
    w = Watermark(LAG)
    w.advance(10_000 * MS, 0.02)
    w.announce(10_050 * MS, 12_050 * MS)
    # the rig's process stalls 3 s: the clock says 13 s, no setpoint has been taken yet
    assert w.advance(13_000 * MS, 0.02) == 9_500 * MS
    assert w.streaming
    for t in range(10_050, 11_000, 10):  # the stream's setpoints as the process takes them, late
        w.setpoint(t * MS)
    assert w.advance(13_100 * MS, 0.02) == 10_990 * MS  # the newest setpoint, not the clock
    for t in range(11_000, 12_051, 10):
        w.setpoint(t * MS + 3000)  # each sent a few us after its due time
    assert not w.streaming  # the last setpoint is in: the move has streamed whole
    assert w.advance(13_200 * MS, 0.02) == 12_700 * MS  # and the clock takes over again
    assert w.max_lag_ns >= 2_000 * MS  # the stall is on record


def test_a_stall_does_not_count_as_quiet_time():
    w = Watermark(LAG, quiet_s=1.0)
    w.advance(10_000 * MS, 0.02)
    w.setpoint(10_000 * MS)
    # a process stopped for 5 s wakes up: it was awake one period, so the stream is not over
    assert w.advance(15_000 * MS, 0.02) == 10_000 * MS
    assert w.streaming
    for _ in range(60):  # 1.2 s awake without a setpoint: now it is over
        value = w.advance(15_000 * MS, 0.02)
    assert not w.streaming
    assert value == 14_500 * MS


def test_a_move_announced_but_never_streamed_is_given_up():
    w = Watermark(LAG, quiet_s=1.0)
    w.advance(10_000 * MS, 0.02)
    w.announce(10_050 * MS, 11_000 * MS)
    now = 10_000
    while w.streaming and now < 20_000:
        now += 20
        w.advance(now * MS, 0.02)
    assert not w.streaming
    assert now < 12_000  # about quiet_s after its start had passed the lag
    assert w.advance(now * MS, 0.02) == (now - 500) * MS


def test_a_republished_record_replaces_the_end_and_a_finished_one_is_ignored():
    w = Watermark(LAG)
    w.advance(10_000 * MS, 0.02)
    w.announce(10_050 * MS, 12_000 * MS)
    w.setpoint(10_050 * MS)
    w.setpoint(10_700 * MS)
    w.announce(10_050 * MS, 10_700 * MS)  # the stream ended held at 10.7 s: the real end
    assert not w.streaming
    w.announce(10_050 * MS, 10_700 * MS)  # the same record again (latched, a late subscriber)
    assert not w.streaming


def test_the_watermark_never_goes_back():
    w = Watermark(LAG)
    a = w.advance(10_000 * MS, 0.02)
    w.announce(9_000 * MS, 9_800 * MS)  # a record of a move long over (its setpoints never seen)
    w.setpoint(9_100 * MS)
    assert w.advance(10_020 * MS, 0.02) >= a


def test_records_of_moves_simulated_long_ago_do_not_hold_it():
    w = Watermark(LAG)
    w.advance(100_000 * MS, 0.02)
    for i in range(100):  # a latched history of records, received when the rig starts
        w.announce((1_000 + 100 * i) * MS, (1_050 + 100 * i) * MS)
    assert not w.streaming
    assert w.advance(100_020 * MS, 0.02) == 99_520 * MS


def test_a_record_of_a_move_already_simulated_past_is_dropped_whatever_was_announced():
    w = Watermark(LAG)
    w.advance(10_000 * MS, 0.02)  # simulated up to 9.5 s
    w.announce(9_000 * MS, 12_000 * MS)
    assert w.announced(9_000 * MS) and not w.announced(9_001 * MS)
    w.announce(9_000 * MS, 9_500 * MS)  # the same move, now ending exactly where the rig has simulated
    assert not w.announced(9_000 * MS) and not w.streaming


def test_the_setpoint_due_at_a_moves_end_completes_it():
    w = Watermark(LAG)
    w.advance(10_000 * MS, 0.02)
    w.announce(10_050 * MS, 11_000 * MS)
    w.setpoint(10_999 * MS)
    assert w.announced(10_050 * MS)
    w.setpoint(11_000 * MS)  # sent exactly at its due time
    assert not w.announced(10_050 * MS) and not w.streaming


def test_a_move_is_given_up_after_exactly_quiet_s_of_awake_time_once_its_start_is_a_lag_old():
    w = Watermark(LAG, quiet_s=1.0)
    w.announce(10_000 * MS, 20_000 * MS)
    w.announce(10_400 * MS, 20_000 * MS)  # started, but not yet a lag ago at 10.5 s
    assert w.advance(10_500 * MS, 1.0) == 10_000 * MS  # nothing simulated before: the clock less the lag
    assert not w.announced(10_000 * MS)  # its start plus the lag is now, and quiet_s has passed
    assert w.announced(10_400 * MS)
    assert w.done_until == 10_000 * MS  # given up to the clock less the lag, not to its end


def test_the_lag_on_record_is_the_clock_less_the_watermark():
    w = Watermark(LAG)
    assert w.lag_s(10_000 * MS) == 0.0  # nothing simulated yet
    w.advance(10_000 * MS, 0.02)
    assert w.max_lag_ns == LAG
    assert w.lag_s(10_250 * MS) == 0.75


def test_a_stop_is_on_record_even_when_the_backlog_is_taken_before_the_clock():
    """The rig's process stopped 2 s mid-move: when it wakes it may take the setpoints queued meanwhile
    before its next step, so the watermark jumps to the newest at once; the lag on record is how far
    behind the clock the simulation was when it woke, 2 s, not what is left after the jump."""
    w = Watermark(LAG)
    w.advance(10_000 * MS, 0.02)
    w.announce(10_050 * MS, 14_050 * MS)
    t = 10_000
    for t in range(10_050, 11_000, 20):  # streaming, the rig awake every 20 ms
        w.setpoint(t * MS)
        w.advance(t * MS + 1000, 0.02)
    assert w.max_lag_ns < LAG + 100 * MS  # the idle lag it started the move from, no more
    for s in range(t + 20, t + 2_000, 20):  # stopped: the queue fills, then the backlog is taken first
        w.setpoint(s * MS)
    w.advance((t + 2_000) * MS, 0.02)
    assert w.max_lag_ns >= 1_990 * MS
