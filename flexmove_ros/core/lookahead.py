"""What a drive holds over time when its setpoints come as trajectory messages with look-ahead.

Each message of the stream carries the setpoint of its own tick and optionally the next few of the
move (``time_from_start`` k / rate from its stamp).  As in a trajectory controller, a message
replaces the rest of the one before from the moment it arrives; until the next one arrives the drive
follows its points at their times, and holds the last.  A stream that is late by fewer ticks than a
message looks ahead therefore moves the robot exactly as planned; a message with one point is held
from its arrival until the next, which is the plain one-setpoint stream.

Which points a message carries is a ``LookAhead``: the next ``dense`` setpoints of the move, one per
tick, then ``sparse`` more every ``step`` ticks, which reach far at little cost.  Between two points
of a message further apart than its first two (its tick), the drive follows the quintic through
their positions, velocities and accelerations (``quintic``, as a trajectory controller's spline
does), sampled at that tick; between points a tick apart it holds each, as before.

``held_setpoints`` turns a batch of K messages, in the order they arrived, into the times at which
the held setpoint changes and the setpoint held from each: what ``simulation.VirtualRig`` queues.
A batch is padded arrays (``pad`` builds them from a list of messages): stamps (K,), point offsets
(K, N), point counts (K,), positions, velocities, accelerations (K, N, m).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

NEVER = np.iinfo(np.int64).max // 4  # the due time of a padding point


@dataclass(frozen=True)
class LookAhead:
    """The setpoints after its own that each message of the stream carries: the next ``dense``, then
    ``sparse`` more ``step`` ticks apart (``sparse`` 0: the dense ones alone)."""

    dense: int = 0
    sparse: int = 0
    step: int = 1

    def __post_init__(self):
        if self.dense < 0 or self.sparse < 0 or self.step < 1:
            raise ValueError(f"a look-ahead needs dense >= 0, sparse >= 0 and step >= 1, got {self}")
        if self.sparse and not self.dense:
            raise ValueError("sparse look-ahead points need at least one dense one: its spacing is the drive's tick")

    @property
    def horizon(self) -> int:
        """How many ticks after its own a message reaches: a stall up to this long changes nothing."""
        return self.dense + self.sparse * self.step

    @functools.cached_property
    def _offsets(self) -> np.ndarray:
        """The ticks after its own that a message far from the move's end carries."""
        return np.concatenate([np.arange(self.dense + 1), self.dense + self.step * np.arange(1, self.sparse + 1)])

    @functools.cached_property
    def _layout(self) -> tuple:
        return tuple(self._offsets.tolist())

    def layout(self, i: int, count: int) -> tuple[np.ndarray, tuple]:
        """``ticks(i, count)``, and the same as ticks after ``i`` (a tuple: a message's layout, the
        same for every message far from the move's end, where it is not built again)."""
        if i + self.horizon < count - 1:
            return i + self._offsets, self._layout
        ticks = self.ticks(i, count)
        return ticks, tuple((ticks - i).tolist())

    def ticks(self, i: int, count: int) -> np.ndarray:
        """The ticks of the move of ``count`` setpoints that tick ``i``'s message carries, from ``i``
        itself; the move's last setpoint is among them whenever the horizon reaches it."""
        if i + self.horizon < count - 1:
            return i + self._offsets
        # the horizon reaches the move's end: the pattern's ticks before it, then the last setpoint
        dense = np.arange(i, min(i + 1 + self.dense, count))
        if dense[-1] >= count - 1:
            return dense
        sparse = i + self.dense + self.step * np.arange(1, self.sparse + 1)
        return np.concatenate([dense, sparse[sparse < count - 1], [count - 1]])


OWN_ONLY = LookAhead()  # each message its own setpoint alone: the plain one-setpoint stream


def quintic(duration, p0, v0, a0, p1, v1, a1, tau):
    """The quintic through ``(p0, v0, a0)`` at 0 and ``(p1, v1, a1)`` at ``duration``, at ``tau``:
    ``(position, velocity, acceleration)``.  Arrays broadcast: ``duration`` and ``tau`` (E, 1) against
    points (E, m)."""
    T = np.asarray(duration, dtype=float)
    s = np.asarray(tau, dtype=float) / T
    h = p1 - p0 - v0 * T - 0.5 * a0 * T * T
    dv = (v1 - v0 - a0 * T) * T
    da = (a1 - a0) * T * T
    c3, c4, c5 = 10.0 * h - 4.0 * dv + 0.5 * da, -15.0 * h + 7.0 * dv - da, 6.0 * h - 3.0 * dv + 0.5 * da
    pos = p0 + s * (v0 * T + s * (0.5 * a0 * T * T + s * (c3 + s * (c4 + s * c5))))
    vel = (v0 * T + s * (a0 * T * T + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))) / T
    acc = (a0 * T * T + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))) / (T * T)
    return pos, vel, acc


