"""The planner's stream process: real-time threads when asked, and gone when the planner is."""

import asyncio
import os
import signal
import subprocess
import time

import pytest
from rosutil import NodeProcess, isolate

pytestmark = pytest.mark.timeout(120)


def children(pid: int) -> list[int]:
    kids = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/children") as fh:
                kids += [int(k) for k in fh.read().split()]
        except FileNotFoundError:
            pass
    return kids


def cmdline(pid: int) -> bytes:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read()
    except FileNotFoundError:
        return b""


def comm(pid: int, tid) -> str:
    with open(f"/proc/{pid}/task/{tid}/comm") as fh:
        return fh.read().strip()


def wait_for(predicate, timeout: float):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    return predicate()


def start_planner(tmp_path, probe, *args):
    """The planner, named for this test, once its stream process's publisher is on the graph (that
    process's threads exist by then); a name of its own, so that an earlier test's planner still listed
    on the graph is not taken for it."""
    name = f"planner_{tmp_path.name}".replace("-", "_").lower()
    node = NodeProcess(
        "flexmove_ros.nodes.planner", ["-r", f"__node:={name}", *args], log_path=tmp_path / "planner.log"
    )

    def streaming():
        return any(i.node_name == f"{name}_stream" for i in probe.get_publishers_info_by_topic("/joint_trajectory"))

    assert probe.spin_until(streaming, 60), node.log()
    return node, stream_pid(node)


def stream_pid(planner) -> int:
    """The pid of the stream process of ``planner`` (a NodeProcess): its one multiprocessing child."""
    kids = [k for k in children(planner.proc.pid) if b"spawn_main" in cmdline(k)]
    assert len(kids) == 1, kids  # the stream process (multiprocessing also starts its resource tracker)
    return kids[0]


def fifo_refused() -> str:
    """Why this user may not give a process SCHED_FIFO ("" when it may), tried on a child of its own."""
    child = subprocess.Popen(["sleep", "30"])
    try:
        os.sched_setscheduler(child.pid, os.SCHED_FIFO, os.sched_param(10))
        return ""
    except OSError as exc:
        return str(exc)
    finally:
        child.kill()
        child.wait()


def test_the_tick_and_middleware_threads_are_real_time(tmp_path, probe):
    if why := fifo_refused():
        pytest.skip(f"SCHED_FIFO is not permitted here: {why}")
    node, stream = start_planner(tmp_path, probe, "-p", "realtime_priority:=10")
    try:
        threads = {int(t): comm(stream, t) for t in os.listdir(f"/proc/{stream}/task")}
        # the tick thread (the process's main thread) and the middleware's threads, whose locks
        # the tick takes on every publish (numpy's BLAS pool predates the request and stays idle)
        tick_side = [t for t, name in threads.items() if t == stream or name.startswith("dds.")]
        assert len(tick_side) > 3, threads
        policies = {threads[t]: os.sched_getscheduler(t) for t in tick_side}
        assert all(p == os.SCHED_FIFO for p in policies.values()), policies
        # the planner itself (services, diagnostics) stays at normal priority
        assert os.sched_getscheduler(node.proc.pid) == os.SCHED_OTHER
    finally:
        node.stop()


def test_the_stream_process_ends_when_the_planner_is_killed(tmp_path, probe):
    node, stream = start_planner(tmp_path, probe)
    try:
        os.kill(node.proc.pid, signal.SIGKILL)  # the planner only, not its process group
        node.proc.wait(10)

        def gone():
            try:
                with open(f"/proc/{stream}/stat") as fh:
                    return fh.read().split(")")[-1].split()[0] == "Z"  # exited, not yet reaped
            except FileNotFoundError:
                return True

        assert wait_for(gone, 5.0), f"stream process {stream} outlived the planner"
    finally:
        node.stop()


