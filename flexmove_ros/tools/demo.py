"""``flexmove demo``: the paper's experiment re-run on the simulated Orthoglide, over real DDS.

Each node runs in a process of its own, as it would on a robot: planner (with its stream process),
accelerometer (simulated rig), monitor and recorder.  This process is the experimenter: it sets the
object and the planner's parameters through the normal parameter services, asks plan_move for each
move, and collects the monitor's residual_oscillation statuses into the session table.  The
simulated robot obeys the setpoint stream (the accelerometer's ``sim.follow`` default), and the table
says how many of each move's setpoints it received of those the stream published.  A move during which
anything was lost or late (a setpoint the robot never felt or felt late, an accelerometer sample, a
monitor ERROR) is marked invalid in the table, and the demo exits non-zero.  Before the table is
printed, the session's bag is read back whole by rosbags and by the mcap reader and compared with
what the publishers say they sent.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass
from pathlib import Path

from ..core.beam import CantileverBeam
from ..core.moves import MoveSettings, plan_move
from ..core.planning import PlanningError
from ..core.units import stamp_ns
from ..io import diagnostics as names
from ..io.config import default_params, limits_from_params, robot_from_params
from ..io.move_info import MoveInfo, level_name, move_name, values_of
from . import procs
from .client import NodeClient, isolated_env

# The paper's Table 1: amplitude of the tip's oscillation after the move (mm)
PAPER = {0.02: ("± 7 ÷ 9", "± 2 ÷ 3"), 0.06: ("± 6 ÷ 8", "± 1"), 0.075: ("± 5 ÷ 6", "± 0.5"), 0.09: ("± 3 ÷ 4", "0.0")}
CASES = {
    "tied": "tied to the period",
    "regardless": "regardless of the period",
    "rigid": "rigid (ruckig)",
    "zv": "ZV shaper",
    "mzv": "MZV shaper",
    "zvd": "ZVD shaper",
    "ei": "EI shaper",
    "2hump_ei": "2-hump EI shaper",
    "optimal": "optimal (LP)",
    "auto": "auto",
    "tune": "tied, auto_tune",
}


class DemoError(RuntimeError):
    pass


@dataclass
class Row:
    mass: float
    k_plant: float
    k_plan: float
    case: str
    periods: str
    duration_s: float
    amplitude_mm: float
    frequency_hz: float
    damping_ratio: float
    level: str
    message: str
    setpoints_received: int = -1  # by the simulated robot during the move (-1: unknown)
    setpoints_planned: int = -1
    setpoints_published: int = -1  # by the stream (fewer than planned when it skipped ticks on purpose)
    setpoints_lost: int = 0  # never reached the simulated robot (gaps in the stream's sequence)
    setpoints_late: int = 0  # reached it after their time had been simulated
    problem: str = ""  # why the row is invalid ("" when nothing was lost or late)
    physics_mm: float = float("nan")  # what the rig's object gives for the planned move, as the monitor measures

    @property
    def physics_error(self) -> float:
        """Measured against physics, relative (NaN where physics is not computed)."""
        return self.amplitude_mm / self.physics_mm - 1.0 if self.physics_mm > 0 else float("nan")

    @property
    def valid(self) -> bool:
        return not self.problem


def physics_mm(
    distance: float,
    k_plan: float,
    periods: float,
    k_plant: float,
    damping: float,
    window_periods: float,
    beam: CantileverBeam | None = None,
) -> float:
    """The residual the object is left with by the paper's profile planned for k_plan with ``periods``,
    as the monitor measures it: half the peak-to-peak of the free swing over ``window_periods`` periods
    of k_plan after the move's end (no servo, no noise).  ``beam`` None: the damped single mode
    (k_plant, damping), in closed form; a beam: its mode 1 at the move's end on the large-deflection
    beam (``elastica.Elastica``, what the monitor reads of the beam rig: mode 1 alone), then its free
    swing (a few mm: linear)."""
    import numpy as np

    from ..core.profiles import SineProfile
    from ..core.residual import end_state

    profile = SineProfile(distance, k_plan, periods)
    t = np.linspace(0.0, profile.duration, 20001)
    tau = np.linspace(0.0, window_periods * 2 * math.pi / k_plan, 20001)
    if beam is not None:
        from ..core.elastica import Elastica

        model = Elastica(beam, 3, damping)
        coarse = np.linspace(0.0, profile.duration, math.ceil(profile.duration / 1e-3) + 1)
        swing = model.simulate(profile.sample(coarse)[2], coarse)
        x0, v0, k_plant = float(swing.q[0, 0]), float(swing.v[0, 0]), model.natural_frequency
    else:
        x0, v0 = end_state(profile.sample(t)[2], t, k_plant, damping)
    wd = k_plant * math.sqrt(1.0 - damping**2)  # the free swing from (x0, v0), in closed form
    x = np.exp(-damping * k_plant * tau) * (
        x0 * np.cos(wd * tau) + (v0 + damping * k_plant * x0) / wd * np.sin(wd * tau)
    )
    return 0.5 * float(x.max() - x.min()) * 1e3


def row_problem(level: str, message: str, received: int, published: int, lost: int, late: int) -> str:
    """Why a move's row is invalid, "" when it is valid: the monitor's ERROR, setpoints the robot lost,
    felt late, or did not receive of those the stream published."""
    problems = []
    if level == "ERROR":
        problems.append(f"monitor: {message}")
    if lost:
        problems.append(f"{lost} setpoints lost in transport")
    if late:
        problems.append(f"{late} setpoints late at the robot")
    if published >= 0 and received >= 0 and received != published:
        problems.append(f"the robot received {received} of {published} published setpoints")
    return "; ".join(problems)


class Nodes:
    """The session's node processes, on a private local ROS domain."""

    def __init__(self, out: Path, distance: float, damping: float, noise: float):
        self.env = isolated_env(1, 100, join=True)
        self.logs = out / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, procs.Proc] = {}
        half = distance / 2
        self._start("planner", "flexmove_ros.nodes.planner", [f"home:=[{-half}, 0.0, 0.0]"])
        self._start(
            "accelerometer",
            "flexmove_ros.nodes.accelerometer",
            [f"sim.damping_ratio:={damping}", f"sim.noise_std:={noise}", f"sim.home:=[{-half}, 0.0, 0.0]"],
        )
        self._start("monitor", "flexmove_ros.nodes.monitor", ["threshold_mm:=0.5"])
        self._start("recorder", "flexmove_ros.nodes.recorder", [f"out:={out / 'bag'}"])

    def _start(self, name, module, params) -> None:
        log = self.logs / f"{name}.log"
        self.procs[name] = procs.Proc(procs.node_command(module, params), self.env, capture=False, log_path=log)

    def check(self) -> None:
        for name, p in self.procs.items():
            if not p.alive():
                tail = p.log()[-1500:]
                raise DemoError(f"the {name} node ended (exit {p.proc.returncode}); its log ends with:\n{tail}")

    def stop(self, name: str, timeout: float = 10.0) -> int | None:
        p = self.procs.get(name)
        return None if p is None else p.end(timeout)

    def stop_all(self) -> None:
        for name in ("recorder", "monitor", "accelerometer", "planner"):
            self.stop(name)