def pad(messages, m: int = 3):
    """``(stamps, offsets, counts, positions, velocities, accelerations)`` of a list of messages, each
    ``(stamp_ns, offsets_ns (n,), positions (n, m), velocities, accelerations)`` (None: zeros)."""
    k_total = len(messages)
    n = max((len(msg[1]) for msg in messages), default=0)
    stamps = np.zeros(k_total, dtype=np.int64)
    offsets = np.full((k_total, n), NEVER, dtype=np.int64)
    counts = np.zeros(k_total, dtype=np.int64)
    arrays = [np.zeros((k_total, n, m)) for _ in range(3)]
    for k, (stamp, offs, *values) in enumerate(messages):
        c = len(offs)
        stamps[k], counts[k], offsets[k, :c] = int(stamp), c, offs
        for out, v in zip(arrays, values):
            if v is not None:
                out[k, :c] = np.asarray(v, dtype=float).reshape(c, m)
    return (stamps, offsets, counts, *arrays)


def held_setpoints(arrived_ns, stamps_ns, offsets_ns, counts, positions, velocities, accelerations):
    """The held setpoint's changes for a padded batch of K messages (see the module): ``(t_ns (E,),
    positions (E, m), velocities (E, m), accelerations (E, m))``, ``t_ns`` strictly increasing.

    Message k takes effect at its arrival with the point due then (its first, if none is due yet),
    and its later points at their due times until message k + 1 arrives; the last message's points
    all follow (a later batch replaces those not yet due).  Between two points further apart than
    the message's first two, the quintic through them is followed at that spacing (see the module)."""
    arrived = np.maximum.accumulate(np.asarray(arrived_ns, dtype=np.int64).reshape(-1))
    k_total = arrived.size
    offsets = np.asarray(offsets_ns, dtype=np.int64).reshape(k_total, -1)
    j = np.arange(offsets.shape[1])[None, :]
    valid = j < np.asarray(counts).reshape(-1, 1)
    due = np.where(valid, np.asarray(stamps_ns, dtype=np.int64).reshape(-1, 1) + offsets, NEVER)
    j0 = np.maximum(np.count_nonzero(due <= arrived[:, None], axis=1) - 1, 0)[:, None]
    following = np.append(arrived[1:], NEVER)[:, None]
    events = valid & ((j == j0) | ((j > j0) & (due < following)))
    t = np.where(j == j0, arrived[:, None], due)[events]
    # two arrivals in the same ns: the later message still takes effect (strictly increasing times)
    idx = np.arange(t.size)
    t = np.maximum.accumulate(t - idx) + idx
    return _between(t, events, due, offsets, positions, velocities=velocities, accelerations=accelerations)


def _between(t, events, due, offsets, positions, velocities, accelerations):
    """The events' setpoints, with the quintic between points of one message further apart than its
    tick (its first two points' spacing) sampled at that tick, up to the next event."""
    pos, vel, acc = positions[events], velocities[events], accelerations[events]
    k, j = np.nonzero(events)
    n = due.shape[1]
    if n < 2 or t.size == 0:
        return t, pos, vel, acc
    tick = offsets[:, 1] - offsets[:, 0]  # NEVER-ish for a one-point message: nothing between
    nxt = np.minimum(j + 1, n - 1)
    due_next = due[k, nxt]
    gap = due_next - due[k, j]
    far = (j + 1 < n) & (due_next < NEVER) & (2 * gap > 3 * tick[k])
    if not np.any(far):
        return t, pos, vel, acc
    e = np.nonzero(far)[0]
    ke, je, ne = k[e], j[e], nxt[e]
    t0, period = due[ke, je], tick[ke]
    until = np.minimum(due_next[e], np.append(t[1:], NEVER)[e])  # the next event takes over
    q = np.arange(1, int(np.max(-(-gap[e] // period))))[None, :]
    grid = t0[:, None] + q * period[:, None]
    inside = (grid > t[e][:, None]) & (grid < until[:, None])
    # the event itself, when it arrived inside the span (after its point was due): the curve then
    taus = np.concatenate([(t[e] - t0)[:, None], grid - t0[:, None]], axis=1)
    ends = tuple(a[ke, jj] for jj in (je, ne) for a in (positions, velocities, accelerations))
    curve = quintic(
        (gap[e] * 1e-9)[:, None, None],
        *(v[:, None, :] for v in ends[:3]),
        *(v[:, None, :] for v in ends[3:]),
        (taus * 1e-9)[..., None],
    )
    late = t[e] > t0
    for out, c in zip((pos, vel, acc), curve):
        out[e[late]] = c[late, 0]
    extra_t = grid[inside]
    merged_t = np.concatenate([t, extra_t])
    order = np.argsort(merged_t, kind="stable")
    return (
        merged_t[order],
        *(np.concatenate([out, c[:, 1:][inside]])[order] for out, c in zip((pos, vel, acc), curve)),
    )
