"""Helpers for tests that run real nodes over real DDS, isolated on a random local domain."""

from __future__ import annotations

import atexit
import contextlib
import os
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from flexmove_ros.io.diagnostics import STREAM, is_part
from flexmove_ros.io.diagnostics import latest as latest_status  # noqa: F401 - the tests import it from here
from flexmove_ros.tools.client import NodeClient
from flexmove_ros.tools.procs import Proc, node_command


def isolate() -> int:
    """This process on a ROS domain no other process here uses, discovery kept on this machine
    (``client.isolated_env``: test workers, a demo or a benchmark running at the same time never share
    one; call before rclpy.init), the kilohertz topics' depth as every node has it; the domain this
    process claimed before is released."""
    from flexmove_ros.nodes.qos import deep_queues
    from flexmove_ros.tools.client import isolated_env, release_domain

    old = os.environ.get("ROS_DOMAIN_ID")
    domain = int(isolated_env(1, 100, join=True)["ROS_DOMAIN_ID"])
    if old and old.isdigit() and int(old) != domain:
        release_domain(int(old))
    deep_queues()  # as every node does: the kilohertz topics' depth holds in this test's readers too
    return domain


@contextlib.contextmanager
def rclpy_here():
    """rclpy in this process, on a domain of its own (``isolate``), shut down at the end."""
    isolate()
    rclpy.init()
    try:
        yield
    finally:
        rclpy.shutdown()


@contextlib.contextmanager
def node_here(cls):
    """A node of ``cls`` with its defaults in this process (inside ``rclpy_here``), closed and
    destroyed at the end."""
    node = cls()
    try:
        yield node
    finally:
        if hasattr(node, "close"):
            node.close()
        node.destroy_node()


