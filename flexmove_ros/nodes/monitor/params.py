"""The monitor's parameter table (its defaults come from ``config/monitor.yaml``)."""

from __future__ import annotations

from ...core import checks
from ..params import Spec

MAX_WINDOW_S = 60.0  # the longest evaluation window: it and a move of up to 60 s fit in what is kept

TABLE = (
    Spec("axis", str, "component of the Imu's linear_acceleration to use: x | y | z"),
    Spec("filter.order", int, "Butterworth order", 1, 16),
    Spec("filter.cutoff_hz", float, "Butterworth cut-off (Hz)", 0.01, 1e5),
    Spec(
        "natural_frequency",
        float,
        "k (rad/s) for a move whose planned_move record is unknown (else the move's own k is used), and "
        "when identification fails",
        *checks.NATURAL_FREQUENCY,
    ),
    Spec(
        "sensor_direction",
        "floats",
        "direction in the robot frame along which the sensor's axis measures (for the motion check)",
    ),
    Spec(
        "window_s",
        float,
        "evaluation window after each move (s); 0 = window_periods natural periods",
        0.0,
        MAX_WINDOW_S,
    ),
    Spec("window_periods", float, "window length in natural periods when window_s is 0", 1.0, 1000.0),
    Spec("threshold_mm", float, "amplitude above which a move is WARN (mm)", 0.0, 1e4),
    Spec("min_fit_quality", float, "R^2 below which identification gives NaN", 0.0, 1.0),
    Spec(
        "mode1_ratio",
        float,
        "the window filtered again, zero-phase, at this many times the move's k (as Hz): the residual is mode "
        "1's alone, higher modes reported apart; 0 = every mode through the filter",
        0.0,
        100.0,
    ),
    Spec(
        "stale_after_s",
        float,
        "wait this long past a window's end for its samples before reporting missing data (s)",
        0.01,
        600.0,
    ),
)
# what the node's refusal reads
CHECKED = (
    "axis",
    "filter.order",
    "filter.cutoff_hz",
    "natural_frequency",
    "sensor_direction",
    "window_s",
    "window_periods",
)
