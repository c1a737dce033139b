"""The planner node: plan_move / stop / execute services and the 1.5 kHz setpoint stream.

Planning and services run here; the stream runs in a child process (``stream_process.py``, driven through
``stream_process``) so that nothing in this process can delay a setpoint.  The move itself is
``core.moves.plan_move``; where it starts, ``core.whereabouts``; auto_tune's rules,
``core.calibration``.  Start times are on the system clock (the stream is paced by it), so the
planner does not follow ``use_sim_time``.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.srv import GetPlan
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from ...core.moves import plan_move
from ...core.planning import PlanningError, Trajectory, path_samples
from ...core.units import NS, fmt_point
from ...core.whereabouts import Whereabouts
from ...io import diagnostics as names
from ...io import trajectory_cdr
from ...io.config import (
    LIMIT_KEYS,
    LOOKAHEAD_KEYS,
    ROBOT_KEYS,
    limits_from_params,
    lookahead_from_params,
    robot_from_params,
)
from ...io.move_info import describe, move_id, move_name, record
from .. import convert, params, qos, status
from ..tap import RawTap
from . import params as planner_params
from . import stream_process
from .auto_tune import AutoTune
from .ringing import RingingStart
from .stream_client import ActiveMove, Outcome, StreamProcess

STOP_LEAD_S = 0.02  # how far ahead of the current tick a stop takes over the stream


@dataclass
class Plan:
    """The last successful plan: its trajectory, its start time, what it was planned with."""

    traj: Trajectory
    start_ns: int
    info: dict
    caveat: str | None = None  # core.moves.Move.caveat
    executed: bool = False


class Busy(ValueError):
    """A plan_move while a move streams: refused before any planning (requests are not queued)."""


class PlannerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("planner", **kwargs)
        planner_params.declare(self)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(lambda changes: self._where_params())
        self._joint_names, home = planner_params.joints_and_home(self._p("joint_names"), self._p("home"))
        self._position = home.copy()  # where the last move streamed left the robot
        self._where = Whereabouts(home, bool(self._p("start_at_home")))
        self._where_params()
        self._robot = robot_from_params(params.values(self, ROBOT_KEYS))
        self._last_plan: Plan | None = None
        self._last_result = ("OK", "no plan yet", status.OK)
        self._refused = {"refused": 0, "refused_busy": 0}  # plan_move refusals since start, and of them busy
        self._stream_state = (status.OK, "")  # of the last move: OK, WARN (stalled), ERROR (ended)
        self._pending: tuple | None = None  # (plan, record_only, stopped, stalled_s) to publish
        self._stopping = False  # a stop waits for the stream's answer
        self._guarded: tuple | None = None  # (move id, why) of a move stopped for another stream on its topic

        self._create_interface()
        self._stream = self._start_stream()
        self._hung_wake = self.create_guard_condition(self._on_hung)
        self._stream.watch(self.create_guard_condition(self._stream.drain).trigger, self._hung_wake.trigger)
        self.create_timer(0.5, self._stream.drain)  # a stop's answer that never comes times out
        # one stream per robot: a move streaming when another publisher appears on its topic is stopped
        self._stream_node = self.get_namespace().rstrip("/") + "/" + self.get_name() + "_stream"
        self.create_timer(0.1, self._guard_stream, callback_group=self._stop_group)
        self.create_timer(float(self._p("diagnostics_period")), self._publish_diagnostics)
        # what exists now lives as long as the node: out of the collector's way, so that a full
        # collection during a plan (thousands of objects per path) does not walk it all
        gc.collect()
        gc.freeze()
        self.get_logger().info(
            f"planner ready: plan_move on {self.resolve_service_name('plan_move')}, stream on "
            f"{self.resolve_topic_name('joint_trajectory')} at {self._p('rate_hz'):g} Hz"
        )

    def _create_interface(self) -> None:
        """Its publishers, the taps of joint_states and object_state, its services, auto_tune and the
        rules for moves from a ringing object."""
        self._planned_pub = self.create_publisher(JointTrajectory, "planned_trajectory", qos.TRAJECTORY)
        self._move_pub = self.create_publisher(DiagnosticStatus, "planned_move", qos.RECORDS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # joint_states and object_state arrive at 50 Hz: taken by a thread of their own, the newest of
        # each batch, so that they never wake the executor (see tap.RawTap.subscribe_latest)
        self._state_tap = RawTap(self.get_name() + "_states", self.get_namespace(), 0.02)
        self._state_tap.subscribe_latest(
            JointState, self.resolve_topic_name("joint_states"), qos_profile_sensor_data, self._on_joint_states
        )
        # planned_trajectory is published from this guard condition, after the reply that started it
        self._planned_wake = self.create_guard_condition(self._publish_pending)
        self._diag_wake = self.create_guard_condition(self._publish_diagnostics)  # a plan's, after its reply
        self.create_service(GetPlan, "plan_move", self._on_plan_move, qos_profile=qos.SERVICES)
        # its own callback group: a stop waits for the stream's answer while the node's other callbacks
        # (among them the timer that reads that answer) go on
        self._stop_group = MutuallyExclusiveCallbackGroup()  # stop and the stream guard, one at a time
        self.create_service(Trigger, "stop", self._on_stop, qos_profile=qos.SERVICES, callback_group=self._stop_group)
        self.create_service(Trigger, "execute", self._on_execute, qos_profile=qos.SERVICES)

        self._tuner = AutoTune(self, lambda: self._stream.active is None)
        self._ringing = RingingStart(
            self,
            lambda cb: self._state_tap.subscribe_latest(
                JointState, self.resolve_topic_name("object_state"), qos_profile_sensor_data, cb
            ),
        )
        self.create_service(Trigger, "settle", self._on_settle, qos_profile=qos.SERVICES)

    def _start_stream(self) -> StreamProcess:
        """The stream process, its publisher on joint_trajectory (remapped as this node's names are)."""
        return StreamProcess(
            stream_process.StreamerConfig(
                node_name=self.get_name() + "_stream",
                namespace=self.get_namespace(),
                topic=self.resolve_topic_name("joint_trajectory"),
                joint_names=self._joint_names,
                realtime_priority=int(self._p("realtime_priority")),
            ),
            self.get_logger(),
            self._on_done,
        )

    def _p(self, name: str):
        return self.get_parameter(name).value

    def _limits(self):
        return limits_from_params(params.values(self, LIMIT_KEYS))

    # ------------------------------------------------------------------ parameters
    def _validate_parameters(self, changes):
        new = params.merged(self, ROBOT_KEYS + planner_params.CHECKED, changes)
        why = planner_params.refusal(new)
        if why is None and any(p.name in ROBOT_KEYS for p in changes):
            robot, why = planner_params.robot_at(new, self._where.best_guess(self._position))
            self._robot = robot or self._robot
        return params.accept() if why is None else params.refuse(why)

    def _where_params(self) -> None:
        """The Whereabouts rules' numbers from the parameters (at start-up and after every set)."""
        self._where.timeout, self._where.tolerance = self._p("joint_states_timeout"), self._p("start_tolerance")
        self._where.start_unchecked = bool(self._p("start_unchecked"))

    def _on_joint_states(self, msg: JointState) -> None:
        rho = convert.named_positions(msg, self._joint_names)
        if rho is not None:  # else not our joints, or no positions
            self._where.measure(self._robot.forward(rho), time.monotonic())

    # ------------------------------------------------------------------ planning
    def _plan(self, request) -> Plan:
        """The move a request asks for, planned and checked; ValueError (or PlanningError) says why not."""
        if self._stream.active is not None:
            raise Busy(
                f"move {self._stream.active.id} is streaming; call stop or wait for it to end (requests are not queued)"
            )
        others = self._other_streams()
        if others:
            raise ValueError(
                f"another node publishes on {self.resolve_topic_name('joint_trajectory')}: "
                f"{', '.join(others)}; one stream per robot"
            )
        goal, start = convert.plan_request_points(request, self._p("frame_id"))
        current, origin = self._where.start_of(start, time.monotonic())
        length = float(np.linalg.norm(goal - current))
        if length < self._p("min_distance"):
            raise ValueError(
                f"zero-length move: the goal is {length:.3g} m from the start {fmt_point(current)} m "
                f"(min_distance {self._p('min_distance'):g} m)"
            )
        k, zeta, profile = self._p("natural_frequency"), self._p("damping_ratio"), self._p("profile")

        def attempt(margin_s):
            start_ns, state, axis, note = self._ringing.initial_for(profile, self._p("start_delay"), k, zeta, margin_s)
            move = plan_move(
                self._robot,
                self._limits(),
                current,
                goal,
                profile,
                settings=planner_params.move_settings(self._p, state, axis),
            )
            if start_ns is not None:  # from the object's predicted swing: ready before that start
                self._ringing.in_time(start_ns)
            return start_ns, note, move

        start_ns, note, move = self._ringing.planned_in_time(attempt)
        traj = move.trajectory  # at most max_duration long: plan_move checks it before planning and after
        if note:
            self.get_logger().info(f"plan_move: planned from {note['start_state']}")
        return Plan(traj, start_ns or self._start_ns(), {**move.info, "origin": origin, **note}, move.caveat)

    def _start_ns(self) -> int:
        return time.time_ns() + round(self._p("start_delay") * NS)

    def _on_plan_move(self, request, response):
        """Plan (and with auto_execute start) a move; its path, empty when refused."""
        frame = self._p("frame_id")
        try:
            plan = self._plan(request)
        except (PlanningError, ValueError) as exc:  # (Unknown is a ValueError)
            self.get_logger().warning(f"plan_move refused: {exc}")
            self._last_result = ("refused", str(exc), status.WARN)
            self._refused["refused"] += 1
            self._refused["refused_busy"] += isinstance(exc, Busy)
            self._diag_wake.trigger()
            response.plan = convert.path_message(frame, self.get_clock().now().nanoseconds, [], np.empty((0, 3)))
            return response
        traj, desc, level = plan.traj, describe(plan.traj, plan.info), status.OK
        if plan.caveat:
            self.get_logger().warning(plan.caveat)
            level, desc = status.WARN, desc + "; non-integer n: residual oscillation expected"
        self._last_plan, self._last_result = plan, ("OK", desc, level)
        if self._p("auto_execute"):
            self._execute_last(plan.start_ns)  # planned_trajectory follows the reply
        self.get_logger().info(f"plan_move: {desc}")
        self._diag_wake.trigger()
        keep = path_samples(traj.t.size, traj.rate_hz, self._p("path_rate_hz"))
        response.plan = convert.path_message(
            frame, plan.start_ns, convert.stamps_ns(plan.start_ns, traj.t[keep], traj.t[0]), traj.position[keep]
        )
        return response

    def _execute_last(self, start_ns: int) -> ActiveMove:
        """Stream the last plan from ``start_ns``; its records are published after this callback."""
        plan = self._last_plan
        plan.executed, plan.start_ns = True, start_ns
        self._tuner.expect(move_name(start_ns))
        self._where.moved, self._where.left_at = True, None  # the robot moves: no rest to rely on
        active = self._stream.start(
            plan.traj,
            start_ns,
            plan.info,
            self._p("max_skip"),
            self._p("max_stall"),
            lookahead=lookahead_from_params(params.values(self, LOOKAHEAD_KEYS)),
            stop_with=(self._robot, self._limits()),
        )
        self._publish_later(plan)
        return active

    def _publish_later(
        self, plan: Plan, record_only: bool = False, stopped: bool = False, stalled_s: float = 0.0
    ) -> None:
        self._pending = (plan, record_only, stopped, stalled_s)
        self._planned_wake.trigger()  # runs after the executor has sent the reply of this callback

    def _publish_pending(self) -> None:
        if self._pending is None:
            return
        (plan, record_only, stopped, stalled_s), self._pending = self._pending, None
        if not record_only:  # bytes: ~50x faster than rclpy messages
            self._planned_pub.publish(trajectory_cdr.encode_move(plan.start_ns, self._joint_names, plan.traj))
        self._move_pub.publish(
            status.move_record(
                record(plan.traj, plan.start_ns, plan.info, stopped, stalled_s), self.get_fully_qualified_name()
            )
        )

    def _on_done(self, move: ActiveMove, out: Outcome) -> None:
        """The stream has ended ``move``: where the robot is now, and how the stream went."""
        self._position = move.traj.position[out.last_index].copy()
        self._where.left(self._position, time.monotonic())
        self._ringing.moved_until = out.end_ns
        self._stream_state = (out.level, out.text if out.level else "")
        if self._guarded is not None and self._guarded[0] == move.id:  # stopped for another stream
            self._stream_state = (status.ERROR, f"{self._guarded[1]}; {out.text}")
        self._guarded = None
        if out.level == status.ERROR:  # ended held: its record again, with the real, earlier end
            self.get_logger().error(out.text)
            self._publish_later(
                Plan(out.held, move.start_ns, move.info), record_only=True, stopped=True, stalled_s=out.stalled_s
            )
        elif out.level == status.WARN:  # felt by the robot: its record again, saying how far the stream fell behind
            self.get_logger().warning(out.text)
            self._publish_later(Plan(move.traj, move.start_ns, move.info), record_only=True, stalled_s=out.stalled_s)
        else:
            self.get_logger().info(out.text)
        self._tuner.apply()

    def _on_execute(self, request, response):
        plan, active = self._last_plan, self._stream.active
        if self._p("auto_execute"):
            response.success, response.message = False, "auto_execute is true: plans start at once"
        elif active is not None:
            response.success, response.message = False, f"move {active.id} is streaming"
        elif plan is None or plan.executed:
            response.success, response.message = False, "no plan waiting: call plan_move first"
        else:
            why = self._where.may_stream(plan.traj.position[0], plan.info["origin"], time.monotonic())
            start_ns, why = self._ringing.execute_at(plan.info, plan.start_ns, self._start_ns(), why)
            if why is not None:
                response.success, response.message = False, why
            else:
                active = self._execute_last(start_ns)
                response.success = True
                response.message = f"move {active.id} starts: {describe(plan.traj, plan.info)}"
        self.get_logger().info(f"execute: {response.message}")
        return response

    def _on_settle(self, request, response):
        """Still a ringing object by moving the robot (out and back, along the object's axis)."""
        try:
            if self._stream.active is not None:
                raise ValueError(f"move {self._stream.active.id} is streaming")
            # with beam.modes, the beam's (its model built once, not within each timed attempt: ~90 ms)
            flex = planner_params.move_settings(self._p).flexibility
            start_ns, traj, info = self._ringing.planned_in_time(
                lambda margin_s: self._ringing.settle(
                    self._robot,
                    self._limits(),
                    lambda: self._where.start_of(None, time.monotonic()),
                    self._p("natural_frequency"),
                    self._p("damping_ratio"),
                    tolerance_m=self._p("residual_tolerance_mm") * 1e-3,
                    start_delay=self._p("start_delay"),
                    rate_hz=self._p("rate_hz"),
                    margin_s=margin_s,
                    max_duration=self._p("max_duration"),
                    uncertainty=self._p("settle.frequency_uncertainty"),
                    flex=flex,
                )
            )
        except (PlanningError, ValueError) as exc:
            response.success, response.message = False, f"settle refused: {exc}"
        else:
            self._last_plan = Plan(traj, start_ns, info)
            active = self._execute_last(start_ns)
            response.success, response.message = True, f"move {active.id}: {info['start_state']}"
        self.get_logger().info(f"settle: {response.message}")
        return response

    async def _on_stop(self, request, response):
        """Stop the streaming move on the shortest stop within the limits; answered when the stream
        has taken the new tail (the executor goes on meanwhile), one stop at a time."""
        response.success, response.message = await self._stop_move()
        self.get_logger().info(f"stop: {response.message}")
        return response

    async def _stop_move(self) -> tuple[bool, str]:
        if self._stopping:
            return False, "a stop is already under way"
        self._stopping = True
        try:
            ok, text, active = await self._stream.stop(self._robot, self._limits(), STOP_LEAD_S)
        finally:
            self._stopping = False
        if active is not None:  # the move changed: published again, same start stamp, for the nodes and bags
            self._publish_later(Plan(active.traj, active.start_ns, active.info, executed=True), stopped=True)
        return ok, text

    def _on_hung(self) -> None:
        """The watchdog saw the stream process stop making progress, or go on again: said at once."""
        hung = self._stream.hung_text()
        if hung is not None:
            self.get_logger().error(hung)
        elif self._stream.active is not None:
            self.get_logger().warning(f"the stream process goes on with move {self._stream.active.id}")
        self._publish_diagnostics()

    def _other_streams(self) -> list[str]:
        """The publishers other than this planner's stream on its stream topic (graph API), by node
        name; one whose node the graph does not know yet by its endpoint GID."""
        topic, own = self.resolve_topic_name("joint_trajectory"), self._stream.gid
        others = set()
        for i in self.get_publishers_info_by_topic(topic):
            name = i.node_namespace.rstrip("/") + "/" + i.node_name
            if (own and tuple(i.endpoint_gid) == own) or (not own and name == self._stream_node):
                continue
            others.add(
                name
                if "_UNKNOWN_" not in name
                else "a node not yet named (endpoint " + "".join(f"{b:02x}" for b in i.endpoint_gid[:12]) + ")"
            )
        return sorted(others)

    async def _guard_stream(self) -> None:
        """While a move streams, another publisher on its topic stops it (the robot would follow both)."""
        if self._stream.active is None or self._stopping:
            return
        others = self._other_streams()
        if not others:
            return
        why = (
            f"another node publishes on {self.resolve_topic_name('joint_trajectory')}: {', '.join(others)}; "
            f"one stream per robot: stopping move {self._stream.active.id}"
        )
        self.get_logger().error(why)
        self._guarded = (self._stream.active.id, why)
        _ok, text = await self._stop_move()
        self.get_logger().error(f"stop: {text}")

    # ------------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self) -> None:
        active, me, (level, problem) = self._stream.active, self.get_fully_qualified_name(), self._stream_state
        hung = self._stream.hung_text()
        measured = self._where.fresh(time.monotonic())
        values = {
            **self._stream.values(),
            "planned_trajectory_subscribers": self._planned_pub.get_subscription_count(),
            "joint_states_fresh": str(measured is not None).lower(),
            "object_state_ignored": self._ringing.implausible,
            "measured_position": "" if measured is None else fmt_point(measured),
        }
        if hung is not None:
            stream = status.status(names.name(self.get_name(), names.STREAM), me, status.ERROR, f"hung: {hung}", values)
        else:
            stream = status.status(
                names.name(self.get_name(), names.STREAM),
                me,
                level,
                (f"streaming move {active.id}" if active else "idle") + (f"; last move: {problem}" if problem else ""),
                values,
            )
        result, text, level = self._last_result
        values, plan = {"result": result, "reason": text, **self._refused, **self._tuner.values()}, self._last_plan
        if result == "OK" and plan is not None:
            values.update(
                {
                    "move_start": move_id(plan.start_ns),
                    "executed": str(plan.executed).lower(),
                    **plan.info,
                    "duration_s": f"{plan.traj.profile.duration:.9g}",
                    "distance_m": f"{plan.traj.profile.distance:.9g}",
                }
            )
        last = status.status(
            names.name(self.get_name(), names.LAST_PLAN),
            me,
            level,
            f"{result}: {text}" if result != "OK" else text,
            values,
        )
        self._diag_pub.publish(status.array(self, [stream, last]))

    def close(self) -> None:
        self._state_tap.close()
        self._stream.close()


def main(args=None) -> None:
    params.run_node(PlannerNode, "planner", args)


if __name__ == "__main__":
    main()
