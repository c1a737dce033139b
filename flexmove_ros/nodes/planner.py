"""The planner node: plan_move / stop / execute services and the 1.5 kHz setpoint stream.

Planning and services run here; the stream runs in a child process (``streamer.py``) so that nothing
in this process can delay a setpoint.  Start times are on the system clock (the stream is paced by
it), so the planner does not follow ``use_sim_time``.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import multiprocessing
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.srv import GetPlan
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from ..core.calibration import tuned, tuning_evidence
from ..core.deadlines import LatenessStats
from ..core.moves import PROFILES, MoveSettings, plan_move
from ..core.whereabouts import Whereabouts
from ..core.planning import SAMPLE_FIELDS, PlanningError, Trajectory, joined, plan_stop
from ..io.config import LIMIT_KEYS as LIMIT_PARAMS
from ..io.config import ROBOT_KEYS as ROBOT_PARAMS
from ..io.config import default_params, limits_from_params, robot_from_params
from ..io import stream_link as link
from ..io import trajectory_cdr
from ..io.move_info import MoveInfo, move_id, move_name
from . import convert, params, planner_params, qos, streamer

STOP_LEAD_S = 0.02  # how far ahead of the current tick a stop takes over the stream
# services keep a deep request queue: a burst of requests is answered (one accepted, the rest refused as
# busy without planning), not dropped by a full queue of rmw's default depth 10
SERVICE_QUEUE_DEPTH = 1000
SERVICE_QOS = QoSProfile(depth=SERVICE_QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)


class Refused(Exception):
    """A plan request that is refused; the message says why."""


class PlannerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("planner", **kwargs)
        d = default_params("planner", ("orthoglide.yaml", "planner.yaml"))
        params.declare_table(self, d, planner_params.TABLE)
        params.declare_robot(self, d, read_only=False)
        for name in LIMIT_PARAMS:
            params.declare(self, name, float(d[name]), "limit (m/s, m/s^2, m/s^3)", lo=1e-9, hi=1e6)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(lambda changes: self._where_params())

        self._joint_names = list(self.get_parameter("joint_names").value)
        if len(self._joint_names) != 3:
            raise ValueError(f"joint_names must name 3 actuators, got {self._joint_names}")
        home = np.array(self.get_parameter("home").value, dtype=float)
        if home.shape != (3,) or not np.all(np.isfinite(home)):
            raise ValueError(f"home must be a finite position x, y, z (m), got {home.tolist()}")
        self._position = home.copy()  # where the last move streamed left the robot
        self._where = Whereabouts(home, bool(self.get_parameter("start_at_home").value))
        self._where_params()
        self._robot = robot_from_params(params.values(self, ROBOT_PARAMS))

        self._planned_pub = self.create_publisher(JointTrajectory, "planned_trajectory", qos.TRAJECTORY)
        # what each move was planned with (k, zeta, profile, duration, ...), once per move, for every node
        self._move_pub = self.create_publisher(DiagnosticStatus, "planned_move", qos.RECORDS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(JointState, "joint_states", self._on_joint_states, qos_profile_sensor_data)
        self.create_subscription(DiagnosticStatus, "residual_oscillation", self._on_residual, qos.RECORDS)
        self._my_moves: set[str] = set()  # residual_oscillation names of the moves this planner streamed
        self._tune_pending: list = []  # identifications waiting for the robot to be idle
        # planned_trajectory is published from this guard condition, after the reply that started it
        self._planned_wake = self.create_guard_condition(self._publish_pending_planned)
        self.create_service(GetPlan, "plan_move", self._on_plan_move, qos_profile=SERVICE_QOS)
        self.create_service(Trigger, "stop", self._on_stop, qos_profile=SERVICE_QOS)
        self.create_service(Trigger, "execute", self._on_execute, qos_profile=SERVICE_QOS)

        # the stream's process
        self._move_id = 0
        self._active: dict | None = None  # the move being streamed
        self._last_plan: dict | None = None  # the last successful plan
        self._pending_planned: dict | None = None
        self._stats = LatenessStats()
        self._stream_state = (DiagnosticStatus.OK, "")  # of the last move: OK, WARN (stalled), ERROR (ended)
        self._last_result = ("OK", "no plan yet", DiagnosticStatus.OK)
        self._replies: list = []
        self._start_stream_process()
        self.create_timer(0.02, self._drain)
        self.create_timer(float(self.get_parameter("diagnostics_period").value), self._publish_diagnostics)
        # what exists now lives as long as the node: out of the collector's way, so that a full
        # collection during a plan (thousands of objects per path) does not walk it all
        gc.collect()
        gc.freeze()
        self.get_logger().info(
            f"planner ready: plan_move on {self.resolve_service_name('plan_move')}, stream on "
            f"{self.resolve_topic_name('joint_trajectory')} at {self.get_parameter('rate_hz').value:g} Hz")

    # ------------------------------------------------------------------ stream process
    def _start_stream_process(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        config = streamer.StreamerConfig(
            node_name=self.get_name() + "_stream", namespace=self.get_namespace(),
            topic=self.resolve_topic_name("joint_trajectory"), joint_names=self._joint_names,
            realtime_priority=int(self.get_parameter("realtime_priority").value))
        self._proc = ctx.Process(target=streamer.run, args=(child, config), name="flexmove-stream", daemon=True)
        self._proc.start()
        child.close()
        if not self._conn.poll(30.0):
            raise RuntimeError("the stream process did not start within 30 s")
        self._handle(self._conn.recv())

    def _drain(self) -> None:
        try:
            while self._conn.poll():
                self._handle(self._conn.recv())
        except (EOFError, OSError):
            self.get_logger().error("the stream process ended unexpectedly")
            self._active = None
            self._last_result = ("ERROR", "the stream process ended", DiagnosticStatus.ERROR)
            raise SystemExit(1)

    def _handle(self, msg) -> None:
        if isinstance(msg, link.Ticks):
            if self._active and self._active["id"] == msg.move_id:
                self._active["stats"].add(msg.ticks, msg.lateness, msg.times)
        elif isinstance(msg, link.Done):
            if self._active and self._active["id"] == msg.move_id:
                summary = self._active["stats"].summary()
                traj = self._active["traj"]
                self._position = traj.position[min(msg.last_tick, traj.t.size - 1)].copy()
                text = (f"move {msg.move_id} done: {summary['published']} setpoints, {summary['overruns']} overruns, "
                        f"lateness p99 {summary['lateness_p99'] * 1e6:.0f} us")
                if msg.stalls or msg.ended:
                    self._report_stalls(text, traj, msg.last_tick, msg.stalls, msg.ended)
                else:
                    self._stream_state = (DiagnosticStatus.OK, "")
                    self.get_logger().info(text)
                self._active = None
                self._apply_tuning()
        elif isinstance(msg, link.Log):
            # one call site per severity: rclpy refuses a call site that changes its severity
            log = self.get_logger()
            if msg.level == "error":
                log.error(msg.text)
            elif msg.level == "warn":
                log.warning(msg.text)
            elif msg.level == "debug":
                log.debug(msg.text)
            else:
                log.info(msg.text)
        elif isinstance(msg, link.Replaced):
            self._replies.append(msg)
        elif isinstance(msg, link.Ready):
            self.get_logger().debug(f"stream process {msg.pid} ready")

    def _send_move(self, traj: Trajectory, start_ns: int) -> int:
        self._move_id += 1
        self._where.moved = True
        self._stats = LatenessStats()  # of the move streaming now, or of the last one
        self._active = {"id": self._move_id, "traj": traj, "start_ns": start_ns, "stats": self._stats}
        max_stall_ticks = round(self.get_parameter("max_stall").value * traj.rate_hz)
        self._conn.send(link.StreamMove(self._move_id, start_ns, traj.rate_hz, traj.joint_position,
                                        traj.joint_velocity, traj.joint_acceleration,
                                        int(self.get_parameter("max_skip").value), max_stall_ticks))
        return self._move_id

    def _report_stalls(self, text: str, traj: Trajectory, last_tick: int, stalls, ended: bool) -> None:
        """A move whose stream fell behind: say so (log and stream status).  It caught up within
        ``max_skip`` setpoints a tick, or, beyond ``max_stall``, it ended holding: then its record
        (``planned_move``) is published again with the real, earlier end for the monitor's window and
        the bags (``planned_trajectory`` keeps the plan)."""
        rate = traj.rate_hz
        longest = max((ticks for _, ticks in stalls), default=0)
        text += f"; the stream stalled {len(stalls)} times, the longest {1e3 * longest / rate:.0f} ms"
        if not ended:
            text += f", and caught up at most {self.get_parameter('max_skip').value} setpoints a tick"
            self._stream_state = (DiagnosticStatus.WARN, text)
            self.get_logger().warning(text)
            return
        end = min(last_tick, traj.t.size - 1)
        cut = {f: getattr(traj, f)[:end + 1].copy() for f in SAMPLE_FIELDS}
        for f in ("velocity", "acceleration", "joint_velocity", "joint_acceleration"):
            cut[f][-1] = 0.0  # the move ends holding its last setpoint
        actual = dataclasses.replace(traj, goal=cut["position"][-1].copy(), **cut)
        text += (f"; beyond max_stall {self.get_parameter('max_stall').value:g} s the move ended at "
                 f"setpoint {end} of {traj.t.size}, held at {_fmt(actual.position[-1])} m")
        self._stream_state = (DiagnosticStatus.ERROR, text)
        self.get_logger().error(text)
        self._pending_planned = {"traj": actual, "start_ns": self._active["start_ns"], "info": self._active_info(),
                                 "stopped": True, "stalled_s": longest / rate, "record_only": True}
        self._planned_wake.trigger()

    def _active_info(self) -> dict:
        """What the streaming move was planned with (its plan's info), for publishing it again."""
        last = self._last_plan or {}
        return last.get("info", {}) if self._active and last.get("start_ns") == self._active["start_ns"] else {}

    # ------------------------------------------------------------------ parameters
    def _validate_parameters(self, changes):
        names = [p.name for p in changes]
        new = params.merged(self, ROBOT_PARAMS + LIMIT_PARAMS + ("profile", "periods", "natural_frequency",
                                                                  "rate_hz"), changes)
        if new["profile"] not in PROFILES:
            return params.refuse(f"profile must be one of {', '.join(PROFILES)}, got {new['profile']!r}")
        for name in ("natural_frequency", "rate_hz") + LIMIT_PARAMS:
            if not params.positive(new[name]):
                return params.refuse(f"{name} must be a finite number > 0, got {new[name]!r}")
        n = new["periods"]
        if not (isinstance(n, float) and math.isfinite(n) and (n == 0.0 or n >= 2.0)):
            return params.refuse(f"periods must be 0 (smallest allowed) or >= 2, got {n!r}")
        if any(name in ROBOT_PARAMS for name in names):
            try:
                robot = robot_from_params(new)
            except (ValueError, TypeError, KeyError) as exc:
                return params.refuse(f"robot geometry refused: {exc}")
            where = self._current_position()
            violation = robot.check(where)
            if violation is not None:  # the robot is there: a geometry that cannot hold it is wrong
                return params.refuse(f"robot geometry refused: the current position {_fmt(where)} m would not be "
                                     f"allowed ({violation})")
            self._robot = robot
        return params.accept()

    # ------------------------------------------------------------------ planning
    def _current_position(self) -> np.ndarray:
        return self._where.best_guess(self._position)

    def _where_params(self) -> None:
        """The Whereabouts rules' numbers from the parameters (at start-up and after every set)."""
        self._where.timeout = self.get_parameter("joint_states_timeout").value
        self._where.tolerance = self.get_parameter("start_tolerance").value

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            rho = [msg.position[list(msg.name).index(n)] for n in self._joint_names]
        except (ValueError, IndexError):
            return  # not our joints, or no positions
        self._where.measure(self._robot.forward(np.array(rho, dtype=float)), time.monotonic())

    def _plan(self, request) -> tuple[Trajectory, dict]:
        if self._active is not None:
            raise Refused(f"move {self._active['id']} is streaming; call stop or wait for it to end "
                          "(requests are not queued)")
        frame = self.get_parameter("frame_id").value
        goal_msg = request.goal
        goal = np.array([goal_msg.pose.position.x, goal_msg.pose.position.y, goal_msg.pose.position.z])
        if not np.all(np.isfinite(goal)):
            raise Refused(f"goal is not finite: {goal.tolist()}")
        if goal_msg.header.frame_id not in ("", frame):
            raise Refused(f"goal frame_id {goal_msg.header.frame_id!r} is not the planner's frame {frame!r}")
        start = None
        if request.start.header.frame_id:
            if request.start.header.frame_id != frame:
                raise Refused(f"start frame_id {request.start.header.frame_id!r} is not the planner's frame {frame!r}")
            sp = request.start.pose.position
            start = np.array([sp.x, sp.y, sp.z])
            if not np.all(np.isfinite(start)):
                raise Refused(f"start is not finite: {start.tolist()}")
        current, origin = self._where.start_of(start, time.monotonic())
        length = float(np.linalg.norm(goal - current))
        shortest = self.get_parameter("min_distance").value
        if length < shortest:
            raise Refused(f"zero-length move: the goal is {length:.3g} m from the start {_fmt(current)} m "
                          f"(min_distance {shortest:g} m)")
        if not (math.isfinite(request.tolerance)):
            raise Refused("tolerance is not finite")
        limits = limits_from_params(params.values(self, LIMIT_PARAMS))
        g = self.get_parameter
        settings = MoveSettings(
            natural_frequency=g("natural_frequency").value, periods=g("periods").value,
            damping_ratio=g("damping_ratio").value, frequency_uncertainty=g("frequency_uncertainty").value,
            residual_tolerance=g("residual_tolerance_mm").value * 1e-3, rate_hz=g("rate_hz").value)
        move = plan_move(self._robot, limits, current, goal, g("profile").value, settings)
        return move.trajectory, {**move.info, "origin": origin}

    def _on_plan_move(self, request, response):
        """Plan (and with auto_execute start) a move; its path, empty when refused."""
        response.plan = self._answer_plan(request)
        self._planned_wake.trigger()  # runs after the executor has sent this response
        return response

    def _answer_plan(self, request):
        frame = self.get_parameter("frame_id").value
        try:
            traj, info = self._plan(request)
            longest = self.get_parameter("max_duration").value
            if traj.t[-1] - traj.t[0] > longest:
                raise Refused(f"the move would take {traj.t[-1] - traj.t[0]:.4g} s, longer than max_duration "
                              f"{longest:g} s")
        except (Refused, PlanningError, ValueError) as exc:  # (Unknown is a ValueError)
            reason = str(exc)
            self.get_logger().warning(f"plan_move refused: {reason}")
            self._last_result = ("refused", reason, DiagnosticStatus.WARN)
            self._publish_diagnostics()
            return convert.path_message(frame, self.get_clock().now().nanoseconds, [], np.empty((0, 3)))
        prof = traj.profile
        desc = self._describe(traj, info)
        level = DiagnosticStatus.OK
        if getattr(prof, "is_period_tied", True) is False:
            self.get_logger().warning(f"periods = {prof.periods:g} is not an integer: residual oscillation "
                                      f"is expected ({prof.residual(prof.natural_frequency) * 1e3:.3g} mm "
                                      "at the nominal k)")
            level = DiagnosticStatus.WARN
            desc += "; non-integer n: residual oscillation expected"
        start_ns = time.time_ns() + round(self.get_parameter("start_delay").value * 1e9)
        self._last_plan = {"traj": traj, "start_ns": start_ns, "executed": False, "info": info}
        self._last_result = ("OK", desc, level)
        if self.get_parameter("auto_execute").value:
            self._execute_last(start_ns, publish=False)  # planned_trajectory follows the reply
        self.get_logger().info(f"plan_move: {desc}")
        self._publish_diagnostics()
        keep = path_samples(traj.t.size, traj.rate_hz, self.get_parameter("path_rate_hz").value)
        return convert.path_message(frame, start_ns, convert.stamps_ns(start_ns, traj.t[keep], traj.t[0]),
                                    traj.position[keep])

    def _plan_details(self, plan: dict) -> dict:
        """What a bag needs to tell the moves apart: matched to planned_trajectory by move_start."""
        traj, ns = plan["traj"], plan["start_ns"]
        return {"move_start": move_id(ns),
                "executed": str(plan["executed"]).lower(), **plan["info"],
                "duration_s": f"{traj.profile.duration:.9g}", "distance_m": f"{traj.profile.distance:.9g}"}

    def _describe(self, traj: Trajectory, info: dict) -> str:
        name = info["profile"] + (f" n = {info['periods']}" if info.get("periods") else "")
        text = (f"{name}, {traj.profile.duration:.4f} s, {traj.t.size} setpoints, "
                f"{_fmt(traj.start)} -> {_fmt(traj.goal)} m")
        if "worst_residual_mm" in info:
            text += (f", worst-case residual {info['worst_residual_mm']} mm over k = {info['band']} "
                     f"(tolerance {info['tolerance_mm']} mm)")
        return text

    def _execute_last(self, start_ns: int, publish: bool = True) -> None:
        plan = self._last_plan
        plan["executed"] = True
        plan["start_ns"] = start_ns
        self._my_moves.add(move_name(start_ns))
        self._send_move(plan["traj"], start_ns)
        self._pending_planned = plan
        if publish:
            self._planned_wake.trigger()  # the whole trajectory, right after this callback

    def _publish_pending_planned(self) -> None:
        plan, self._pending_planned = self._pending_planned, None
        if plan is None:
            return
        traj = plan["traj"]
        if not plan.get("record_only"):
            self._planned_pub.publish(trajectory_cdr.encode(  # bytes: ~50x faster than rclpy messages
                plan["start_ns"], self._joint_names, convert.stamps_ns(0, traj.t, traj.t[0]), traj.joint_position,
                traj.joint_velocity, traj.joint_acceleration))
        info = self._move_info(plan)
        self._move_pub.publish(DiagnosticStatus(
            name=info.name, hardware_id=self.get_fully_qualified_name(), level=DiagnosticStatus.OK,
            message=f"{info.profile}, {info.duration_s:.4f} s, k = {info.natural_frequency:.6g} rad/s"
                    + (" (stopped)" if info.stopped else ""),
            values=[KeyValue(key=k, value=v) for k, v in info.to_values().items()]))

    def _move_info(self, plan: dict) -> MoveInfo:
        """The record of a move as it streams (``planned_move``)."""
        traj, info = plan["traj"], plan.get("info", {})
        line = np.asarray(traj.goal, dtype=float) - np.asarray(traj.start, dtype=float)
        length = float(np.linalg.norm(line))
        direction = line / length if length > 0 else np.full(3, np.nan)
        peak = float(np.max(np.abs(traj.acceleration @ direction))) if length > 0 else 0.0
        return MoveInfo(start_ns=plan["start_ns"], duration_s=float(traj.t[-1] - traj.t[0]),
                        natural_frequency=float(info.get("natural_frequency", "nan")),
                        damping_ratio=float(info.get("damping_ratio", "nan")), profile=info.get("profile", ""),
                        periods=info.get("periods", ""), distance_m=length, direction=tuple(direction.tolist()),
                        peak_acceleration=peak, setpoints=int(traj.t.size), rate_hz=float(traj.rate_hz),
                        stopped=bool(plan.get("stopped", False)), stalled_s=float(plan.get("stalled_s", 0.0)))

    def _on_execute(self, request, response):
        if self.get_parameter("auto_execute").value:
            response.success, response.message = False, "auto_execute is true: plans start at once"
        elif self._active is not None:
            response.success, response.message = False, f"move {self._active['id']} is streaming"
        elif self._last_plan is None or self._last_plan["executed"]:
            response.success, response.message = False, "no plan waiting: call plan_move first"
        else:
            why = self._where.may_stream(self._last_plan["traj"].position[0], self._last_plan["info"]["origin"],
                                         time.monotonic())
            if why is not None:
                response.success, response.message = False, why
            else:
                start_ns = time.time_ns() + round(self.get_parameter("start_delay").value * 1e9)
                self._execute_last(start_ns)
                response.success, response.message = True, f"move {self._move_id} starts: {self._describe(self._last_plan['traj'], self._last_plan['info'])}"
        self.get_logger().info(f"execute: {response.message}")
        return response

    def _on_stop(self, request, response):
        active = self._active
        if active is None:
            response.success, response.message = False, "nothing is moving"
            return response
        traj = active["traj"]
        rate = traj.rate_hz
        elapsed = (time.time_ns() - active["start_ns"]) * 1e-9
        index = max(0, math.ceil((elapsed + STOP_LEAD_S) * rate))  # the tick the stop takes over
        if index >= traj.t.size - 1:
            response.success, response.message = True, "the move is already ending"
            return response
        limits = limits_from_params(params.values(self, LIMIT_PARAMS))
        stop = plan_stop(self._robot, limits, traj, index)
        self._replies.clear()
        self._conn.send(link.ReplaceTail(active["id"], index, stop.joint_position, stop.joint_velocity,
                                         stop.joint_acceleration))
        deadline = time.monotonic() + 2.0
        while not self._replies and time.monotonic() < deadline:
            if self._conn.poll(0.01):
                self._handle(self._conn.recv())
        if not self._replies:
            response.success, response.message = False, "the stream did not answer"
        else:
            reply = self._replies.pop()
            ok, why = reply.ok, reply.reason
            if ok and self._active is not None:
                self._active["traj"] = joined(traj, index, stop)
                # the move changed: publish it again, same start stamp, for the nodes and bags
                self._pending_planned = {"traj": self._active["traj"], "start_ns": active["start_ns"],
                                         "info": self._active_info(), "stopped": True}
                self._planned_wake.trigger()
                response.success = True
                response.message = (f"stopping at {_fmt(stop.position[-1])} m within "
                                    f"{stop.t[-1] - stop.t[0]:.3f} s")
            elif ok:
                response.success, response.message = True, "the move ended meanwhile"
            else:
                response.success, response.message = False, f"stop refused: {why}"
        self.get_logger().info(f"stop: {response.message}")
        return response

    # ------------------------------------------------------------------ auto_tune
    def _on_residual(self, status: DiagnosticStatus) -> None:
        """The monitor's report of a move: evidence for auto_tune, if it is one of ours and good."""
        if not self.get_parameter("auto_tune").value or status.name not in self._my_moves:
            return
        self._my_moves.discard(status.name)
        g = self.get_parameter
        evidence = tuning_evidence({kv.key: kv.value for kv in status.values},
                                   _level(status.level) == _level(DiagnosticStatus.ERROR), status.message,
                                   g("tune.min_fit_quality").value, g("tune.min_amplitude_mm").value)
        if isinstance(evidence, str):
            self.get_logger().info(f"auto_tune: {status.name}: no update, {evidence}")
            return
        self._tune_pending.append((status.name, evidence))
        if self._active is None:
            self._apply_tuning()
        else:
            self.get_logger().info(f"auto_tune: {status.name}: update waits for the running move to end")

    def _apply_tuning(self) -> None:
        """Step natural_frequency and damping_ratio towards the latest good identification, through
        the parameter services' own path (so set_parameters callbacks, ros2 param and bags see it)."""
        if not self._tune_pending or self._active is not None:
            return
        name, ev = self._tune_pending[-1]
        self._tune_pending.clear()
        step = self.get_parameter("tune.max_step").value
        k_old = self.get_parameter("natural_frequency").value
        z_old = self.get_parameter("damping_ratio").value
        k_new, z_new = tuned(k_old, z_old, ev, step)
        results = self.set_parameters([Parameter("natural_frequency", value=float(k_new)),
                                       Parameter("damping_ratio", value=float(z_new))])
        if all(r.successful for r in results):
            self.get_logger().info(
                f"auto_tune: natural_frequency {k_old:.6g} -> {k_new:.6g} rad/s, damping_ratio {z_old:.4g} -> "
                f"{z_new:.4g} (evidence: {name} identified k = {ev.natural_frequency:.6g} rad/s, zeta = "
                f"{ev.damping_ratio:.4g}, R^2 = {ev.r2:.4f}, residual ±{ev.amplitude_mm:.3g} mm; step bound "
                f"{100 * step:g} %)")
        else:
            self.get_logger().warning(f"auto_tune: update refused: {'; '.join(r.reason for r in results)}")

    # ------------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self) -> None:
        s = self._stats.summary()
        stream = DiagnosticStatus(name=f"{self.get_name()}: stream", hardware_id=self.get_fully_qualified_name())
        level, problem = self._stream_state
        stream.level = level
        stream.message = (f"streaming move {self._active['id']}" if self._active else "idle") + \
            (f"; last move: {problem}" if problem else "")
        measured = self._where.fresh(time.monotonic())
        stream.values = [KeyValue(key="streaming", value=str(self._active is not None).lower()),
                         KeyValue(key="planned_trajectory_subscribers",
                                  value=str(self._planned_pub.get_subscription_count())),
                         KeyValue(key="joint_states_fresh", value=str(measured is not None).lower()),
                         KeyValue(key="measured_position", value="" if measured is None else _fmt(measured))] + [
            KeyValue(key=key, value=_num(s.get(key)))
            for key in ("rate_hz", "published", "overruns", "stalls", "longest_stall")
        ] + [KeyValue(key=f"{key}_us", value=_num(s.get(key), 1e6))
             for key in ("lateness_p50", "lateness_p99", "lateness_p999", "lateness_max")]
        result, text, level = self._last_result
        plan = DiagnosticStatus(name=f"{self.get_name()}: last plan", hardware_id=self.get_fully_qualified_name(),
                                level=level, message=f"{result}: {text}" if result != "OK" else text)
        plan.values = [KeyValue(key="result", value=result), KeyValue(key="reason", value=text)]
        if result == "OK" and self._last_plan is not None:
            plan.values += [KeyValue(key=k, value=v) for k, v in self._plan_details(self._last_plan).items()]
        self._diag_pub.publish(DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()),
                                               status=[stream, plan]))

    def close(self) -> None:
        try:
            self._conn.send(link.Quit())
        except (OSError, ValueError):
            pass
        self._proc.join(timeout=5.0)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=2.0)


def path_samples(size: int, rate_hz: float, path_rate_hz: float) -> np.ndarray:
    """Indices of the setpoints plan_move's path keeps: the ones nearest to a ``path_rate_hz`` grid
    from the first, and always the last (the exact end point)."""
    if path_rate_hz >= rate_hz:
        return np.arange(size)
    grid = np.round(np.arange(0.0, (size - 1) / rate_hz, 1.0 / path_rate_hz) * rate_hz).astype(np.int64)
    return np.unique(np.r_[grid[grid < size - 1], size - 1])


def _level(value) -> int:
    """A DiagnosticStatus level as an int (rclpy gives its byte field as bytes)."""
    return value[0] if isinstance(value, (bytes, bytearray)) else int(value)


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _num(value, scale: float = 1.0) -> str:
    if value is None:
        return "nan"
    if isinstance(value, int):
        return str(value)
    return f"{value * scale:.6g}"


def main(args=None) -> None:
    params.run_node(PlannerNode, "planner", args)


if __name__ == "__main__":
    main()
