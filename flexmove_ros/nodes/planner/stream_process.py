"""The real-time setpoint stream, in a process of its own.

The planner hands each planned move (actuator positions, velocities, accelerations per control tick
and the absolute start time) to this process over a pipe.  Here one thread does nothing but pace the
ticks to absolute deadlines and publish one prepared ``JointTrajectory`` per tick (its bytes,
``SetpointWire``: the tick's
setpoint and later ones of the move, ``core.lookahead.LookAhead``, which a drive follows while the
stream is late): no
executor, no callbacks, no other Python code competing for the GIL, garbage collection off during a
move, and optionally SCHED_FIFO.  Messages are built a few dozen ticks ahead in the slack after each
publish, so a tick only publishes; its reports to the planner leave through a helper thread, so that
a planner slow to read them can never block a tick.

Each tick publishes one setpoint, at most ``max_skip`` beyond the next unpublished one: after a stall the
move catches up in bounded steps and still ends on time; a move that lags by more than
``max_stall_ticks`` ends holding its last published setpoint (``core.deadlines.StallGuard``).
Consecutive setpoints never differ by more than ``1 + max_skip`` ticks of the move.

The messages over the pipe are the dataclasses of ``io.stream_link`` (StreamMove, ReplaceTail, Quit
in; Ready, Started, Replaced, Ticks every STATS_PERIOD_S, Done, Log, and Matched while idle, out).
Statistics are the planner's job: this process only measures.  Commands are received, unpickled and turned into row
lists by a helper thread (``_Inbox``), so a stop's new tail costs the tick loop one array splice.
"""

from __future__ import annotations

import gc
import os
import queue
import signal
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from ...core.deadlines import DeadlineClock, StallGuard, TickLog, wake_spin
from ...io.stream_link import Done, Log, Matched, Quit, Ready, Replaced, ReplaceTail, Started, StreamMove, Ticks
from ...io.trajectory_cdr import SetpointWire

PREPARE_AHEAD = 48  # ticks of messages kept built ahead of the stream
ORPHAN_LEAD_S = 0.1  # how far ahead of the stream the stop of an orphaned move takes over
PREPARE_PER_TICK = 6  # how many of them one tick's slack may build
STATS_PERIOD_S = 0.25


@dataclass
class StreamerConfig:
    node_name: str
    namespace: str
    topic: str  # fully qualified, already remapped by the planner
    joint_names: list = field(default_factory=list)
    realtime_priority: int = 0


def set_realtime_priority(priority: int) -> str | None:
    """Ask for SCHED_FIFO at ``priority`` for the calling thread (and the threads it starts later);
    the reason when refused."""
    if priority <= 0:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (OSError, AttributeError) as exc:
        return f"realtime_priority {priority} refused ({exc}); streaming without it"
    return None


class _Move:
    """The move being streamed: its sample arrays, and the messages built ahead."""

    def __init__(self, cmd: StreamMove):
        self.move_id = cmd.move_id
        self.start_ns = int(cmd.start_ns)
        self.rate_hz = float(cmd.rate_hz)
        self.lookahead = cmd.lookahead
        self.pos, self.vel, self.acc = (
            np.array(a, dtype=float) for a in (cmd.positions, cmd.velocities, cmd.accelerations)
        )
        self.ready: dict = {}
        self.guard = StallGuard(cmd.max_skip, cmd.max_stall_ticks)
        self.stop_with = cmd.stop_with
        self.replaced = False  # a new tail (a stop) has been taken

    @property
    def count(self) -> int:
        return len(self.pos)

    def replace(self, tail: _Tail) -> None:
        self.pos, self.vel, self.acc = (
            np.concatenate([old[: tail.from_tick], new])
            for old, new in ((self.pos, tail.pos), (self.vel, tail.vel), (self.acc, tail.acc))
        )
        # a message built ahead looks ahead into the tail it replaces
        for key in [k for k in self.ready if k + self.lookahead.horizon >= tail.from_tick]:
            del self.ready[key]


@dataclass
class _Tail:
    """A ReplaceTail, ready to splice into a ``_Move``."""

    move_id: int
    from_tick: int
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray


_GONE = object()  # the inbox's word that the pipe has closed