def plan_cases(masses, k_error: float, profiles, distance: float, tune_moves: int = 0):
    """(mass, k_plant, k_plan, case, periods, expected duration) of every move, in order; with
    ``tune_moves`` the planner's auto_tune learns k over that many period-tied moves per mass."""
    params = default_params("planner")
    robot, limits = robot_from_params(params), limits_from_params(params)
    a, b = [-distance / 2, 0.0, 0.0], [distance / 2, 0.0, 0.0]
    out = []
    for m in masses:
        k_plant = CantileverBeam(tip_mass=m).natural_frequency
        k_plan = k_plant * (1.0 + k_error)
        try:
            n = plan_move(robot, limits, a, b, "sine", settings=MoveSettings(k_plan)).trajectory.profile.periods
        except PlanningError as exc:
            raise DemoError(f"mass {m} kg: {exc}") from None
        if tune_moves:
            out += [(m, k_plant, k_plan, "tune", 0.0, 2 * math.pi * n / k_plan) for _ in range(tune_moves)]
            continue
        for case in profiles:
            periods = {"tied": float(n), "regardless": n + 0.5}.get(case)
            duration = 2 * math.pi * periods / k_plan if periods else 1.0
            out.append((m, k_plant, k_plan, case, periods, duration))
    return out


@dataclass(frozen=True)
class DemoSettings:
    """What a demo session does: the tip masses, the error in the planner's k, the profiles, the move,
    the simulated plant (damping, sensor noise, ``rig_model`` ``beam`` or one linear mode), the
    monitor's window, and ``tune_moves`` period-tied moves per mass learnt by auto_tune instead."""

    masses: tuple = (0.02, 0.06, 0.075, 0.09)
    k_error: float = 0.0
    profiles: tuple = ("tied", "regardless")
    out: object = None
    distance: float = 0.41
    damping: float = 0.005
    noise: float = 0.002
    window_periods: float = 3.0
    report: bool = True
    quiet: bool = False
    tune_moves: int = 0
    rig_model: str = "beam"


