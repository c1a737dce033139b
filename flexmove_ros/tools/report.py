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
from ..io import diagnostics as names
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


class _Gathered:
    """What a session's bag holds, gathered message by message: the accelerometer's samples along one
    axis, each planned move, its planned_move record, the planner's last-plan details and the
    monitor's report."""

    NAMES = ("accel", "planned_trajectory", "residual_oscillation", "/diagnostics", "planned_move")

    def __init__(self, bag, axis_i: int):
        self.bag, self.axis = bag, axis_i
        self.topics = {name: find_topic(bag.topics, name) for name in self.NAMES}
        self.at, self.av = [], []
        self.moves: dict[int, Move] = {}
        self.planned: dict[str, dict] = {}
        self.details: dict[str, dict] = {}
        self.monitor: dict[str, dict] = {}
        self._take = {
            self.topics["accel"]: self._accel,
            self.topics["planned_trajectory"]: self._plan,
            self.topics["planned_move"]: self._record,
            self.topics["residual_oscillation"]: self._report,
            self.topics["/diagnostics"]: self._diagnostics,
        }
        self._take.pop(None, None)

    @property
    def wanted(self) -> list:
        return list(self._take)

    def take(self, msg) -> None:
        self._take[msg.topic](msg)

    def _accel(self, msg) -> None:
        ns, acc, _ = ImuWire.decode(msg.data)
        self.at.append(ns)
        self.av.append(acc[self.axis])

    def _plan(self, msg) -> None:
        m = self.bag.deserialize(msg)
        if not m.points:
            return
        start, pts = stamp_ns(m.header.stamp), m.points
        self.moves[start] = Move(
            start,
            np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in pts]),
            np.array([p.positions for p in pts], dtype=float),
            np.array([p.velocities for p in pts], dtype=float),
            np.array([p.accelerations for p in pts], dtype=float),
        )

    def _record(self, msg) -> None:
        v = values_of(self.bag.deserialize(msg))
        if "move_start" in v:
            self.planned[v["move_start"]] = v  # a republished move (after a stop) replaces its record

    def _report(self, msg) -> None:
        s = self.bag.deserialize(msg)
        self.monitor[s.name] = {**values_of(s), "level": int(s.level), "message": s.message}

    def _diagnostics(self, msg) -> None:
        for s in self.bag.deserialize(msg).status:
            v = values_of(s)
            if names.is_part(s.name, names.LAST_PLAN) and "move_start" in v:
                self.details[v["move_start"]] = v

    def session(self, warning) -> Session:
        order = np.argsort(np.array(self.at, dtype=np.int64), kind="stable")
        out = []
        for start in sorted(self.moves):
            mv, key = self.moves[start], move_id(start)
            mv.details = {**self.details.get(key, {}), **self.planned.get(key, {})}
            mv.record = self.planned.get(key)  # the planner's planned_move record, when the bag has it
            mv.monitor = self.monitor.get(mv.name, {})
            out.append(mv)
        return Session(out, np.array(self.at, dtype=np.int64)[order], np.array(self.av)[order], warning)


def load_session(path, axis: str = "x") -> Session:
    """Moves, accelerometer samples and recorded statuses of a bag; ``BagError`` when it lacks them."""
    with BagReader(path) as bag:
        got = _Gathered(bag, AXES[axis])
        missing = [n for n in ("accel", "planned_trajectory") if got.topics[n] is None]
        if missing:
            raise BagError(
                f"{path}: no {' and no '.join(missing)} topic in the bag (it has: "
                f"{', '.join(sorted(bag.topics)) or 'nothing'})"
            )
        total = getattr(getattr(bag, "_reader", None), "message_count", 0) or 0
        for i, msg in enumerate(bag.messages(got.wanted)):
            if i % 5000 == 0:
                _progress(i, total)
            got.take(msg)
        _progress(total, total)
        warning = bag.warning
    if not got.at:
        raise BagError(f"{path}: the accel topic holds no samples")
    if not got.moves:
        raise BagError(f"{path}: the planned_trajectory topic holds no move")
    return got.session(warning)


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
    problem: str = ""  # why there is no residual, when there is none (amplitude NaN)


def analyse(
    session: Session,
    robot,
    fallback_k: float | None = None,
    window_periods: float = 3.0,
    order: int = 4,
    cutoff_hz: float = 20.0,
) -> list[MoveReport]:
    """Each move's report; a move without a record of its k is read with ``fallback_k`` (default: the
    planner's default k)."""
    if fallback_k is None:
        fallback_k = _planner_k({})
    t_ns, a = session.accel_t, session.accel
    fs = sample_rate(t_ns)
    if not math.isfinite(fs) or cutoff_hz >= fs / 2:
        raise BagError(f"the accel samples ({t_ns.size}, {fs:.4g} Hz) are too few or too slow to analyse")
    causal = StreamingFilter(butter_lowpass(order, cutoff_hz, fs)).process(a)  # as the monitor filtered them
    signal = _Signal(t_ns, a, causal, fs, order, cutoff_hz=cutoff_hz)
    nexts = [mv.start_ns for mv in session.moves[1:]] + [None]
    return [
        _analyse_move(i, mv, robot, signal, k=_move_k(mv, fallback_k), window_periods=window_periods, until_ns=until)
        for (i, mv), until in zip(enumerate(session.moves, start=1), nexts)
    ]


