"""The package's diagnostics by name, in one place.  Each node publishes statuses named
``<node name>: <part>`` on /diagnostics; whoever reads them (the demo, calibration, the benchmarks, the
tests) finds a part with ``is_part`` or ``latest``, whatever the node was named or remapped to."""

from __future__ import annotations

STREAM = "stream"  # the planner's stream: idle or streaming, counters, subscribers matched
LAST_PLAN = "last plan"  # the planner's last plan_move: its result, refusals
SAMPLES = "samples"  # the accelerometer's samples, and the simulated rig's setpoints and lag
OBJECT_STATE = "object state"  # the monitor's estimate of the object's state
BAG = "bag"  # the recorder's bag: messages written and lost per topic


def name(node: str, part: str) -> str:
    """The name of ``node``'s status ``part``."""
    return f"{node}: {part}"


def is_part(status_name: str, part: str) -> bool:
    """Whether a status of this name is a ``part`` status (of any node)."""
    return status_name.endswith(f": {part}")


def latest(arrays, part):
    """The newest status among DiagnosticArrays (oldest first) that is a ``part`` status, or whose name
    ``part(name)`` accepts when it is a function; None if there is none."""
    matches = part if callable(part) else (lambda status_name: is_part(status_name, part))
    for arr in reversed(arrays):
        for st in arr.status:
            if matches(st.name):
                return st
    return None