class _Watch:
    """What the session's nodes say of themselves, from the client's ``Watcher``: each move's
    ``planned_move`` record (``planned``), the simulated robot's setpoint counters, the recorder's
    counts per topic and the stream's count of its last move (the newest while idle)."""

    def __init__(self, watcher):
        self.planned: dict[str, MoveInfo] = watcher.moves
        # "simulated": how far the robot had simulated when it said so (ns); its counts include every
        # setpoint it had taken up to there
        self.rig = {"stamp": 0, "simulated": 0, "received": None, "lost": 0, "late": 0, "published": 0}
        self.recorded: dict = {}
        self.stream = {"stamp": 0, "published": -1, "matched": -1}
        watcher.on_status(self._on_status)

    def counted(self, end_ns: int) -> bool:
        """Whether the robot's and the stream's counts include a move that ended at ``end_ns``: the robot
        has simulated past it (not merely said so after it: a starved robot takes the stream late, and
        its status meanwhile lacks the move's last setpoints), and the stream is idle after it."""
        after = end_ns + 200_000_000
        return self.rig["simulated"] > after and self.stream["stamp"] > after

    def _on_status(self, name, seen) -> None:
        v = seen.values
        if names.is_part(name, names.SAMPLES) and "setpoints_received" in v:
            try:
                lag_ns = round(float(v.get("lag_s", "0")) * 1e9)
            except ValueError:
                lag_ns = 0
            self.rig.update(
                stamp=seen.stamp_ns,
                simulated=seen.stamp_ns - lag_ns,
                received=int(v["setpoints_received"]),
                lost=int(v.get("setpoints_lost", 0)),
                late=int(v.get("setpoints_late", 0)),
                published=int(v.get("published", 0)),
            )
        elif names.is_part(name, names.BAG):
            self.recorded.update({t: int(n) for t, n in v.items() if t.startswith("/") and n.isdigit()})
        elif names.is_part(name, names.STREAM) and v.get("streaming") == "false":
            try:
                self.stream.update(
                    stamp=seen.stamp_ns,
                    published=int(float(v.get("published", "-1"))),
                    matched=int(v.get("stream_subscribers", "-1")),
                )
            except ValueError:
                pass


