"""The real-time setpoint stream, in a process of its own.

The planner hands each planned move (actuator positions, velocities, accelerations per control tick
and the absolute start time) to this process over a pipe.  Here one thread does nothing but pace the
ticks to absolute deadlines and publish one prepared one-point ``JointTrajectory`` per tick (its bytes, ``SetpointWire``): no
executor, no callbacks, no other Python code competing for the GIL, garbage collection off during a
move, and optionally SCHED_FIFO.  Messages are built a few dozen ticks ahead in the slack after each
publish, so a tick only publishes; its reports to the planner leave through a helper thread, so that
a planner slow to read them can never block a tick.

Each tick publishes one setpoint, at most ``max_skip`` beyond the next unpublished one: after a stall the
move catches up in bounded steps and still ends on time; a move that lags by more than
``max_stall_ticks`` ends holding its last published setpoint (``core.deadlines.StallGuard``).
Consecutive setpoints never differ by more than ``1 + max_skip`` ticks of the move.

The messages over the pipe are the dataclasses of ``io.stream_link`` (StreamMove, ReplaceTail, Quit
in; Ready, Started, Replaced, Ticks every STATS_PERIOD_S, Done, Log out).  Statistics are the
planner's job: this process only measures.
"""

from __future__ import annotations

import gc
import os
import queue
import signal
import threading
import time
from dataclasses import dataclass, field

from ..core.deadlines import DeadlineClock, StallGuard, TickLog
from ..io.trajectory_cdr import SetpointWire
from ..io.stream_link import Done, Log, Quit, Ready, ReplaceTail, Replaced, Started, StreamMove, Ticks

PREPARE_AHEAD = 48  # ticks of messages kept built ahead of the stream
PREPARE_PER_TICK = 6  # how many of them one tick's slack may build
STATS_PERIOD_S = 0.25


@dataclass
class StreamerConfig:
    node_name: str
    namespace: str
    topic: str  # fully qualified, already remapped by the planner
    joint_names: list = field(default_factory=list)
    realtime_priority: int = 0
    qos_depth: int = 1000  # about 0.7 s of setpoints for a subscriber that falls behind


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
    """The move being streamed: sample arrays as row lists, and the messages built ahead."""

    def __init__(self, cmd: StreamMove):
        self.move_id = cmd.move_id
        self.start_ns = int(cmd.start_ns)
        self.rate_hz = float(cmd.rate_hz)
        self.pos, self.vel, self.acc = cmd.positions.tolist(), cmd.velocities.tolist(), cmd.accelerations.tolist()
        self.ready: dict = {}
        self.guard = StallGuard(cmd.max_skip, cmd.max_stall_ticks)

    @property
    def count(self) -> int:
        return len(self.pos)

    def replace(self, from_tick, pos, vel, acc) -> None:
        self.pos[from_tick:] = pos.tolist()
        self.vel[from_tick:] = vel.tolist()
        self.acc[from_tick:] = acc.tolist()
        for key in [k for k in self.ready if k >= from_tick]:
            del self.ready[key]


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


