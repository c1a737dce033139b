"""The ``flexmove`` command: offline planning, and the tools around the ROS nodes."""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from ..core import checks
from ..core.units import AXES
from .cli_args import OneLineParser, finite, in_range, positive
from .cli_plan import add_plan_parser


# ---------------------------------------------------------------------------------------- send-fa101
def add_send_parser(sub) -> None:
    p = sub.add_parser(
        "send-fa101",
        help="send FA101 samples over UDP (a CSV file or a generated signal)",
        description="Stream samples in the accelerometer node's UDP datagram format, paced in "
        "real time, to test the chain without hardware.",
    )
    p.add_argument("--host", default="127.0.0.1", help="destination address (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=5601, choices=range(1, 65536), metavar="PORT")
    p.add_argument("--csv", metavar="FILE", help="time [s] + volts or m/s^2 columns; default: a generated signal")
    p.add_argument("--rate-hz", type=positive, default=1500.0, help="sample rate of the generated signal (Hz)")
    p.add_argument("--seconds", type=positive, default=10.0, help="length of the generated signal (s)")
    p.add_argument("--amplitude-v", type=finite, default=0.2, help="generated sine amplitude (V)")
    p.add_argument("--frequency-hz", type=positive, default=0.92, help="generated sine frequency (Hz)")
    p.add_argument("--noise-v", type=finite, default=0.002, help="generated white noise std (V)")
    p.add_argument("--offset-v", type=finite, default=0.0, help="sensor offset (V), also for m/s^2 CSV files")
    p.add_argument("--sensitivity-v-per-g", type=finite, default=1.0, help="for CSV files in m/s^2")
    p.add_argument("--samples-per-datagram", type=int, default=15, choices=range(1, 1025), metavar="1..1024")
    p.set_defaults(func=cmd_send_fa101)


def cmd_send_fa101(args) -> int:
    import socket
    import time

    from ..core.sensor import SensorModel
    from ..io import fa101

    if args.csv:
        t, values, unit = fa101.read_csv(args.csv)
        if unit != "V":
            values = SensorModel(args.sensitivity_v_per_g, args.offset_v).to_volts(values)
        period = np.diff(t)
        if np.ptp(period) > 1e-6 * np.mean(period):
            print("flexmove send-fa101: error: the CSV file's samples are not evenly spaced", file=sys.stderr)
            return 1
        period_ns, volts = round(float(np.mean(period)) * 1e9), values
    else:
        period_ns = round(1e9 / args.rate_hz)
        t = np.arange(round(args.seconds * args.rate_hz)) * period_ns * 1e-9
        rng = np.random.default_rng(0)
        volts = (
            args.offset_v
            + args.amplitude_v * np.sin(2 * math.pi * args.frequency_hz * t)
            + rng.normal(0.0, abs(args.noise_v), t.size)
        )
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.time_ns() + 50_000_000
    n = fa101.send_stream(sock, (args.host, args.port), t0, period_ns, volts, per_datagram=args.samples_per_datagram)
    print(
        f"sent {len(volts)} samples in {n} datagrams to {args.host}:{args.port} "
        f"({1e9 / period_ns:g} Hz, {args.samples_per_datagram} per datagram)"
    )
    return 0


# ---------------------------------------------------------------------------------------- demo
def add_demo_parser(sub) -> None:
    p = sub.add_parser("demo", help="re-run the paper's experiment on the simulated Orthoglide (real nodes, DDS)")
    p.add_argument(
        "--masses",
        type=in_range(1e-4, 10.0, "kg"),
        nargs="+",
        default=[0.02, 0.06, 0.075, 0.09],
        metavar="KG",
        help="tip masses (kg), default the paper's 0.02 0.06 0.075 0.09",
    )
    p.add_argument(
        "--k-error",
        type=finite,
        default=0.0,
        help="relative error of the planner's k against the plant's, e.g. 0.03 (default 0)",
    )
    p.add_argument(
        "--profiles",
        default="sine",
        help="comma list: sine (tied to the period and regardless of it), rigid, zv, mzv, zvd, ei, "
        "2hump_ei, optimal, auto; default sine",
    )
    p.add_argument("--distance", type=in_range(1e-3, 0.5, "m"), default=0.41, help="travel (m), default 0.41")
    p.add_argument(
        "--damping", type=in_range(*checks.DAMPING_RATIO), default=0.005, help="the simulated object's damping ratio"
    )
    p.add_argument(
        "--noise", type=in_range(0.0, 10.0, "m/s^2"), default=0.002, help="the simulated sensor's noise (m/s^2)"
    )
    p.add_argument(
        "--rig",
        choices=("beam", "single"),
        default="beam",
        help="beam (default): the simulated rig carries the paper's beam, three modes, at large "
        "deflection; single: one linear mode of the beam's k (the paper's model)",
    )
    p.add_argument("--out", help="session folder, default flexmove_session/<time>")
    p.add_argument("--no-report", action="store_true", help="skip the report's figures at the end")
    p.add_argument(
        "--auto-tune",
        action="store_true",
        help="instead of the profiles: period-tied moves with the planner's auto_tune learning k",
    )
    p.add_argument(
        "--tune-moves",
        type=int,
        default=4,
        choices=range(1, 51),
        metavar="N",
        help="moves per mass with --auto-tune (default 4)",
    )
    p.add_argument(
        "--scenario",
        choices=("table", "ringing"),
        default="table",
        help="table: the paper's Table 1 (default); ringing: moves that start from a ringing object "
        "(from rest, cancel_oscillation, settle)",
    )
    p.set_defaults(func=cmd_demo)


def cmd_demo(args) -> int:
    from . import demo

    if args.scenario == "ringing":
        from . import demo_ringing

        try:
            demo_ringing.run(out=args.out, noise=args.noise, report=not args.no_report)
        except demo.DemoError as exc:
            print(f"\nflexmove demo: error: {exc}", file=sys.stderr)
            return 1
        return 0

    profiles = []
    for name in (x.strip() for x in args.profiles.split(",") if x.strip()):
        if name == "sine":
            profiles += ["tied", "regardless"]
        elif name in demo.CASES:
            profiles.append(name)
        else:
            print(
                f"flexmove demo: error: unknown profile {name!r} "
                "(sine, rigid, zv, mzv, zvd, ei, 2hump_ei, optimal, auto)",
                file=sys.stderr,
            )
            return 2
    if not profiles and not args.auto_tune:
        print(f"flexmove demo: error: --profiles {args.profiles!r} selects no profile", file=sys.stderr)
        return 2
    if not (0 <= args.damping < 1) or args.noise < 0 or abs(args.k_error) >= 0.5:
        print("flexmove demo: error: need 0 <= --damping < 1, --noise >= 0 and |--k-error| < 0.5", file=sys.stderr)
        return 2
    try:
        rows, _ = demo.run(
            masses=args.masses,
            k_error=args.k_error,
            profiles=profiles,
            out=args.out,
            distance=args.distance,
            damping=args.damping,
            noise=args.noise,
            report=not args.no_report,
            tune_moves=args.tune_moves if args.auto_tune else 0,
            rig_model=args.rig,
        )
    except demo.DemoError as exc:
        print(f"\nflexmove demo: error: {exc}", file=sys.stderr)
        return 1
    invalid = [r for r in rows if not r.valid]
    if invalid:
        print(
            f"\nflexmove demo: {len(invalid)} of {len(rows)} results are invalid (something was lost or late on "
            "the way; see the table)",
            file=sys.stderr,
        )
        return 1
    return 0


# ---------------------------------------------------------------------------------------- report
def add_report_parser(sub) -> None:
    p = sub.add_parser("report", help="analyse a recorded session: table and the paper's figures per move")
    p.add_argument("bag", nargs="?", help="bag folder (or its .mcap / .db3 file)")
    p.add_argument("--compare", nargs=2, metavar=("BAG_A", "BAG_B"), help="two sessions side by side")
    p.add_argument("--out", help="folder for summary.csv/.md and the PNGs, default <bag>/../report")
    p.add_argument("--axis", choices=sorted(AXES), default="x", help="accelerometer axis (default x)")
    p.add_argument("--params-file", help="the robot's parameter file, if not the packaged defaults")
    p.add_argument("--no-plots", action="store_true")
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from ..io.bags import BagError
    from .report import compare, report_bag

    try:
        if args.compare:
            compare(*args.compare, axis=args.axis, params_file=args.params_file)
        elif args.bag:
            report_bag(args.bag, args.out, axis=args.axis, params_file=args.params_file, plots=not args.no_plots)
        else:
            print("flexmove report: error: give a BAG or --compare BAG_A BAG_B", file=sys.stderr)
            return 2
    except BagError as exc:
        print(f"flexmove report: error: {exc}", file=sys.stderr)
        return 2
    return 0


# ---------------------------------------------------------------------------------------- calibrate
def add_calibrate_parser(sub) -> None:
    p = sub.add_parser("calibrate", help="identify the object's k and damping with a few moves, write a params file")
    p.add_argument("--axis", choices=sorted(AXES), default="x", help="axis of the moves (default x)")
    p.add_argument("--travel", type=positive, default=0.2, help="travel of each move (m), default 0.2")
    p.add_argument("--moves", type=int, default=4, choices=range(2, 101), metavar="N", help="default 4")
    p.add_argument(
        "--periods",
        type=finite,
        default=2.5,
        help="n of the exciting sine moves, not an integer on purpose (default 2.5)",
    )
    p.add_argument(
        "--max-spread",
        type=positive,
        default=0.005,
        help="largest relative spread of k over the moves to trust the result (default 0.005)",
    )
    p.add_argument("--min-fit-quality", type=positive, default=0.9, help="smallest R^2 of each fit (default 0.9)")
    p.add_argument("--out", help="folder for calibration.yaml and fits.png, default flexmove_calibration/<time>")
    p.set_defaults(func=cmd_calibrate)


def cmd_calibrate(args) -> int:
    from . import calibrate

    if args.periods < 2 or float(args.periods).is_integer():
        print(
            "flexmove calibrate: error: --periods must be >= 2 and not an integer (the move must excite the object)",
            file=sys.stderr,
        )
        return 2
    try:
        calibrate.run(
            axis=args.axis,
            travel=args.travel,
            moves=args.moves,
            periods=args.periods,
            out=args.out,
            max_k_spread=args.max_spread,
            min_r2=args.min_fit_quality,
        )
    except calibrate.CalibrationError as exc:
        print(f"flexmove calibrate: error: {exc}", file=sys.stderr)
        return 1
    return 0


# ---------------------------------------------------------------------------------------- record
def add_record_parser(sub) -> None:
    p = sub.add_parser("record", help="record the session's topics into a rosbag2 bag (MCAP) until Ctrl-C")
    p.add_argument(
        "--topics",
        nargs="+",
        metavar="TOPIC",
        help="default: joint_trajectory planned_trajectory accel accel_filtered residual_oscillation /diagnostics",
    )
    p.add_argument("--out", required=True, help="bag folder to create")
    p.set_defaults(func=lambda a: _recorder().record_cli(a.topics, a.out))


def add_bag_parser(sub) -> None:
    p = sub.add_parser("bag", help="bag tools")
    bsub = p.add_subparsers(dest="bag", required=True, parser_class=OneLineParser)
    r = bsub.add_parser(
        "recover",
        help="rewrite a bag cut short (a recorder killed: no metadata.yaml, no footer) "
        "in place as a whole bag every tool reads",
    )
    r.add_argument("path", help="the bag folder")
    r.set_defaults(func=cmd_bag_recover)


def cmd_bag_recover(args) -> int:
    from ..io.bags import BagError, recover_bag

    try:
        counts = recover_bag(args.path)
    except BagError as exc:
        print(f"flexmove bag recover: error: {exc}", file=sys.stderr)
        return 1
    print(
        f"{args.path}: recovered {sum(counts.values())} messages on {len(counts)} topics "
        f"({', '.join(f'{t} {n}' for t, n in sorted(counts.items()))}); the cut file is kept as *.cut"
    )
    return 0


def _recorder():
    from ..nodes import recorder

    return recorder


# ---------------------------------------------------------------------------------------- bench
def add_bench_parser(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks, each beside its baseline in the same run")
    bsub = p.add_subparsers(dest="bench", required=True, parser_class=OneLineParser)
    s = bsub.add_parser("stream", help="the 1.5 kHz setpoint stream against a plain rclpy timer publisher")
    s.add_argument("--seconds", type=positive, default=10.0, help="length of the streamed move (s)")
    s.add_argument("--rate-hz", type=positive, default=1500.0)
    s.add_argument(
        "--realtime-priority",
        type=int,
        default=10,
        choices=range(100),
        metavar="0..99",
        help="SCHED_FIFO priority for the stream (0 = off), default 10",
    )
    s.set_defaults(func=lambda a: _bench("stream").bench_stream(a.seconds, a.rate_hz, a.realtime_priority))
    s = bsub.add_parser("plan", help="plan_move round-trip time from a client in another process")
    s.add_argument("--calls", type=int, default=50, choices=range(1, 100001), metavar="N")
    s.set_defaults(func=lambda a: _bench("plan").bench_plan(a.calls))
    s = bsub.add_parser("accel", help="the accelerometer's UDP source at several rates into another process")
    s.add_argument("--seconds", type=positive, default=10.0, help="per rate (s)")
    s.add_argument("--rates-hz", type=positive, nargs="+", default=[1500.0, 3000.0, 6000.0])
    s.set_defaults(func=lambda a: _bench("accel").bench_accel(a.rates_hz, a.seconds))
    s = bsub.add_parser("profiles", help="every candidate profile's duration and worst-case residual; auto's pick")
    s.add_argument("--distance", type=positive, help="travel (m); with --frequency replaces the paper's case")
    s.add_argument("--frequency", type=positive, help="natural frequency k (rad/s)")
    s.add_argument("--uncertainty", type=finite, default=0.05, help="relative uncertainty of k, default 0.05")
    s.add_argument("--tolerance", type=positive, default=1.0, help="residual tolerance (mm), default 1")
    s.add_argument("--damping", type=finite, default=0.005, help="damping ratio, default 0.005")
    s.set_defaults(
        func=lambda a: _bench("profiles").bench_profiles(
            [(a.distance or 0.41, a.frequency or 5.78), (0.2, 12.0), (0.3, 3.0)], a.uncertainty, a.tolerance, a.damping
        )
    )
    s = bsub.add_parser("monitor", help="the monitor's filter and metrics, in process and live")
    s.add_argument("--seconds", type=positive, default=10.0, help="live run per rate (s)")
    s.set_defaults(func=lambda a: _bench("monitor").bench_monitor(a.seconds))
    s = bsub.add_parser(
        "loop",
        help="the whole loop's CPU (per node, streaming and idle) and losses, beside a bare "
        "raw 1.5 kHz publisher/subscriber pair",
    )
    s.add_argument("--stream-seconds", type=positive, default=20.0, help="moves back and forth for this long (s)")
    s.add_argument("--idle-seconds", type=positive, default=10.0, help="then idle for this long (s)")
    s.add_argument("--baseline-seconds", type=positive, default=10.0, help="the raw pair's run (s)")
    s.set_defaults(func=lambda a: _bench("loop").bench_loop(a.stream_seconds, a.idle_seconds, a.baseline_seconds))


def _bench(name: str):
    """The benchmark module ``bench.<name>`` (imported when it runs: it needs ROS)."""
    import importlib

    return importlib.import_module(f".bench.{name}", __package__)


# ---------------------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="flexmove", description="Oscillation-free moves of flexible objects on an Orthoglide (flexmove_ros)."
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    add_plan_parser(sub)
    add_demo_parser(sub)
    add_report_parser(sub)
    add_calibrate_parser(sub)
    add_send_parser(sub)
    add_record_parser(sub)
    add_bag_parser(sub)
    add_bench_parser(sub)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except (OSError, ValueError) as exc:
        print(f"flexmove {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
