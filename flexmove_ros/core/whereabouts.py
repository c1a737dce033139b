"""Where the robot is, as far as a planner can tell: the rules that decide where a move may start.

A move starts where the robot is, or it is not streamed.  Fresh measurements (``joint_states``, at
most ``timeout`` s old) are where a move starts and what a given start is checked against.  An older
one still counts, up to ``rest_timeout``, when it was taken after this planner's last move ended and
where that move left the robot: the robot has not moved since (a busy machine delays joint_states,
it does not move the robot).  Without
them a move starts only at an explicit start (the caller's word), or at ``home`` if the robot is
known to be there: right after start-up, when told so, before any move or measurement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class Unknown(ValueError):
    """Where a move would start is not known, or not where the robot is; the message says why."""


@dataclass
class Whereabouts:
    home: np.ndarray  # m, where the robot is at start-up if ``start_at_home``
    start_at_home: bool = False
    timeout: float = 0.5  # s, how long a measurement tells where the robot is
    tolerance: float = 1e-3  # m, how far a move's first setpoint may be from the measured position
    measured: np.ndarray | None = None  # the last measured platform position (m)
    measured_at: float = -math.inf  # its arrival time (s, a monotonic clock)
    moved: bool = False  # a move has streamed since start-up
    rest_timeout: float = 5.0  # s, how long a measurement at rest where the last move ended counts
    left_at: np.ndarray | None = None  # where the planner's last move left the robot (m)
    left_time: float = math.inf  # when that move ended (s, the monotonic clock)
    source: str = "joint_states"  # what the measurements are called in the reasons
    start_unchecked: bool = False  # take request.start on the caller's word when nothing else tells (unsafe)

    def measure(self, position, now: float) -> bool:
        """A measured platform position at time ``now``; False (ignored) unless finite."""
        p = np.asarray(position, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            return False
        self.measured, self.measured_at = p, float(now)
        return True

    def left(self, position, now: float) -> None:
        """The planner's last move has ended at time ``now``, leaving the robot at ``position``."""
        self.left_at, self.left_time = np.asarray(position, dtype=float).copy(), float(now)

    def fresh(self, now: float) -> np.ndarray | None:
        """The measured position if it is fresh, or at rest where the last move left the robot."""
        if self.measured is None:
            return None
        age = now - self.measured_at
        if age <= self.timeout:
            return self.measured
        if (
            age <= self.rest_timeout
            and self.left_at is not None
            and self.measured_at > self.left_time
            and float(np.linalg.norm(self.measured - self.left_at)) <= self.tolerance
        ):
            return self.measured
        return None

    def why_unknown(self, now: float) -> str:
        if self.measured is None:
            seen = f"no {self.source} received"
        else:
            seen = f"the last {self.source} arrived {now - self.measured_at:.3g} s ago (timeout {self.timeout:g} s)"
        home = " or restart with start_at_home:=true if the robot is at home" if not self.moved else ""
        return f"where the robot is is not known: {seen}; give request.start{home}"

    def _at_home(self) -> bool:
        return self.start_at_home and not self.moved and self.measured is None

    def start_of(self, start, now: float) -> tuple[np.ndarray, str]:
        """Where a move starts, ``start`` if given, and how that is known ("joint_states",
        "request.start" or "home"); Unknown when it is not, or ``start`` is not where the robot is."""
        measured = self.fresh(now)
        given = None if start is None else np.asarray(start, dtype=float)
        if measured is not None:
            if given is None:
                return measured.copy(), self.source
            gap = float(np.linalg.norm(given - measured))
            if gap > self.tolerance:
                raise Unknown(
                    f"start {given.tolist()} is {gap:.4g} m from the measured position "
                    f"{measured.tolist()} (start_tolerance {self.tolerance:g} m)"
                )
            return given, "request.start"
        if given is not None:
            return self._checked_start(given), "request.start"
        if self._at_home():
            return np.array(self.home, dtype=float), "home"
        raise Unknown(self.why_unknown(now))

    def last_known(self) -> tuple[np.ndarray | None, str]:
        """Without a fresh measurement: the most recent of where this planner's last move left the
        robot and the last (stale) measurement, or home right after start-up; and what it is."""
        known = []
        if self.left_at is not None:
            known.append((self.left_time, self.left_at, "where the last move left the robot"))
        if self.measured is not None:
            known.append((self.measured_at, self.measured, f"the last {self.source}"))
        if known:
            _, where, what = max(known, key=lambda k: k[0])
            return where, what
        if self._at_home():
            return np.asarray(self.home, dtype=float), "home (start_at_home)"
        return None, ""

    def _checked_start(self, given: np.ndarray) -> np.ndarray:
        """The caller's start when no measurement is fresh: it must agree with what is known of where
        the robot is, or ``start_unchecked`` must say to take it on the caller's word."""
        if self.start_unchecked:
            return given
        where, what = self.last_known()
        if where is None:
            raise Unknown(
                f"start {given.tolist()} cannot be checked: no fresh {self.source} and no move or "
                "measurement since start-up tell where the robot is (start_unchecked:=true takes "
                "request.start on your word: unsafe)"
            )
        gap = float(np.linalg.norm(given - where))
        if gap > self.tolerance:
            raise Unknown(
                f"start {given.tolist()} is {gap:.4g} m from {what}, {np.asarray(where).tolist()} "
                f"(start_tolerance {self.tolerance:g} m; no fresh {self.source}; start_unchecked:=true "
                "takes request.start on your word: unsafe)"
            )
        return given

    def may_stream(self, first, origin: str, now: float) -> str | None:
        """Why a waiting plan whose first setpoint is ``first`` (planned from ``origin``) may not
        start now; None: it may."""
        measured = self.fresh(now)
        if measured is not None:
            gap = float(np.linalg.norm(np.asarray(first, dtype=float) - measured))
            if gap <= self.tolerance:
                return None
            return f"the robot is {gap:.4g} m from the plan's start (start_tolerance {self.tolerance:g} m); plan again"
        if origin == "request.start" or (origin == "home" and self._at_home()):
            return None
        return self.why_unknown(now)

    def best_guess(self, last_streamed) -> np.ndarray:
        """Where the robot most likely is, for checking a geometry: measured, else where the last
        move left it (``last_streamed``)."""
        return self.measured if self.measured is not None else np.asarray(last_streamed, dtype=float)
