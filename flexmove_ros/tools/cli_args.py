"""What the ``flexmove`` commands share: one-line argument errors, bounded number types, reading a
parameter file."""

from __future__ import annotations

import argparse
import math
import sys

from ..core import checks


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a bad argument as one line on stderr and exits with status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be finite")
    return value


def in_range(lo: float, hi: float, unit: str = ""):
    """An argument type: a finite number in ``[lo, hi]``, checked before anything is planned or allocated."""

    def parse(text: str) -> float:
        value = finite(text)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{text!r} must lie in [{lo:g}, {hi:g}]{' ' + unit if unit else ''}")
        return value

    return parse


def periods_arg(text: str) -> float:
    value = finite(text)
    if checks.why_not(checks.periods, value) or value > checks.PERIODS[1]:
        raise argparse.ArgumentTypeError(
            f"{text!r}: periods must be 0 (smallest allowed) or in [{checks.PERIODS[0]:g}, {checks.PERIODS[1]:g}]"
        )
    return value


def read_params_or_exit(path, node: str, command: str) -> dict:
    """A parameter file's values, or one line and exit 2 (a missing file, bad YAML, not a parameter file)."""
    from ..io.config import read_params

    try:
        return read_params(path, node)
    except (OSError, ValueError) as exc:
        print(f"flexmove {command}: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
