"""What a drive holds over time when its setpoints come as trajectory messages with look-ahead.

Each message of the stream carries the setpoint of its own tick and optionally the next few of the
move (``time_from_start`` k / rate from its stamp).  As in a trajectory controller, a message
replaces the rest of the one before from the moment it arrives; until the next one arrives the drive
follows its points at their times, and holds the last.  A stream that is late by fewer ticks than a
message looks ahead therefore moves the robot exactly as planned; a message with one point is held
from its arrival until the next, which is the plain one-setpoint stream.

``held_setpoints`` turns a batch of K messages, in the order they arrived, into the times at which
the held setpoint changes and the setpoint held from each: what ``simulation.VirtualRig`` queues.
A batch is padded arrays (``pad`` builds them from a list of messages): stamps (K,), point offsets
(K, N), point counts (K,), positions, velocities, accelerations (K, N, m).
"""

from __future__ import annotations

import numpy as np

NEVER = np.iinfo(np.int64).max // 4  # the due time of a padding point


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
    all follow (a later batch replaces those not yet due)."""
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
    return t, positions[events], velocities[events], accelerations[events]
