"""The accelerometer's simulated source: the Orthoglide carrying the flexible object (``core.simulation``),
driven by the setpoints the robot would get (the stream, or the planned trajectory), sampled by the
FA101 model; it also publishes the robot's joint_states and the object's true state."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory

from ...core.lookahead import NEVER
from ...core.simulation import VirtualRig
from ...core.units import NS, axis_name
from ...core.watermark import Watermark
from ...io import trajectory_cdr
from ...io.move_info import MoveInfo, move_name, values_of
from .. import convert, params
from .. import qos as qos_profiles
from .. import status as diag
from ..tap import RawTap, SequenceGaps
from . import params as ap
from .source import FAILURE_SHOWN_S, Source

SIM_PERIOD_S = 0.02  # how often the simulated source takes its setpoints and publishes its batch of samples
SIM_LAG_S = 0.5  # with no move announced or streaming, how far behind the clock the simulation runs
CHUNK_S = 0.05  # s of samples simulated at a time when the rig catches up (joint_states are published between)
STREAM_QUIET_S = 1.0  # awake time without a setpoint after which a stream (or an announced move) is over
INTERLEAVED_S = 1.0  # two steps back of the stream's sequence numbers within this are two streams
JOINT_STATES_LAG_S = 0.02  # joint_states tell where the actuators were this long ago: setpoints sent
# before then have arrived, so the look ahead of the simulation is seldom redone


class SimulatedSource(Source):
    """The simulated rig: its parameters are ``sim.*``; ``sim.follow`` says which setpoints it obeys."""

    def __init__(self, wiring, sensor, robot):
        super().__init__(wiring, sensor)
        node = self._node
        self._robot = robot
        self._lock = threading.Lock()
        home = list(self._param("sim.home"))
        if len(home) != 3:
            raise ValueError(f"sim.home must be a platform position x, y, z (m), got {home}")
        violation = self._robot.check(np.asarray(home, dtype=float))
        if violation is not None:
            raise ValueError(f"sim.home {home} is not a position the robot can be at: {violation}")
        self._rig = VirtualRig(self._robot, ap.rig_config(params.values(node, ap.SIM_PARAMS)), self._sensor, home=home)
        follow = self._param("sim.follow")
        self._joints = list(self._param("sim.joint_names"))
        if len(self._joints) != 3 or len(set(self._joints)) != 3:
            raise ValueError(f"sim.joint_names must name 3 different actuators, got {self._joints}")
        rate = self._param("sim.joint_states_rate_hz")
        self._joint_period_ns = round(NS / rate) if rate > 0 else 0
        self._chunk_ns = round(CHUNK_S * NS)
        if rate > 0:
            # as a robot driver does: reliable, a short queue, on the node's relative joint_states
            self._joint_pub = node.create_publisher(JointState, "joint_states", 10)
        # the simulated object's true relative state, beside what the monitor estimates (object_state)
        self._truth_pub = node.create_publisher(JointState, "sim/object_state", 10)
        self._truth_axis: tuple = (None, "axis")  # (the rig's direction, its joint name)
        self._stream_buf: list = []  # (sent ns, serialized message, sequence number) not yet simulated
        self._stream_gaps = SequenceGaps()
        self._late_seen, self._late_wall = 0, -1e9  # rig.late as diagnostics last saw it, and when it grew
        # event time: the simulation runs up to the newest setpoint while a move streams (core.watermark)
        self._mark = Watermark(round(SIM_LAG_S * NS), STREAM_QUIET_S)
        self._first_seen: tuple | None = None  # (stamp ns, points) of the first stream message received
        self._not_begun: dict = {}  # start ns -> (rate Hz, end ns) of announced moves whose first message is due
        self._last_seq: int | None = None  # the last stream message's publication sequence number
        self._backs: list = []  # when the sequence last stepped back (a new or another publisher)
        self._stream_tap = None
        if follow == "planned_trajectory":
            node.create_subscription(JointTrajectory, "planned_trajectory", self._on_planned, qos_profiles.TRAJECTORY)
        elif follow == "joint_trajectory":
            # raw, taken by the simulation's own thread each period (see tap.RawTap): an executor
            # callback cannot keep up with a 1.5 kHz stream here
            self._stream_tap = RawTap(node.get_name() + "_servo", node.get_namespace(), thread=False)
            self._stream_topic = node.resolve_topic_name("joint_trajectory")
            self._stream_tap.subscribe(JointTrajectory, self._stream_topic, qos_profiles.KHZ, self._on_setpoint)
            # each move's start and end, announced by the planner: until its last setpoint is in, the
            # simulation waits for it however late this process reads the stream
            node.create_subscription(DiagnosticStatus, "planned_move", self._on_move_record, qos_profiles.RECORDS)
        else:
            raise ValueError(f"sim.follow must be one of {', '.join(ap.FOLLOW)}, got {follow!r}")
        self._period_ns = round(1e9 / self._param("rate_hz"))
        self._next_ns = (time.time_ns() // self._period_ns) * self._period_ns
        self._next_joint_ns = 0
        self.detail = (
            f"({self._rig.config.describe()}, servos {self._rig.config.servo_bandwidth_hz:g} Hz"
            f"{' with feed-forward' if self._rig.config.feed_forward else ''}, following {follow})"
        )

    def loops(self) -> list:
        return [("sim", self._loop)]

    def apply(self, names: set, sensor) -> None:
        super().apply(names, sensor)
        if any(n.startswith("sim.") for n in names):
            # the plant changes now, by the clock: the simulation, which runs behind it, takes the change when
            # it gets there, so that what the robot did before still rings until then (``reconfigure_at``)
            config = ap.rig_config(params.values(self._node, ap.SIM_PARAMS))
            with self._lock:
                self._rig.reconfigure_at(time.time_ns(), config, sensor)
            self._log.info(f"simulated plant reconfigured and at rest: {config.describe()}")

    def close(self) -> None:
        if self._stream_tap is not None:
            self._stream_tap.close()

    def _on_planned(self, msg: JointTrajectory) -> None:
        if not msg.points:
            return
        t, pos, vel, acc = convert.trajectory_arrays(msg)
        if pos.shape[1:] != (3,) or vel.shape != pos.shape or acc.shape != pos.shape:
            self._log.warning("planned_trajectory without 3 positions, velocities and accelerations; ignored")
            return
        start_ns = convert.to_ns(msg.header.stamp)
        end_ns = start_ns + round(float(t[-1]) * NS)
        with self._lock:
            simulated = self._rig.simulated_until()
            if end_ns < simulated:  # e.g. the latched move of a session before this node started
                self._log.debug(f"ignoring a move that ended {(simulated - end_ns) * 1e-6:.0f} ms ago")
                return
            late = self._rig.late
            self._rig.add_move(start_ns, t, pos, vel, acc)  # a new move's points already simulated: late
            missed = self._rig.late - late
        if missed:
            self._log.warning(
                f"a move arrived {(simulated - start_ns) * 1e-6:.0f} ms after its start had "
                f"been simulated: the simulated object missed that part of it ({missed} setpoints late)"
            )

    def _on_setpoint(self, _topic: str, data: bytes, info: dict) -> None:
        """A message of the stream takes effect when it was sent (its DDS source timestamp), and the
        drive follows its look-ahead points until the next one (``core.lookahead``): the robot feels
        every stall of the stream longer than the look-ahead, not this host's own delays in receiving
        it (a real drive has a CPU of its own).  Messages are read a batch at a time (``_flush_stream``)."""
        arrived = int(info.get("source_timestamp") or info.get("received_timestamp") or time.time_ns())
        lost = self._stream_gaps.add(info)
        with self._lock:
            self._stream_buf.append((arrived, data, info.get("publication_sequence_number")))
        if lost:
            with self._counters.lock:
                self._counters.setpoints_lost += lost
                self._counters.last_loss_wall = time.monotonic()
            self._log.error(
                f"{lost} setpoints of the stream were lost in transport: the simulated robot "
                "did not feel them, and the move's result is invalid",
                throttle_duration_sec=2.0,
            )

    def _stream_batch(self, buf):
        """The messages of ``buf`` that name every joint once, padded for ``VirtualRig.follow_batch``
        (columns in ``sim.joint_names`` order) with their arrival times; the others are counted as
        malformed."""
        runs, malformed = trajectory_cdr.decode_batch([b[1] for b in buf])
        parts = []
        for indices, sp in runs:
            try:
                if len(set(sp.joint_names)) != len(sp.joint_names) or sp.offsets_ns.shape[1] == 0:
                    raise ValueError("no point, or a joint named twice")
                order = [sp.joint_names.index(n) for n in self._joints]
            except ValueError:
                malformed += indices
                continue
            zeros = np.zeros_like(sp.positions[..., order])
            pick = lambda values: zeros if values is None else values[..., order]
            parts.append(
                (
                    indices,
                    sp.stamps_ns,
                    sp.offsets_ns,
                    sp.positions[..., order],
                    pick(sp.velocities),
                    pick(sp.accelerations),
                )
            )
        if malformed:
            with self._counters.lock:
                self._counters.setpoints_malformed += len(malformed)
        if not parts:
            return None
        n = max(p[2].shape[1] for p in parts)

        def padded(a, fill):
            width = [(0, 0), (0, n - a.shape[1])] + [(0, 0)] * (a.ndim - 2)
            return np.pad(a, width, constant_values=fill)

        arrived = np.array([buf[i][0] for p in parts for i in p[0]], dtype=np.int64)
        return (
            arrived,
            np.concatenate([p[1] for p in parts]),
            np.concatenate([padded(p[2], NEVER) for p in parts]),
            np.concatenate([np.full(len(p[0]), p[2].shape[1]) for p in parts]),
            *(np.concatenate([padded(p[k], 0.0) for p in parts]) for k in (3, 4, 5)),
        )

    def _interleaved(self, seqs) -> bool:
        """Two publishers on the stream topic (graph API) are two streams that may reach this robot; so are
        two steps back of the sequence numbers within INTERLEAVED_S (one publisher's only go up; one
        step back is a restarted stream).  It then follows
        none of them (its drives hold) until INTERLEAVED_S passes without a step back; every message
        meanwhile is counted and refused.  Called with the lock held."""
        now = time.monotonic()
        known = [q for q in seqs if q is not None]
        if known:
            prev = known[0] - 1 if self._last_seq is None else self._last_seq
            backs = int(np.count_nonzero(np.diff(np.array([prev] + known)) <= 0))
            self._last_seq = known[-1]
            self._backs = [t for t in self._backs if now - t < INTERLEAVED_S] + [now] * backs
        c = self._counters
        # two publishers on the stream topic are two streams that may reach this robot: none is followed
        several = self._stream_tap.node.count_publishers(self._stream_topic) > 1
        with c.lock:
            if len(self._backs) >= 2 or several:
                c.last_interleaved_wall = now
            if now - c.last_interleaved_wall >= INTERLEAVED_S:
                return False
            c.setpoints_interleaved += len(seqs)
        self._log.error(
            "two streams reach the simulated robot (their publishers' sequence numbers "
            "interleave): it follows neither and holds; the moves' results are invalid",
            throttle_duration_sec=2.0,
        )
        return True

    def _flush_stream(self) -> None:
        """Messages received so far go to the rig's servos (called with the lock held)."""
        buf, self._stream_buf = self._stream_buf, []
        if not buf:
            return
        batch = self._stream_batch(buf)
        if batch is None:
            return
        self._mark.setpoint(int(batch[0].max()))
        self._missed_starts(batch[1], batch[3])
        if self._interleaved([b[2] for b in buf]):
            return
        if self._rig.simulated_until() >= int(batch[0][0]):
            self._log.warning("setpoints arrived after their time had been simulated", throttle_duration_sec=5.0)
        self._rig.follow_batch(*batch)

    def _missed_starts(self, stamps, counts) -> None:
        """The first message of an announced move (or the first this robot ever received): the
        setpoints due before it never reached this robot (a reader the stream had not matched yet
        when it began, a robot started mid-move, or a loss in transport); called with the lock held."""
        if self._first_seen is None:
            self._first_seen = (int(stamps[0]), int(counts[0]))
        for start in [s for s in self._not_begun if int(stamps.max()) >= s]:
            rate, end = self._not_begun.pop(start)
            first = int(np.argmax(stamps >= start))
            self._missed_start(start, end, rate, int(stamps[first]), int(counts[first]))

    def _never_reached(self) -> None:
        """Announced moves the watermark has given up (no setpoint for quiet_s of this process's own
        awake time past their start) without a single message here: every setpoint of theirs is lost
        to this robot (called with the lock held)."""
        for start in [s for s in self._not_begun if not self._mark.announced(s)]:
            rate, end = self._not_begun.pop(start)
            self._missed_start(start, end, rate, end, 1)

    def _missed_start(self, start: int, end: int, rate: float, first: int, count: int) -> None:
        """Setpoints of the move from ``start`` to ``end`` before its first message here, at ``first``
        with ``count`` points: beyond that message's own look-ahead they are counted as lost (a first
        message past the move's end: that move never streamed, a later one does)."""
        missing = round((first - start) * 1e-9 * rate) + (first == end)
        if first > end or missing <= count - 1:
            return
        with self._counters.lock:
            self._counters.setpoints_lost += missing
            self._counters.last_loss_wall = time.monotonic()
        self._log.error(
            f"the first {missing} setpoints of {move_name(start)} never reached the simulated robot "
            "(the stream began before it had matched this robot, or they were lost): it held its "
            "position meanwhile, and the move's result is invalid"
        )

    def _on_move_record(self, record: DiagnosticStatus) -> None:
        try:
            info = MoveInfo.from_values(values_of(record))
        except ValueError:
            return
        with self._lock:
            self._mark.announce(info.start_ns, info.end_ns)
            # a move not over yet whose stream has not reached this robot: its first message is awaited
            rated = math.isfinite(info.rate_hz) and info.rate_hz > 0
            due = rated and info.end_ns > time.time_ns()
            if due and (self._mark.newest is None or self._mark.newest < info.start_ns):
                self._not_begun[info.start_ns] = (info.rate_hz, info.end_ns)
            elif rated and self._first_seen is not None and info.start_ns < self._first_seen[0] <= info.end_ns:
                # this robot's very first message came in the middle of this move, before its record
                self._missed_start(info.start_ns, info.end_ns, info.rate_hz, *self._first_seen)

    def _loop(self) -> None:
        """The simulated source's one thread: every SIM_PERIOD_S it takes the setpoints that have
        arrived, simulates up to the watermark and publishes the samples, the rig's true state and
        its joint_states.  It sleeps to absolute deadlines; a period it overslept (a busy machine,
        a stopped process) counts as one period of awake time (``Watermark.advance``)."""
        period = SIM_PERIOD_S
        deadline = time.monotonic()
        while not self._stop.is_set():
            deadline += period
            delay = deadline - time.monotonic()
            if delay < -period:  # overslept: start afresh from now
                deadline = time.monotonic()
            elif self._stop.wait(max(0.0, delay)):
                return
            if self._stream_tap is not None:
                self._stream_tap.drain()
            self._simulate(period)

    def _publish_joint_states(self, now_ns: int) -> None:
        """The actuators' actual positions and velocities JOINT_STATES_LAG_S ago, stamped with that time
        (the simulation itself runs behind, so the rig looks ahead through the setpoints it has
        received); called with the lock held."""
        at = now_ns - round(JOINT_STATES_LAG_S * NS)
        state = self._rig.actuators_at(at)
        if state is None:
            return
        pos, vel = state
        self._joint_pub.publish(
            JointState(
                header=Header(stamp=convert.stamp(at)), name=self._joints, position=pos.tolist(), velocity=vel.tolist()
            )
        )

    def _simulate(self, awake_s: float) -> None:
        now = time.time_ns()
        with self._lock:
            self._flush_stream()
            upto = self._mark.advance(now, awake_s)
            self._never_reached()
            self._joint_states_due(now)
        # a rig far behind the clock catches up CHUNK_S of samples at a time, publishing between them, so
        # that its joint_states (from the setpoints, not the simulation) keep coming meanwhile
        while True:
            with self._lock:
                if upto < self._next_ns:
                    return
                end = min(upto, self._next_ns + self._chunk_ns)
                t_ns = np.arange(self._next_ns, end + 1, self._period_ns, dtype=np.int64)
                self._next_ns = int(t_ns[-1]) + self._period_ns
                _, volts, _ = self._rig.samples(t_ns)
                x, v = self._rig.plant.state.tolist()
                if end < upto:  # catching up (not after the last chunk: the next call's come first, as usual)
                    self._joint_states_due(time.time_ns())
            self._publish_samples(t_ns, volts)
            direction = self._rig.config.direction
            if self._truth_axis[0] != direction:
                self._truth_axis = (direction, axis_name(direction) or "axis")
            self._truth_pub.publish(
                JointState(
                    header=Header(stamp=convert.stamp(int(t_ns[-1]))),
                    name=[self._truth_axis[1]],
                    position=[x],
                    velocity=[v],
                )
            )

    def _joint_states_due(self, now: int) -> None:
        """joint_states, when their period has passed (called with the lock held)."""
        if self._joint_period_ns and now >= self._next_joint_ns:
            self._next_joint_ns = now + self._joint_period_ns
            self._publish_joint_states(now)

    def state(self, level, message: str, values: dict) -> tuple:
        """The simulated robot's counters and lag into ``values``; ERROR while it missed setpoints or two
        streams reached it."""
        c, now = self._counters, time.time_ns()
        with self._lock:
            rig, mark = self._rig, self._mark
            actual = rig.actual_positions
            values.update(
                setpoints_received=rig.received,
                setpoints_rejected=rig.rejected,
                setpoints_late=rig.late,
                actuator_positions="" if actual is None else " ".join(f"{x:.9g}" for x in actual),
                lag_s=f"{mark.lag_s(now):.3f}",
                max_lag_s=f"{mark.max_lag_ns * 1e-9:.3f}",
                streaming=str(mark.streaming).lower(),
                plant=rig.config.describe(),
            )
        with c.lock:
            values["setpoints_malformed"] = c.setpoints_malformed
            values["setpoints_lost"] = lost = c.setpoints_lost
            values["setpoints_interleaved"] = interleaved = c.setpoints_interleaved
            interleaving = time.monotonic() - c.last_interleaved_wall < FAILURE_SHOWN_S
        if rig.late > self._late_seen:
            self._late_seen, self._late_wall = rig.late, time.monotonic()
        recent = time.monotonic() - max(c.last_loss_wall, self._late_wall) < FAILURE_SHOWN_S
        if recent and (lost or rig.late):
            level = diag.ERROR
            message += (
                f"; the simulated robot missed setpoints ({lost} lost in transport, {rig.late} arrived "
                "after their time was simulated): the results of those moves are invalid"
            )
        if interleaving:
            level = diag.ERROR
            message += (
                f"; two streams reached the simulated robot ({interleaved} setpoints refused): it followed neither"
            )
        return level, message
