"""``flexmove bench stream``: the planner's setpoint stream against an rclpy timer publisher and a bare
paced loop at the same rate, in the same run."""

from __future__ import annotations

import json
import math
import os
import sys
import time

from ...io import diagnostics as names
from ..client import plan_request
from ..procs import Proc, node_command
from .common import cpu_seconds, isolated_env, print_table, role, stolen_seconds


def _stream_row(name, summary, expected, cpu, sub) -> list:
    us = lambda k: f"{summary.get(k, float('nan')) * 1e6:.0f}"
    return [
        name,
        f"{summary['rate_hz']:.2f}",
        us("lateness_p50"),
        us("lateness_p99"),
        us("lateness_p999"),
        us("lateness_max"),
        str(summary["overruns"]),
        f"{summary['stalls']} / {1e3 * summary['longest_stall'] / float(summary['rate_nominal']):.1f}",
        f"{100 * cpu:.0f}%",
        f"{sub['received']}/{expected}",
    ]


def bench_stream(seconds: float, rate: float, realtime_priority: int) -> int:
    k = 5.78
    periods = max(2, round(seconds * k / (2 * math.pi)))
    duration = 2 * math.pi * periods / k
    print(
        f"flexmove bench stream: {duration:.2f} s move at {rate:g} Hz (sine n = {periods}), "
        f"realtime_priority {realtime_priority}; baseline: rclpy timer publisher, same rate and length"
    )
    ours = _run_ours(rate, periods, duration, realtime_priority)
    if ours is None:
        print("flexmove bench stream: error: the planner did not come up", file=sys.stderr)
        return 1
    base = _run_baseline(rate, duration, realtime_priority)
    for result in (ours["sub"], base["sub"]):
        os.unlink(result.pop("stamps"))
    _print_results(rate, ours, base)
    return 0


def _run_ours(rate: float, periods: int, duration: float, realtime_priority: int) -> dict | None:
    """The planner streaming one move to a subscriber process: what its diagnostics and the subscriber
    say, its CPU share and the time stolen meanwhile; None if the planner did not come up."""
    import rclpy
    from nav_msgs.srv import GetPlan

    from ..client import Watcher, path_setpoints

    env = isolated_env(join=True)
    planner = Proc(
        node_command(
            "flexmove_ros.nodes.planner",
            [
                f"periods:={float(periods)}",
                f"rate_hz:={float(rate)}",
                f"realtime_priority:={realtime_priority}",
                "home:=[-0.2, 0.0, 0.0]",
                "start_at_home:=true",
                "start_delay:=0.5",
            ],
        ),
        env,
        capture=False,
    )
    rclpy.init()
    node = rclpy.create_node("bench_stream_client")
    watch = Watcher(node)
    try:
        cli = node.create_client(GetPlan, "plan_move")
        if not cli.wait_for_service(30):
            return None
        sub = Proc(role("subscribe", "joint_trajectory", duration + 3.0), env)
        sub.proc.stdout.readline()
        time.sleep(1.0)
        cpu0, wall0, steal0 = cpu_seconds(planner.pid), time.perf_counter(), stolen_seconds()
        fut = cli.call_async(plan_request([0.2, 0.0, 0.0], "world"))
        rclpy.spin_until_future_complete(node, fut, timeout_sec=30)
        n = path_setpoints(fut.result().plan, rate)  # the setpoints the move streams (its path is sampled)
        end = time.monotonic() + duration + 2.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        cpu = (cpu_seconds(planner.pid) - cpu0) / (time.perf_counter() - wall0)
        steal = stolen_seconds() - steal0
        ours_sub = json.loads(sub.finish().strip().splitlines()[-1])
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        planner.end()
    return {"out": _summary(watch.values(names.STREAM), rate), "sub": ours_sub, "n": n, "cpu": cpu, "steal": steal}


def _summary(last: dict, rate: float) -> dict:
    """The stream's rate, overruns, stalls and lateness (s) from its last diagnostics' values."""
    return {
        "rate_hz": float(last.get("rate_hz", "nan")),
        "overruns": int(last.get("overruns", -1)),
        "stalls": int(last.get("stalls", -1)),
        "longest_stall": int(last.get("longest_stall", -1)),
        "rate_nominal": rate,
        **{
            key: float(last.get(f"{key}_us", "nan")) * 1e-6
            for key in ("lateness_p50", "lateness_p99", "lateness_p999", "lateness_max")
        },
    }


def _run_baseline(rate: float, duration: float, realtime_priority: int) -> dict:
    """The baseline, alone on its own domain in the same run: an rclpy timer publisher of the same rate
    and length to the same subscriber, and the bare deadline loop (the machine's floor)."""
    env_b = isolated_env()
    sub = Proc(role("subscribe", "joint_trajectory", duration + 4.0), env_b)
    sub.proc.stdout.readline()
    steal0 = stolen_seconds()
    base = Proc(role("timer-publisher", rate, duration, 1.0), env_b)
    base_out = json.loads(base.finish(timeout=duration + 60).strip().splitlines()[-1])
    base_out["rate_nominal"] = rate
    base_steal = stolen_seconds() - steal0
    base_sub = json.loads(sub.finish(timeout=duration + 60).strip().splitlines()[-1])
    floor = Proc(role("bare-loop", rate, duration, realtime_priority), env_b)
    floor_out = json.loads(floor.finish(timeout=duration + 60).strip().splitlines()[-1])
    floor_out["rate_nominal"] = rate
    return {"out": base_out, "sub": base_sub, "steal": base_steal, "floor": floor_out}


def _print_results(rate: float, ours: dict, base: dict) -> None:
    o, b, floor_out = ours["out"], base["out"], base["floor"]
    header = [
        "publisher",
        "rate Hz",
        "p50 us",
        "p99 us",
        "p99.9 us",
        "max us",
        "overruns",
        "stalls / longest ms",
        "CPU",
        "received",
    ]
    rows = [
        _stream_row("flexmove stream", o, ours["n"], ours["cpu"], ours["sub"]),
        _stream_row("rclpy timer", b, b["expected"], b["cpu"], base["sub"]),
        _stream_row("bare loop, no ROS", floor_out, floor_out["expected"], floor_out["cpu"], {"received": "-"}),
    ]
    print_table(header, rows)
    err = abs(o["rate_hz"] - rate) / rate
    lost = ours["n"] - o["overruns"] - ours["sub"]["received"]
    print(
        f"flexmove: mean rate error {100 * err:.4f} % (target < 0.05 %), p99 lateness "
        f"{o['lateness_p99'] * 1e6:.0f} us (target < 100 us with realtime_priority), "
        f"{lost} published setpoints lost in transport (target 0)"
    )
    print(
        f"ratio to baseline: rate {o['rate_hz'] / b['rate_hz']:.4f}, p99 lateness "
        f"{o['lateness_p99'] / b['lateness_p99']:.3f}, overruns {o['overruns']} vs {b['overruns']}"
    )
    floor_err = abs(floor_out["rate_hz"] - rate) / rate
    print(
        f"machine floor: the bare deadline loop skipped {floor_out['overruns']} ticks "
        f"(rate error {100 * floor_err:.4f} %); a publisher here cannot expect fewer"
    )
    print(
        f"CPU time the hypervisor gave to other guests meanwhile: {1e3 * ours['steal']:.0f} ms (flexmove run), "
        f"{1e3 * base['steal']:.0f} ms (baseline run); a stall of the whole machine costs both alike"
    )
