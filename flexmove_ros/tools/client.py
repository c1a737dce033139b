"""A small synchronous client of the flexmove nodes, for the tools that drive them (demo, calibrate)."""

from __future__ import annotations

import os
import random
import sys
import time
from dataclasses import dataclass

from ..core.units import stamp_ns

ISOLATION_KEYS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")


_CLAIMS: dict = {}  # domain -> the open lock file that claims it for this process


def claim_domain(lo: int, hi: int) -> int:
    """A ROS domain in [lo, hi], chosen at random among those no other process on this machine has
    claimed: each claim is an exclusive lock on a file in the temporary folder, held while this
    process lives (or until ``release_domain``), so that two tools, or two test workers, running at
    once never share a domain."""
    import fcntl
    import tempfile

    ids = list(range(int(lo), int(hi) + 1))
    random.SystemRandom().shuffle(ids)
    for domain in ids:
        if domain in _CLAIMS:
            continue
        fh = open(os.path.join(tempfile.gettempdir(), f"flexmove-ros-domain-{domain}.lock"), "a")  # noqa: SIM115 - held open for as long as the domain is claimed (its lock)
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        _CLAIMS[domain] = fh
        return domain
    raise RuntimeError(f"every ROS domain in {lo}..{hi} is claimed by another process on this machine")


def release_domain(domain: int) -> None:
    fh = _CLAIMS.pop(int(domain), None)
    if fh is not None:
        fh.close()


def isolated_env(lo: int, hi: int, join: bool = False) -> dict:
    """A copy of the environment on a ROS domain in [lo, hi] of this process's own (``claim_domain``),
    discovery kept on this machine, for the node processes a tool starts; ``join``: this process uses
    that domain too (before ``rclpy.init``)."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(claim_domain(lo, hi))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    if join:
        os.environ.update({k: env[k] for k in ISOLATION_KEYS})
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
    return env


def plan_request(goal, frame_id: str = ""):
    """A plan_move request to ``goal`` (m) from the current position (an empty frame_id: the
    planner's own frame)."""
    from nav_msgs.srv import GetPlan

    req = GetPlan.Request()
    req.goal.header.frame_id = frame_id
    req.goal.pose.position.x, req.goal.pose.position.y, req.goal.pose.position.z = map(float, goal)
    return req


def path_setpoints(path, rate_hz: float) -> int:
    """How many setpoints the move of a plan_move path streams at ``rate_hz``: the path is sampled
    (``path_rate_hz``) but keeps the first and the last setpoint, so its stamps span the move."""
    if not path.poses:
        return 0
    return round((stamp_ns(path.poses[-1].header.stamp) - stamp_ns(path.poses[0].header.stamp)) * 1e-9 * rate_hz) + 1


class ClientError(RuntimeError):
    """A node that does not answer, or refuses what it is asked."""


@dataclass(frozen=True)
class Seen:
    """One diagnostics status as a tool saw it: its level, message, values and the array's stamp (ns)."""

    level: int
    message: str
    values: dict
    stamp_ns: int


class Watcher:
    """What the nodes say of themselves, as every tool reads it: one subscription to ``/diagnostics``
    keeping each status's newest ``Seen`` by name, and, with ``records``, one to ``planned_move``
    keeping each move's record (``io.move_info.MoveInfo``) by name.  ``on_status(hook)`` has
    ``hook(name, seen)`` called for every status as it arrives (a consumer that keeps more than the
    newest)."""

    def __init__(self, node, records: bool = False, depth: int = 50):
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

        from ..nodes import qos

        self.seen: dict[str, Seen] = {}
        self.moves: dict = {}
        self._hooks: list = []
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, depth)
        if records:
            node.create_subscription(DiagnosticStatus, "planned_move", self._on_record, qos.RECORDS)

    def on_status(self, hook) -> None:
        self._hooks.append(hook)

    def status(self, part: str, since_ns: int | None = None) -> Seen | None:
        """The newest status that is a ``part`` status (``io.diagnostics``), stamped at or after
        ``since_ns`` if given; None if there is none."""
        from ..io.diagnostics import is_part

        got = [s for name, s in self.seen.items() if is_part(name, part)]
        got = [s for s in got if since_ns is None or s.stamp_ns >= since_ns]
        return max(got, key=lambda s: s.stamp_ns, default=None)

    def values(self, part: str) -> dict:
        """The newest ``part`` status's values ({} before any)."""
        seen = self.status(part)
        return {} if seen is None else seen.values

    def _on_diag(self, arr) -> None:
        from ..io.move_info import level_of, values_of

        stamp = stamp_ns(arr.header.stamp)
        for st in arr.status:
            seen = self.seen[st.name] = Seen(level_of(st.level), st.message, values_of(st), stamp)
            for hook in self._hooks:
                hook(st.name, seen)

    def _on_record(self, st) -> None:
        from ..io.move_info import MoveInfo, values_of

        try:
            self.moves[st.name] = MoveInfo.from_values(values_of(st))
        except ValueError:
            pass