class _Session:
    """One demo session: its nodes, what they say, and one step per stage (ready, each move, the
    recorder caught up, the tables and the bag check)."""

    def __init__(self, settings: DemoSettings):
        s = self.s = settings
        self.cases = plan_cases(s.masses, s.k_error, s.profiles, s.distance, s.tune_moves)
        self.out, self.nodes, self.node, self.statuses = open_session(
            s.out, "%Y%m%d-%H%M%S", "flexmove_demo", distance=s.distance, damping=s.damping, noise=s.noise
        )
        self.t_start = time.monotonic()
        self.client = NodeClient(self.node, check=self.nodes.check, error=DemoError)
        self.watch = _Watch(self.client.watch)
        self.rows: list[Row] = []
        self.first = self.before = {}
        self.at = -s.distance / 2

    def echo(self, text="", end="\n") -> None:
        if not self.s.quiet:
            print(text, end=end, flush=True)

    def wait_ready(self) -> None:
        """Until every node is up and has discovered the others: a move planned before then reaches
        them late."""
        s, node, spin_until, watch = self.s, self.node, self.client.spin_until, self.watch
        self.echo(
            f"flexmove demo: {len(self.cases)} moves of {s.distance:g} m, masses "
            f"{', '.join(f'{m:g}' for m in s.masses)} kg, k error {s.k_error:+.1%}, plant damping {s.damping:g}, "
            + ("the beam's 3 modes at large deflection" if s.rig_model == "beam" else "one linear mode")
            + f"; session in {self.out}"
        )
        spin_until(
            lambda: node.count_publishers("/accel") > 0 and node.count_subscribers("/accel") >= 2,
            60.0,
            "the nodes to come up",
        )
        seen, measured = planner_subscribers(self.client, 2)  # the monitor and the recorder
        if seen < 2:
            raise DemoError(f"the planner sees {seen} of 2 subscribers of planned_trajectory after 30 s")
        if not measured:
            raise DemoError("the planner has no joint_states from the simulated robot after 30 s")
        spin_until(
            lambda: node.count_subscribers("/joint_trajectory") >= 2,
            30.0,
            "the simulated robot and the recorder to subscribe to the stream",
        )
        # the graph lists a subscription before the stream's publisher has matched it: a move streamed
        # meanwhile would reach the robot late (and be reported invalid)
        spin_until(
            lambda: watch.stream["matched"] >= node.count_subscribers("/joint_trajectory"),
            30.0,
            "the stream to match the simulated robot and the recorder",
        )
        spin_until(lambda: watch.rig["received"] is not None, 10.0, "the simulated robot's diagnostics")
        self.before = self.first = dict(watch.rig)
        if s.tune_moves:
            self.client.set_params("planner", auto_tune=True, damping_ratio=0.0)

    def _configure(self, case_of, k_plan: float, first_of_mass: bool) -> None:
        """The rig at rest with this tip mass's beam (its modes at large deflection) or its k as
        one linear mode, the monitor's window, and the planner's profile for the case."""
        s, set_params = self.s, self.client.set_params
        m, k_plant, _, case, periods, _ = case_of
        set_params(
            "accelerometer",
            **{"sim.tip_mass": float(m), "sim.natural_frequency": 0.0 if s.rig_model == "beam" else float(k_plant)},
        )
        set_params("monitor", natural_frequency=float(k_plan), window_periods=float(s.window_periods))
        if case == "tune":
            if first_of_mass:
                set_params("planner", profile="sine", periods=0.0, natural_frequency=float(k_plan))
        elif periods is None:  # rigid, a shaper or auto
            set_params("planner", profile=case, natural_frequency=float(k_plan), damping_ratio=float(s.damping))
        else:  # the paper's own profile: not corrected for the damping
            set_params(
                "planner", profile="sine", natural_frequency=float(k_plan), periods=float(periods), damping_ratio=0.0
            )

    def move(self, i: int) -> Row:
        """Move ``i`` of the session: configured, planned, streamed and reported; its row."""
        s, client, watch = self.s, self.client, self.watch
        m, k_plant, k_plan, case, periods, _ = self.cases[i]
        first_of_mass = i == 0 or self.cases[i - 1][0] != m
        if case == "tune" and not first_of_mass:
            k_plan = client.get_param("planner", "natural_frequency")  # what auto_tune has learnt so far
        label = f"m = {m:g} kg, {CASES[case]}" + (f" (n = {periods:g})" if periods else "")
        left = sum(d + (s.window_periods + 1.5) * 2 * math.pi / kp + 1.5 for _, _, kp, _, _, d in self.cases[i:])
        self.echo(
            f"[{i + 1}/{len(self.cases)}] {label}: k = {k_plant:.4g} rad/s, planner k = {k_plan:.4g} rad/s, "
            f"about {left:.0f} s left ...",
            end="",
        )
        self._configure(self.cases[i], k_plan, first_of_mass)
        self.at = -self.at
        resp = client.plan_move([self.at, 0.0, 0.0], f"the move ({label})", say=self.echo)
        name = move_name(stamp_ns(resp.plan.poses[0].header.stamp))
        client.spin_until(lambda: name in self.statuses, 60.0, f"the monitor's report of {name}")
        client.spin_until(lambda: name in watch.planned, 5.0, f"the planner's planned_move record of {name}")
        info = watch.planned[name]
        client.spin_until(
            lambda: watch.counted(info.end_ns), 10.0, "the simulated robot's and the planner's diagnostics"
        )
        counts = {key: watch.rig[key] - self.before[key] for key in ("received", "lost", "late")}
        self.before = dict(watch.rig)
        if case == "tune":
            self._wait_tuned(k_plan)
        row = self._row(self.cases[i], k_plan, self.statuses[name], info, counts)
        self.echo(
            f" ±{row.amplitude_mm:.3g} mm ({row.duration_s:.2f} s, {counts['received']}/"
            f"{watch.stream['published']} setpoints)" + ("" if row.valid else f" INVALID: {row.problem}")
        )
        return row

    def _wait_tuned(self, k_plan: float) -> None:
        """auto_tune's moment to apply what the monitor reported."""
        import rclpy

        end = time.monotonic() + 2.0
        while time.monotonic() < end and self.client.get_param("planner", "natural_frequency") == k_plan:
            rclpy.spin_once(self.node, timeout_sec=0.1)

    def _row(self, case_of, k_plan: float, st, info: MoveInfo, counts: dict) -> Row:
        s, published = self.s, self.watch.stream["published"]
        m, k_plant, _, case, periods, _ = case_of
        v, level = values_of(st), level_name(st.level)
        beam = CantileverBeam(tip_mass=m) if s.rig_model == "beam" else None
        return Row(
            mass=m,
            k_plant=k_plant,
            k_plan=k_plan,
            case=plan_details(self.client, info.start_ns).get("profile", "auto") if case == "auto" else case,
            periods=f"{periods:g}" if periods else "",
            duration_s=float(v["move_duration_s"]),
            amplitude_mm=float(v["amplitude_mm"]),
            frequency_hz=float(v.get("frequency_hz", "nan")),
            damping_ratio=float(v.get("damping_ratio", "nan")),
            level=level,
            message=st.message,
            setpoints_received=counts["received"],
            setpoints_planned=info.setpoints,
            setpoints_published=published,
            setpoints_lost=counts["lost"],
            setpoints_late=counts["late"],
            problem=row_problem(
                level,
                st.message,
                received=counts["received"],
                published=published,
                lost=counts["lost"],
                late=counts["late"],
            ),
            physics_mm=physics_mm(
                s.distance,
                k_plan,
                periods,
                k_plant=k_plant,
                damping=s.damping,
                window_periods=s.window_periods,
                beam=beam,
            )
            if periods
            else math.nan,
        )

    def wait_recorded(self) -> dict:
        """What the publishers say they had sent by the rig's first diagnostics after the last move (a
        count that no longer grows), once the recorder holds it or after 30 s: the recorder may lag
        them on a busy machine, and what was in flight when it closed would be missing from the bag."""
        watch, spin_until = self.watch, self.client.spin_until
        self.client.set_params("planner", profile="sine", periods=0.0, auto_tune=False)
        sent = {"/joint_trajectory": sum(max(r.setpoints_published, 0) for r in self.rows), "/accel": 0}
        if self.rows:
            since = watch.rig["stamp"]
            spin_until(lambda: watch.rig["stamp"] > since, 10.0, "the simulated robot's diagnostics")
            sent["/accel"] = watch.rig["published"] - self.first["published"]
        try:
            spin_until(lambda: all(watch.recorded.get(t, 0) >= n for t, n in sent.items()), 30.0, "")
        except DemoError:
            pass  # the bag check says what is missing
        return sent

    def finish(self, recorder_exit, sent: dict) -> None:
        """The bag checked against what was sent, the tables written and printed, the report drawn; the
        bag's problem raised after the table is out."""
        out, echo = self.out, self.echo
        try:
            check_bag(out / "bag", recorder_exit, self.nodes, echo, sent)
            bag_problem = None
        except DemoError as exc:
            bag_problem = exc
        write_tables(self.rows, out)
        echo()
        echo(markdown_table(self.rows))
        if self.s.report:
            from .report import report_bag

            report_bag(out / "bag", out / "report", echo=lambda *a, **k: None)
        echo(
            f"\nsession: {out} (bag/, table.csv, table.md"
            + (", report/" if self.s.report else "")
            + f"); {time.monotonic() - self.t_start:.0f} s"
        )
        if bag_problem is not None:
            raise bag_problem


