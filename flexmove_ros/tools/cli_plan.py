"""``flexmove plan``: a move planned offline with any profile of ``core.moves``, its residual checked
against an independent integration, as text, CSV or the paper-style plot."""

from __future__ import annotations

import math
import sys

import numpy as np

from ..core import checks
from ..core.units import AXES
from .cli_args import finite, in_range, periods_arg, positive, read_params_or_exit


def add_plan_parser(sub) -> None:
    from ..core.moves import PROFILES

    p = sub.add_parser(
        "plan",
        help="plan one move offline and print its figures",
        description="Plan one move offline, with any of the planner's profiles (the paper's "
        "sine by default): duration, peaks, actuator peaks through the Orthoglide "
        "inverse kinematics, residual oscillation.",
    )
    p.add_argument("--profile", choices=list(PROFILES), default="sine", help="motion profile (default sine)")
    p.add_argument("--distance", type=in_range(1e-6, 10.0, "m"), required=True, help="travel L (m)")
    p.add_argument(
        "--frequency",
        type=in_range(*checks.NATURAL_FREQUENCY, "rad/s"),
        required=True,
        help="natural frequency k of the object (rad/s)",
    )
    p.add_argument(
        "--periods",
        type=periods_arg,
        default=0.0,
        help="n; 0 (default) picks the smallest integer n >= 2 within every limit",
    )
    p.add_argument("--axis", choices=sorted(AXES), default="x", help="direction of the move (default x)")
    p.add_argument(
        "--start",
        type=finite,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="start point (m); default: centred on the isotropic point",
    )
    p.add_argument(
        "--true-frequency",
        type=in_range(*checks.NATURAL_FREQUENCY, "rad/s"),
        help="the object's actual frequency (rad/s) for the relative motion; default k",
    )
    p.add_argument(
        "--damping",
        type=in_range(*checks.DAMPING_RATIO, ""),
        default=0.0,
        help="damping ratio of the object: the shapers and auto design for it, the residual includes it",
    )
    p.add_argument(
        "--uncertainty",
        type=in_range(0.0, 0.9, ""),
        default=0.05,
        help="auto: the true k lies in k (1 +- this), default 0.05",
    )
    p.add_argument(
        "--tolerance",
        type=in_range(1e-6, 1e4, "mm"),
        default=1.0,
        help="auto: largest residual over that band (mm), default 1",
    )
    _add_limit_and_beam_args(p)
    p.add_argument("--params-file", help="a ROS 2 parameter file overriding config/orthoglide.yaml")
    p.add_argument("--csv", metavar="FILE", help="write the sampled move as CSV")
    p.add_argument("--plot", metavar="FILE", help="write the paper's Fig. 1 and Fig. 2 curves as PNG")
    p.set_defaults(func=cmd_plan)


def _add_limit_and_beam_args(p) -> None:
    """``flexmove plan``'s limits, robust band and beam options."""
    p.add_argument("--max-velocity", type=positive, help="platform limit (m/s)")
    p.add_argument("--max-acceleration", type=positive, help="platform limit (m/s^2)")
    p.add_argument("--max-jerk", type=positive, help="platform limit (m/s^3)")
    p.add_argument("--actuator-max-velocity", type=positive, help="per-actuator limit (m/s)")
    p.add_argument("--actuator-max-acceleration", type=positive, help="per-actuator limit (m/s^2)")
    p.add_argument(
        "--max-duration",
        type=in_range(0.01, 130.0, "s"),
        default=60.0,
        help="longest move planned (s, default 60, as the planner's max_duration): a request whose move "
        "would be longer is refused before any work (exit 2)",
    )
    p.add_argument(
        "--rate-hz", type=in_range(10.0, 20000.0, "Hz"), default=1500.0, help="sampling rate (Hz), default 1500"
    )
    p.add_argument(
        "--beam-modes",
        type=int,
        choices=range(7),
        default=0,
        metavar="N",
        help="plan for, and report on, the first N modes of the paper's steel beam with --tip-mass (mode 1's "
        "participation, the modes below --bound-below-hz bounded, the first three at large deflection); "
        "0 (default): one linear mode of participation 1",
    )
    p.add_argument(
        "--tip-mass", type=in_range(0.0, 10.0, "kg"), default=0.09, help="the beam's tip mass (kg), default 0.09"
    )
    p.add_argument(
        "--bound-below-hz",
        type=in_range(0.0, 1e4, "Hz"),
        default=40.0,
        help="higher modes below this are bounded (Hz, default 40: twice the monitor's cut-off)",
    )
    p.add_argument("--linear", action="store_true", help="with --beam-modes: no large-deflection correction")


