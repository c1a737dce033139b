"""``flexmove bench plan``: plan_move round trips for the default path beside the every-setpoint
baseline and the optimal profile, and the encoding of ``planned_trajectory`` against rclpy messages."""

from __future__ import annotations

import sys
import time

import numpy as np

from ..client import plan_request
from ..procs import Proc, node_command
from .common import isolated_env, percentiles, print_table

PLAN_GOAL = (0.205, 0.0, 0.0)


def bench_plan(calls: int) -> int:
    """plan_move round trips from an rclpy client in another process: the default path (setpoints at
    ``path_rate_hz``) against the baseline of a path with every setpoint (``path_rate_hz`` = the
    control rate), two planners of the same run with their calls interleaved, beside an empty service
    call (stop, nothing moving) on the first."""
    planners = _start_planners()
    try:
        timed = _time_calls(calls)
    finally:
        for proc in planners.values():
            proc.end()
    if timed is None:
        print("flexmove bench plan: error: the planners did not come up", file=sys.stderr)
        return 1
    _print_plan(calls, *timed)
    return 0


def _start_planners() -> dict:
    """Three planners on this process's private domain: the default path, every setpoint, optimal."""
    env = isolated_env(join=True)
    common = ["-p", "auto_execute:=false", "-p", "home:=[-0.205, 0.0, 0.0]", "-p", "start_at_home:=true"]
    planners = {
        "default": Proc(
            node_command("flexmove_ros.nodes.planner", ros_args=["-r", "__ns:=/sampled", *common]),
            env,
            capture=False,
        ),
        "every": Proc(
            node_command(
                "flexmove_ros.nodes.planner", ["path_rate_hz:=4000.0"], ros_args=["-r", "__ns:=/every", *common]
            ),
            env,
            capture=False,
        ),
        "optimal": Proc(
            node_command(
                "flexmove_ros.nodes.planner",
                ["profile:=optimal", "damping_ratio:=0.005"],
                ros_args=["-r", "__ns:=/optimal", *common],
            ),
            env,
            capture=False,
        ),
    }
    return planners


def _time_calls(calls: int):
    """``(times ms by call, poses by planner, the last every-setpoint reply)`` of ``calls`` rounds, their
    calls interleaved (the first 3 rounds warm up both sides); None if the planners did not come up."""
    import rclpy
    from nav_msgs.srv import GetPlan
    from std_srvs.srv import Trigger

    rclpy.init()
    node = rclpy.create_node("bench_plan_client")
    try:
        clients = {
            "default": node.create_client(GetPlan, "/sampled/plan_move"),
            "every": node.create_client(GetPlan, "/every/plan_move"),
            "optimal": node.create_client(GetPlan, "/optimal/plan_move"),
        }
        trig = node.create_client(Trigger, "/sampled/stop")
        if not (all(c.wait_for_service(30) for c in clients.values()) and trig.wait_for_service(10)):
            return None

        def call(client, request):
            fut = client.call_async(request)
            rclpy.spin_until_future_complete(node, fut, timeout_sec=10)
            if not fut.done():
                raise RuntimeError("a call to the planner timed out")
            return fut.result()

        times = {"default": [], "every": [], "optimal": [], "empty": []}
        poses, response = {}, None
        for i in range(calls + 3):
            for key in ("default", "every", "optimal"):
                t = time.perf_counter()
                reply = call(clients[key], plan_request(PLAN_GOAL, "world"))
                response = reply if key == "every" else response
                dt = time.perf_counter() - t
                poses[key] = len(reply.plan.poses)
                if i >= 3:  # the first calls warm up both sides
                    times[key].append(dt * 1e3)
            t = time.perf_counter()
            call(trig, Trigger.Request())
            if i >= 3:
                times["empty"].append((time.perf_counter() - t) * 1e3)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return times, poses, response


def _print_plan(calls: int, times: dict, poses: dict, response) -> None:
    from nav_msgs.srv import GetPlan
    from rclpy.serialization import deserialize_message, serialize_message

    raw = serialize_message(response)  # the last reply, of every setpoint
    decodes = []
    for _ in range(5):
        t = time.perf_counter()
        deserialize_message(raw, GetPlan.Response)
        decodes.append((time.perf_counter() - t) * 1e3)
    base_p99 = float(np.percentile(times["every"], 99))
    rows = [
        [label, str(poses.get(key, "-")), *percentiles(times[key]), f"{np.percentile(times[key], 99) / base_p99:.3f}"]
        for key, label in (
            ("default", "plan_move, path_rate_hz default"),
            ("every", "plan_move, every setpoint (baseline)"),
            ("optimal", "plan_move, profile optimal"),
            ("empty", "stop (empty call)"),
        )
    ]
    print(
        f"flexmove bench plan: {calls} calls per row for the 0.41 m move (sine n = 2, 2.17 s; optimal: +-5 %, "
        "1 mm, zeta 0.005, 1.46 s), an rclpy client in another process, the calls of the planners interleaved"
    )
    print_table(["call", "poses", "p50 ms", "p99 ms", "max ms", "p99 / baseline p99"], rows)
    print(
        f"target: plan_move p99 < 20 ms.  The rclpy client spends {float(np.median(decodes)):.1f} ms of the "
        "baseline's round trip turning its bytes into Python messages (median of 5 deserialize_message calls, "
        "in this process)"
    )
    ours, theirs = _bench_trajectory_encoding()
    print(
        f"planned_trajectory of that move (3263 points): encoded as bytes {ours:.2f} ms, built as rclpy messages "
        f"and serialized (baseline) {theirs:.1f} ms: {theirs / ours:.0f}x (median of 9 each, in this process; "
        "target >= 10x)"
    )


def _bench_trajectory_encoding() -> tuple[float, float]:
    """Median ms to turn the paper's move into planned_trajectory bytes: ``io.trajectory_cdr.encode``
    against the rclpy messages the fast constructors build, serialized."""
    from rclpy.serialization import serialize_message

    from ...core.moves import MoveSettings, plan_move
    from ...io import trajectory_cdr
    from ...io.config import default_params, limits_from_params, robot_from_params
    from ...nodes import convert

    d = default_params("planner", ("orthoglide.yaml", "planner.yaml"))
    traj = plan_move(
        robot_from_params(d),
        limits_from_params(d),
        [-0.205, 0.0, 0.0],
        list(PLAN_GOAL),
        "sine",
        settings=MoveSettings(5.78),
    ).trajectory
    names = list(d["joint_names"])
    ours, theirs = [], []
    for _ in range(9):
        t = time.perf_counter()
        trajectory_cdr.encode(
            0,
            names,
            convert.stamps_ns(0, traj.t, traj.t[0]),
            traj.joint_position,
            traj.joint_velocity,
            accelerations=traj.joint_acceleration,
        )
        ours.append(time.perf_counter() - t)
        t = time.perf_counter()
        serialize_message(
            convert.joint_trajectory_message(
                names, 0, traj.t, traj.joint_position, traj.joint_velocity, accelerations=traj.joint_acceleration
            )
        )
        theirs.append(time.perf_counter() - t)
    return float(np.median(ours)) * 1e3, float(np.median(theirs)) * 1e3