class _Inbox:
    """Commands from the planner, received and unpickled by a helper thread; a ReplaceTail arrives
    as a ``_Tail``.  ``get`` returns a command, None when there is none, ``_GONE`` when the pipe closed.
    ``on_gone()``, called in this thread when the pipe closes, may return a last ``_Tail`` (the stream's
    own stop of the move under way), queued before ``_GONE``."""

    def __init__(self, conn, on_gone=None):
        self._conn = conn
        self._on_gone = on_gone
        self._held: list = []
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        threading.Thread(target=self._run, daemon=True, name="stream-inbox").start()

    def _run(self) -> None:
        while True:
            try:
                cmd = self._conn.recv()
            except (EOFError, OSError):
                tail = self._on_gone() if self._on_gone is not None else None
                if tail is not None:
                    self._queue.put(tail)
                self._queue.put(_GONE)
                return
            if isinstance(cmd, Quit):  # the planner is ending: a move under way is brought to rest first
                tail = self._on_gone() if self._on_gone is not None else None
                if tail is not None:
                    self._queue.put(tail)
            elif isinstance(cmd, ReplaceTail):
                cmd = _Tail(
                    cmd.move_id,
                    cmd.from_tick,
                    *(np.array(a, dtype=float) for a in (cmd.positions, cmd.velocities, cmd.accelerations)),
                )
            self._queue.put(cmd)

    def get(self, timeout: float | None = None):
        if self._held:
            return self._held.pop()
        try:
            return self._queue.get(timeout=timeout) if timeout else self._queue.get_nowait()
        except queue.Empty:
            return None

    def put_back(self, cmd) -> None:
        """Keep ``cmd`` for the next ``get`` after the current move (a ``_GONE`` waiting for it to end)."""
        self._held.append(cmd)


class _Outbox:
    """Messages to the planner, sent by a helper thread: a planner slow to read (a busy machine)
    fills the pipe, and a blocking send must never hold up the tick loop."""

    def __init__(self, conn):
        self._conn = conn
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, daemon=True, name="stream-outbox")
        self._thread.start()

    def send(self, msg) -> None:
        self._queue.put(msg)

    def _run(self) -> None:
        while True:
            msg = self._queue.get()
            if msg is None:
                return
            try:
                self._conn.send(msg)
            except (OSError, ValueError):
                return

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(timeout=2.0)