def _setup(args):
    """``(robot, limits, start, goal, beam, settings)`` of ``flexmove plan``'s arguments."""
    from ..core.moves import MoveSettings
    from ..core.planning import Limits
    from ..io.config import default_params, limits_from_params, robot_from_params

    params = default_params("planner")
    if args.params_file:
        params.update(read_params_or_exit(args.params_file, "planner", "plan"))
    robot = robot_from_params(params)
    limits = limits_from_params(params)
    overrides = {name: getattr(args, name) for name in Limits.__dataclass_fields__ if getattr(args, name) is not None}
    limits = Limits(**{**limits.__dict__, **overrides})
    direction = np.zeros(3)
    direction[AXES[args.axis]] = 1.0
    start = np.array(args.start) if args.start else -0.5 * args.distance * direction + 0.0
    goal = start + args.distance * direction
    beam = flex = None
    if args.beam_modes:
        from ..core.beam import CantileverBeam
        from ..core.optimal import beam_flexibility

        beam = CantileverBeam(tip_mass=args.tip_mass)
        flex = beam_flexibility(
            beam,
            args.beam_modes,
            not args.linear,
            2 * math.pi * args.bound_below_hz,
            args.frequency,
            damping_ratio=args.damping,
        )
    settings = MoveSettings(
        natural_frequency=args.frequency,
        periods=args.periods,
        damping_ratio=args.damping,
        frequency_uncertainty=args.uncertainty,
        residual_tolerance=args.tolerance * 1e-3,
        rate_hz=args.rate_hz,
        max_duration=args.max_duration,
        flexibility=flex,
    )
    return robot, limits, start, goal, beam, settings


