"""Settle: active damping by the robot itself.  The shortest motion along the object's flexible axis
that starts and ends at rest where the robot is and leaves a ringing object still, planned by the
same linear program as ``optimal``'s moves (``reverse``: the motion goes out and back)."""

from __future__ import annotations

import numpy as np

from .optimal import RIGID_MODE, Flexibility, actuator_bounds, planned_for, search_and_verify
from .residual import free_amplitude

SETTLE_SPAN_M = 0.05  # how far along the axis a settle's actuator bounds are taken, either side


def plan_settle(
    robot,
    limits,
    position,
    direction,
    natural_frequency: float,
    damping_ratio: float,
    initial,
    tolerance_m: float,
    uncertainty: float = 0.0,
    rate_hz: float = 1500.0,
    max_solve_s: float | None = None,
    max_duration: float = 60.0,
    flex: Flexibility = RIGID_MODE,
):
    """The shortest motion along the object's flexible axis ``direction`` that starts and ends at rest at
    ``position`` and leaves the object, ringing with the relative state ``initial = (x, v)``, within
    ``tolerance_m`` (over k (1 +- uncertainty)): active damping by the robot itself.  A ``Trajectory``
    whose profile is a ``KnotProfile`` of distance 0, checked like every plan, at most ``max_duration``
    s long; PlanningError says why when there is none.  ``flex``: the object's participation, higher
    modes and large deflection, planned for and verified as ``optimal.plan_optimal`` does, with its
    tolerance and budget (``optimal.planned_for``; ``max_solve_s`` None: the default for ``flex``)."""
    from .planning import PlanningError, as_point, on_line

    position = as_point("position", position)
    d = as_point("direction", direction)
    if not np.linalg.norm(d) > 0:
        raise PlanningError("settle: the flexible axis must be a non-zero vector")
    d = d / np.linalg.norm(d)
    violation = robot.check(position[None, :])
    if violation is not None:
        raise PlanningError(f"settle: {violation}")
    spec, freqs, budget = planned_for(flex, natural_frequency, damping_ratio, uncertainty, tolerance_m, max_solve_s)
    if max(free_amplitude(*initial, k, spec.damping_ratio) for k in freqs) <= tolerance_m:
        raise PlanningError(f"settle: the object is already still (within {tolerance_m * 1e3:g} mm)")
    actuator = actuator_bounds(
        robot, limits, position + np.outer(np.linspace(-SETTLE_SPAN_M, SETTLE_SPAN_M, 101), d), d
    )

    def sample(profile):  # out along d and back: it ends where it started
        return on_line(robot, profile, rate_hz, position, d, end=position)

    return search_and_verify(
        robot,
        limits,
        spec,
        freqs,
        sample,
        length=0.0,
        lower=0.0,
        actuator=actuator,
        max_solve_s=budget,
        initial=tuple(initial),
        reverse=True,
        d=d,
        max_duration=max_duration,
        flex=flex,
    )
