"""How far a simulated rig may simulate: event time, never its own process's lag.

A simulated robot must feel every setpoint at the time it was sent.  Its process reads them late
when the machine is busy, so it may only simulate up to a *watermark* behind which no setpoint can
still arrive:

- while a move is announced (its planned start and end are known) or setpoints are streaming, the
  watermark is the newest setpoint received: delivery is reliable and in order, so every earlier one
  is in;
- otherwise it is the clock minus ``lag_ns``, so that a setpoint that left on time has arrived.

The watermark never goes back.  An announced move that has not streamed after ``quiet_s`` of the
rig's own awake time past its start (a move planned but never executed, a stream that died) is
given up, so that an idle rig moves on.  Awake time, not the clock: a rig process stopped for
seconds wakes up with its own queue full of setpoints, and must not give up on them meanwhile.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Watermark:
    lag_ns: int
    quiet_s: float = 1.0
    value: int | None = None  # ns: everything up to here may be simulated
    newest: int | None = None  # ns: the newest setpoint received
    done_until: int = -(2**62)  # ns: setpoints up to here belonged to moves that have ended
    max_lag_ns: int = 0  # the largest (clock - watermark) seen
    _moves: dict = field(default_factory=dict)  # announced start ns -> end ns, not yet streamed whole
    _quiet: float = 0.0  # awake s without a new setpoint

    def announce(self, start_ns: int, end_ns: int) -> None:
        """A move that will stream from ``start_ns`` to ``end_ns``; the same start again (after a stop,
        or a stream that ended held) replaces its end."""
        start_ns, end_ns = int(start_ns), int(end_ns)
        if self.value is not None and end_ns <= self.value:
            self._moves.pop(start_ns, None)  # already simulated past its end (a latched record of long ago)
            return
        if end_ns <= self.done_until or (self.newest is not None and end_ns <= self.newest):
            self._moves.pop(start_ns, None)  # it has streamed whole already (a late or repeated record)
            self.done_until = max(self.done_until, end_ns)
            return
        self._moves[start_ns] = end_ns
        self._quiet = 0.0

    def setpoint(self, sent_ns: int) -> None:
        """A setpoint received, sent at ``sent_ns`` (in order)."""
        sent_ns = int(sent_ns)
        if self.newest is None or sent_ns > self.newest:
            self.newest = sent_ns
        self._quiet = 0.0
        for start, end in list(self._moves.items()):
            if self.newest >= end:  # its last setpoint is in (sent at or after its due time)
                del self._moves[start]
                self.done_until = max(self.done_until, self.newest)

    def announced(self, start_ns: int) -> bool:
        """Whether the move from ``start_ns`` is announced and neither streamed whole nor given up."""
        return int(start_ns) in self._moves

    @property
    def streaming(self) -> bool:
        """Whether a move is announced and not yet streamed whole, or setpoints of no ended move arrive."""
        return bool(self._moves) or (
            self.newest is not None and self.newest > self.done_until and self._quiet < self.quiet_s
        )

    def advance(self, now_ns: int, awake_s: float) -> int:
        """The watermark at the clock ``now_ns``, the rig having been awake ``awake_s`` since the last
        call (its own loop period, not the time it was descheduled)."""
        now_ns = int(now_ns)
        woke_at = self.value
        self._quiet += max(0.0, float(awake_s))
        if self._moves and self._quiet >= self.quiet_s:
            started = [s for s in self._moves if s + self.lag_ns <= now_ns]
            for s in started:  # announced, started, and nothing streamed meanwhile: given up
                self.done_until = max(self.done_until, min(self._moves.pop(s), now_ns - self.lag_ns))
        if self.streaming:
            target = self.newest if self.newest is not None else self.value
        else:
            target = now_ns - self.lag_ns
        if target is not None and (self.value is None or target > self.value):
            self.value = target
        # the lag on record: how far behind the clock it woke (a stopped process, whatever it took first),
        # or on its first call where it starts from
        behind = woke_at if woke_at is not None else self.value
        if behind is not None:
            self.max_lag_ns = max(self.max_lag_ns, now_ns - behind)
        return self.value if self.value is not None else now_ns - self.lag_ns

    def lag_s(self, now_ns: int) -> float:
        """How far the watermark is behind the clock (s)."""
        return 0.0 if self.value is None else (int(now_ns) - self.value) * 1e-9
