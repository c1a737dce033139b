"""The post-move evaluation window and its metrics, one definition for the monitor, the report and
calibrate.

After a move ends the object swings freely; the window is ``window_s`` seconds from the move's end,
or ``window_periods`` natural periods of the k the move was planned with.  Its (filtered) tip
acceleration gives the residual metrics (``signal.residual_metrics``), provided the window holds at
least ``MIN_SAMPLES`` samples and ``MIN_COVERAGE`` of those its length and the sample rate promise.

A move whose object did not move at all during the move is no move to evaluate: when the planned
base acceleration along the sensor's axis is clearly above the noise (``MOTION_MIN_EXPECTED``), the
tip's measured swing during the move must reach ``MOTION_MIN_RATIO`` of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .checks import positive
from .signal import ResidualMetrics, residual_metrics
from .units import NS

MIN_SAMPLES = 16  # fewer samples than this are no window
MIN_COVERAGE = 0.9  # share of the expected samples that must be there
MOTION_MIN_EXPECTED = 0.05  # m/s^2: planned acceleration along the axis below which motion is not checked
MOTION_MIN_RATIO = 0.1  # measured swing during the move / planned peak acceleration below which nothing moved
# (a move of sharp acceleration pulses swings a soft object little: the optimal move on the paper's
# object swings its tip 0.2 times its peak base acceleration, a stream that reaches no one 0.001)


MODE1_RATIO = 5.0  # the monitor's default mode1_ratio (config/monitor.yaml): mode 1 read apart from higher modes


def window_bounds(
    end_ns: int, natural_frequency: float, window_s: float = 0.0, window_periods: float = 3.0
) -> tuple[int, int]:
    """``(from, to)`` in ns: ``window_s`` after ``end_ns``, or ``window_periods`` periods of k when 0."""
    length = float(window_s)
    if not length > 0:
        k = positive("the window's natural_frequency", natural_frequency, "rad/s")
        length = float(window_periods) * 2 * math.pi / k
    return int(end_ns), int(end_ns) + round(length * NS)


def select(t_ns, values, t_from: int, t_to: int):
    """The samples with ``t_from <= t <= t_to``."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    sel = (t_ns >= t_from) & (t_ns <= t_to)
    return t_ns[sel], np.asarray(values, dtype=float)[sel]


@dataclass(frozen=True)
class WindowResult:
    metrics: ResidualMetrics | None
    problem: str | None  # why there are no metrics (data missing, no motion, a failed evaluation)
    samples: int
    expected: float  # samples the window should hold
    motion: float = math.nan  # m/s^2, the tip's half peak-to-peak swing during the move (if checked)


def motion_problem(t_ns, filtered, start_ns: int, end_ns: int, expected_peak: float) -> tuple[str | None, float]:
    """``(problem, measured)``: a problem when the planned base acceleration along the sensor's axis
    (``expected_peak``, m/s^2) is well above the noise and the tip hardly moved during the move."""
    if not (math.isfinite(expected_peak) and expected_peak >= MOTION_MIN_EXPECTED):
        return None, math.nan
    _, y = select(t_ns, filtered, start_ns, end_ns)
    if y.size < MIN_SAMPLES:
        return None, math.nan  # the window's own sample count says what is missing
    lo, hi = np.percentile(y, [1.0, 99.0])
    measured = 0.5 * float(hi - lo)
    if measured < MOTION_MIN_RATIO * expected_peak:
        return (
            f"no motion: the tip swung {measured:.3g} m/s^2 during the move against a planned "
            f"{expected_peak:.3g} m/s^2 along the sensor's axis (is the stream reaching the robot?)"
        ), measured
    return None, measured


def stamp_gaps(t_ns, fs_hz: float) -> int:
    """Samples missing from a regularly sampled series, from its stamps: a step of more than 1.5
    sample periods misses ``round(step * fs) - 1`` samples."""
    t = np.asarray(t_ns, dtype=np.int64)
    if t.size < 2 or not (math.isfinite(fs_hz) and fs_hz > 0):
        return 0
    steps = np.diff(t) * 1e-9 * fs_hz
    big = steps[steps > 1.5]
    return int(np.sum(np.round(big) - 1))  # 0 when none is


def evaluate(
    t_ns,
    filtered,
    t_from: int,
    t_to: int,
    fs_hz: float,
    natural_frequency: float,
    min_r2: float = 0.8,
    mode1_ratio: float = 0.0,
) -> WindowResult:
    """Residual metrics of the window ``[t_from, t_to]`` of (filtered) tip acceleration samples;
    ``mode1_ratio`` > 0: of mode 1 alone, the window filtered again (zero-phase) at that many times
    ``natural_frequency`` (as Hz), higher modes reported apart (``signal.residual_metrics``)."""
    t, y = select(t_ns, filtered, t_from, t_to)
    expected = (t_to - t_from) * 1e-9 * (fs_hz if math.isfinite(fs_hz) else 0.0)
    if t.size == 0:
        return WindowResult(
            None, "no accelerometer samples in the evaluation window (accelerometer silent or stale)", 0, expected
        )
    if t.size < MIN_SAMPLES or t.size < MIN_COVERAGE * expected:
        return WindowResult(
            None,
            f"data missing: {t.size} of about {expected:.0f} samples in the evaluation window",
            int(t.size),
            expected,
        )
    missing = stamp_gaps(t, fs_hz)
    if missing:  # a filter run across a gap, and a fit with holes: no result to trust
        return WindowResult(
            None,
            f"data missing: {missing} samples lost inside the evaluation window (gaps in their stamps)",
            int(t.size),
            expected,
        )
    try:
        metrics = residual_metrics(
            t * 1e-9,
            y,
            natural_frequency,
            min_r2=min_r2,
            mode1_cutoff_hz=mode1_ratio * natural_frequency / (2 * math.pi) or None,
        )
    except ValueError as exc:
        return WindowResult(None, f"evaluation failed: {exc}", int(t.size), expected)
    return WindowResult(metrics, None, int(t.size), expected)


def expected_motion(peak_acceleration: float, direction, sensor_direction) -> float:
    """The planned peak base acceleration seen along the sensor's axis (m/s^2); NaN if unknown."""
    d = np.asarray(direction, dtype=float)
    s = np.asarray(sensor_direction, dtype=float)
    if d.shape != (3,) or s.shape != (3,) or not (np.all(np.isfinite(d)) and np.all(np.isfinite(s))):
        return math.nan
    ns = float(np.linalg.norm(s))
    nd = float(np.linalg.norm(d))
    if ns == 0 or nd == 0:
        return math.nan
    return abs(float(peak_acceleration)) * abs(float(d @ s)) / (nd * ns)