def run(**settings) -> tuple[list[Row], Path]:
    """A demo session (``DemoSettings``): the nodes started, every move made and reported, the bag
    checked; its rows and folder.  DemoError when it cannot go on, or when its bag is not whole."""
    session = _Session(DemoSettings(**settings))
    sent: dict = {}
    try:
        session.wait_ready()
        for i in range(len(session.cases)):
            session.rows.append(session.move(i))
        sent = session.wait_recorded()
    finally:
        rec = close_session(session.node, session.nodes)
    session.finish(rec, sent)
    return session.rows, session.out


def open_session(out, name_format: str, node_name: str, distance: float, damping: float, noise: float):
    """``(session folder, Nodes, this process's node, the monitor's reports by name)``: the folder made
    (DemoError if it holds a bag already), the nodes started, rclpy initialised."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus

    from ..nodes import qos

    out = Path(out or time.strftime("flexmove_session/" + name_format))
    if (out / "bag").exists():
        raise DemoError(f"{out / 'bag'} exists already: choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    nodes = Nodes(out, distance, damping, noise)
    rclpy.init()
    node = rclpy.create_node(node_name)
    statuses: dict = {}
    node.create_subscription(
        DiagnosticStatus, "residual_oscillation", lambda s: statuses.__setitem__(s.name, s), qos.RECORDS
    )
    return out, nodes, node, statuses


def close_session(node, nodes: Nodes):
    """This process's node and rclpy ended, the recorder first (its bag closed), then the other nodes;
    the recorder's exit code."""
    import rclpy

    node.destroy_node()
    rclpy.try_shutdown()
    rec = nodes.stop("recorder")
    nodes.stop_all()
    return rec


