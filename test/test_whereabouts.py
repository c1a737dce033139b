"""Where a move may start: measured, given, or home right after start-up; never a guess."""

import numpy as np
import pytest

from flexmove_ros.core.whereabouts import Unknown, Whereabouts

HOME = np.array([-0.1, 0.0, 0.0])


def test_fresh_measurements_are_where_a_move_starts_and_what_a_start_is_checked_against():
    w = Whereabouts(HOME, timeout=0.5, tolerance=1e-3)
    assert w.measure([0.05, 0.02, 0.0], now=10.0)
    start, origin = w.start_of(None, now=10.2)
    assert np.array_equal(start, [0.05, 0.02, 0.0]) and origin == "joint_states"
    start, origin = w.start_of([0.0505, 0.02, 0.0], now=10.2)  # within 1 mm: the caller's exact start
    assert np.array_equal(start, [0.0505, 0.02, 0.0]) and origin == "request.start"
    with pytest.raises(Unknown, match="from the measured position"):
        w.start_of([0.06, 0.02, 0.0], now=10.2)
    assert w.may_stream([0.0502, 0.02, 0.0], "joint_states", now=10.3) is None
    assert "plan again" in w.may_stream([0.052, 0.02, 0.0], "joint_states", now=10.3)
    assert not w.measure([np.nan, 0.0, 0.0], now=10.4)  # ignored: still the last finite one
    assert np.array_equal(w.fresh(10.4), [0.05, 0.02, 0.0])


def test_without_fresh_measurements_only_a_given_start_or_home_after_start_up():
    w = Whereabouts(HOME, start_at_home=False, timeout=0.5)
    with pytest.raises(Unknown, match=r"no joint_states received.*start_at_home"):
        w.start_of(None, now=0.0)
    # nothing tells where the robot is: the caller's start alone is taken only when told to (unsafe)
    with pytest.raises(Unknown, match=r"cannot be checked.*start_unchecked"):
        w.start_of([0.1, 0.0, 0.0], now=0.0)
    w.start_unchecked = True
    assert w.start_of([0.1, 0.0, 0.0], now=0.0)[1] == "request.start"
    assert w.may_stream([0.1, 0.0, 0.0], "request.start", now=1.0) is None

    w = Whereabouts(HOME, start_at_home=True, timeout=0.5)
    start, origin = w.start_of(None, now=0.0)
    assert np.array_equal(start, HOME) and origin == "home"
    assert w.may_stream(HOME, "home", now=1.0) is None
    w.moved = True  # after a move, home is no longer where the robot is
    with pytest.raises(Unknown, match="no joint_states received") as err:
        w.start_of(None, now=1.0)
    assert "start_at_home" not in str(err.value)
    assert w.may_stream(HOME, "home", now=1.0) is not None

    w = Whereabouts(HOME, start_at_home=True, timeout=0.5)
    w.measure([0.0, 0.0, 0.0], now=0.0)  # once measured, home is not assumed again
    with pytest.raises(Unknown, match="arrived 2 s ago"):
        w.start_of(None, now=2.0)
    assert np.array_equal(w.best_guess(HOME), [0.0, 0.0, 0.0])


def test_stale_joint_states_still_count_at_rest_where_the_last_move_left_the_robot():
    """A busy machine delays joint_states; it does not move the robot.  A measurement taken after
    the planner's last move ended, where that move left the robot, counts up to rest_timeout."""
    import numpy as np

    from flexmove_ros.core.whereabouts import Unknown, Whereabouts

    w = Whereabouts(np.zeros(3), timeout=0.5, tolerance=1e-3, rest_timeout=5.0)
    end = np.array([0.205, 0.0, 0.0])
    w.measure(end + [0.0004, 0.0, 0.0], 9.0)  # during the move's last instants: before it ended
    w.left(end, 10.0)
    with pytest.raises(Unknown):
        w.start_of(None, 10.6)  # 1.6 s old and taken before the end: it does not count
    w.measure(end + [0.0004, 0.0, 0.0], 10.1)
    assert np.allclose(w.start_of(None, 10.7)[0], end, atol=1e-3)  # 0.6 s old, at rest there
    assert w.fresh(15.2) is None  # beyond rest_timeout
    w.measure(end + [0.01, 0.0, 0.0], 10.2)  # somewhere else: something moved it
    assert w.fresh(10.8) is None
    w.left_at = None  # a move is streaming again
    w.measure(end, 10.3)
    assert w.fresh(10.9) is None


def test_a_given_start_without_fresh_measurements_must_agree_with_what_is_known():
    """After a restart the caller's start (0, 0, 0) was taken with the robot elsewhere: a 174 mm jump."""
    home = np.array([-0.2, 0.0, 0.0])
    w = Whereabouts(home, start_at_home=True, timeout=0.5, tolerance=1e-3)
    with pytest.raises(Unknown, match=r"0.2 m from home \(start_at_home\)"):
        w.start_of([0.0, 0.0, 0.0], now=0.0)
    assert w.start_of(home + [0.0005, 0, 0], now=0.0)[1] == "request.start"  # within start_tolerance
    w.moved = True
    w.left(np.array([0.1, 0.0, 0.0]), now=5.0)  # where the last move left it
    with pytest.raises(Unknown, match="from where the last move left the robot"):
        w.start_of(home, now=10.0)
    assert w.start_of([0.1, 0.0, 0.0], now=10.0)[1] == "request.start"
    w.measure([0.05, 0.0, 0.0], now=20.0)  # a later measurement, stale by now=30, is what is known
    with pytest.raises(Unknown, match="from the last joint_states"):
        w.start_of([0.1, 0.0, 0.0], now=30.0)
    w.start_unchecked = True
    assert w.start_of([0.1, 0.0, 0.0], now=30.0)[1] == "request.start"


