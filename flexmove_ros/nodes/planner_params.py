"""The planner node's parameters, in one table: name, type, description, range, read-only.

Declared by ``params.declare_table`` with the defaults of ``config/planner.yaml`` (and the robot and
limits of ``config/orthoglide.yaml``); the README's planner table lists the same.
"""

from ..core.moves import PROFILES
from .params import Spec

RO = {"read_only": True}

TABLE = (
    Spec("frame_id", str, "frame of plan_move's start, goal and of the returned path"),
    Spec("profile", str, "motion profile: " + " | ".join(PROFILES)),
    Spec("natural_frequency", float, "first natural frequency k of the carried object (rad/s)", 0.05, 1e4),
    Spec("periods", float, "n of the sine profile: 0 = smallest integer n >= 2 within the limits, else n >= 2",
         0.0, 1000.0),
    Spec("damping_ratio", float, "damping ratio of the object: the sine (integer n) is corrected for it, the "
         "shapers, optimal and auto design for it; 0 = the paper's profile", 0.0, 0.99),
    Spec("frequency_uncertainty", float, "auto: the true k may lie anywhere in k (1 +- this)", 0.0, 0.9),
    Spec("residual_tolerance_mm", float, "auto: largest residual accepted over that band (mm)", 1e-6, 1e4),
    Spec("rate_hz", float, "control rate of the setpoint stream (Hz)", 10.0, 4000.0),
    Spec("auto_execute", bool, "start streaming as soon as a plan succeeds"),
    Spec("max_skip", int, "setpoints a tick may skip to catch up after a stall (a step is at most 1 + max_skip "
         "ticks)", 0, 100),
    Spec("max_duration", float, "longest move planned (s); a longer one is refused with the reason", 0.01, 130.0),
    Spec("max_stall", float, "a move whose stream falls more than this behind (s) ends, holding its last setpoint",
         0.0, 10.0),
    Spec("start_tolerance", float, "largest distance of a move's first setpoint from the measured position (m)",
         0.0, 1.0),
    Spec("min_distance", float, "a goal closer than this to the start (m) is refused: nothing to move", 0.0, 1.0),
    Spec("joint_states_timeout", float, "joint_states older than this (s) do not tell where the robot is",
         0.001, 3600.0),
    Spec("start_delay", float, "time from a plan to its first setpoint (s)", 0.005, 10.0),
    Spec("path_rate_hz", float, "plan_move's path: setpoints sampled at this rate (Hz), and the last; >= rate_hz: "
         "every setpoint", 0.1, 4000.0),
    Spec("auto_tune", bool, "move natural_frequency and damping_ratio towards what the monitor identifies after "
         "each move"),
    Spec("tune.min_fit_quality", float, "auto_tune: smallest R^2 of the monitor's fit to act on", 0.0, 1.0),
    Spec("tune.min_amplitude_mm", float, "auto_tune: smallest residual (mm) worth identifying from", 0.0, 1e4),
    Spec("tune.max_step", float, "auto_tune: largest relative change per move", 1e-4, 1.0),
    Spec("joint_names", list, "names of the three actuators, x, y, z", **RO),
    Spec("home", "floats", "platform position (m) of the robot at start-up, used only with start_at_home", **RO),
    Spec("start_at_home", bool, "the robot is at home when the planner starts: until its first joint_states or "
         "move, a plan without request.start starts there", **RO),
    Spec("realtime_priority", int, "SCHED_FIFO priority of the stream, 0 = off", 0, 99, **RO),
    Spec("diagnostics_period", float, "period of /diagnostics (s)", 0.05, 60.0, **RO),
)
