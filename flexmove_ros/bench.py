"""Benchmarks: ``flexmove bench stream`` and ``flexmove bench plan``.

Each benchmark runs its subject and a baseline in the same run, on an isolated local ROS domain, and
prints both side by side.  Helper roles (a subscriber that counts what arrives, the baseline rclpy
timer publisher) run as separate processes: ``python -m flexmove_ros.bench ROLE ...``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np

from .client import isolated_env as _isolated_env, plan_request
from .core.deadlines import LatenessStats
from .core.units import NS


def isolated_env(join: bool = False) -> dict:
    """A private local domain for one benchmark (above the tests' and the demo's 1..100)."""
    return _isolated_env(101, 200, join)


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process and its live children, from /proc."""
    total = 0.0
    tick = os.sysconf("SC_CLK_TCK")
    pids = [pid]
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            pids += [int(x) for x in fh.read().split()]
    except OSError:
        pass
    for p in pids:
        try:
            with open(f"/proc/{p}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / tick
        except OSError:
            pass
    return total


def stolen_seconds() -> float:
    """CPU time the hypervisor gave to other guests so far (all CPUs; 0 on bare metal), /proc/stat."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


class Proc:
    def __init__(self, args, env, capture=True):
        self.p = subprocess.Popen(args, env=env, stdout=subprocess.PIPE if capture else subprocess.DEVNULL,
                                  stderr=subprocess.PIPE if capture else subprocess.DEVNULL, text=True,
                                  start_new_session=True)

    def finish(self, timeout=30.0) -> str:
        try:
            out, err = self.p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.end()
            out, err = self.p.communicate()
        if self.p.returncode not in (0, -signal.SIGINT):
            raise RuntimeError(f"{self.p.args[2:4]} failed ({self.p.returncode}): {(err or '')[-2000:]}")
        return out or ""

    def end(self) -> None:
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGINT)
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                pass
        try:
            os.killpg(self.p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def received_between(sub_result: dict, t0_ns: int, t1_ns: int) -> int:
    """How many distinct samples stamped in [t0, t1) the subscriber role received."""
    stamps = np.load(sub_result["stamps"])
    os.unlink(sub_result["stamps"])
    return int(np.unique(stamps[(stamps >= t0_ns) & (stamps < t1_ns)]).size)


def send_measured(port: int, rate: float, seconds: float, warmup_s: float = 1.5):
    """A warm-up burst (so that every subscription has matched), then the measured signal; returns
    (t0_ns, t1_ns, count) of the measured part."""
    import socket

    from .core.sensor import SensorModel
    from .io import fa101

    period_ns = round(1e9 / rate)
    per = max(1, round(rate / 100))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        n_w = round(warmup_s * rate)
        seq = fa101.send_stream(sock, ("127.0.0.1", port), time.time_ns() + 50_000_000, period_ns,
                                np.zeros(n_w), per)
        time.sleep(1.0)
        n = round(seconds * rate)
        t = np.arange(n) * period_ns * 1e-9
        volts = SensorModel().to_volts(0.3 * np.sin(2 * np.pi * 0.9 * t))
        t0 = time.time_ns() + 100_000_000
        fa101.send_stream(sock, ("127.0.0.1", port), t0, period_ns, volts, per, sequence=seq)
    finally:
        sock.close()
    return t0, t0 + n * period_ns, n


def _role(*args) -> list:
    return [sys.executable, "-m", "flexmove_ros.bench", *map(str, args)]


# --------------------------------------------------------------------------- helper roles
def role_subscribe(topic: str, seconds: float, kind: str = "joint_trajectory") -> None:
    """Count messages on ``topic`` (JointTrajectory or Imu) for ``seconds``; print JSON."""
    import struct

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu
    from trajectory_msgs.msg import JointTrajectory

    from .nodes.tap import RawTap

    rclpy.init()
    tap = RawTap("bench_subscriber")
    stamps = []
    recv_ns = []

    def on_msg(_topic, data: bytes, info):  # the header's stamp is the first field of both types
        recv_ns.append(info.get("received_timestamp") or time.time_ns())
        sec, nanosec = struct.unpack_from("<iI", data, 4)
        stamps.append(sec * NS + nanosec)

    msg_type = Imu if kind == "imu" else JointTrajectory
    tap.subscribe(msg_type, tap.node.resolve_topic_name(topic),
                  QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE), on_msg)
    print(json.dumps({"ready": True}), flush=True)
    time.sleep(seconds)
    tap.close()
    rclpy.try_shutdown()
    s = np.array(stamps, dtype=np.int64)
    r = np.array(recv_ns, dtype=np.int64)
    lat = (r - s) * 1e-9 if s.size else np.zeros(0)
    import tempfile

    path = tempfile.NamedTemporaryFile(prefix="flexmove-stamps-", suffix=".npy", delete=False).name
    np.save(path, s)
    print(json.dumps({"received": int(s.size), "unique": int(np.unique(s).size), "stamps": path,
                      "latency_p50": float(np.percentile(lat, 50)) if lat.size else None,
                      "latency_p99": float(np.percentile(lat, 99)) if lat.size else None}), flush=True)


def role_timer_publisher(rate: float, seconds: float, delay: float) -> None:
    """The baseline a user would write: an rclpy timer publishing one-point JointTrajectory at ``rate``.

    Each callback publishes the setpoint of the control tick that is current (the same rule as the
    flexmove stream), so lateness and skipped ticks are measured the same way."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    rclpy.init()
    node = rclpy.create_node("bench_timer_publisher")
    pub = node.create_publisher(JointTrajectory, "joint_trajectory",
                                QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    period = 1.0 / rate
    count = int(round(seconds * rate)) + 1
    t0 = time.perf_counter() + delay
    start_ns = time.time_ns() + round(delay * 1e9)
    stats = {"ticks": [], "late": [], "times": []}
    state = {"next": 0}

    def tick():
        now = time.perf_counter()
        if now < t0:
            return
        i = max(state["next"], math.floor((now - t0) / period))
        if i >= count:
            timer.cancel()
            return
        ns = start_ns + round(i * 1e9 / rate)
        msg = JointTrajectory(joint_names=["a", "b", "c"],
                              points=[JointTrajectoryPoint(positions=[0.0, 0.0, 0.0], velocities=[0.0] * 3,
                                                           accelerations=[0.0] * 3)])
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns // NS, ns % NS
        pub.publish(msg)
        stats["ticks"].append(i)
        stats["late"].append(now - (t0 + i * period))
        stats["times"].append(now)
        state["next"] = i + 1

    timer = node.create_timer(period, tick)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    end = t0 + seconds + 0.5
    while time.perf_counter() < end and not timer.is_canceled():
        rclpy.spin_once(node, timeout_sec=0.01)
    cpu = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    node.destroy_node()
    rclpy.try_shutdown()
    st = LatenessStats()
    st.add(stats["ticks"], stats["late"], stats["times"])
    print(json.dumps({**st.summary(), "cpu": cpu, "expected": count}), flush=True)


def role_bare_loop(rate: float, seconds: float, realtime_priority: int) -> None:
    """The machine's floor: the stream's deadline loop with nothing to publish, no ROS, no other
    thread, at the same rate, length and priority.  Whatever it skips, any publisher here skips."""
    import gc

    from .core.deadlines import DeadlineClock, TickLog
    from .nodes.streamer import set_realtime_priority

    refused = set_realtime_priority(realtime_priority)
    count = int(round(seconds * rate)) + 1
    log = TickLog(count)
    clock = DeadlineClock(time.perf_counter() + 0.2, rate)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    gc.disable()
    i = 0
    while i < count:
        tick, late = clock.wait(i)
        log.add(tick, late, time.perf_counter())
        i = tick + 1
    gc.enable()
    cpu = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    st = LatenessStats()
    st.add(*log.take())
    print(json.dumps({**st.summary(), "cpu": cpu, "expected": count, "refused": refused}), flush=True)


# --------------------------------------------------------------------------- bench stream
def _stream_row(name, summary, expected, cpu, sub) -> list:
    us = lambda k: f"{summary.get(k, float('nan')) * 1e6:.0f}"  # noqa: E731
    return [name, f"{summary['rate_hz']:.2f}", us("lateness_p50"), us("lateness_p99"), us("lateness_p999"),
            us("lateness_max"), str(summary["overruns"]),
            f"{summary['stalls']} / {1e3 * summary['longest_stall'] / float(summary['rate_nominal']):.1f}",
            f"{100 * cpu:.0f}%", f"{sub['received']}/{expected}"]


def _print_table(header, rows) -> None:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, *rows]:
        print("  ".join(str(c).rjust(w) for c, w in zip(r, widths)))


def bench_stream(seconds: float, rate: float, realtime_priority: int) -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.srv import GetPlan

    env = isolated_env(join=True)
    k = 5.78
    periods = max(2, round(seconds * k / (2 * math.pi)))
    duration = 2 * math.pi * periods / k
    print(f"flexmove bench stream: {duration:.2f} s move at {rate:g} Hz (sine n = {periods}), "
          f"realtime_priority {realtime_priority}; baseline: rclpy timer publisher, same rate and length")

    planner = Proc([sys.executable, "-m", "flexmove_ros.nodes.planner", "--ros-args", "-p", f"periods:={float(periods)}",
                    "-p", f"rate_hz:={float(rate)}", "-p", f"realtime_priority:={realtime_priority}",
                    "-p", "home:=[-0.2, 0.0, 0.0]", "-p", "start_at_home:=true", "-p", "start_delay:=0.5"], env,
                   capture=False)
    rclpy.init()
    node = rclpy.create_node("bench_stream_client")
    last = {}

    def on_diag(arr):
        for st in arr.status:
            if st.name.endswith(": stream"):
                last.update({kv.key: kv.value for kv in st.values}, message=st.message)

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    try:
        cli = node.create_client(GetPlan, "plan_move")
        if not cli.wait_for_service(30):
            print("flexmove bench stream: error: the planner did not come up", file=sys.stderr)
            return 1
        sub = Proc(_role("subscribe", "joint_trajectory", duration + 3.0), env)
        sub.p.stdout.readline()
        time.sleep(1.0)
        cpu0, wall0, steal0 = cpu_seconds(planner.p.pid), time.perf_counter(), stolen_seconds()
        fut = cli.call_async(plan_request([0.2, 0.0, 0.0], "world"))
        rclpy.spin_until_future_complete(node, fut, timeout_sec=30)
        n = len(fut.result().plan.poses)
        end = time.monotonic() + duration + 2.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        cpu = (cpu_seconds(planner.p.pid) - cpu0) / (time.perf_counter() - wall0)
        steal = stolen_seconds() - steal0
        ours_sub = json.loads(sub.finish().strip().splitlines()[-1])
        ours = {"rate_hz": float(last.get("rate_hz", "nan")), "overruns": int(last.get("overruns", -1)),
                "stalls": int(last.get("stalls", -1)), "longest_stall": int(last.get("longest_stall", -1)),
                "rate_nominal": rate,
                **{key: float(last.get(f"{key}_us", "nan")) * 1e-6
                   for key in ("lateness_p50", "lateness_p99", "lateness_p999", "lateness_max")}}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        planner.end()

    # the baseline, alone on its own domain in the same run
    env_b = isolated_env()
    sub = Proc(_role("subscribe", "joint_trajectory", duration + 4.0), env_b)
    sub.p.stdout.readline()
    steal0 = stolen_seconds()
    base = Proc(_role("timer-publisher", rate, duration, 1.0), env_b)
    base_out = json.loads(base.finish(timeout=duration + 60).strip().splitlines()[-1])
    base_out["rate_nominal"] = rate
    base_steal = stolen_seconds() - steal0
    base_sub = json.loads(sub.finish(timeout=duration + 60).strip().splitlines()[-1])
    for result in (ours_sub, base_sub):
        os.unlink(result.pop("stamps"))
    floor = Proc(_role("bare-loop", rate, duration, realtime_priority), env_b)
    floor_out = json.loads(floor.finish(timeout=duration + 60).strip().splitlines()[-1])
    floor_out["rate_nominal"] = rate

    header = ["publisher", "rate Hz", "p50 us", "p99 us", "p99.9 us", "max us", "overruns",
              "stalls / longest ms", "CPU", "received"]
    rows = [_stream_row("flexmove stream", ours, n, cpu, ours_sub),
            _stream_row("rclpy timer", base_out, base_out["expected"], base_out["cpu"], base_sub),
            _stream_row("bare loop, no ROS", floor_out, floor_out["expected"], floor_out["cpu"],
                        {"received": "-"})]
    _print_table(header, rows)
    err = abs(ours["rate_hz"] - rate) / rate
    lost = n - ours["overruns"] - ours_sub["received"]
    print(f"flexmove: mean rate error {100 * err:.4f} % (target < 0.05 %), p99 lateness "
          f"{ours['lateness_p99'] * 1e6:.0f} us (target < 100 us with realtime_priority), "
          f"{lost} published setpoints lost in transport (target 0)")
    print(f"ratio to baseline: rate {ours['rate_hz'] / base_out['rate_hz']:.4f}, p99 lateness "
          f"{ours['lateness_p99'] / base_out['lateness_p99']:.3f}, overruns {ours['overruns']} vs {base_out['overruns']}")
    floor_err = abs(floor_out["rate_hz"] - rate) / rate
    print(f"machine floor: the bare deadline loop skipped {floor_out['overruns']} ticks "
          f"(rate error {100 * floor_err:.4f} %); a publisher here cannot expect fewer")
    print(f"CPU time the hypervisor gave to other guests meanwhile: {1e3 * steal:.0f} ms (flexmove run), "
          f"{1e3 * base_steal:.0f} ms (baseline run); a stall of the whole machine costs both alike")
    return 0


# --------------------------------------------------------------------------- bench plan
PLAN_GOAL = (0.205, 0.0, 0.0)


def bench_plan(calls: int) -> int:
    """plan_move round trips from an rclpy client in another process: the default path (setpoints at
    ``path_rate_hz``) against the baseline of a path with every setpoint (``path_rate_hz`` = the
    control rate), two planners of the same run with their calls interleaved, beside an empty service
    call (stop, nothing moving) on the first."""
    import rclpy
    from nav_msgs.srv import GetPlan
    from std_srvs.srv import Trigger

    env = isolated_env(join=True)
    common = ["-p", "auto_execute:=false", "-p", "home:=[-0.205, 0.0, 0.0]", "-p", "start_at_home:=true"]
    planners = {"default": Proc([sys.executable, "-m", "flexmove_ros.nodes.planner", "--ros-args",
                                 "-r", "__ns:=/sampled", *common], env, capture=False),
                "every": Proc([sys.executable, "-m", "flexmove_ros.nodes.planner", "--ros-args",
                               "-r", "__ns:=/every", *common, "-p", "path_rate_hz:=4000.0"], env, capture=False),
                "optimal": Proc([sys.executable, "-m", "flexmove_ros.nodes.planner", "--ros-args",
                                 "-r", "__ns:=/optimal", *common, "-p", "profile:=optimal", "-p", "damping_ratio:=0.005"],
                                env, capture=False)}
    rclpy.init()
    node = rclpy.create_node("bench_plan_client")
    try:
        clients = {"default": node.create_client(GetPlan, "/sampled/plan_move"),
                   "every": node.create_client(GetPlan, "/every/plan_move"),
                   "optimal": node.create_client(GetPlan, "/optimal/plan_move")}
        trig = node.create_client(Trigger, "/sampled/stop")
        if not (all(c.wait_for_service(30) for c in clients.values()) and trig.wait_for_service(10)):
            print("flexmove bench plan: error: the planners did not come up", file=sys.stderr)
            return 1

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
        for proc in planners.values():
            proc.end()
    from rclpy.serialization import deserialize_message, serialize_message

    raw = serialize_message(response)  # the last reply, of every setpoint
    decodes = []
    for _ in range(5):
        t = time.perf_counter()
        deserialize_message(raw, GetPlan.Response)
        decodes.append((time.perf_counter() - t) * 1e3)
    base_p99 = float(np.percentile(times["every"], 99))
    rows = [[label, str(poses.get(key, "-")), *_percentiles(times[key]),
             f"{np.percentile(times[key], 99) / base_p99:.3f}"]
            for key, label in (("default", "plan_move, path_rate_hz default"),
                               ("every", "plan_move, every setpoint (baseline)"),
                               ("optimal", "plan_move, profile optimal"),
                               ("empty", "stop (empty call)"))]
    print(f"flexmove bench plan: {calls} calls per row for the 0.41 m move (sine n = 2, 2.17 s; optimal: +-5 %, "
          "1 mm, zeta 0.005, 1.46 s), an rclpy client in another process, the calls of the planners interleaved")
    _print_table(["call", "poses", "p50 ms", "p99 ms", "max ms", "p99 / baseline p99"], rows)
    print(f"target: plan_move p99 < 20 ms.  The rclpy client spends {float(np.median(decodes)):.1f} ms of the "
          "baseline's round trip turning its bytes into Python messages (median of 5 deserialize_message calls, "
          "in this process)")
    ours, theirs = _bench_trajectory_encoding()
    print(f"planned_trajectory of that move (3263 points): encoded as bytes {ours:.2f} ms, built as rclpy messages "
          f"and serialized (baseline) {theirs:.1f} ms: {theirs / ours:.0f}x (median of 9 each, in this process; "
          "target >= 10x)")
    return 0


def _bench_trajectory_encoding() -> tuple[float, float]:
    """Median ms to turn the paper's move into planned_trajectory bytes: ``io.trajectory_cdr.encode``
    against the rclpy messages the fast constructors build, serialized."""
    from rclpy.serialization import serialize_message

    from .core.planning import plan_sine
    from .io import trajectory_cdr
    from .io.config import default_params, limits_from_params, robot_from_params
    from .nodes import convert

    d = default_params("planner", ("orthoglide.yaml", "planner.yaml"))
    traj = plan_sine(robot_from_params(d), limits_from_params(d), [-0.205, 0.0, 0.0], list(PLAN_GOAL), 5.78)
    names = list(d["joint_names"])
    ours, theirs = [], []
    for _ in range(9):
        t = time.perf_counter()
        trajectory_cdr.encode(0, names, convert.stamps_ns(0, traj.t, traj.t[0]), traj.joint_position,
                              traj.joint_velocity, traj.joint_acceleration)
        ours.append(time.perf_counter() - t)
        t = time.perf_counter()
        serialize_message(convert.joint_trajectory_message(names, 0, traj.t, traj.joint_position, traj.joint_velocity,
                                                           traj.joint_acceleration))
        theirs.append(time.perf_counter() - t)
    return float(np.median(ours)) * 1e3, float(np.median(theirs)) * 1e3


def _percentiles(ms) -> list:
    v = np.asarray(ms)
    return [f"{np.percentile(v, 50):.2f}", f"{np.percentile(v, 99):.2f}", f"{v.max():.2f}"]


# --------------------------------------------------------------------------- bench accel
def bench_accel(rates_hz, seconds: float) -> int:


    print(f"flexmove bench accel: UDP source, {seconds:g} s per rate, 100 datagrams/s, subscriber in another "
          "process; baseline: the samples sent")
    rows = []
    for rate in rates_hz:
        env = isolated_env()
        port = free_udp_port()
        node = Proc([sys.executable, "-m", "flexmove_ros.nodes.accelerometer", "--ros-args", "-p", "source:=udp",
                     "-p", f"udp.port:={port}"], env, capture=False)
        sub = Proc(_role("subscribe", "accel", seconds + 9.0, "imu"), env)
        try:
            sub.p.stdout.readline()
            time.sleep(2.0)  # node up
            cpu0, wall0 = cpu_seconds(node.p.pid), time.perf_counter()
            t0, t1, n = send_measured(port, rate, seconds)
            time.sleep(0.5)
            cpu = (cpu_seconds(node.p.pid) - cpu0) / (time.perf_counter() - wall0)
            got = json.loads(sub.finish(timeout=seconds + 30).strip().splitlines()[-1])
            got["received"] = received_between(got, t0, t1)
        finally:
            node.end()
            sub.end()
        lost = n - got["received"]
        rows.append([f"{rate / 1000:g} kHz", str(n), str(got["received"]), str(lost), f"{100 * lost / n:.3f}%",
                     f"{(got['latency_p50'] or float('nan')) * 1e3:.2f}", f"{(got['latency_p99'] or float('nan')) * 1e3:.2f}",
                     f"{100 * cpu:.0f}%"])
    _print_table(["rate", "sent", "received", "lost", "lost %", "latency p50 ms", "latency p99 ms", "CPU"], rows)
    print("latency: from the sample's own time to its arrival, so it includes the datagram's 10 ms of batching; "
          "target: zero lost at 3 kHz")
    return 0


# --------------------------------------------------------------------------- bench monitor
def bench_monitor(seconds: float) -> int:
    from scipy import signal as sps

    from .core.signal import SampleRing, StreamingFilter, butter_lowpass, residual_metrics

    fs = 1500.0
    n = int(60 * fs)
    t = (np.arange(n) * round(1e9 / fs)).astype(np.int64)
    x = 0.2 * np.sin(2 * np.pi * 0.92 * t * 1e-9) + np.random.default_rng(0).normal(0, 0.002, n)
    sos = butter_lowpass(4, 20.0, fs)
    batch = 30  # what the node filters every 20 ms at 1.5 kHz

    def ours():
        f, ring = StreamingFilter(sos), SampleRing(int(120 * fs))
        for i in range(0, n, batch):
            ring.extend(t[i:i + batch], x[i:i + batch], f.process(x[i:i + batch]))
            if i % int(6 * fs) == 0 and i:  # one move evaluated every 6 s
                wt, _, wy = ring.window(int(t[i] - 3.3e9), int(t[i]))
                residual_metrics(wt * 1e-9, wy, 5.78)

    def per_sample():  # the baseline: one scipy call per sample
        zi = sps.sosfilt_zi(sos) * x[0]
        m = n // 10
        for i in range(m):
            _, zi = sps.sosfilt(sos, x[i:i + 1], zi=zi)
        return m

    t0 = time.perf_counter()
    ours()
    rate_ours = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    m = per_sample()
    rate_base = m / (time.perf_counter() - t0)
    print("flexmove bench monitor: in-process filter + metrics on 60 s of 1.5 kHz data")
    _print_table(["method", "samples/s", "x real time at 1.5 kHz"],
                 [["batched sosfilt (20 ms) + ring + metrics per move", f"{rate_ours:,.0f}", f"{rate_ours / fs:,.0f}"],
                  ["one sosfilt call per sample (baseline)", f"{rate_base:,.0f}", f"{rate_base / fs:,.0f}"]])
    print(f"ratio batched / per-sample: {rate_ours / rate_base:.1f}")



    rows = []
    for rate in (1500.0, 3000.0):
        env = isolated_env()
        port = free_udp_port()
        accel = Proc([sys.executable, "-m", "flexmove_ros.nodes.accelerometer", "--ros-args", "-p", "source:=udp",
                      "-p", f"udp.port:={port}"], env, capture=False)
        mon = Proc([sys.executable, "-m", "flexmove_ros.nodes.monitor"], env, capture=False)
        sub = Proc(_role("subscribe", "accel_filtered", seconds + 9.0, "imu"), env)
        try:
            sub.p.stdout.readline()
            time.sleep(2.0)
            cpu0, cpu_a0, wall0 = cpu_seconds(mon.p.pid), cpu_seconds(accel.p.pid), time.perf_counter()
            t0, t1, count = send_measured(port, rate, seconds)
            time.sleep(0.5)
            wall = time.perf_counter() - wall0
            cpu = (cpu_seconds(mon.p.pid) - cpu0) / wall
            cpu_a = (cpu_seconds(accel.p.pid) - cpu_a0) / wall
            got = json.loads(sub.finish(timeout=seconds + 30).strip().splitlines()[-1])
            got["received"] = received_between(got, t0, t1)
        finally:
            for p in (accel, mon, sub):
                p.end()
        rows.append([f"{rate / 1000:g} kHz", str(count), str(got["received"]), f"{100 * cpu:.0f}%",
                     f"{100 * cpu_a:.0f}%"])
    print(f"live pipeline, {seconds:g} s per rate: UDP -> accelerometer -> monitor -> accel_filtered subscriber")
    _print_table(["rate", "samples sent", "filtered received", "monitor CPU", "accelerometer CPU"], rows)
    print("target: keeps up at 3 kHz with under half a core")
    return 0


# --------------------------------------------------------------------------- bench profiles
def bench_profiles(cases, uncertainty: float, tolerance_mm: float, damping: float) -> int:
    from .core.autoselect import plan_auto
    from .core.planning import PlanningError
    from .io.config import default_params, limits_from_params, robot_from_params

    params = default_params("planner")
    robot, limits = robot_from_params(params), limits_from_params(params)
    print(f"flexmove bench profiles: worst-case residual over k (1 ± {uncertainty:g}), damping {damping:g}, "
          f"tolerance {tolerance_mm:g} mm; baseline: the shortest integer-n sine profile within the same bound")
    for distance, k in cases:
        start, goal = np.array([-distance / 2, 0, 0]), np.array([distance / 2, 0, 0])
        print(f"\nL = {distance:g} m, k = {k:g} rad/s ({k / (2 * np.pi):.3f} Hz)")
        t0 = time.perf_counter()
        try:
            choice = plan_auto(robot, limits, start, goal, k, damping, uncertainty, tolerance_mm * 1e-3)
        except PlanningError as exc:
            print(f"  auto refuses: {exc}")
            continue
        elapsed = time.perf_counter() - t0
        rows = []
        for c in sorted(choice.candidates, key=lambda c: c.duration):
            rows.append([("-> " if c.chosen else "   ") + c.name, f"{c.duration:.3f}", f"{c.peak_acceleration:.3f}",
                         f"{c.worst_residual * 1e3:.3f}", "yes" if c.feasible else "", c.note[:60]])
        _print_table(["candidate", "duration s", "peak accel m/s²", "worst residual mm", "within", "note"], rows)
        sine = choice.shortest_sine()
        ratio = choice.candidate.duration / sine.duration if sine else float("nan")
        print(f"  auto: {choice.candidate.name}, {choice.candidate.duration:.3f} s, worst case "
              f"{choice.candidate.worst_residual * 1e3:.3f} mm; shortest sine within the bound: "
              f"{sine.name if sine else 'none'} {sine.duration if sine else float('nan'):.3f} s; "
              f"ratio auto / sine = {ratio:.3f} (target <= 0.5 for the paper's case); chosen in {elapsed * 1e3:.0f} ms")
        _bench_optimal(robot, limits, start, goal, k, damping, uncertainty, tolerance_mm, choice, sine)
    return 0


def _bench_optimal(robot, limits, start, goal, k, damping, uncertainty, tolerance_mm, choice, sine,
                   repeats: int = 11) -> None:
    """The optimal move beside the screened candidates: its duration as ratios to them, and its
    planning time (p50/p99 of ``repeats`` plans, the first one, warming up scipy, left out)."""
    from .core.optimal import plan_optimal
    from .core.planning import PlanningError

    times = []
    try:
        for _ in range(repeats + 1):
            t0 = time.perf_counter()
            traj = plan_optimal(robot, limits, start, goal, k, damping, uncertainty, tolerance_mm * 1e-3)
            times.append(time.perf_counter() - t0)
    except PlanningError as exc:
        print(f"  optimal refuses: {exc}")
        return
    ms = np.array(times[1:]) * 1e3
    d = traj.t[-1]
    best = min((c for c in choice.candidates if c.feasible), key=lambda c: c.duration)
    print(f"  optimal: {d:.3f} s, worst case {traj.profile.worst_residual * 1e3:.3f} mm (verified on the samples at "
          f"81 frequencies); each candidate's duration / optimal: fastest screened ({best.name}) "
          f"{best.duration / d:.3f}, shortest sine {sine.duration / d if sine else float('nan'):.3f}; "
          f"planned in p50 {np.percentile(ms, 50):.0f} ms, p99 {np.percentile(ms, 99):.0f} ms "
          "(targets: 150 and 400 ms for the paper's case)")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m flexmove_ros.bench")
    sub = p.add_subparsers(dest="role", required=True)
    s = sub.add_parser("subscribe")
    s.add_argument("topic")
    s.add_argument("seconds", type=float)
    s.add_argument("kind", nargs="?", default="joint_trajectory", choices=("joint_trajectory", "imu"))
    t = sub.add_parser("timer-publisher")
    t.add_argument("rate", type=float)
    t.add_argument("seconds", type=float)
    t.add_argument("delay", type=float)
    b = sub.add_parser("bare-loop")
    b.add_argument("rate", type=float)
    b.add_argument("seconds", type=float)
    b.add_argument("realtime_priority", type=int)
    args = p.parse_args(argv)
    if args.role == "subscribe":
        role_subscribe(args.topic, args.seconds, args.kind)
    elif args.role == "bare-loop":
        role_bare_loop(args.rate, args.seconds, args.realtime_priority)
    else:
        role_timer_publisher(args.rate, args.seconds, args.delay)


if __name__ == "__main__":
    main()
