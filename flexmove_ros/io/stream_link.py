"""The link between the planner and its stream process: the messages each side sends the other.

Plain picklable dataclasses over a ``multiprocessing`` pipe; both sides import them from here, so a
field added or renamed is one change.  Times are ns on the system clock, ticks are setpoint indices
of the move (tick ``i`` is due at ``start_ns + i / rate_hz``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.lookahead import OWN_ONLY, LookAhead


# ---------------------------------------------------------------- planner -> stream
@dataclass(frozen=True)
class StreamMove:
    """Stream this move: one message per tick from ``start_ns``, the tick's setpoint and the later
    ones ``lookahead`` names."""

    move_id: int
    start_ns: int
    rate_hz: float
    positions: np.ndarray  # (n, 3) actuator positions (m)
    velocities: np.ndarray  # (n, 3) m/s
    accelerations: np.ndarray  # (n, 3) m/s^2
    max_skip: int = 2  # setpoints a late tick may skip
    max_stall_ticks: int = 375  # beyond this lag the move ends, held
    lookahead: LookAhead = OWN_ONLY  # setpoints of the move after its own that each tick's message carries
    # (robot, limits, the move's planning.Trajectory): with them the stream brings the move to rest by
    # itself, as a stop would, when the planner is gone mid-move; None: it ends where it is
    stop_with: tuple | None = None


@dataclass(frozen=True)
class ReplaceTail:
    """From tick ``from_tick`` on, the move ``move_id`` continues with these setpoints (a stop)."""

    move_id: int
    from_tick: int
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


@dataclass(frozen=True)
class Quit:
    """End the stream process."""


# ---------------------------------------------------------------- stream -> planner
@dataclass(frozen=True)
class Ready:
    pid: int
    gid: tuple = ()  # the stream publisher's endpoint GID, as the graph lists it (empty: not found)


@dataclass(frozen=True)
class Started:
    move_id: int


@dataclass(frozen=True)
class Matched:
    """How many subscriptions the stream's publisher has matched (sent when it changes, while idle): a
    reader the graph lists but the publisher has not matched yet would miss the start of a move."""

    count: int


@dataclass(frozen=True)
class Replaced:
    """The answer to a ReplaceTail: ``ok``, or why not."""

    move_id: int
    ok: bool
    from_tick: int
    reason: str = ""


@dataclass(frozen=True)
class Ticks:
    """Records of published ticks since the last Ticks: index, lateness (s), publish time (s)."""

    move_id: int
    ticks: np.ndarray
    lateness: np.ndarray
    times: np.ndarray


@dataclass(frozen=True)
class Done:
    """The move's stream ended at ``last_tick``; ``stalls``: (tick where it fell behind, ticks
    behind) for each stall beyond ``max_skip``; ``ended``: a stall beyond ``max_stall_ticks`` ended
    it, held at its last published setpoint; ``slowest_publish_s``: the longest one ``publish`` call
    took (a writer blocked in the middleware, rather than a tick woken late)."""

    move_id: int
    last_tick: int
    stalls: list = field(default_factory=list)
    ended: bool = False
    slowest_publish_s: float = 0.0

    @property
    def longest_stall(self) -> int:
        """How many ticks the stream fell behind at most (0 without a stall beyond ``max_skip``)."""
        return max((ticks for _, ticks in self.stalls), default=0)


@dataclass(frozen=True)
class Log:
    level: str  # "debug" | "info" | "warn" | "error"
    text: str
