"""The planner's side of its stream process (``stream_process.py``): start it, hand it moves and new tails,
read what it reports.

Everything here runs in the planner's executor thread but one helper thread that blocks on the pipe
and wakes the executor when the stream has sent something (``watch``): an idle planner does not poll.
``drain`` reads the pipe, adds
the tick records to the streaming move's statistics, relays the stream's log lines, resolves the
futures of ``replace_tail`` and hands a finished move to ``on_done`` with its ``Outcome``.
"""

from __future__ import annotations

import math
import multiprocessing
import threading
import time
from dataclasses import dataclass, field, replace

from rclpy.task import Future

from ...core.deadlines import LatenessStats
from ...core.lookahead import OWN_ONLY, LookAhead
from ...core.planning import Trajectory, held_at, joined, plan_stop
from ...core.units import NS, fmt_point
from ...io import stream_link as link
from .. import status
from . import stream_process

REPLY_TIMEOUT_S = 2.0  # how long a replace_tail waits for the stream's answer
HUNG_S = 0.05  # a streaming move whose stream publishes nothing for this long: the stream process is hung
WATCH_PERIOD_S = 0.01  # how often the watchdog looks


@dataclass
class ActiveMove:
    """A move handed to the stream: what it streams, when, and how it is going."""

    id: int
    traj: Trajectory
    start_ns: int
    info: dict  # what it was planned with (the plan's info)
    stats: LatenessStats = field(default_factory=LatenessStats)


@dataclass(frozen=True)
class Outcome:
    """How a move's stream ended: ``level`` 0 (on time, or every stall within the messages' look-ahead,
    so the robot followed the plan), 1 (a stall beyond the look-ahead, caught up: the robot held its
    setpoint meanwhile) or 2 (ended held at ``held``, the trajectory as streamed); ``text`` says so;
    ``stalled_s``: how far the stream fell behind, when that was felt (level 1 or 2)."""

    level: int
    text: str
    held: Trajectory | None = None
    stalled_s: float = 0.0
    last_tick: int = 0
    move_samples: int = 1
    end_ns: int = 0  # when the last published setpoint was due

    @property
    def last_index(self) -> int:
        """The last setpoint the stream published, as a sample of the move."""
        return min(self.last_tick, self.move_samples - 1)


def outcome(move: ActiveMove, done: link.Done, max_skip: int, max_stall: float, lookahead: int = 0) -> Outcome:
    """What ``done`` says of ``move``: its summary line, and whether and how it stalled; a stall of at
    most ``lookahead`` ticks (the messages' horizon) is ridden through by a drive that follows each
    message's look-ahead."""
    s = move.stats.summary()
    traj, rate = move.traj, move.traj.rate_hz
    text = (
        f"move {done.move_id} done: {s['published']} setpoints, {s['overruns']} overruns, "
        f"lateness p99 {s['lateness_p99'] * 1e6:.0f} us"
    )
    last = min(done.last_tick, traj.t.size - 1)
    ends = {"last_tick": done.last_tick, "move_samples": traj.t.size, "end_ns": move.start_ns + round(last / rate * NS)}
    if not (done.stalls or done.ended):
        return Outcome(0, text, **ends)
    longest = done.longest_stall
    text += (
        f"; the stream stalled {len(done.stalls)} times, the longest {1e3 * longest / rate:.0f} ms "
        f"(its slowest publish call {1e3 * done.slowest_publish_s:.1f} ms)"
    )
    if not done.ended and longest <= lookahead:
        return Outcome(
            0,
            text + f", within its messages' look-ahead of {1e3 * lookahead / rate:.0f} ms: the robot followed the plan",
            **ends,
        )
    if not done.ended:
        text += f", beyond its messages' look-ahead of {1e3 * lookahead / rate:.0f} ms: the robot held its setpoint"
        return Outcome(
            1, text + f", and caught up at most {max_skip} setpoints a tick", stalled_s=longest / rate, **ends
        )
    held = held_at(traj, done.last_tick)
    text += (
        f"; beyond max_stall {max_stall:g} s the move ended at setpoint {held.t.size - 1} of {traj.t.size}, "
        f"held at {fmt_point(held.position[-1])} m"
    )
    return Outcome(2, text, held, longest / rate, **ends)


async def stop_move(active: ActiveMove, robot, limits, lead_s: float, replace_tail, streaming, attempts: int = 3):
    """The shortest stop within ``limits`` of ``active`` from ``lead_s`` ahead of now, through
    ``await replace_tail(index, stop)`` (a ``Replaced``, None when the stream did not answer) while
    ``streaming()``: ``(ok, what happened, the move changed or None)``.  A stop refused because its tick
    went out meanwhile (a loaded machine) is planned again from further ahead, the lead doubled, up to
    ``attempts`` times."""
    for _ in range(attempts):
        if not streaming():
            return True, "the move ended meanwhile", None
        traj = active.traj
        elapsed = (time.time_ns() - active.start_ns) * 1e-9
        index = max(0, math.ceil((elapsed + lead_s) * traj.rate_hz))  # the tick the stop takes over
        if index >= traj.t.size - 1:
            return True, "the move is already ending", None
        stop = plan_stop(robot, limits, traj, index)
        reply = await replace_tail(index, stop)
        if reply is None:
            return False, "the stream did not answer", None
        if reply.ok:
            break
        lead_s *= 2
    else:
        return False, f"stop refused: {reply.reason}", None
    if not streaming():
        return True, "the move ended meanwhile", None
    active.traj = joined(traj, index, stop)
    return True, f"stopping at {fmt_point(stop.position[-1])} m within {stop.t[-1] - stop.t[0]:.3f} s", active