def check_bag(bag: Path, recorder_exit, nodes: Nodes, echo, published: dict | None = None) -> None:
    """The session's bag, after its recorder ended with ``recorder_exit``: read back whole by rosbags and
    by the mcap reader, as its metadata.yaml says, with at least what the publishers say they sent
    (``verify_bag``), or DemoError."""
    from ..io.bags import BagError, verify_bag

    if recorder_exit not in (0, None):
        raise DemoError(f"the recorder ended with {recorder_exit}; see {nodes.logs / 'recorder.log'}")
    try:
        counts = verify_bag(bag, published=published)
    except BagError as exc:
        raise DemoError(f"the session's bag does not read back whole: {exc}") from None
    sent = "".join(f", {n} of {t} as published" for t, n in sorted((published or {}).items()))
    echo(
        f"bag checked: {sum(counts.values())} messages on {len(counts)} topics read back whole by rosbags and by "
        f"the mcap reader (CRCs checked), the same counts as its metadata.yaml{sent}"
    )


def planner_subscribers(client, wanted: int) -> tuple[int, bool]:
    """Matched subscriptions of the planner's planned_trajectory, and whether it has fresh
    joint_states (it knows where the robot is), from its diagnostics (up to 30 s)."""

    def seen() -> tuple[int, bool]:
        v = client.watch.values(names.STREAM)
        return int(v.get("planned_trajectory_subscribers", -1)), v.get("joint_states_fresh") == "true"

    try:
        client.spin_until(lambda: seen()[0] >= wanted and seen()[1], 30.0, "the planner to discover the other nodes")
    except DemoError:
        pass
    return seen()


