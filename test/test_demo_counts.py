"""The demo's per-move setpoint counts are the simulated robot's once it has simulated past the move's
end: a status it published after the end while still behind it lacks the move's last setpoints."""

from flexmove_ros.tools.client import Seen
from flexmove_ros.tools.demo import _Watch

S = 1_000_000_000


class _Watcher:
    def __init__(self):
        self.moves = {}

    def on_status(self, hook):
        self.hook = hook


def _watch():
    watcher = _Watcher()
    return _Watch(watcher), watcher.hook


def _rig(stamp_ns, lag_s, received):
    return Seen(0, "", {"setpoints_received": str(received), "lag_s": f"{lag_s:.3f}"}, stamp_ns)


def _stream(stamp_ns, published):
    return Seen(0, "", {"streaming": "false", "published": str(published)}, stamp_ns)


def test_a_status_after_the_end_from_a_robot_still_behind_it_does_not_count_the_move():
    watch, hook = _watch()
    end = 100 * S
    hook("planner: stream", _stream(end + S, 2073))
    hook("accelerometer: samples", _rig(end + S, 2.5, 1950))  # 1.5 s behind the move's end
    assert watch.rig["received"] == 1950 and not watch.counted(end)
    hook("accelerometer: samples", _rig(end + 3 * S, 0.5, 2073))
    assert watch.counted(end) and watch.rig["received"] == 2073


def test_the_move_counts_once_both_the_robot_and_the_stream_are_past_its_end():
    watch, hook = _watch()
    end = 100 * S
    hook("accelerometer: samples", _rig(end + S, 0.5, 10))
    assert not watch.counted(end)  # the stream has said nothing since the move ended
    hook("planner: stream", _stream(end + 100_000_000, 10))
    assert not watch.counted(end)  # only 0.1 s after it
    hook("planner: stream", _stream(end + S, 10))
    assert watch.counted(end)


def test_a_malformed_lag_reads_as_none():
    watch, hook = _watch()
    hook("accelerometer: samples", Seen(0, "", {"setpoints_received": "5", "lag_s": "x"}, 7 * S))
    assert watch.rig["simulated"] == 7 * S