class _Streamer:
    """The tick loop: one prepared setpoint published per tick of a move; commands answered in the
    slack after each publish."""

    def __init__(self, pub, joint_names, inbox: _Inbox, outbox: _Outbox, progress=None):
        self._pub, self._inbox, self._out = pub, inbox, outbox
        # the last tick published, in memory the planner reads (its watchdog); -1 between moves
        self._progress = progress
        # the move streaming and its next tick, for a stop of our own when the planner is gone
        self._current: _Move | None = None
        self._next_tick = 0
        self._orphaned = False
        self._names = list(joint_names)
        self._wire = SetpointWire(self._names)
        self._rest = np.zeros((1, len(joint_names)))

    def build(self, move: _Move, i: int, hold: bool = False) -> bytes:
        """Tick ``i``'s message (serialized), stamped with its tick: its setpoint and the later ones
        of the move its look-ahead names; ``hold``: setpoint ``i`` alone, at rest there."""
        if self._wire.rate_hz != move.rate_hz:
            self._wire = SetpointWire(self._names, move.rate_hz)
        stamp_ns = move.start_ns + round(i * 1e9 / move.rate_hz)
        if hold:
            return self._wire.encode(stamp_ns, move.pos[i : i + 1], self._rest, self._rest)
        ticks, layout = move.lookahead.layout(i, move.count)
        return self._wire.encode(stamp_ns, move.pos[ticks], move.vel[ticks], move.acc[ticks], layout)

    def _prepare(self, move: _Move, i: int) -> None:
        """Build up to PREPARE_PER_TICK of the next PREPARE_AHEAD messages from tick ``i``."""
        built, j = 0, i
        while j < min(i + PREPARE_AHEAD, move.count) and built < PREPARE_PER_TICK:
            if j not in move.ready:
                move.ready[j] = self.build(move, j)
                built += 1
            j += 1

    def stop_tail(self) -> _Tail | None:
        """When the planner is gone mid-move (called by the inbox thread): the same smooth stop a
        ``stop`` would stream, from ORPHAN_LEAD_S ahead, as a tail; None when there is nothing to stop,
        the move is already being stopped, or it came without what a stop needs."""
        move, next_tick = self._current, self._next_tick
        if move is None:
            return None
        if move.stop_with is None or move.replaced:
            return None
        from ...core.planning import plan_stop

        robot, limits, traj = move.stop_with
        index = min(next_tick + round(ORPHAN_LEAD_S * move.rate_hz), move.count - 1)
        if index >= move.count - 1:
            return None
        stop = plan_stop(robot, limits, traj, index)
        self._orphaned = True
        return _Tail(move.move_id, index, stop.joint_position, stop.joint_velocity, stop.joint_acceleration)

    def _answer(self, move: _Move, next_tick: int) -> bool:
        """Answer a command waiting in the inbox, if any; False when told to quit."""
        self._next_tick = next_tick
        cmd = self._inbox.get()
        if cmd is None:
            return True
        if (cmd is _GONE or isinstance(cmd, Quit)) and self._orphaned and move.replaced:  # to rest first, then end
            self._inbox.put_back(cmd)
            return True
        if isinstance(cmd, _Tail):
            if cmd.move_id != move.move_id:
                self._out.send(Replaced(cmd.move_id, False, cmd.from_tick, "that move is not streaming"))
            elif cmd.from_tick < next_tick:
                self._out.send(
                    Replaced(
                        cmd.move_id, False, cmd.from_tick, f"tick {cmd.from_tick} already published (at {next_tick})"
                    )
                )
            else:
                move.replace(cmd)
                move.replaced = True
                self._out.send(Replaced(cmd.move_id, True, cmd.from_tick))
        elif isinstance(cmd, StreamMove):
            self._out.send(Log("error", "a move arrived while another is streaming; ignored"))
        return not (cmd is _GONE or isinstance(cmd, Quit))

    def _begin(self, move: _Move) -> DeadlineClock:
        """Before the first tick: its first messages built, the planner told; the move's absolute
        start time (system clock) mapped onto perf_counter."""
        for i in range(min(PREPARE_AHEAD, move.count)):
            move.ready[i] = self.build(move, i)
        self._current, self._next_tick = move, 0
        self._out.send(Started(move.move_id))
        return DeadlineClock(
            time.perf_counter() + (move.start_ns - time.time_ns()) * 1e-9,
            move.rate_hz,
            wake_spin(move.lookahead.horizon),
        )

    def _end_held(self, move: _Move, i: int, due: int, late: float, log: TickLog) -> int:
        """Stalled beyond max_stall: the move ends where the robot has been holding, at rest there;
        returns that setpoint."""
        held = max(i - 1, 0)
        self._pub.publish(self.build(move, held, hold=True))
        log.add(held, late, time.perf_counter())
        behind_ms = 1e3 * (due - i) / move.rate_hz
        text = f"the stream fell {behind_ms:.0f} ms behind; the move ends at setpoint {held} of {move.count}, held"
        self._out.send(Log("error", f"move {move.move_id}: {text}"))
        return held

    def _started_late(self, move: _Move, skipped: int, late_s: float) -> None:
        self._out.send(
            Log(
                "warn",
                f"move {move.move_id} started {1e3 * late_s:.0f} ms late: its first {skipped} setpoints were "
                "skipped; a longer start_delay or realtime_priority gives the stream the time it needs",
            )
        )

    def _finish(self, move: _Move, last: int, log: TickLog, slowest: float) -> None:
        """After the last tick: the planner told how the move went; nothing is streaming."""
        self._out.send(Ticks(move.move_id, *log.take()))
        self._out.send(Done(move.move_id, last, list(move.guard.stalls), move.guard.ended, slowest))
        self._current = None
        if self._progress is not None:
            self._progress.value = -1

    def stream(self, move: _Move) -> bool:
        """Publish the move tick by tick; False when told to quit."""
        clock = self._begin(move)
        log, out, guard = TickLog(move.count), self._out, move.guard
        next_stats = time.perf_counter() + STATS_PERIOD_S
        i, keep_going, slowest = 0, True, 0.0
        wall = 0  # the next wall-clock tick: one setpoint is published per tick
        while i < move.count:
            due, late = clock.wait(wall)
            wall = due + 1
            tick = guard.choose(i, due)  # never a jump: at most max_skip beyond the next unpublished one
            if guard.ended:  # stalled too long: the move ends where the robot has been holding
                i = self._end_held(move, i, due, late, log) + 1
                break
            tick = min(tick, move.count - 1)  # however late, the move ends on its last setpoint
            data = move.ready.pop(tick, None) or self.build(move, tick)
            before = time.perf_counter()
            self._pub.publish(data)
            if self._progress is not None:
                self._progress.value = tick
            now = time.perf_counter()
            slowest = max(slowest, now - before)
            log.add(tick, late, now)
            if i == 0 and tick > 0 and tick == due:
                self._started_late(move, tick, now - clock.deadline(0))
            skipped, i = tick - i, tick + 1
            # slack: drop what a late tick skipped, build the next messages, answer the planner
            if skipped:
                for key in [k for k in move.ready if k < i]:
                    del move.ready[key]
            self._prepare(move, i)
            if not self._answer(move, i):
                keep_going = False
                break
            if now >= next_stats:
                out.send(Ticks(move.move_id, *log.take()))
                next_stats = now + STATS_PERIOD_S
        self._finish(move, i - 1, log, slowest)
        return keep_going

    def serve(self, parent: int) -> None:
        """Wait for moves and stream them, until Quit, the pipe closes or the planner is gone; while
        idle, say how many subscriptions the publisher has matched whenever that changes."""
        matched = None
        while True:
            cmd = self._inbox.get(timeout=0.2)
            if cmd is None:
                if os.getppid() != parent:  # the planner is gone (re-parented to init or a subreaper)
                    return
                count = self._pub.get_subscription_count()
                if count != matched:
                    matched = count
                    self._out.send(Matched(count))
                continue
            if cmd is _GONE or isinstance(cmd, Quit):
                return
            if isinstance(cmd, StreamMove):
                gc.disable()
                try:
                    if not self.stream(_Move(cmd)):
                        return
                finally:
                    gc.enable()
                    gc.collect()
            elif isinstance(cmd, _Tail):
                self._out.send(Replaced(cmd.move_id, False, cmd.from_tick, "no move is streaming"))