def run(conn, config: StreamerConfig) -> None:
    """Entry point of the streaming process (``multiprocessing`` target)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the planner decides when this process ends
    parent = os.getppid()
    # before any thread exists, so that every thread of this process inherits the policy: the
    # tick thread shares the GIL with the outbox thread and middleware locks with the DDS threads,
    # and any of them preempted at normal priority while holding one would stall the tick
    refused = set_realtime_priority(config.realtime_priority)
    pipe = conn
    conn = _Outbox(pipe)  # sends go through the helper thread; polls and receives use the pipe
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from trajectory_msgs.msg import JointTrajectory

    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(config.node_name, namespace=config.namespace or "/")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=config.qos_depth,
                     reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointTrajectory, config.topic, qos)
    names = list(config.joint_names)
    if refused:
        conn.send(Log("warn", refused))
    elif config.realtime_priority > 0:
        conn.send(Log("info", f"streaming with SCHED_FIFO priority {config.realtime_priority}"))
    wire = SetpointWire(names)
    rest = [0.0] * len(names)

    def build(move: _Move, i: int, hold: bool = False) -> bytes:
        """Setpoint ``i``'s message (serialized), stamped with its tick; ``hold``: at rest there."""
        stamp_ns = move.start_ns + round(i * 1e9 / move.rate_hz)
        return wire.encode(stamp_ns, move.pos[i], rest if hold else move.vel[i], rest if hold else move.acc[i])

    def stream(move: _Move) -> bool:
        """Publish the move tick by tick; False when told to quit."""
        # map the move's absolute start time (system clock) onto perf_counter
        clock = DeadlineClock(time.perf_counter() + (move.start_ns - time.time_ns()) * 1e-9, move.rate_hz)
        log = TickLog(move.count)
        for i in range(min(PREPARE_AHEAD, move.count)):
            move.ready[i] = build(move, i)
        conn.send(Started(move.move_id))
        next_stats = time.perf_counter() + STATS_PERIOD_S
        i = 0
        keep_going = True
        guard = move.guard
        wall = 0  # the next wall-clock tick: one setpoint is published per tick
        while i < move.count:
            due, late = clock.wait(wall)
            wall = due + 1
            tick = guard.choose(i, due)  # never a jump: at most max_skip beyond the next unpublished one
            if guard.ended:  # stalled too long: the move ends where the robot has been holding
                pub.publish(build(move, max(i - 1, 0), hold=True))
                log.add(max(i - 1, 0), late, time.perf_counter())
                conn.send(Log("error", f"move {move.move_id}: the stream fell {1e3 * (due - i) / move.rate_hz:.0f}"
                              f" ms behind; the move ends at setpoint {max(i - 1, 0)} of {move.count}, held"))
                i = max(i - 1, 0) + 1
                break
            tick = min(tick, move.count - 1)  # however late, the move ends on its last setpoint
            msg = move.ready.pop(tick, None) or build(move, tick)
            pub.publish(msg)
            now = time.perf_counter()
            skipped = tick - i
            log.add(tick, late, now)
            if i == 0 and tick > 0 and tick == due:
                conn.send(Log("warn", f"move {move.move_id} started {1e3 * (now - clock.deadline(0)):.0f} ms "
                              f"late: its first {tick} setpoints were skipped; a longer start_delay or "
                              "realtime_priority gives the stream the time it needs"))
            i = tick + 1
            # slack: drop what a late tick skipped, build the next messages, answer the planner
            if skipped:
                for key in [k for k in move.ready if k < i]:
                    del move.ready[key]
            built = 0
            j = i
            while j < min(i + PREPARE_AHEAD, move.count) and built < PREPARE_PER_TICK:
                if j not in move.ready:
                    move.ready[j] = build(move, j)
                    built += 1
                j += 1
            if pipe.poll():
                cmd = pipe.recv()
                if isinstance(cmd, ReplaceTail):
                    if cmd.move_id != move.move_id:
                        conn.send(Replaced(cmd.move_id, False, cmd.from_tick, "that move is not streaming"))
                    elif cmd.from_tick < i:
                        conn.send(Replaced(cmd.move_id, False, cmd.from_tick,
                                           f"tick {cmd.from_tick} already published (at {i})"))
                    else:
                        move.replace(cmd.from_tick, cmd.positions, cmd.velocities, cmd.accelerations)
                        conn.send(Replaced(cmd.move_id, True, cmd.from_tick))
                elif isinstance(cmd, Quit):
                    keep_going = False
                    break
                elif isinstance(cmd, StreamMove):
                    conn.send(Log("error", "a move arrived while another is streaming; ignored"))
            if now >= next_stats:
                conn.send(Ticks(move.move_id, *log.take()))
                next_stats = now + STATS_PERIOD_S
        conn.send(Ticks(move.move_id, *log.take()))
        conn.send(Done(move.move_id, i - 1, list(guard.stalls), guard.ended))
        return keep_going

    conn.send(Ready(os.getpid()))
    gc.collect()
    gc.freeze()
    try:
        while True:
            if not pipe.poll(0.2):
                if os.getppid() != parent:  # the planner is gone (re-parented to init or a subreaper)
                    break
                continue
            cmd = pipe.recv()
            if isinstance(cmd, Quit):
                break
            if isinstance(cmd, StreamMove):
                gc.disable()
                try:
                    if not stream(_Move(cmd)):
                        break
                finally:
                    gc.enable()
                    gc.collect()
            elif isinstance(cmd, ReplaceTail):
                conn.send(Replaced(cmd.move_id, False, cmd.from_tick, "no move is streaming"))
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        pass
    finally:
        conn.close()
        node.destroy_node()
        rclpy.try_shutdown()
