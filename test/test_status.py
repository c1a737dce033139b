"""nodes.status: the diagnostics every node builds survive serialization as they were meant."""

import pytest

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.serialization import deserialize_message, serialize_message

from flexmove_ros.io.move_info import level_name, level_of, values_of
from flexmove_ros.nodes import status


@pytest.mark.parametrize("level", [status.OK, status.WARN, status.ERROR, DiagnosticStatus.ERROR])
def test_a_status_keeps_its_level_and_values_through_the_wire(level):
    st = status.status("planner: stream", "/planner", level, "idle", {"published": 3, "rate_hz": "1500"})
    back = deserialize_message(serialize_message(st), DiagnosticStatus)
    assert level_of(back.level) == level_of(level)
    assert values_of(back) == {"published": "3", "rate_hz": "1500"}
    assert back.name == "planner: stream" and back.message == "idle"


def test_levels_read_by_name():
    assert [level_name(x) for x in (b"\x00", 1, DiagnosticStatus.ERROR, 3, 9)] == ["OK", "WARN", "ERROR", "STALE", "?"]


def test_numbers_are_written_as_status_text():
    import numpy as np

    assert status.number(None) == "nan"
    assert status.number(7) == "7" and status.number(np.int64(7)) == "7"
    assert status.number(float("inf")) == "nan"
    assert status.number(1.23456789e-4, 1e6) == "123.457"
