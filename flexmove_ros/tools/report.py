"""``flexmove report BAG``: offline analysis of a recorded session, with the paper's figures.

Works on any rosbag2 bag (ours or ``ros2 bag record``'s, MCAP or sqlite3) that holds ``accel`` and
``planned_trajectory``; ``planned_move`` (or, in older bags, the planner's ``/diagnostics``) gives each
move's k and profile, ``residual_oscillation`` the monitor's numbers.  Each move's window and metrics
are the monitor's own (``core.window``).
"""

from __future__ import annotations

import csv
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core import checks
from ..core import window as post_move
from ..core.plant import SingleModePlant
from ..core.signal import StreamingFilter, butter_lowpass, sample_rate, zero_phase
from ..core.simulation import platform_motion
from ..core.units import AXES, NS, stamp_ns
from ..io.bags import BagError, BagReader, find_topic
from ..io.config import default_params, read_params, robot_from_params
from ..io.imu_cdr import ImuWire
from ..io.move_info import end_of, move_id, move_name, record_of, values_of


@dataclass
class Move:
    start_ns: int
    t: np.ndarray  # s from start
    rho: np.ndarray
    rho_dot: np.ndarray
    rho_ddot: np.ndarray
    details: dict = field(default_factory=dict)  # from the planner's diagnostics and planned_move
    record: dict | None = None  # the planned_move record's values
    monitor: dict = field(default_factory=dict)  # from residual_oscillation

    @property
    def end_ns(self) -> int:
        return self.start_ns + round(self.t[-1] * NS)

    @property
    def name(self) -> str:
        return move_name(self.start_ns)


@dataclass
class Session:
    moves: list
    accel_t: np.ndarray  # ns
    accel: np.ndarray  # m/s^2, the chosen axis
    warning: str | None = None


def _progress(done: int, total: int, stream=sys.stderr) -> None:
    if total <= 0 or not stream.isatty():
        return
    frac = min(1.0, done / total)
    bar = "#" * int(30 * frac)
    stream.write(f"\rreading bag [{bar:<30}] {100 * frac:3.0f}%")
    if done >= total:
        stream.write("\n")
    stream.flush()


def load_session(path, axis: str = "x") -> Session:
    """Moves, accelerometer samples and recorded statuses of a bag; ``BagError`` when it lacks them."""
    axis_i = AXES[axis]
    with BagReader(path) as bag:
        accel_topic = find_topic(bag.topics, "accel")
        plan_topic = find_topic(bag.topics, "planned_trajectory")
        missing = [n for n, t in (("accel", accel_topic), ("planned_trajectory", plan_topic)) if t is None]
        if missing:
            raise BagError(
                f"{path}: no {' and no '.join(missing)} topic in the bag (it has: "
                f"{', '.join(sorted(bag.topics)) or 'nothing'})"
            )
        status_topic = find_topic(bag.topics, "residual_oscillation")
        diag_topic = find_topic(bag.topics, "/diagnostics")
        info_topic = find_topic(bag.topics, "planned_move")
        wanted = [t for t in (accel_topic, plan_topic, status_topic, diag_topic, info_topic) if t]
        planned: dict[str, dict] = {}
        total = getattr(getattr(bag, "_reader", None), "message_count", 0) or 0
        moves: dict[int, Move] = {}
        details: dict[str, dict] = {}
        monitor: dict[str, dict] = {}
        at, av = [], []
        for i, msg in enumerate(bag.messages(wanted)):
            if i % 5000 == 0:
                _progress(i, total)
            if msg.topic == accel_topic:
                ns, acc, _ = ImuWire.decode(msg.data)
                at.append(ns)
                av.append(acc[axis_i])
            elif msg.topic == plan_topic:
                m = bag.deserialize(msg)
                if not m.points:
                    continue
                start = stamp_ns(m.header.stamp)
                pts = m.points
                moves[start] = Move(
                    start,
                    np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in pts]),
                    np.array([p.positions for p in pts], dtype=float),
                    np.array([p.velocities for p in pts], dtype=float),
                    np.array([p.accelerations for p in pts], dtype=float),
                )
            elif msg.topic == info_topic:
                v = values_of(bag.deserialize(msg))
                if "move_start" in v:
                    planned[v["move_start"]] = v  # a republished move (after a stop) replaces its record
            elif msg.topic == status_topic:
                s = bag.deserialize(msg)
                monitor[s.name] = {**values_of(s), "level": int(s.level), "message": s.message}
            elif msg.topic == diag_topic:
                for s in bag.deserialize(msg).status:
                    v = values_of(s)
                    if s.name.endswith("last plan") and "move_start" in v:
                        details[v["move_start"]] = v
        _progress(total, total)
        warning = bag.warning
    if not at:
        raise BagError(f"{path}: the accel topic holds no samples")
    if not moves:
        raise BagError(f"{path}: the planned_trajectory topic holds no move")
    order = np.argsort(np.array(at, dtype=np.int64), kind="stable")
    out = []
    for start in sorted(moves):
        mv = moves[start]
        key = move_id(start)
        mv.details = {**details.get(key, {}), **planned.get(key, {})}
        mv.record = planned.get(key)  # the planner's planned_move record, when the bag has it
        mv.monitor = monitor.get(mv.name, {})
        out.append(mv)
    return Session(out, np.array(at, dtype=np.int64)[order], np.array(av)[order], warning)