class StreamProcess:
    """The stream's child process and the pipe to it.  ``logger`` gets the stream's log lines;
    ``on_done(move, outcome)`` is called when the move it streamed has ended."""

    def __init__(self, config: stream_process.StreamerConfig, logger, on_done, start_timeout: float = 30.0):
        self._logger, self._on_done = logger, on_done
        self.active: ActiveMove | None = None
        self.stats = LatenessStats()  # of the move streaming now, or of the last one
        # of the last move that ended: how far the stream fell behind its schedule at most (s; a stall
        # caught up a few setpoints a tick is one run of lag, however many short runs of overruns it
        # made), and the longest one publish call took (s)
        self.lag_s, self.slowest_publish_s = 0.0, 0.0
        self.max_skip, self.max_stall, self.lookahead = 2, 0.25, OWN_ONLY
        self._next_id = 0
        self._reply: tuple[Future, float] | None = None  # a replace_tail waiting for its answer
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._progress = ctx.RawValue("q", -1)  # the last tick the stream published (-1: none this move)
        self.hung: tuple | None = None  # (since when, monotonic; the last tick published) while no progress
        self.gid: tuple = ()  # the stream publisher's endpoint GID (from its Ready)
        self.matched = 0  # subscriptions the stream's publisher has matched (its last Matched)
        self._proc = ctx.Process(
            target=stream_process.run, args=(child, config, self._progress), name="flexmove-stream", daemon=True
        )
        self._proc.start()
        child.close()
        if not self._conn.poll(start_timeout):
            raise RuntimeError(f"the stream process did not start within {start_timeout:g} s")
        self._handle(self._conn.recv())
        self._closed = threading.Event()
        self._drained = threading.Event()

    def watch(self, wake, on_hung=None) -> None:
        """Call ``wake()`` (a guard condition's trigger) whenever the stream has sent something, so that
        the executor runs ``drain``; a helper thread blocks on the pipe meanwhile.  A second thread is
        the watchdog: while a move is due to stream, no new tick for HUNG_S sets ``hung`` and calls
        ``on_hung()`` (and again when the stream makes progress once more)."""
        threading.Thread(target=self._watchdog, args=(on_hung or wake,), daemon=True, name="stream-watchdog").start()

        def run():
            while not self._closed.is_set():
                try:
                    ready = self._conn.poll(0.5)
                except (EOFError, OSError):
                    ready = True  # drain() finds out what happened
                if ready and not self._closed.is_set():
                    self._drained.clear()
                    wake()
                    self._drained.wait(1.0)

        threading.Thread(target=run, daemon=True, name="stream-watch").start()

    def _watchdog(self, on_change) -> None:
        last, changed = -2, time.monotonic()
        while not self._closed.wait(WATCH_PERIOD_S if self.active is not None else 0.1):
            active, now = self.active, time.monotonic()
            tick = self._progress.value
            if tick != last:
                last, changed = tick, now
                if self.hung is not None:
                    self.hung = None
                    on_change()
                continue
            if active is None or self.hung is not None:
                continue
            due = (time.time_ns() - active.start_ns) * 1e-9 * active.traj.rate_hz  # ticks due by now
            if due < HUNG_S * active.traj.rate_hz or tick >= active.traj.t.size - 1:
                continue  # not started yet, or its last setpoint is out
            if now - changed >= HUNG_S:
                self.hung = (changed, tick)
                on_change()

    def hung_text(self) -> str | None:
        """What the watchdog sees, when the stream process makes no progress; None when it does."""
        hung, active = self.hung, self.active
        if hung is None or active is None:
            return None
        return (
            f"the stream process has published nothing for {(time.monotonic() - hung[0]) * 1e3:.0f} ms, at "
            f"setpoint {max(hung[1], 0)} of {active.traj.t.size} of move {active.id}: the robot holds there"
        )

    @property
    def last_id(self) -> int:
        return self._next_id

    def start(
        self,
        traj: Trajectory,
        start_ns: int,
        info: dict,
        max_skip: int,
        max_stall: float,
        lookahead: LookAhead = OWN_ONLY,
        stop_with: tuple | None = None,
    ) -> ActiveMove:
        """Stream ``traj`` from ``start_ns``, each message with the later setpoints ``lookahead`` names; a
        stream that falls more than ``max_stall`` s behind ends.  ``stop_with``: (robot, limits), with
        which the stream process stops the move by itself if the planner dies during it."""
        self._next_id += 1
        self.max_skip, self.max_stall, self.lookahead = int(max_skip), float(max_stall), lookahead
        self.active = ActiveMove(self._next_id, traj, int(start_ns), info)
        self.stats = self.active.stats
        self._progress.value = -1
        self.hung = None
        self._conn.send(
            link.StreamMove(
                self._next_id,
                int(start_ns),
                traj.rate_hz,
                traj.joint_position,
                traj.joint_velocity,
                accelerations=traj.joint_acceleration,
                max_skip=self.max_skip,
                max_stall_ticks=round(self.max_stall * traj.rate_hz),
                lookahead=self.lookahead,
                stop_with=None if stop_with is None else (*stop_with, replace(traj, profile=None)),
            )
        )
        return self.active

    def replace_tail(self, from_tick: int, tail: Trajectory) -> Future:
        """Ask the stream to continue the active move with ``tail`` from ``from_tick``; the future gets
        the stream's ``Replaced``, or None when it did not answer within REPLY_TIMEOUT_S."""
        future = Future()
        if self._reply is not None:  # one at a time: an earlier request is answered as unanswered
            self._reply[0].set_result(None)
        self._reply = (future, time.monotonic() + REPLY_TIMEOUT_S)
        self._conn.send(
            link.ReplaceTail(
                self.active.id, int(from_tick), tail.joint_position, tail.joint_velocity, tail.joint_acceleration
            )
        )
        return future

    async def stop(self, robot, limits, lead_s: float, attempts: int = 3):
        """Stop the active move on the shortest stop within ``limits`` from ``lead_s`` ahead of now:
        ``(ok, what happened, the move changed or None)``, once the stream has answered.  A stop the
        stream refuses because its tick went out meanwhile (a loaded machine) is planned again from
        further ahead, the lead doubled, up to ``attempts`` times."""
        active = self.active
        if active is None:
            return False, "nothing is moving", None
        hung = self.hung_text()
        if hung is not None:
            return False, f"{hung}; no stop can be streamed until it goes on", None
        return await stop_move(
            active, robot, limits, lead_s, self.replace_tail, streaming=lambda: self.active is active, attempts=attempts
        )

    def drain(self) -> None:
        """Handle what the stream has sent; SystemExit when the process has ended."""
        try:
            while self._conn.poll():
                self._handle(self._conn.recv())
        except (EOFError, OSError):
            self._logger.error("the stream process ended unexpectedly")
            self.active = None
            raise SystemExit(1) from None
        if self._reply is not None and time.monotonic() > self._reply[1]:
            self._reply[0].set_result(None)
            self._reply = None
        self._drained.set()

    def _handle(self, msg) -> None:
        active = self.active
        if isinstance(msg, link.Ticks):
            if active and active.id == msg.move_id:
                active.stats.add(msg.ticks, msg.lateness, msg.times)
        elif isinstance(msg, link.Done):
            if active and active.id == msg.move_id:
                self.active = None
                self.lag_s = msg.longest_stall / active.traj.rate_hz
                self.slowest_publish_s = msg.slowest_publish_s
                self._on_done(active, outcome(active, msg, self.max_skip, self.max_stall, self.lookahead.horizon))
        elif isinstance(msg, link.Log):
            self._relay(msg)
        elif isinstance(msg, link.Replaced):
            if self._reply is not None:
                self._reply[0].set_result(msg)
                self._reply = None
        elif isinstance(msg, link.Matched):
            self.matched = msg.count
        elif isinstance(msg, link.Ready):
            self.gid = tuple(msg.gid)
            self._logger.debug(f"stream process {msg.pid} ready")

    def values(self) -> dict:
        """The stream's numbers for diagnostics: streaming, and the statistics of the last move."""
        s = self.stats.summary()
        return {
            "streaming": str(self.active is not None).lower(),
            "stream_subscribers": self.matched,
            **{
                key: status.number(s.get(key))
                for key in ("rate_hz", "published", "overruns", "stalls", "longest_stall")
            },
            **{
                f"{key}_us": status.number(s.get(key), 1e6)
                for key in ("lateness_p50", "lateness_p99", "lateness_p999", "lateness_max")
            },
            "longest_lag_ms": status.number(self.lag_s, 1e3),
            "slowest_publish_ms": status.number(self.slowest_publish_s, 1e3),
        }

    def _relay(self, msg: link.Log) -> None:
        # one call site per severity: rclpy refuses a call site that changes its severity
        if msg.level == "error":
            self._logger.error(msg.text)
        elif msg.level == "warn":
            self._logger.warning(msg.text)
        elif msg.level == "debug":
            self._logger.debug(msg.text)
        else:
            self._logger.info(msg.text)

    def close(self) -> None:
        self._closed.set()
        try:
            self._conn.send(link.Quit())
        except (OSError, ValueError):
            pass
        self._proc.join(timeout=5.0)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=2.0)
