"""Moves from a ringing object, in the planner: the monitor's ``object_state`` (the object's estimated
relative state along its flexible axis) predicted to a move's start, and the rules for using it.

An estimate is used only when it is fresh (``cancel.max_age``), precise (``cancel.max_std_mm``) and
the object rings at all (``cancel.min_amplitude_mm``); the monitor publishes ``object_state`` only
while its filter is consistent, so a diverged estimate never arrives.  Everything else plans from
rest, and the reason is given.
"""

from __future__ import annotations

import math
import time

import numpy as np
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from ...core.oscillation import Estimate
from ...core.timecheck import why_not
from ...core.units import AXES, NS, stamp_ns
from ..params import Spec

TABLE = (
    Spec(
        "cancel_oscillation",
        bool,
        "optimal (and auto) moves start from the object's estimated oscillation "
        "(object_state) and end with it at rest; false: every move assumes the object at rest",
    ),
    Spec("cancel.max_age", float, "object_state older than this (s) is not used", 0.001, 10.0),
    Spec("cancel.max_std_mm", float, "an estimate less precise than this (mm, position) is not used", 1e-6, 1e3),
    Spec("cancel.min_amplitude_mm", float, "a swing below this (mm) counts as at rest", 0.0, 1e3),
    Spec(
        "cancel.plan_margin",
        float,
        "a move from the object's state starts this long (s) after start_delay, so "
        "that its plan is ready before the state it was planned from",
        0.0,
        5.0,
    ),
    Spec(
        "settle.frequency_uncertainty",
        float,
        "settle: the object is left still for every k in k (1 +- this); 0 = "
        "at k only, shortest (at k (1 +- 0.05) it then leaves 1.9 mm of a 20 mm swing)",
        0.0,
        0.5,
    ),
)


TIED = "start_tied"  # a plan's info key: it holds only at its planned start time


