"""The planner node's parameters, in one table: name, type, description, range, read-only.

Declared by ``params.declare_table`` with the defaults of ``config/planner.yaml`` (and the robot and
limits of ``config/orthoglide.yaml``); the README's planner table lists the same.
"""

import functools
import math

import numpy as np

from ...core import checks
from ...core.beam import CantileverBeam
from ...core.moves import PROFILES, MoveSettings
from ...core.units import fmt_point
from ...io.config import LIMIT_KEYS, LOOKAHEAD_KEYS, default_params, robot_from_params
from .. import params
from ..params import Spec

RO = {"read_only": True}

TABLE = (
    Spec("frame_id", str, "frame of plan_move's start, goal and of the returned path"),
    Spec("profile", str, "motion profile: " + " | ".join(PROFILES)),
    Spec(
        "natural_frequency", float, "first natural frequency k of the carried object (rad/s)", *checks.NATURAL_FREQUENCY
    ),
    Spec(
        "periods",
        float,
        "n of the sine profile: 0 = smallest integer n >= 2 within the limits, else n >= 2",
        0.0,
        checks.PERIODS[1],
    ),
    Spec(
        "damping_ratio",
        float,
        "damping ratio of the object: the sine (integer n) is corrected for it, the "
        "shapers, optimal and auto design for it; 0 = the paper's profile",
        *checks.DAMPING_RATIO,
    ),
    Spec(
        "frequency_uncertainty",
        float,
        "auto: the true k may lie anywhere in k (1 +- this)",
        *checks.FREQUENCY_UNCERTAINTY,
    ),
    Spec("residual_tolerance_mm", float, "auto: largest residual accepted over that band (mm)", 1e-6, 1e4),
    Spec("rate_hz", float, "control rate of the setpoint stream (Hz)", 10.0, 4000.0),
    Spec("auto_execute", bool, "start streaming as soon as a plan succeeds"),
    Spec(
        "max_skip",
        int,
        "setpoints a tick may skip to catch up after a stall (a step is at most 1 + max_skip ticks)",
        0,
        100,
    ),
    Spec(
        "lookahead_points",
        int,
        "setpoints of the move after its own that each stream message carries, one per tick: a drive "
        "follows them while the stream is late, so a stall shorter than the look-ahead changes nothing",
        0,
        375,
    ),
    Spec(
        "lookahead_tail_points",
        int,
        "setpoints after those that each stream message also carries, lookahead_tail_step ticks apart "
        "(a drive follows the quintic between them): they reach far for a few points",
        0,
        100,
    ),
    Spec("lookahead_tail_step", int, "ticks between the look-ahead's tail points", 1, 375),
    Spec(
        "max_duration",
        float,
        "longest move planned (s); a longer one is refused with the reason, before any "
        "planning when the limits alone make it longer",
        0.01,
        130.0,
    ),
    Spec(
        "max_stall",
        float,
        "a move whose stream falls more than this behind (s) ends, holding its last setpoint",
        0.0,
        10.0,
    ),
    Spec(
        "start_tolerance", float, "largest distance of a move's first setpoint from the measured position (m)", 0.0, 1.0
    ),
    Spec("min_distance", float, "a goal closer than this to the start (m) is refused: nothing to move", 0.0, 1.0),
    Spec(
        "joint_states_timeout", float, "joint_states older than this (s) do not tell where the robot is", 0.001, 3600.0
    ),
    Spec("start_delay", float, "time from a plan to its first setpoint (s)", 0.005, 10.0),
    Spec(
        "path_rate_hz",
        float,
        "plan_move's path: setpoints sampled at this rate (Hz), and the last; >= rate_hz: every setpoint",
        0.1,
        4000.0,
    ),
    Spec(
        "auto_tune",
        bool,
        "move natural_frequency and damping_ratio towards what the monitor identifies after each move",
    ),
    Spec("tune.min_fit_quality", float, "auto_tune: smallest R^2 of the monitor's fit to act on", 0.0, 1.0),
    Spec("tune.min_amplitude_mm", float, "auto_tune: smallest residual (mm) worth identifying from", 0.0, 1e4),
    Spec("tune.max_step", float, "auto_tune: largest relative change per move", 1e-4, 1.0),
    Spec("joint_names", list, "names of the three actuators, x, y, z", **RO),
    Spec("home", "floats", "platform position (m) of the robot at start-up, used only with start_at_home", **RO),
    Spec(
        "start_unchecked",
        bool,
        "without fresh joint_states, take request.start on the caller's word even where "
        "it disagrees with where the last move left the robot, or nothing tells (unsafe: a wrong start is a jump)",
    ),
    Spec(
        "start_at_home",
        bool,
        "the robot is at home when the planner starts: until its first joint_states or "
        "move, a plan without request.start starts there",
        **RO,
    ),
    Spec("realtime_priority", int, "SCHED_FIFO priority of the stream, 0 = off", 0, 99, **RO),
    Spec(
        "beam.modes",
        int,
        "optimal: plan for the beam's first N modes (mode 1's tip participation, the modes below "
        "beam.bound_below_hz bounded over +-10 %, corrected for large deflection); 0 = one linear mode of "
        "participation 1",
        0,
        6,
    ),
    Spec(
        "beam.large_deflection",
        bool,
        "optimal with beam.modes: correct for, and verify on, the first three modes at large deflection",
    ),
    Spec(
        "beam.bound_below_hz",
        float,
        "optimal with beam.modes: the higher modes below this are bounded (Hz); twice the monitor's filter cut-off",
        0.0,
        1e4,
    ),
    *params.beam_specs("beam."),
    Spec("beam.tip_mass", float, "the beam's tip mass (kg)", 0.0, 1e3),
    Spec(
        "beam.max_deflection_mm",
        float,
        "optimal with large deflection: a move swinging the tip further from the platform is refused (mm)",
        0.0,
        1e4,
    ),
    Spec(
        "beam.max_stress_mpa",
        float,
        "optimal with large deflection: a move bending the beam's root harder is refused (MPa)",
        0.0,
        1e5,
    ),
    Spec("diagnostics_period", float, "period of /diagnostics (s)", 0.05, 60.0, **RO),
)