_STARTED: list = []  # every NodeProcess of this test run, for stop_all()


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to now (for an accelerometer's UDP source)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop_all() -> None:
    """End every NodeProcess still running: a fixture whose teardown failed half-way must not
    leave its nodes (and their stream processes) running for the rest of the run."""
    for node in _STARTED:
        node.stop()


atexit.register(stop_all)


class NodeProcess(Proc):
    """A node run as ``python -m module --ros-args ...`` in a session of its own, its output in
    ``log_path``; ``stop`` ends it with SIGINT, then SIGKILL to everything it started (``tools.procs``,
    the one way the tools and the tests start and end processes)."""

    def __init__(self, module: str, ros_args=(), log_path=None):
        super().__init__(node_command(module, ros_args=ros_args), capture=False, log_path=log_path)
        self._stopped = False
        _STARTED.append(self)

    def stop(self, timeout: float = 10.0) -> int:
        if not self._stopped:
            self._stopped = True
            self.end(timeout)
        return self.proc.returncode


RELIABLE = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class RawBox:
    """Messages taken in serialized form by a RawTap (fast enough for kHz streams even on a loaded
    machine) and deserialized only when the test looks at them."""

    def __init__(self, msg_type):
        import threading

        self._type = msg_type
        self._raw: list = []
        self._sent: list = []  # each message's DDS source timestamp (ns): when its publisher wrote it
        self._lock = threading.Lock()
        self.stopped = False  # ``stop``: what arrives after is dropped (a tap cannot unsubscribe)

    def stop(self) -> None:
        self.stopped = True

    def sink(self, _topic, data, info) -> None:
        if self.stopped:
            return
        with self._lock:
            self._raw.append(data)
            self._sent.append(info.get("source_timestamp") or 0)

    def clear(self) -> None:
        with self._lock:
            self._raw.clear()
            self._sent.clear()

    def sent_ns(self):
        """When each message was published (DDS source timestamps, ns), as an int64 array."""
        import numpy as np

        with self._lock:
            return np.array(self._sent, dtype=np.int64)

    def __len__(self) -> int:
        return len(self._raw)

    def setpoints(self, since: int = 0) -> list:
        """JointTrajectory messages as the rig takes them (``VirtualRig.follow``): (stamp ns, offsets ns,
        positions, velocities, accelerations), every point, look-ahead included."""
        from flexmove_ros.io.trajectory_cdr import decode_setpoints

        with self._lock:
            raw = list(self._raw[since:])
        out = []
        for r in raw:
            m = decode_setpoints(r)
            out.append(
                (
                    m.stamp_ns,
                    m.offsets_ns[0],
                    m.positions[0],
                    None if m.velocities is None else m.velocities[0],
                    None if m.accelerations is None else m.accelerations[0],
                )
            )
        return out

    def messages(self) -> list:
        from rclpy.serialization import deserialize_message

        with self._lock:
            raw = list(self._raw)
        return [deserialize_message(r, self._type) for r in raw]

    def __iter__(self):
        return iter(self.messages())

    def __getitem__(self, i):
        """One message, or a list of them for a slice (an assertion's message may show the last few)."""
        from rclpy.serialization import deserialize_message

        with self._lock:
            picked = self._raw[i]
        if isinstance(i, slice):
            return [deserialize_message(r, self._type) for r in picked]
        return deserialize_message(picked, self._type)

    def __eq__(self, other):
        return self.messages() == list(other)


class Probe(Node):
    """A test-side node: record topics, call services, set parameters."""

    def __init__(self, name="probe"):
        super().__init__(name)
        self.received: dict[str, list] = {}

    def record(self, msg_type, topic, qos=RELIABLE):
        box = self.received.setdefault(topic, [])
        self._subs = getattr(self, "_subs", {})
        self._subs[topic] = self.create_subscription(msg_type, topic, box.append, qos)
        return box

    def record_raw(self, msg_type, topic, qos=RELIABLE) -> RawBox:
        """Record a kHz topic through a RawTap (see flexmove_ros.nodes.tap)."""
        from flexmove_ros.nodes.tap import RawTap

        if getattr(self, "_tap", None) is None:
            self._tap = RawTap(self.get_name() + "_tap")
        box = RawBox(msg_type)
        self._tap.subscribe(msg_type, self.resolve_topic_name(topic), qos, box.sink)
        return box

    def destroy_node(self):
        if getattr(self, "_tap", None) is not None:
            self._tap.close()
            self._tap = None
        return super().destroy_node()

    def forget(self, topic) -> None:
        """Stop recording ``topic``: a kHz stream left running crowds this node's executor, and a
        large service response that is not acknowledged in time is dropped by the middleware."""
        sub = getattr(self, "_subs", {}).pop(topic, None)
        if sub is not None:
            self.destroy_subscription(sub)

    def matched(self, topic: str, node_name: str, publishers=()) -> bool:
        """``node_name`` subscribes to ``topic`` and each of ``publishers`` has matched every subscription
        of it (a count alone is met by this probe's own subscriptions, before the node under test is up)."""
        subs = self.get_subscriptions_info_by_topic(topic)
        return any(i.node_name == node_name for i in subs) and all(
            p.get_subscription_count() >= len(subs) for p in publishers
        )

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.01)

    @property
    def client(self) -> NodeClient:
        """This node's service and parameter client (``tools.client``, the tools' own), failing a test
        with AssertionError."""
        if getattr(self, "_client", None) is None:
            self._client = NodeClient(self, error=AssertionError, step=0.01)
        return self._client

    def spin_until(self, predicate, timeout: float) -> bool:
        try:
            self.client.spin_until(predicate, timeout, "")
        except AssertionError:
            return False
        return True

    def call(self, srv_type, name, request, timeout=10.0):
        return self.client.call(srv_type, name, request, timeout=timeout, wait=timeout)

    def set_params(self, node, **values):
        """Each parameter's SetParametersResult (a refusal is returned, not raised)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return self.call(SetParameters, f"/{node}/set_parameters", req).results

    def get_param(self, node, name):
        return self.client.get_param(node, name, wait=10.0)


def wait_planner_sees(probe, subscribers: int, timeout: float = 30.0, stream: int = 0, measured: bool = True) -> None:
    """Until the planner's planned_trajectory has ``subscribers`` matched subscriptions (from its
    diagnostics), and its joint_trajectory stream ``stream`` subscribers besides this probe's (the
    simulated robot obeys the stream): a move planned before discovery has finished reaches late
    joiners late.  ``measured``: and the planner has fresh joint_states (it knows where the robot is)."""
    from diagnostic_msgs.msg import DiagnosticArray

    seen = {"n": -1, "fresh": False, "matched": -1}

    def on_diag(arr):
        for st in arr.status:
            if is_part(st.name, STREAM):
                for kv in st.values:
                    if kv.key == "planned_trajectory_subscribers":
                        seen["n"] = int(kv.value)
                    elif kv.key == "joint_states_fresh":
                        seen["fresh"] = kv.value == "true"
                    elif kv.key == "stream_subscribers":
                        seen["matched"] = int(kv.value)

    sub = probe.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    try:
        assert probe.spin_until(lambda: seen["n"] >= subscribers and (seen["fresh"] or not measured), timeout), (
            f"the planner sees {seen['n']} planned_trajectory subscribers, not {subscribers}"
            + ("" if seen["fresh"] or not measured else ", and no fresh joint_states")
        )
        if stream:
            assert probe.spin_until(lambda: probe.count_subscribers("/joint_trajectory") >= stream, timeout), (
                f"{probe.count_subscribers('/joint_trajectory')} joint_trajectory subscribers, not {stream}"
            )
            # the graph shows a subscription before the stream's publisher has matched it, and a move
            # streamed meanwhile would reach it late: until the publisher says it has matched them all
            seen["matched"] = -1
            assert probe.spin_until(lambda: seen["matched"] >= probe.count_subscribers("/joint_trajectory"), timeout), (
                f"the stream has matched {seen['matched']} of "
                f"{probe.count_subscribers('/joint_trajectory')} subscribers"
            )
    finally:
        probe.destroy_subscription(sub)


class Driver:
    """A stand-in robot driver for tests that run the planner without a simulated robot: it
    publishes ``joint_states`` (50 Hz, from its own thread) at the last setpoint the stream sent, as
    a drive that follows perfectly would, and at ``home`` before any."""

    def __init__(
        self,
        robot,
        home,
        joint_names=("actuator_x", "actuator_y", "actuator_z"),
        topic="/joint_states",
        stream="/joint_trajectory",
    ):
        import threading

        import numpy as np
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Header
        from trajectory_msgs.msg import JointTrajectory

        from flexmove_ros.io import trajectory_cdr
        from flexmove_ros.nodes.tap import RawTap

        self._names = list(joint_names)
        self._position = [float(x) for x in robot.inverse(np.asarray(home, dtype=float))]
        self._last = None
        self._lock = threading.Lock()
        self._decode = trajectory_cdr.decode
        self.node = rclpy.create_node("test_driver")
        self._pub = self.node.create_publisher(JointState, topic, 10)
        self._msg, self._header = JointState, Header
        self._tap = RawTap("test_driver_tap")
        self._tap.subscribe(JointTrajectory, stream, RELIABLE, self._sink)
        self.node.create_timer(0.02, self._publish)
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._executor.spin, daemon=True)
        self._thread.start()

    def _sink(self, _topic, data, _info) -> None:
        with self._lock:
            self._last = data

    def _publish(self) -> None:
        with self._lock:
            data, self._last = self._last, None
        if data is not None:
            msg = self._decode(data)
            order = [msg.joint_names.index(n) for n in self._names]
            self._position = [msg.points[0].positions[i] for i in order]
        self._pub.publish(
            self._msg(
                header=self._header(stamp=self.node.get_clock().now().to_msg()),
                name=self._names,
                position=list(self._position),
            )
        )

    def close(self) -> None:
        self._tap.close()
        self._executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()


@contextlib.contextmanager
def loop_probe(procs: dict):
    """A probe of a started planner + accelerometer + monitor set (``procs``, after ``isolate`` and
    ``rclpy.init``): once the monitor filters samples and the planner sees the monitor and the robot,
    ``(probe, residual_oscillation statuses, state)`` with the stream (raw) and /diagnostics recorded;
    afterwards every node is stopped and must have exited 0."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import Imu
    from trajectory_msgs.msg import JointTrajectory

    probe = Probe()
    statuses = probe.record(DiagnosticStatus, "residual_oscillation", LATCHED)
    filtered = probe.record(Imu, "accel_filtered")
    assert probe.spin_until(lambda: len(filtered) > 50, 30), procs["accelerometer"].log() + procs["monitor"].log()
    probe.forget("accel_filtered")
    wait_planner_sees(probe, 1, stream=1)  # the monitor; the simulated robot on the stream
    state = {
        "procs": procs,
        "stream": probe.record_raw(JointTrajectory, "joint_trajectory"),
        "diags": probe.record(DiagnosticArray, "/diagnostics"),
    }
    try:
        yield probe, statuses, state
    finally:
        probe.destroy_node()
        rclpy.shutdown()
        for p in procs.values():
            p.stop()
    for name, p in procs.items():
        assert p.proc.returncode == 0, name + p.log()[-2000:]