class NodeClient:
    """Calls services and sets or gets parameters of other nodes, spinning its own node meanwhile.

    ``check`` (optional) is called while waiting, e.g. to notice that a node process has ended.
    ``watch`` is the node's ``Watcher`` (with the planned_move records), made on first use.
    """

    def __init__(self, node, check=None, error=ClientError, step: float = 0.05):
        self.node = node
        self._check = check
        self._error = error
        self._step = step  # s, the longest a spin waits for work before the predicate is asked again
        self._watch: Watcher | None = None

    @property
    def watch(self) -> Watcher:
        if self._watch is None:
            self._watch = Watcher(self.node, records=True)
        return self._watch

    def spin_until(self, predicate, timeout: float, what: str) -> None:
        import rclpy

        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return
            rclpy.spin_once(self.node, timeout_sec=self._step)
            if self._check is not None:
                self._check()
        if not predicate():
            raise self._error(f"timed out waiting for {what}")

    def call(self, srv_type, name: str, request, timeout: float = 20.0, wait: float = 30.0):
        cli = self.node.create_client(srv_type, name)
        try:
            self.spin_until(cli.service_is_ready, wait, f"service {name} (is the node running?)")
            fut = cli.call_async(request)
            self.spin_until(fut.done, timeout, f"{name} to answer")
            return fut.result()
        finally:
            self.node.destroy_client(cli)

    def get_params(self, target: str, names, wait: float = 30.0) -> dict:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        names = list(names)
        res = self.call(GetParameters, f"/{target}/get_parameters", GetParameters.Request(names=names), wait=wait)
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}

    def get_param(self, target: str, name: str, wait: float = 30.0):
        return self.get_params(target, [name], wait)[name]

    def set_params(self, target: str, **values) -> None:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        bad = [r.reason for r in self.call(SetParameters, f"/{target}/set_parameters", req).results if not r.successful]
        if bad:
            raise self._error(f"{target} refused {values}: {'; '.join(bad)}")

    def plan_move(self, goal, what: str, service: str = "plan_move", retries: int = 1, pause_s: float = 1.0, say=None):
        """plan_move's reply for a move to ``goal`` (m) with a path.  A refusal is asked again ``retries``
        times after ``pause_s`` (a busy moment: a stream still ending, joint_states late, planning slower
        than its margin), each said with ``say`` (default: on stderr); the last one raises this client's
        error with ``what`` and the planner's reason (from its "last plan" diagnostics, published as it
        refuses)."""
        from nav_msgs.srv import GetPlan

        from ..io.diagnostics import LAST_PLAN

        last_plan = lambda: self.watch.values(LAST_PLAN)
        for attempt in range(retries + 1):
            before = _refusals(last_plan())
            resp = self.call(GetPlan, service, plan_request(goal))
            if resp.plan.poses:
                return resp
            try:
                self.spin_until(
                    lambda: last_plan().get("result") == "refused" and _refusals(last_plan()) > before,
                    3.0,
                    "the planner's diagnostics",
                )
                reason = last_plan().get("reason", "")
            except self._error:
                reason = "(no diagnostics from the planner: see its log)"
            if attempt < retries:
                (say or _stderr)(f"plan_move refused {what}: {reason}; asking again in {pause_s:g} s")
                until = time.monotonic() + pause_s
                self.spin_until(lambda: time.monotonic() >= until, pause_s + 1.0, "")
        raise self._error(f"plan_move refused {what}: {reason}")


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _refusals(values: dict | None) -> int:
    """The planner's count of refused plan_move requests in its diagnostics (-1 before any)."""
    try:
        return int((values or {}).get("refused", -1))
    except ValueError:
        return -1