class RingingStart:
    """Part of the planner node: the latest ``object_state`` and what a move may start from."""

    def __init__(self, node, subscribe=None):
        """``subscribe(callback)``: how ``object_state`` reaches ``callback`` (default: a subscription
        on ``node``'s executor)."""
        self._node = node
        self._latest: tuple | None = None  # (stamp ns, x, v, std, axis name, received monotonic)
        self.moved_until = 0  # ns: the end of the last move streamed; an estimate from before it is out of date
        self.implausible = 0  # object_state messages stamped far from this node's clock, ignored
        if subscribe is None:
            node.create_subscription(JointState, "object_state", self._on_state, qos_profile_sensor_data)
        else:
            subscribe(self._on_state)

    def _p(self, name):
        return self._node.get_parameter(name).value

    def _on_state(self, msg: JointState) -> None:
        try:
            name, x, v = msg.name[0], float(msg.position[0]), float(msg.velocity[0])
            std = float(msg.effort[0]) if len(msg.effort) else math.inf
        except (IndexError, TypeError, ValueError):
            return
        if name in AXES and math.isfinite(x) and math.isfinite(v):
            stamp = stamp_ns(msg.header.stamp)
            why = why_not(stamp, time.time_ns())
            if why is not None:  # a state from the future (or long past) never stands for the object now
                self.implausible += 1
                self._node.get_logger().warning(f"object_state {why}: ignored", throttle_duration_sec=5.0)
                return
            self._latest = (stamp, x, v, std, name, time.monotonic())

    def state_at(self, start_ns: int, natural_frequency: float, damping_ratio: float):
        """``((x, v), axis, amplitude)`` predicted to ``start_ns``, or ``(None, why not, amplitude)``."""
        got = self._latest
        if got is None:
            return None, "no object_state received", 0.0
        stamp, x, v, std, name, received = got
        age = time.monotonic() - received
        if age > self._p("cancel.max_age"):
            return None, f"object_state is {age:.2f} s old (cancel.max_age {self._p('cancel.max_age'):g} s)", 0.0
        if stamp < self.moved_until:  # predicted freely, it would miss the rest of that move
            return (
                None,
                (
                    f"object_state is from {(self.moved_until - stamp) * 1e-9:.2f} s before the last move "
                    "ended (the monitor's samples lag the clock): wait for a newer one"
                ),
                0.0,
            )
        if not std * 1e3 <= self._p("cancel.max_std_mm"):
            return None, f"the estimate's uncertainty {std * 1e3:.3g} mm is above cancel.max_std_mm", 0.0
        est = Estimate(
            stamp * 1e-9,
            x,
            v,
            std,
            math.nan,
            consistency=1.0,
            natural_frequency=natural_frequency,
            damping_ratio=damping_ratio,
        )
        if est.amplitude * 1e3 < self._p("cancel.min_amplitude_mm"):
            return None, f"the object is at rest (±{est.amplitude * 1e3:.3g} mm)", est.amplitude
        axis = np.zeros(3)
        axis[AXES[name]] = 1.0
        return est.state_at(start_ns * 1e-9), axis, est.amplitude

    def margin(self, planning_s: float | None = None) -> float:
        """How long after start_delay a move from the object's state starts: ``cancel.plan_margin``, or,
        after a plan that took ``planning_s`` (a busy machine), half as long again as that took."""
        margin = self._p("cancel.plan_margin")
        return margin if planning_s is None else max(margin, 1.5 * planning_s + 0.05)

    def start_ns(self, delay_s: float, margin_s: float | None = None) -> int:
        """When a move planned from the object's state starts: after the planning it needs."""
        return time.time_ns() + round((delay_s + (self.margin() if margin_s is None else margin_s)) * NS)

    def initial_for(
        self,
        profile: str,
        start_delay: float,
        natural_frequency: float,
        damping_ratio: float,
        margin_s: float | None = None,
    ):
        """``(start_ns, initial state, axis, note)`` for a move about to be planned with ``profile``:
        the object's predicted state when cancel_oscillation applies, else None; ``note`` (``{}``
        without cancel_oscillation) is the plan's ``start_state``, what it started from and why."""
        if not self._p("cancel_oscillation"):
            return None, None, None, {}
        start_ns = self.start_ns(start_delay, margin_s)
        state, axis, amplitude = self.state_at(start_ns, natural_frequency, damping_ratio)
        if state is None:
            return None, None, None, {"start_state": f"rest: {axis}"}
        if profile not in ("optimal", "auto"):
            return (
                None,
                None,
                None,
                {
                    "start_state": f"rest: the object swings ±{amplitude * 1e3:.3g} mm, and only "
                    f"optimal and auto moves can start from that (profile {profile})"
                },
            )
        return start_ns, state, axis, {"start_state": f"the object's swing, ±{amplitude * 1e3:.3g} mm", TIED: "true"}

    @staticmethod
    def execute_at(info: dict, planned_ns: int, now_ns: int, why: str | None):
        """When ``execute`` starts a waiting plan, and why not: a plan from the object's swing only
        at the time it was planned for, before it has passed."""
        if why is None and info.get(TIED) and planned_ns < now_ns:
            why = "the plan started from the object's swing at a time now past: plan again"
        return (planned_ns if info.get(TIED) else now_ns), why

    def settle(
        self,
        robot,
        limits,
        where,
        natural_frequency,
        damping_ratio,
        tolerance_m,
        start_delay,
        rate_hz,
        margin_s=None,
        max_duration: float = 60.0,
        uncertainty: float = 0.0,
        flex=None,
    ):
        """``(start_ns, trajectory, info)`` of a settle from the object's predicted state, where the robot
        is (``where()``: position and origin, as ``Whereabouts.start_of``); ``info``: its record, with
        ``start_state`` saying what it does; ``flex``: the object's beam (``optimal.Flexibility``, None:
        one linear mode).  ValueError (a PlanningError) says why there is none."""
        from ...core.settle import plan_settle

        start_ns = self.start_ns(start_delay, margin_s)
        state, axis, amplitude = self.state_at(start_ns, natural_frequency, damping_ratio)
        if state is None:
            raise ValueError(f"nothing to settle from: {axis}")
        position, origin = where()
        traj = plan_settle(
            robot,
            limits,
            position,
            axis,
            natural_frequency,
            damping_ratio=damping_ratio,
            initial=state,
            tolerance_m=tolerance_m,
            uncertainty=uncertainty,
            rate_hz=rate_hz,
            max_duration=max_duration,
            **({} if flex is None else {"flex": flex}),
        )
        self.in_time(start_ns)
        text = (
            f"settling a swing of ±{amplitude * 1e3:.3g} mm in {traj.t[-1]:.3f} s of motion along "
            f"{'xyz'[int(np.argmax(np.abs(axis)))]}"
        )
        return (
            start_ns,
            traj,
            {
                "profile": "settle",
                "periods": "",
                "natural_frequency": f"{natural_frequency:.9g}",
                "damping_ratio": f"{damping_ratio:g}",
                "start_state": text,
                TIED: "true",
                "origin": origin,
            },
        )

    def in_time(self, start_ns: int) -> None:
        """TooLate if a plan from the object's state was not ready well before its start."""
        left = (start_ns - time.time_ns()) * 1e-9
        if left < 0.01:
            raise TooLate(
                f"planning from the object's state took longer than its margin "
                f"(cancel.plan_margin {self._p('cancel.plan_margin'):g} s; {-left:.3f} s late)"
            )

    def planned_in_time(self, plan, attempts: int = 3):
        """``plan(margin_s)`` (which calls ``in_time``) with ``cancel.plan_margin``; when it was too late
        (a busy machine), planned again from the state predicted for a start that leaves it the time
        it really took, up to ``attempts`` times."""
        margin = None
        for attempt in range(attempts):
            began = time.monotonic()
            try:
                return plan(margin)
            except TooLate:
                if attempt == attempts - 1:
                    raise
                margin = self.margin(time.monotonic() - began)


class TooLate(ValueError):
    """A plan from the object's state that was ready too late for the start it was planned for."""