def test_the_edges_of_fresh_and_of_at_rest_count():
    w = Whereabouts(home=np.zeros(3), timeout=0.5, rest_timeout=5.0, tolerance=1e-3)
    w.measure([0.0, 0.0, 0.0], 10.0)
    assert w.fresh(10.5) is not None and w.fresh(10.5000001) is None  # exactly the timeout old: fresh
    # at rest where the last move left it: exactly rest_timeout old and exactly the tolerance away
    w.left([0.0, 0.0, 0.0], 9.0)
    w.measure([0.001, 0.0, 0.0], 10.0)
    assert w.fresh(15.0) is not None and w.fresh(15.0000001) is None
    # a measurement taken the instant the move ended may predate its last setpoints: it does not count
    w.left([0.001, 0.0, 0.0], 10.0)
    assert w.fresh(12.0) is None


def test_a_start_exactly_the_tolerance_away_is_taken_and_the_reasons_name_everything():
    w = Whereabouts(home=np.zeros(3), timeout=0.5, tolerance=1e-3)
    assert w.last_known() == (None, "")
    with pytest.raises(Unknown) as err:
        w.start_of([0.1, 0.0, 0.0], 1.0)
    assert str(err.value) == (
        "start [0.1, 0.0, 0.0] cannot be checked: no fresh joint_states and no move or measurement since "
        "start-up tell where the robot is (start_unchecked:=true takes request.start on your word: unsafe)"
    )
    w.measure([0.0, 0.0, 0.0], 10.0)
    assert w.start_of([0.001, 0.0, 0.0], 10.1)[1] == "request.start"  # fresh, at the tolerance
    assert w.start_of([0.001, 0.0, 0.0], 12.0)[1] == "request.start"  # stale, at the tolerance
    with pytest.raises(Unknown) as err:
        w.start_of([0.002, 0.0, 0.0], 12.0)
    assert str(err.value) == (
        "start [0.002, 0.0, 0.0] is 0.002 m from the last joint_states, [0.0, 0.0, 0.0] (start_tolerance "
        "0.001 m; no fresh joint_states; start_unchecked:=true takes request.start on your word: unsafe)"
    )
    assert w.why_unknown(12.0) == (
        "where the robot is is not known: the last joint_states arrived 2 s ago (timeout 0.5 s); give "
        "request.start or restart with start_at_home:=true if the robot is at home"
    )
    w.moved = True
    assert w.why_unknown(12.0) == (
        "where the robot is is not known: the last joint_states arrived 2 s ago (timeout 0.5 s); give request.start"
    )


def test_positions_given_as_integers_come_back_as_floats():
    w = Whereabouts(home=[0, 0, 0], start_at_home=True)
    assert w.start_of(None, 1.0)[0].dtype == np.float64  # home
    assert w.last_known()[0].dtype == np.float64
    assert w.start_of([0, 0, 0], 1.0)[0].dtype == np.float64  # the caller's start
    w.measure([0, 0, 0], 1.0)
    w.left([0, 0, 0], 0.5)
    assert w.start_of(None, 1.1)[0].dtype == np.float64  # measured
    assert w.left_at.dtype == np.float64


def test_a_waiting_plan_may_start_at_exactly_the_tolerance_and_says_how_stale_the_robot_is():
    w = Whereabouts(HOME, start_at_home=False, timeout=0.5, tolerance=2.0**-10)
    w.measure([0.0, 0.0, 0.0], now=10.0)
    assert w.may_stream([2.0**-10, 0.0, 0.0], "joint_states", now=10.1) is None
    assert w.may_stream([2.0**-10 * 1.001, 0.0, 0.0], "joint_states", now=10.1) is not None
    # the measurement has gone stale: a plan from it may not start, and the reason says since when
    why = w.may_stream([0.0, 0.0, 0.0], "joint_states", now=15.0)
    assert why == (
        "where the robot is is not known: the last joint_states arrived 5 s ago (timeout 0.5 s); give "
        "request.start or restart with start_at_home:=true if the robot is at home"
    )


def test_the_best_guess_is_the_measurement_else_where_the_robot_was_sent():
    w = Whereabouts(HOME, timeout=0.5)
    guess = w.best_guess([1, 2, 3])
    assert guess.dtype == float and guess.tolist() == [1.0, 2.0, 3.0]
    w.measure([0.05, 0.0, 0.0], now=1.0)
    assert w.best_guess([1, 2, 3]).tolist() == [0.05, 0.0, 0.0]  # even when stale