def _own_gid(node, config: StreamerConfig, timeout_s: float = 1.0) -> tuple:
    """This process's stream publisher as its own graph lists it (its endpoint GID), so that the
    planner tells it from any other publisher on the topic even before their node names are known."""
    end = time.monotonic() + timeout_s
    while True:
        for info in node.get_publishers_info_by_topic(config.topic):
            if info.node_name == node.get_name() and info.node_namespace == node.get_namespace():
                return tuple(info.endpoint_gid)
        if time.monotonic() > end:
            return ()
        time.sleep(0.01)


def run(conn, config: StreamerConfig, progress=None) -> None:
    """Entry point of the streaming process (``multiprocessing`` target)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the planner decides when this process ends
    parent = os.getppid()
    # before any thread exists, so that every thread of this process inherits the policy: the
    # tick thread shares the GIL with the helper threads and middleware locks with the DDS threads,
    # and any of them preempted at normal priority while holding one would stall the tick
    refused = set_realtime_priority(config.realtime_priority)
    from ...core import planning  # noqa: F401 - loaded now: a stop of our own must not wait for the import

    outbox = _Outbox(conn)
    holder: list = []  # the streamer, once it exists, for the inbox's stop when the planner is gone
    inbox = _Inbox(conn, lambda: holder[0].stop_tail() if holder else None)
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from trajectory_msgs.msg import JointTrajectory

    from ..qos import KHZ, deep_queues

    deep_queues()
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(config.node_name, namespace=config.namespace or "/")
    pub = node.create_publisher(JointTrajectory, config.topic, KHZ)
    if refused:
        outbox.send(Log("warn", refused))
    elif config.realtime_priority > 0:
        outbox.send(Log("info", f"streaming with SCHED_FIFO priority {config.realtime_priority}"))
    outbox.send(Ready(os.getpid(), _own_gid(node, config)))
    gc.collect()
    gc.freeze()
    try:
        holder.append(_Streamer(pub, config.joint_names, inbox, outbox, progress))
        holder[0].serve(parent)
    except KeyboardInterrupt:
        pass
    finally:
        outbox.close()
        try:  # the last setpoints (a move brought to rest) reach the robot before the writer goes
            from rclpy.duration import Duration

            pub.wait_for_all_acked(Duration(seconds=1.0))
        except Exception:  # noqa: BLE001, S110 - the context may already be gone
            pass
        node.destroy_node()
        rclpy.try_shutdown()