@dataclass
class MoveReport:
    index: int
    move: Move
    profile: str
    periods: str
    duration_s: float
    amplitude_mm: float
    frequency_hz: float
    damping_ratio: float
    energy: float  # integral of u^2 dt, m^2/s^3
    monitor_mm: float
    window_s: float
    curves: dict


def analyse(
    session: Session,
    robot,
    fallback_k: float = 5.78,
    window_periods: float = 3.0,
    order: int = 4,
    cutoff_hz: float = 20.0,
) -> list[MoveReport]:
    t_ns, a = session.accel_t, session.accel
    fs = sample_rate(t_ns)
    if not math.isfinite(fs) or cutoff_hz >= fs / 2:
        raise BagError(f"the accel samples ({t_ns.size}, {fs:.4g} Hz) are too few or too slow to analyse")
    sos = butter_lowpass(order, cutoff_hz, fs)
    causal = StreamingFilter(sos).process(a)  # as the monitor filtered them
    reports = []
    for i, mv in enumerate(session.moves, start=1):
        try:
            k = float(mv.details.get("natural_frequency", fallback_k) or fallback_k)
        except ValueError:
            k = fallback_k
        if not (math.isfinite(k) and k > 0):
            k = fallback_k
        window = float(mv.monitor.get("window_s", "nan"))
        end_ns = end_of(record_of(mv.record), mv.end_ns)
        w0, w1 = post_move.window_bounds(end_ns, k, window if math.isfinite(window) else 0.0, window_periods)
        window = (w1 - w0) / NS
        # mode 1 alone, as the monitor reads it by default
        metrics = post_move.evaluate(t_ns, causal, w0, w1, fs, k, mode1_ratio=post_move.MODE1_RATIO).metrics
        p, pd, pdd = platform_motion(robot, mv.rho, mv.rho_dot, mv.rho_ddot)
        d = p[-1] - p[0]
        d = d / np.linalg.norm(d) if np.linalg.norm(d) > 0 else np.array([1.0, 0.0, 0.0])
        s, v, u = (p - p[0]) @ d, pd @ d, pdd @ d
        energy = float(np.trapezoid(u * u, mv.t))
        # the model's relative motion over the move and the window, with the identified k and zeta
        k_rel = metrics.k_used if metrics else k
        zeta = metrics.damping_ratio if metrics and math.isfinite(metrics.damping_ratio) else 0.0
        dt = 1.0 / fs
        tt = np.arange(0.0, mv.t[-1] + window, dt)
        uu = np.interp(tt, mv.t, u, right=0.0)
        states, a_rel_abs = SingleModePlant(k_rel, min(max(zeta, 0.0), checks.DAMPING_RATIO[1])).simulate(uu, dt)
        span = (t_ns >= mv.start_ns - round(0.5 * NS)) & (t_ns <= w1)
        curves = {
            "t": mv.t,
            "s": s,
            "v": v,
            "u": u,
            "t_rel": tt,
            "x_r": states[:, 0],
            "v_r": states[:, 1],
            "a_r": a_rel_abs - uu,
            "t_acc": (t_ns[span] - mv.start_ns) * 1e-9,
            "acc": a[span],
            "acc_zero_phase": zero_phase(a[span], fs, order, cutoff_hz) if np.count_nonzero(span) > 30 else a[span],
            "window": (mv.t[-1], mv.t[-1] + window),
        }
        profile = mv.details.get("profile", "?")
        reports.append(
            MoveReport(
                i,
                mv,
                profile,
                mv.details.get("periods", ""),
                float(mv.t[-1]),
                metrics.amplitude_mm if metrics else float("nan"),
                metrics.frequency_hz if metrics else float("nan"),
                metrics.damping_ratio if metrics else float("nan"),
                energy,
                float(mv.monitor.get("amplitude_mm", "nan")),
                window,
                curves,
            )
        )
    return reports