def cmd_plan(args) -> int:
    from ..core.moves import plan_move
    from ..core.planning import PlanningError, TooMuchWork

    robot, limits, start, goal, beam, settings = _setup(args)
    try:
        move = plan_move(robot, limits, start, goal, args.profile, settings=settings)
    except PlanningError as exc:
        print(f"flexmove plan: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, TooMuchWork) else 1
    true_k = args.true_frequency or args.frequency
    if args.profile == "sine" and args.damping == 0:  # the paper's profile, in closed form
        code = _print_sine(args, move.trajectory, (start, goal), limits, true_k)
    else:
        code = _print_other_move(args, move, (start, goal), limits, true_k)
    if beam is not None:
        _print_beam(move.trajectory, (goal - start) / np.linalg.norm(goal - start), beam, args)
    return code


def _print_sine(args, traj, line, limits, true_k) -> int:
    """The paper's move: its figures, the actuators, the residual in closed form; CSV and plot if asked."""
    prof, (start, goal) = traj.profile, line
    chosen = "given" if args.periods else "smallest integer n >= 2 within the limits"
    print(
        f"profile            sine, n = {prof.periods:g} ({chosen})"
        + ("" if prof.is_period_tied else "  [non-integer n: residual oscillation expected]")
    )
    print(
        f"move               {_vec(start)} -> {_vec(goal)} m, L = {prof.distance:g} m, "
        f"k = {prof.natural_frequency:g} rad/s"
    )
    print(f"duration           {prof.duration:.6f} s ({traj.t.size} samples at {args.rate_hz:g} Hz)")
    print(f"peak velocity      {prof.peak_velocity:.6g} m/s      (limit {limits.max_velocity:g})")
    print(f"peak acceleration  {prof.peak_acceleration:.6g} m/s^2    (limit {limits.max_acceleration:g})")
    print(f"peak jerk          {prof.peak_jerk:.6g} m/s^3    (limit {limits.max_jerk:g})")
    vpeak, apeak = traj.actuator_peaks()
    for i, name in enumerate("xyz"):
        print(
            f"actuator {name}         travel {traj.joint_position[0, i]:.4f} -> {traj.joint_position[-1, i]:.4f} m, "
            f"peak |v| {vpeak[i]:.4g} m/s, peak |a| {apeak[i]:.4g} m/s^2"
        )
    print(
        f"residual at k_true {prof.residual(true_k, args.damping) * 1e3:.4g} mm (k_true = {true_k:g} rad/s, "
        f"damping {args.damping:g}, one linear mode of participation 1)"
    )
    _write_sine_files(args, traj, true_k)
    return 0


def _write_sine_files(args, traj, true_k) -> None:
    from ..core.profiles import relative_motion

    prof = traj.profile
    if args.csv:
        from ..io.tables import write_columns_csv

        s, v, u = prof.sample(traj.t)
        x_r, v_r, a_r = relative_motion(prof, traj.t, true_k)
        write_columns_csv(args.csv, _columns(traj, {"s": s, "v": v, "u": u, "x_r": x_r, "v_r": v_r, "a_r": a_r}))
        print(f"wrote {args.csv}")
    if args.plot:
        from .plots import plot_profile

        # two natural periods after the move show what is left of the oscillation
        t = np.arange(0.0, prof.duration + 2 * 2 * math.pi / true_k, 1.0 / args.rate_hz)
        plot_profile(
            args.plot,
            t,
            prof.sample(t),
            relative_motion(prof, t, true_k),
            title=f"L = {prof.distance:g} m, k = {prof.natural_frequency:g} rad/s, n = {prof.periods:g}",
        )
        print(f"wrote {args.plot}")


def _print_beam(traj, line, beam, args) -> None:
    """The beam's block: each mode's residual, linear and at large deflection, the swing and the root stress."""
    from ..core.beam_residuals import beam_residuals

    true_k = args.true_frequency or args.frequency
    r = beam_residuals(
        traj.acceleration @ line,
        traj.t,
        beam,
        args.beam_modes,
        args.damping,
        natural_frequency=true_k,
        large_deflection=not args.linear,
    )
    print(
        f"beam               the paper's steel beam, tip mass {args.tip_mass:g} kg, {args.beam_modes} modes "
        f"(mode 1 at k_true = {true_k:g} rad/s)"
    )
    for i, (w, g, x, a) in enumerate(zip(r.frequencies, r.participations, r.residuals, r.accelerations)):
        print(
            f"  mode {i + 1}           {w:.5g} rad/s ({w / (2 * math.pi):.4g} Hz), participation {g:+.4f}: residual "
            f"{x * 1e3:.4g} mm, {a:.4g} m/s^2"
        )
    for i, (x, a) in enumerate(zip(r.large_residuals, r.large_accelerations)):
        print(f"  mode {i + 1}, large deflection  residual {x * 1e3:.4g} mm, {a:.4g} m/s^2")
    print(
        f"  peak tip swing   {r.peak_deflection * 1e3:.4g} mm from the platform ({r.peak_deflection / beam.length:.0%} "
        f"of the beam's length)"
    )
    print(f"  peak root stress {r.peak_root_stress / 1e6:.4g} MPa")


def _print_other_move(args, move, line, limits, true_k) -> int:
    """``flexmove plan`` for a profile other than the paper's: its figures from the sampled move."""
    start, goal = line
    from ..core.residual import residual_vibration

    traj = move.trajectory
    line = (goal - start) / np.linalg.norm(goal - start)
    v, a = traj.velocity @ line, traj.acceleration @ line
    extra = "".join(
        f", {key} {move.info[key]}"
        for key in ("worst_residual_mm", "band", "tolerance_mm", "higher_residual_m_s2", "higher_across_band_m_s2")
        if key in move.info
    )
    print(
        f"profile            {move.info['profile']}"
        + (f", n = {move.info['periods']}" if move.info["periods"] else "")
        + extra
    )
    print(
        f"move               {_vec(start)} -> {_vec(goal)} m, L = {traj.profile.distance:g} m, "
        f"k = {args.frequency:g} rad/s"
    )
    print(f"duration           {traj.t[-1] - traj.t[0]:.6f} s ({traj.t.size} samples at {args.rate_hz:g} Hz)")
    _print_peaks(traj, v, a, limits, args.rate_hz)
    left = residual_vibration(a, traj.t, true_k, args.damping)
    print(
        f"residual at k_true {left * 1e3:.4g} mm (k_true = {true_k:g} rad/s, damping {args.damping:g}, one linear mode "
        "of participation 1)"
    )
    if args.csv:
        from ..io.tables import write_columns_csv

        write_columns_csv(args.csv, _columns(traj, {"s": (traj.position - start) @ line, "v": v, "u": a}))
        print(f"wrote {args.csv}")
    if args.plot:
        _plot_other_move(args, traj, move.info["profile"], true_k)
    return 0


def _print_peaks(traj, v, a, limits, rate_hz: float) -> None:
    """The move's peak velocity, acceleration and jerk along its line against the limits, and each
    actuator's travel and peaks."""
    jerk = np.diff(a) * rate_hz
    print(f"peak velocity      {np.max(np.abs(v)):.6g} m/s      (limit {limits.max_velocity:g})")
    print(f"peak acceleration  {np.max(np.abs(a)):.6g} m/s^2    (limit {limits.max_acceleration:g})")
    print(
        f"peak jerk          {np.max(np.abs(jerk), initial=0.0):.6g} m/s^3    (limit {limits.max_jerk:g}, "
        "between samples)"
    )
    vpeak, apeak = traj.actuator_peaks()
    for i, name in enumerate("xyz"):
        print(
            f"actuator {name}         travel {traj.joint_position[0, i]:.4f} -> {traj.joint_position[-1, i]:.4f} m, "
            f"peak |v| {vpeak[i]:.4g} m/s, peak |a| {apeak[i]:.4g} m/s^2"
        )


def _plot_other_move(args, traj, profile: str, true_k: float) -> None:
    """The paper's figures for the sampled move, its relative motion by the exact discrete plant (the
    sine's has a closed form), two natural periods after the move."""
    from ..core.plant import SingleModePlant
    from .plots import plot_profile

    t = np.arange(0.0, traj.profile.duration + 2 * 2 * math.pi / true_k, 1.0 / args.rate_hz)
    s_, v_, u_ = traj.profile.sample(t)
    states, tip = SingleModePlant(true_k, args.damping).simulate(u_, 1.0 / args.rate_hz)
    title = f"L = {traj.profile.distance:g} m, k = {args.frequency:g} rad/s, {profile}"
    plot_profile(args.plot, t, (s_, v_, u_), (states[:, 0], states[:, 1], tip - u_), title=title)
    print(f"wrote {args.plot}")


def _columns(traj, along: dict) -> dict:
    """The CSV of a sampled move: t, the columns ``along`` the line, platform and actuator positions,
    actuator velocities and accelerations."""
    columns = {"t": traj.t, **along}
    for i, name in enumerate("xyz"):
        columns[f"p_{name}"] = traj.position[:, i]
    for i, name in enumerate("xyz"):
        columns[f"rho_{name}"] = traj.joint_position[:, i]
        columns[f"rho_dot_{name}"] = traj.joint_velocity[:, i]
        columns[f"rho_ddot_{name}"] = traj.joint_acceleration[:, i]
    return columns


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"