def plan_details(client, since_ns: int) -> dict:
    """The planner's description of its last plan (from its diagnostics stamped at or after
    ``since_ns``), e.g. auto's choice."""
    fresh = lambda: client.watch.status(names.LAST_PLAN, since_ns)
    client.spin_until(lambda: fresh() is not None and "profile" in fresh().values, 5.0, "the planner's diagnostics")
    return fresh().values


def _ratio_by_mass(rows):
    by = {}
    for r in rows:
        by.setdefault(r.mass, {})[r.case] = r
    return by


def markdown_table(rows) -> str:
    lines = [
        "| m [kg] | k plant [rad/s] | k planner [rad/s] | case | n | duration [s] | measured [±mm] | "
        "physics [±mm] | paper [±mm] | frequency [Hz] | setpoints received |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    invalid = [r for r in rows if not r.valid]
    for r in rows:
        paper = PAPER.get(r.mass, ("", ""))
        paper_text = {"regardless": paper[0], "tied": paper[1]}.get(r.case, "")
        lines.append(
            f"| {r.mass:g} | {r.k_plant:.4g} | {r.k_plan:.4g} | {CASES.get(r.case, r.case)} | {r.periods} | "
            f"{r.duration_s:.3f} | {r.amplitude_mm:.3f} | {_physics(r)} | {paper_text} | {r.frequency_hz:.4g} | "
            f"{_setpoints(r)} |"
        )
    if invalid:
        lines.append("")
        lines += [f"**INVALID** m = {r.mass:g} kg, {CASES.get(r.case, r.case)}: {r.problem}" for r in invalid]
    ratios = []
    for m, cases in _ratio_by_mass(rows).items():
        if "tied" in cases and "regardless" in cases and cases["tied"].amplitude_mm > 0:
            ratios.append(f"m = {m:g} kg: {cases['regardless'].amplitude_mm / cases['tied'].amplitude_mm:.1f}x")
    if ratios:
        lines.append("")
        lines.append(
            "Residual regardless of the period / tied to the period: "
            + ", ".join(ratios)
            + " (the paper: about 3 to 10 times)"
        )
    return "\n".join(lines)


def _physics(r: Row) -> str:
    """The damped single mode's residual and how far the measurement is from it."""
    return "" if not r.physics_mm > 0 else f"{r.physics_mm:.3f} ({100 * r.physics_error:+.1f} %)"


def _setpoints(r: Row) -> str:
    """``received/published`` (and the planned count where the stream skipped ticks on purpose);
    bold and marked when the row is invalid."""
    if r.setpoints_published < 0:
        return ""
    text = f"{r.setpoints_received}/{r.setpoints_published}"
    if r.setpoints_planned > r.setpoints_published:
        text += f" ({r.setpoints_planned - r.setpoints_published} skipped)"
    return text if r.valid else f"**{text}** (INVALID)"


def write_tables(rows, out: Path) -> None:
    with open(out / "table.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "mass_kg",
                "k_plant",
                "k_planner",
                "case",
                "periods",
                "duration_s",
                "amplitude_mm",
                "paper_mm",
                "frequency_hz",
                "damping_ratio",
                "level",
                "setpoints_received",
                "setpoints_planned",
                "setpoints_published",
                "setpoints_lost",
                "setpoints_late",
                "problem",
                "physics_mm",
            ]
        )
        for r in rows:
            paper = PAPER.get(r.mass, ("", ""))
            w.writerow(
                [
                    r.mass,
                    f"{r.k_plant:.6g}",
                    f"{r.k_plan:.6g}",
                    r.case,
                    r.periods,
                    f"{r.duration_s:.6g}",
                    f"{r.amplitude_mm:.6g}",
                    {"regardless": paper[0], "tied": paper[1]}.get(r.case, ""),
                    f"{r.frequency_hz:.6g}",
                    f"{r.damping_ratio:.6g}",
                    r.level,
                    r.setpoints_received,
                    r.setpoints_planned,
                    r.setpoints_published,
                    r.setpoints_lost,
                    r.setpoints_late,
                    r.problem,
                    f"{r.physics_mm:.6g}",
                ]
            )
    (out / "table.md").write_text(markdown_table(rows) + "\n", encoding="utf-8")