BEAM = (
    "beam.length",
    "beam.width",
    "beam.thickness",
    "beam.youngs_modulus",
    "beam.density",
    "beam.tip_mass",
    "beam.tip_inertia",
)
# what refusal() reads
CHECKED = ("profile", "periods", "natural_frequency", "rate_hz") + LIMIT_KEYS + BEAM + LOOKAHEAD_KEYS


def refusal(new: dict) -> str | None:
    """Why the planner's merged parameter values ``new`` are refused, or None (the checks the
    descriptors' ranges cannot express; the robot's geometry is checked by the node)."""
    if new["profile"] not in PROFILES:
        return f"profile must be one of {', '.join(PROFILES)}, got {new['profile']!r}"
    for name in ("natural_frequency", "rate_hz") + LIMIT_KEYS:
        if why := checks.why_not(checks.positive, name, new[name]):
            return why
    if why := checks.why_not(checks.periods, new["periods"]):
        return why
    if new["lookahead_tail_points"] > 0 and new["lookahead_points"] < 1:
        return "lookahead_tail_points need lookahead_points >= 1: a drive interpolates the tail at their spacing"
    try:
        _beam(*params.beam_values(new, "beam.", new["beam.tip_mass"]))
    except (ValueError, TypeError) as exc:
        return f"beam refused: {exc}"
    return None


@functools.lru_cache(maxsize=8)
def _beam(length, width, thickness, youngs_modulus, density, tip_mass, tip_inertia) -> CantileverBeam:
    return CantileverBeam(
        length=length,
        width=width,
        thickness=thickness,
        youngs_modulus=youngs_modulus,
        density=density,
        tip_mass=tip_mass,
        tip_inertia=tip_inertia,
    )


@functools.lru_cache(maxsize=8)
def _flexibility(beam_values: tuple, modes: int, large: bool, bound_below_hz: float, k: float, zeta: float):
    from ...core.optimal import beam_flexibility

    return beam_flexibility(_beam(*beam_values), modes, large, 2 * math.pi * bound_below_hz, k, damping_ratio=zeta)


def declare(node) -> None:
    """Declare every planner parameter on ``node``: the table, the robot and the limits."""
    from .ringing import TABLE as RINGING

    d = default_params("planner", ("orthoglide.yaml", "planner.yaml"))
    params.declare_table(node, d, TABLE + RINGING)
    params.declare_robot(node, d, read_only=False)
    for name in LIMIT_KEYS:
        params.declare(node, name, float(d[name]), "limit (m/s, m/s^2, m/s^3)", lo=1e-9, hi=1e6)


def joints_and_home(joint_names, home) -> tuple[list, np.ndarray]:
    """The read-only ``joint_names`` and ``home``, checked; ValueError says what is wrong."""
    names = list(joint_names)
    if len(names) != 3:
        raise ValueError(f"joint_names must name 3 actuators, got {names}")
    point = np.array(home, dtype=float)
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise ValueError(f"home must be a finite position x, y, z (m), got {point.tolist()}")
    return names, point


def robot_at(new: dict, where) -> tuple:
    """(the robot of the merged values ``new``, None), or (None, why it is refused): a geometry must
    hold the robot where it is now."""
    try:
        robot = robot_from_params(new)
    except (ValueError, TypeError, KeyError) as exc:
        return None, f"robot geometry refused: {exc}"
    violation = robot.check(where)
    if violation is not None:
        return None, (
            f"robot geometry refused: the current position {fmt_point(where)} m would not be allowed ({violation})"
        )
    return robot, None


def move_settings(value, initial_state=None, object_axis=None) -> MoveSettings:
    """The settings a move is planned with, from the parameters (``value(name)``), in SI units."""
    flex = None
    if value("beam.modes") > 0:
        flex = _flexibility(
            params.beam_values({n: value(n) for n in BEAM}, "beam.", value("beam.tip_mass")),
            int(value("beam.modes")),
            bool(value("beam.large_deflection")),
            float(value("beam.bound_below_hz")),
            float(value("natural_frequency")),
            zeta=float(value("damping_ratio")),
        )
    deflection, stress = value("beam.max_deflection_mm"), value("beam.max_stress_mpa")
    return MoveSettings(
        natural_frequency=value("natural_frequency"),
        periods=value("periods"),
        damping_ratio=value("damping_ratio"),
        frequency_uncertainty=value("frequency_uncertainty"),
        residual_tolerance=value("residual_tolerance_mm") * 1e-3,
        rate_hz=value("rate_hz"),
        max_duration=value("max_duration"),
        initial_state=initial_state,
        object_axis=None if object_axis is None else tuple(float(a) for a in object_axis),
        flexibility=flex,
        max_deflection=deflection * 1e-3 if deflection > 0 else math.inf,
        max_stress=stress * 1e6 if stress > 0 else math.inf,
    )