HEADER = [
    "move",
    "start",
    "profile",
    "n",
    "duration [s]",
    "amplitude [±mm]",
    "monitor [±mm]",
    "frequency [Hz]",
    "damping",
    "∫u² dt [m²/s³]",
]


def table_rows(reports) -> list[list[str]]:
    def f(x, fmt):
        return format(x, fmt) if math.isfinite(x) else "nan"

    return [
        [
            str(r.index),
            r.move.name.split()[1],
            r.profile,
            r.periods,
            f(r.duration_s, ".3f"),
            f(r.amplitude_mm, ".3f"),
            f(r.monitor_mm, ".3f"),
            f(r.frequency_hz, ".4f"),
            f(r.damping_ratio, ".4f"),
            f(r.energy, ".4g"),
        ]
        for r in reports
    ]


def markdown(header, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def text_table(header, rows) -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    return "\n".join("  ".join(str(c).rjust(w) for c, w in zip(r, widths)) for r in [header, *rows])


def report_bag(bag, out=None, axis="x", params_file=None, plots=True, echo=print) -> list[MoveReport]:
    params = default_params("planner")
    if params_file:
        params.update(read_params(params_file, "planner"))
    session = load_session(bag, axis)
    if session.warning:
        print(f"flexmove report: warning: {session.warning}", file=sys.stderr)
    reports = analyse(session, robot_from_params(params))
    out = Path(out) if out else Path(bag).resolve().parent / "report"
    out.mkdir(parents=True, exist_ok=True)
    rows = table_rows(reports)
    with open(out / "summary.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(HEADER)
        w.writerows(rows)
    (out / "summary.md").write_text(markdown(HEADER, rows) + "\n", encoding="utf-8")
    if plots:
        for r in reports:
            from .plots import plot_move

            plot_move(out / f"move_{r.index:02d}.png", r)
    echo(text_table(HEADER, rows))
    echo(f"wrote {out}/summary.csv, summary.md" + (f" and {len(reports)} figures" if plots else ""))
    return reports


def compare(bag_a, bag_b, axis="x", params_file=None, echo=print) -> None:
    params = default_params("planner")
    if params_file:
        params.update(read_params(params_file, "planner"))
    robot = robot_from_params(params)
    ra = analyse(load_session(bag_a, axis), robot)
    rb = analyse(load_session(bag_b, axis), robot)
    header = ["move", "A profile", "A duration [s]", "A ±mm", "B profile", "B duration [s]", "B ±mm", "B / A"]
    rows = []
    for i in range(max(len(ra), len(rb))):
        a = ra[i] if i < len(ra) else None
        b = rb[i] if i < len(rb) else None
        ratio = b.amplitude_mm / a.amplitude_mm if a and b and a.amplitude_mm > 0 else float("nan")
        rows.append(
            [
                str(i + 1),
                f"{a.profile} {a.periods}".strip() if a else "",
                f"{a.duration_s:.3f}" if a else "",
                f"{a.amplitude_mm:.3f}" if a else "",
                f"{b.profile} {b.periods}".strip() if b else "",
                f"{b.duration_s:.3f}" if b else "",
                f"{b.amplitude_mm:.3f}" if b else "",
                f"{ratio:.2f}" if math.isfinite(ratio) else "",
            ]
        )
    echo(f"A = {bag_a}\nB = {bag_b}")
    echo(text_table(header, rows))


def plot_object_state(bag, png) -> bool:
    """The monitor's ``object_state`` beside the simulated rig's ``sim/object_state`` (its truth), as
    a figure (``plots.plot_object_state``); False when the bag has neither."""
    with BagReader(bag) as reader:
        topics = {name: find_topic(reader.topics, name) for name in ("object_state", "sim/object_state")}
        wanted = [t for t in topics.values() if t]
        if not wanted:
            return False
        got: dict[str, list] = {t: [] for t in wanted}
        for msg in reader.messages(wanted):
            m = reader.deserialize(msg)
            if len(m.position):
                got[msg.topic].append((stamp_ns(m.header.stamp), m.position[0], m.effort[0] if len(m.effort) else 0.0))
    from .plots import plot_object_state as draw

    series = {
        label: got[topics[name]]
        for label, name in (("truth", "sim/object_state"), ("estimate", "object_state"))
        if topics[name] and got[topics[name]]
    }
    if not series:
        return False
    draw(png, series)
    return True