@dataclass(frozen=True)
class _Signal:
    """The session's accelerometer samples (int ns, m/s^2), filtered causally as the monitor did, and
    the filter."""

    t_ns: np.ndarray
    raw: np.ndarray
    causal: np.ndarray
    fs: float
    order: int
    cutoff_hz: float


def _planner_k(params: dict) -> float:
    """The planner's k in ``params`` (a --params file), else its packaged default (config/planner.yaml)."""
    if "natural_frequency" in params:
        return float(params["natural_frequency"])
    return float(default_params("planner", ("planner.yaml",))["natural_frequency"])


def _move_k(mv: Move, fallback_k: float) -> float:
    """The k the move was planned with, from the planner's details, else ``fallback_k``."""
    try:
        k = float(mv.details.get("natural_frequency", fallback_k) or fallback_k)
    except ValueError:
        return fallback_k
    return k if math.isfinite(k) and k > 0 else fallback_k


def _analyse_move(
    i: int, mv: Move, robot, sig: _Signal, *, k: float, window_periods: float, until_ns: int | None = None
) -> MoveReport:
    """Move ``i``'s report; no residual when its window reaches ``until_ns`` (the next move's start:
    that swing is the next move's too) or past the last sample."""
    window = float(mv.monitor.get("window_s", "nan"))
    end_ns = end_of(record_of(mv.record), mv.end_ns)
    w0, w1 = post_move.window_bounds(end_ns, k, window if math.isfinite(window) else 0.0, window_periods)
    window = (w1 - w0) / NS
    problem = ""
    if until_ns is not None and w1 > until_ns:
        problem = (
            f"its window ({window:.3g} s, read with k = {k:.4g} rad/s) reaches "
            f"{(w1 - until_ns) * 1e-9:.3g} s into the next move"
            + ("" if mv.record else "; the bag has no planned_move record of the move's k")
        )
        metrics = None
    elif sig.t_ns.size and w1 > sig.t_ns[-1]:
        problem = f"the recording ends {(w1 - sig.t_ns[-1]) * 1e-9:.3g} s before its window ({window:.3g} s) does"
        metrics = None
    else:  # mode 1 alone, as the monitor reads it by default
        metrics = post_move.evaluate(
            sig.t_ns, sig.causal, w0, w1, sig.fs, natural_frequency=k, mode1_ratio=post_move.MODE1_RATIO
        ).metrics
    p, pd, pdd = platform_motion(robot, mv.rho, mv.rho_dot, mv.rho_ddot)
    d = p[-1] - p[0]
    d = d / np.linalg.norm(d) if np.linalg.norm(d) > 0 else np.array([1.0, 0.0, 0.0])
    s, v, u = (p - p[0]) @ d, pd @ d, pdd @ d
    curves = {"t": mv.t, "s": s, "v": v, "u": u, "window": (mv.t[-1], mv.t[-1] + window)}
    curves.update(_model_curves(mv, u, metrics, k=k, window=window, fs=sig.fs))
    span = (sig.t_ns >= mv.start_ns - round(0.5 * NS)) & (sig.t_ns <= w1)
    curves.update(
        {
            "t_acc": (sig.t_ns[span] - mv.start_ns) * 1e-9,
            "acc": sig.raw[span],
            "acc_zero_phase": zero_phase(sig.raw[span], sig.fs, sig.order, sig.cutoff_hz)
            if np.count_nonzero(span) > 30
            else sig.raw[span],
        }
    )
    nan = float("nan")
    return MoveReport(
        index=i,
        move=mv,
        profile=mv.details.get("profile", "?"),
        periods=mv.details.get("periods", ""),
        duration_s=float(mv.t[-1]),
        amplitude_mm=metrics.amplitude_mm if metrics else nan,
        frequency_hz=metrics.frequency_hz if metrics else nan,
        damping_ratio=metrics.damping_ratio if metrics else nan,
        energy=float(np.trapezoid(u * u, mv.t)),
        monitor_mm=float(mv.monitor.get("amplitude_mm", "nan")),
        window_s=window,
        curves=curves,
        problem=problem,
    )


def _model_curves(mv: Move, u, metrics, *, k: float, window: float, fs: float) -> dict:
    """The model's relative motion over the move and the window, with the identified k and zeta."""
    k_rel = metrics.k_used if metrics else k
    zeta = metrics.damping_ratio if metrics and math.isfinite(metrics.damping_ratio) else 0.0
    dt = 1.0 / fs
    tt = np.arange(0.0, mv.t[-1] + window, dt)
    uu = np.interp(tt, mv.t, u, right=0.0)
    states, a_rel_abs = SingleModePlant(k_rel, min(max(zeta, 0.0), checks.DAMPING_RATIO[1])).simulate(uu, dt)
    return {"t_rel": tt, "x_r": states[:, 0], "v_r": states[:, 1], "a_r": a_rel_abs - uu}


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
    reports = analyse(session, robot_from_params(params), fallback_k=_planner_k(params))
    for r in reports:
        if r.problem:
            print(f"flexmove report: move {r.index}: no residual: {r.problem}", file=sys.stderr)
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
    k = _planner_k(params)
    ra = analyse(load_session(bag_a, axis), robot, fallback_k=k)
    rb = analyse(load_session(bag_b, axis), robot, fallback_k=k)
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
