"""The planner's rules for using the monitor's object_state (nodes.planner.ringing), on a stand-in node."""

import math
import time
from types import SimpleNamespace

import pytest

pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

from flexmove_ros.core.oscillation import Estimate
from flexmove_ros.nodes.planner.ringing import TIED, RingingStart

K, ZETA = 5.78, 0.005
PARAMS = {
    "cancel_oscillation": True,
    "cancel.max_age": 0.2,
    "cancel.max_std_mm": 0.5,
    "cancel.min_amplitude_mm": 0.05,
    "cancel.plan_margin": 0.3,
}


class Stand:
    def __init__(self, **values):
        self.values = {**PARAMS, **values}

    def create_subscription(self, *args, **kwargs):
        return None

    def get_parameter(self, name):
        return SimpleNamespace(value=self.values[name])


def state(stamp_ns, x=4e-3, v=0.0, std=1e-5, name="x"):
    msg = JointState(name=[name], position=[x], velocity=[v], effort=[std])
    msg.header.stamp = Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    return msg


def test_a_fresh_precise_estimate_is_predicted_to_the_start():
    r = RingingStart(Stand())
    now = time.time_ns()
    r._on_state(state(now - 500_000_000))
    start = now + 350_000_000
    got, axis, amplitude = r.state_at(start, K, ZETA)
    want = Estimate((now - 500_000_000) * 1e-9, 4e-3, 0.0, 1e-5, math.nan, 1.0, K, ZETA).state_at(start * 1e-9)
    assert got == pytest.approx(want, abs=1e-9) and list(axis) == [1.0, 0.0, 0.0]
    assert amplitude == pytest.approx(4e-3, rel=1e-3)


@pytest.mark.parametrize(
    "case,why",
    [
        ("old", "old"),
        ("imprecise", "uncertainty"),
        ("still", "at rest"),
        ("before the move ended", "before the last move ended"),
        ("none", "no object"),
    ],
)
def test_an_estimate_that_may_not_be_used_says_why(case, why):
    r = RingingStart(Stand())
    now = time.time_ns()
    if case != "none":
        r._on_state(state(now, std=1e-3 if case == "imprecise" else 1e-5, x=1e-5 if case == "still" else 4e-3))
    if case == "old":
        r._latest = r._latest[:-1] + (time.monotonic() - 1.0,)
    if case == "before the move ended":
        r.moved_until = now + 1
    got, reason, _ = r.state_at(now, K, ZETA)
    assert got is None and why in reason, reason


def test_only_optimal_and_auto_start_from_a_swing_and_a_tied_plan_keeps_its_time():
    r = RingingStart(Stand())
    r._on_state(state(time.time_ns()))
    start, initial, _, note = r.initial_for("zvd", 0.05, K, ZETA)
    assert start is None and "only optimal and auto" in note["start_state"]
    start, initial, _, note = r.initial_for("optimal", 0.05, K, ZETA)
    assert initial is not None and note[TIED] == "true" and start > time.time_ns() + 0.3e9
    assert RingingStart.execute_at(note, start, start - 1, None) == (start, None)
    assert "plan again" in RingingStart.execute_at(note, start, start + 1, None)[1]
    assert RingingStart(Stand(cancel_oscillation=False)).initial_for("optimal", 0.05, K, ZETA) == (None, None, None, {})


def test_a_plan_too_slow_for_its_margin_is_planned_again_for_a_start_that_leaves_it_the_time():
    """On a busy machine planning takes longer than cancel.plan_margin: the move is planned again from
    the state predicted for a later start, one that leaves it 1.5 times what planning took."""
    r = RingingStart(Stand())
    margins = []

    def plan(margin_s):  # planning takes 0.5 s, longer than the 0.3 s margin
        margins.append(margin_s)
        start_ns = r.start_ns(0.05, margin_s)
        time.sleep(0.5)
        r.in_time(start_ns)
        return start_ns

    start_ns = r.planned_in_time(plan)
    assert margins[0] is None and len(margins) == 2
    assert margins[1] >= 1.5 * 0.5
    assert start_ns > time.time_ns()  # ready before its start


def test_a_plan_that_is_always_too_late_is_refused_after_its_attempts():
    from flexmove_ros.nodes.planner.ringing import TooLate

    r = RingingStart(Stand())
    calls = []

    def plan(margin_s):
        calls.append(margin_s)
        r.in_time(time.time_ns() - 1)

    with pytest.raises(TooLate, match="longer than its margin"):
        r.planned_in_time(plan)
    assert len(calls) == 3
