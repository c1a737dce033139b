"""The domain's rules for one value, each written once: a positive quantity, a natural frequency, a
damping ratio, a fraction, the sine's number of periods, an axis.  Each check returns the value as
the type it is used as, or raises ValueError that names the value and the rule; the ranges below are
the ones every node's parameter table and every command-line option offer (the edges), while the core
accepts any value its rule allows."""

from __future__ import annotations

import math

from .units import AXES

# the ranges the edges offer (parameters, command-line options); the core itself takes any k > 0
NATURAL_FREQUENCY = (0.05, 1e4)  # rad/s: a period from 0.6 ms to about 2 minutes
DAMPING_RATIO = (0.0, 0.99)  # under-damped; the rule itself is [0, 1)
FREQUENCY_UNCERTAINTY = (0.0, 0.9)  # a band k (1 +- u)
PERIODS = (2.0, 1000.0)  # the sine's n when given; 0 picks the smallest integer n >= 2


def _float(name: str, value) -> float:
    """``value`` as a float (not a bool), else ValueError naming ``name``."""
    try:
        if isinstance(value, bool):
            raise TypeError
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None


def positive(name: str, value, unit: str = "") -> float:
    """``value`` as a float, if it is a finite number > 0; else ValueError naming ``name`` and ``unit``."""
    value = _float(name, value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0 {unit}".rstrip() + f", got {value!r}")
    return value


def natural_frequency(value, name: str = "natural_frequency") -> float:
    """A natural frequency k (rad/s): a finite number > 0."""
    return positive(name, value, "rad/s")


def fraction(name: str, value) -> float:
    """A number in [0, 1): a damping ratio (under-damped), a relative uncertainty."""
    value = _float(name, value)
    if not (math.isfinite(value) and 0.0 <= value < 1.0):
        raise ValueError(f"{name} must lie in [0, 1), got {value!r}")
    return value


def damping_ratio(value, name: str = "damping_ratio") -> float:
    """A damping ratio: in [0, 1), an under-damped mode."""
    return fraction(name, value)


def periods(value, choose: bool = True) -> float:
    """The sine's number of periods n: >= 2 (n = 1 drives the object at resonance), or 0 where
    ``choose`` lets the planner pick the smallest integer n >= 2 within the limits."""
    value = _float("periods", value)
    if choose and not (math.isfinite(value) and (value == 0.0 or value >= 2.0)):
        raise ValueError(f"periods must be 0 (smallest allowed) or >= 2, got {value!r}")
    if not choose and not (math.isfinite(value) and value >= 2.0):
        raise ValueError(f"periods must be >= 2 (n = 1 drives the object at resonance), got {value!r}")
    return value


def axis(value) -> int:
    """An axis name, x, y or z, as its index in a position."""
    if value not in AXES:
        raise ValueError(f"axis must be x, y or z, got {value!r}")
    return AXES[value]


def why_not(check, *args) -> str | None:
    """None if ``check(*args)`` passes, else its reason: for the nodes' refusals, which return text."""
    try:
        check(*args)
    except ValueError as exc:
        return str(exc)
    return None