def test_a_late_move_skips_at_most_max_skip_a_tick_or_ends_held():
    import multiprocessing

    import numpy as np

    from flexmove_ros.io.stream_link import Done, Log, Quit, Ready, StreamMove, Ticks
    from flexmove_ros.nodes.planner import stream_process as streamer

    isolate()
    ctx = multiprocessing.get_context("spawn")
    conn, child = ctx.Pipe()
    proc = ctx.Process(
        target=streamer.run,
        args=(
            child,
            streamer.StreamerConfig(
                node_name="late_stream", namespace="/", topic="/joint_trajectory", joint_names=["a", "b", "c"]
            ),
        ),
        daemon=True,
    )
    proc.start()
    child.close()
    try:
        assert conn.poll(60) and isinstance(conn.recv(), Ready)
        n, rate = 200, 1000.0
        rows = np.zeros((n, 3))
        rows[:, 0] = np.arange(n)

        def late_move(move_id, max_skip, max_stall_ticks):
            """A move whose first 30 ticks are already past when it arrives."""
            conn.send(
                StreamMove(move_id, time.time_ns() - 30_000_000, rate, rows, rows, rows, max_skip, max_stall_ticks)
            )
            got, ticks = [], []
            while conn.poll(10):
                msg = conn.recv()
                got.append(msg)
                if isinstance(msg, Ticks):
                    ticks += list(msg.ticks)
                if isinstance(msg, Done):
                    return got, np.array(ticks)
            raise AssertionError(f"move {move_id} never ended: {got}")

        # a late tick may skip up to max_skip setpoints: with 100, the first ~30 are skipped, as before
        got, ticks = late_move(1, 100, 1000)
        done = got[-1]
        assert (done.move_id, done.last_tick, done.stalls, done.ended) == (1, n - 1, [], False)
        assert 0.0 < done.slowest_publish_s < 1.0  # what one publish call took, measured
        assert ticks[0] >= 30 and ticks[-1] == n - 1 and np.all(np.diff(ticks) > 0)
        warnings = [m.text for m in got if isinstance(m, Log) and m.level == "warn"]
        assert any(f"first {ticks[0]} setpoints were skipped" in w for w in warnings), got
        # beyond max_skip the move is not jumped into: it starts at its first setpoint and catches up
        # at most max_skip setpoints a tick
        got, ticks = late_move(2, 2, 1000)
        last, stalls, ended = got[-1].last_tick, got[-1].stalls, got[-1].ended
        assert last == n - 1 and not ended and stalls[0][0] == 0 and stalls[0][1] >= 30
        assert ticks[0] <= 2 and np.diff(ticks).max() <= 3  # the published setpoints: steps of at most 1 + max_skip
        # stalls beyond max_stall end the move where it is, holding
        got, ticks = late_move(3, 2, 10)
        last, stalls, ended = got[-1].last_tick, got[-1].stalls, got[-1].ended
        assert ended and last == 0 and ticks.size == 1
        errors = [m.text for m in got if isinstance(m, Log) and m.level == "error"]
        assert any("ends at setpoint 0 of 200, held" in e for e in errors), got
    finally:
        conn.send(Quit())
        proc.join(10)
        if proc.is_alive():
            proc.kill()
    assert proc.exitcode == 0


def test_a_stop_refused_for_a_tick_already_published_is_planned_again_further_ahead():
    """The stream refuses a new tail whose first tick it has published (the planner was slow on a loaded
    machine): the stop is planned again, its lead doubled, and the move stops."""
    import numpy as np

    from flexmove_ros.core.planning import plan_sine
    from flexmove_ros.io.config import default_params, limits_from_params, robot_from_params
    from flexmove_ros.io.stream_link import Replaced
    from flexmove_ros.nodes.planner.stream_client import ActiveMove, stop_move

    d = default_params("planner")
    robot, limits = robot_from_params(d), limits_from_params(d)
    traj = plan_sine(robot, limits, [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0], 5.78)
    active = ActiveMove(1, traj, time.time_ns() - 500_000_000, {})
    asked = []

    async def replace_tail(index, tail):  # the stream: the first stop's tick is already out
        asked.append(index)
        if len(asked) == 1:
            return Replaced(1, False, index, f"tick {index} already published (at {index + 3})")
        return Replaced(1, True, index)

    ok, text, changed = asyncio.run(stop_move(active, robot, limits, 0.02, replace_tail, lambda: True))
    assert ok and text.startswith("stopping") and changed is active, text
    # the second plan starts further ahead: its lead twice the first's (plus the time between them)
    assert len(asked) == 2 and asked[1] - asked[0] >= round(0.02 * traj.rate_hz)
    assert np.all(np.isfinite(changed.traj.joint_position)) and np.allclose(changed.traj.velocity[-1], 0.0)
    # refused every time: no change, and the stream's reason
    asked.clear()
    never = lambda index, tail: _answer(Replaced(1, False, index, "tick already published"))
    fresh = ActiveMove(2, traj, time.time_ns() - 500_000_000, {})
    ok, text, changed = asyncio.run(stop_move(fresh, robot, limits, 0.02, never, lambda: True))
    assert not ok and changed is None and "already published" in text and fresh.traj is traj


async def _answer(reply):
    return reply


def test_a_stall_within_the_look_ahead_is_on_time_beyond_it_felt(robot, limits):
    from flexmove_ros.core.planning import plan_sine
    from flexmove_ros.io.stream_link import Done
    from flexmove_ros.nodes.planner.stream_client import ActiveMove, outcome

    traj = plan_sine(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78)
    move = ActiveMove(7, traj, 10**18, {})
    calm = outcome(move, Done(7, traj.t.size - 1, [], False), 2, 0.25, 15)
    assert calm.level == 0 and calm.stalled_s == 0.0
    ridden = outcome(move, Done(7, traj.t.size - 1, [(600, 15), (900, 4)], False), 2, 0.25, 15)
    assert ridden.level == 0 and ridden.stalled_s == 0.0 and "within its messages' look-ahead of 10 ms" in ridden.text
    felt = outcome(move, Done(7, traj.t.size - 1, [(600, 16)], False, 0.0934), 2, 0.25, 15)
    assert felt.level == 1 and felt.stalled_s == pytest.approx(16 / 1500.0) and "held its setpoint" in felt.text
    assert "its slowest publish call 93.4 ms" in felt.text  # a writer blocked, told from a late wake-up
    ended = outcome(move, Done(7, 650, [(600, 400)], True), 2, 0.25, 15)
    assert ended.level == 2 and ended.held.t.size == 651
