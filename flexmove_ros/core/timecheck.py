"""Whether a stamp is plausible against the receiving node's own clock.

A sample or state stamped far ahead of the clock (a sender whose clock is wrong, a forged message)
would otherwise become the node's "newest" and hide every true sample after it; one far behind
describes a past that is no longer kept.  Both are counted and dropped by the node, never used.
``AHEAD_S``: far more than clock skew between machines synchronised by NTP or PTP, and than a
sender replaying a recording a little ahead of time (``flexmove send-fa101`` unpaced); ``BEHIND_S``: more
than any lag a busy machine or a stopped process gives a simulated rig (its event time runs seconds
behind), less than the monitor's 120 s of samples.
"""

from __future__ import annotations

import numpy as np

from .units import NS

AHEAD_S = 5.0
BEHIND_S = 60.0


def plausible(t_ns, now_ns: int, ahead_s: float = AHEAD_S, behind_s: float = BEHIND_S):
    """Per stamp (ns, scalar or array): within ``[now - behind_s, now + ahead_s]``."""
    t = np.asarray(t_ns, dtype=np.int64)
    now = int(now_ns)
    return (t <= now + round(ahead_s * NS)) & (t >= now - round(behind_s * NS))


def why_not(t_ns: int, now_ns: int, ahead_s: float = AHEAD_S, behind_s: float = BEHIND_S) -> str | None:
    """Why one stamp is not plausible ("... s ahead of this node's clock"), None when it is."""
    d = (int(t_ns) - int(now_ns)) / NS
    if d > ahead_s:
        return f"stamped {d:.3g} s ahead of this node's clock (more than {ahead_s:g} s)"
    if -d > behind_s:
        return f"stamped {-d:.3g} s behind this node's clock (more than {behind_s:g} s)"
    return None
