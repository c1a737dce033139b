"""Absolute-deadline pacing and lateness statistics for a fixed-rate loop (no ROS)."""

from __future__ import annotations

import math
import time

import numpy as np

SPIN_S = 150e-6  # the last stretch before a deadline spun rather than slept: wakes within microseconds


def wake_spin(lookahead: int) -> float:
    """How long a stream spins before each deadline: ``SPIN_S`` when each message is the drive's only
    setpoint (``lookahead`` 0: its arrival time is when the robot moves), none when each message also
    carries the next ones (the drive follows their own times: a message woken 0.2 ms late changes
    nothing, and the spin would cost about 15 % of a core at 1.5 kHz)."""
    return SPIN_S if int(lookahead) <= 0 else 0.0


class DeadlineClock:
    """Ticks ``i = 0, 1, ...`` due at ``t0 + i / rate_hz`` on ``time.perf_counter``.

    ``wait(i)`` sleeps to tick ``i``'s deadline (coarse sleep, then a short spin) and returns the
    tick that is current on waking: ``i`` when on time, a later one when the loop fell behind, so a
    late loop catches up instead of bursting stale ticks.
    """

    def __init__(self, t0: float, rate_hz: float, spin_s: float = SPIN_S):
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        self.t0 = float(t0)
        self.period = 1.0 / float(rate_hz)
        self.spin_s = float(spin_s)

    def deadline(self, i: int) -> float:
        return self.t0 + i * self.period

    def current_tick(self, now: float | None = None) -> int:
        now = time.perf_counter() if now is None else now
        return max(0, math.floor((now - self.t0) / self.period + 1e-9))

    def wait(self, i: int) -> tuple[int, float]:
        """Sleep until tick ``i`` is due; return ``(tick, lateness_s)`` of the tick current on waking."""
        due = self.deadline(i)
        remaining = due - time.perf_counter()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        now = time.perf_counter()
        while now < due:
            now = time.perf_counter()
        tick = max(i, self.current_tick(now))
        return tick, now - self.deadline(tick)


class LatenessStats:
    """Statistics of a stream from chunks of (tick, lateness s, publish time s) records.

    Overruns are ticks that were never published because the loop woke after their successor was
    due; a stall is one such run of consecutive overruns (``longest_stall`` ticks at most), so that
    one long preemption reads differently from many short ones.  The achieved rate is published
    ticks over the span of their publish times.
    """

    def __init__(self):
        self._late: list[np.ndarray] = []
        self.published = 0
        self.overruns = 0
        self.stalls = 0
        self.longest_stall = 0
        self._last_tick = -1
        self.first_time: float | None = None
        self.last_time: float | None = None

    def add(self, ticks, lateness, times) -> None:
        ticks = np.asarray(ticks, dtype=np.int64)
        if ticks.size == 0:
            return
        gaps = np.diff(np.concatenate([[self._last_tick], ticks])) - 1
        skipped = gaps[gaps > 0]
        self.overruns += int(np.sum(skipped))
        self.stalls += int(skipped.size)
        if skipped.size:
            self.longest_stall = max(self.longest_stall, int(skipped.max()))
        self._last_tick = int(ticks[-1])
        self._late.append(np.asarray(lateness, dtype=float))
        self.published += int(ticks.size)
        if self.first_time is None:
            self.first_time = float(times[0])
        self.last_time = float(times[-1])

    def summary(self) -> dict:
        lat = np.concatenate(self._late) if self._late else np.zeros(0)
        span = (self.last_time - self.first_time) if self.published > 1 else 0.0
        out = {
            "published": self.published,
            "overruns": self.overruns,
            "stalls": self.stalls,
            "longest_stall": self.longest_stall,
            "rate_hz": (self.published - 1) / span if span > 0 else math.nan,
        }
        keys = ("lateness_p50", "lateness_p99", "lateness_p999", "lateness_max")
        if lat.size:
            values = list(np.percentile(lat, [50, 99, 99.9])) + [lat.max()]
        else:
            values = [math.nan] * 4
        out.update({k: float(v) for k, v in zip(keys, values)})
        return out


class TickLog:
    """Preallocated per-tick records written by a real-time loop and handed out in chunks."""

    def __init__(self, capacity: int):
        self.ticks = np.empty(capacity, dtype=np.int64)
        self.lateness = np.empty(capacity)
        self.times = np.empty(capacity)
        self.n = 0
        self._sent = 0

    def add(self, tick: int, lateness: float, now: float) -> None:
        if self.n >= self.ticks.size:  # a replaced tail can make a move longer
            for name in ("ticks", "lateness", "times"):
                arr = getattr(self, name)
                setattr(self, name, np.concatenate([arr, np.empty_like(arr)]))
        self.ticks[self.n], self.lateness[self.n], self.times[self.n] = tick, lateness, now
        self.n += 1

    def take(self):
        """The records added since the last ``take``, as (ticks, lateness, times) copies."""
        sl = slice(self._sent, self.n)
        self._sent = self.n
        return self.ticks[sl].copy(), self.lateness[sl].copy(), self.times[sl].copy()


class StallGuard:
    """Which setpoint a tick of a move publishes, so that the stream never jumps.

    Each wall-clock tick publishes one setpoint.  When the loop wakes behind the move (a stall), it
    does not jump to the setpoint the clock says is due: each tick publishes at most ``max_skip``
    setpoints beyond the next unpublished one, so the move catches up within bounded steps and still
    ends on time.  (A hold of T s followed by that catch-up leaves a swinging object about k v T^2,
    second order; holding and shifting the rest of the move instead would leave about v T.)  Once the
    move lags by more than ``max_stall_ticks``, it ends where it is (``ended``): the robot has been
    holding its last setpoint all that time.
    """

    def __init__(self, max_skip: int, max_stall_ticks: int):
        self.max_skip = max(0, int(max_skip))
        self.max_stall_ticks = max(0, int(max_stall_ticks))
        self.stalls: list[tuple[int, int]] = []  # (setpoint index where the loop fell behind, most ticks behind)
        self.ended = False
        self._behind = False

    def choose(self, expected: int, due: int) -> int:
        """The setpoint to publish when the next unpublished one is ``expected`` and the clock says
        setpoint ``due`` (>= expected) is current."""
        lag = due - expected
        if lag > self.max_stall_ticks:
            self.ended = True
            self.stalls.append((expected, lag))
            return expected
        if lag > self.max_skip:
            if not self._behind:
                self.stalls.append((expected, lag))
            elif lag > self.stalls[-1][1]:  # a stall that deepens while it catches up: its deepest lag
                self.stalls[-1] = (self.stalls[-1][0], lag)
            self._behind = True
            return expected + self.max_skip
        self._behind = False
        return due
