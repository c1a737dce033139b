"""What a drive holds over time when its setpoints come as trajectory messages with look-ahead.

Each message of the stream carries the setpoint of its own tick and optionally the next few of the
move (``time_from_start`` k / rate from its stamp).  As in a trajectory controller, a message
replaces the rest of the one before from the moment it arrives; until the next one arrives the drive
follows its points at their times, and holds the last.  A stream that is late by fewer ticks than a
message looks ahead therefore moves the robot exactly as planned; a message with one point is held
from its arrival until the next, which is the plain one-setpoint stream.

``held_setpoints`` turns a batch of messages, in the order they arrived, into the times at which the
held setpoint changes and the setpoint held from each: what ``simulation.VirtualRig`` queues.
"""

from __future__ import annotations

import numpy as np


def held_setpoints(arrived_ns, stamps_ns, offsets_ns, positions, velocities, accelerations):
    """For K messages (arrival and stamp times in ns; per message its points' offsets (n,) from the
    stamp and their positions, velocities and accelerations (n, m)), the held setpoint's changes:
    ``(t_ns (E,), positions (E, m), velocities (E, m), accelerations (E, m))``, ``t_ns`` increasing.

    Message k takes effect at its arrival with the point due then (its first, if none is due yet),
    and its later points at their due times until message k + 1 arrives; the last message's points
    all follow (a later batch replaces those not yet due)."""
    k_total = len(arrived_ns)
    arrived = np.maximum.accumulate(np.asarray(arrived_ns, dtype=np.int64).reshape(-1)) if k_total else \
        np.zeros(0, dtype=np.int64)
    times, rows = [], []
    last = None
    for k in range(k_total):
        at = int(arrived[k])
        if last is not None and at <= last:
            at = last + 1  # two arrivals in the same ns: the later message still takes effect
        due = int(stamps_ns[k]) + np.asarray(offsets_ns[k], dtype=np.int64)
        end = int(arrived[k + 1]) if k + 1 < k_total else None
        j0 = max(int(np.searchsorted(due, at, side="right")) - 1, 0)
        j1 = due.size if end is None else max(int(np.searchsorted(due, end, side="left")), j0 + 1)
        t = due[j0:j1].copy()
        t[0] = at
        if t.size > 1:
            t[1:] = np.maximum(t[1:], at + np.arange(1, t.size))
        times.append(t)
        rows.append((k, j0, j1))
        last = int(t[-1])
    if not times:
        empty = np.zeros((0, 0))
        return np.zeros(0, dtype=np.int64), empty, empty, empty
    pick = lambda arrays: np.concatenate([np.asarray(arrays[k], dtype=float)[j0:j1] for k, j0, j1 in rows])
    return np.concatenate(times), pick(positions), pick(velocities), pick(accelerations)
