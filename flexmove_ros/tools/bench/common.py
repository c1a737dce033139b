"""What the benchmarks share: a private ROS domain each, CPU and steal accounting from /proc, the helper
roles' command lines, a UDP sender for the accelerometer's source, and plain tables."""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from ..client import isolated_env as _isolated_env
from ..procs import Proc, node_command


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


def free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def udp_accelerometer(env: dict, port: int) -> Proc:
    """An accelerometer node taking FA101 datagrams on ``port`` (what ``send_measured`` sends)."""
    return Proc(
        node_command("flexmove_ros.nodes.accelerometer", ["source:=udp", f"udp.port:={port}"]), env, capture=False
    )


def received_between(sub_result: dict, t0_ns: int, t1_ns: int) -> int:
    """How many distinct samples stamped in [t0, t1) the subscriber role received."""
    stamps = np.load(sub_result["stamps"])
    os.unlink(sub_result["stamps"])
    return int(np.unique(stamps[(stamps >= t0_ns) & (stamps < t1_ns)]).size)


def send_measured(port: int, rate: float, seconds: float, warmup_s: float = 1.5):
    """A warm-up burst (so that every subscription has matched), then the measured signal; returns
    (t0_ns, t1_ns, count) of the measured part."""
    import socket

    from ...core.sensor import SensorModel
    from ...io import fa101

    period_ns = round(1e9 / rate)
    per = max(1, round(rate / 100))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        n_w = round(warmup_s * rate)
        seq = fa101.send_stream(
            sock, ("127.0.0.1", port), time.time_ns() + 50_000_000, period_ns, np.zeros(n_w), per_datagram=per
        )
        time.sleep(1.0)
        n = round(seconds * rate)
        t = np.arange(n) * period_ns * 1e-9
        volts = SensorModel().to_volts(0.3 * np.sin(2 * np.pi * 0.9 * t))
        t0 = time.time_ns() + 100_000_000
        fa101.send_stream(sock, ("127.0.0.1", port), t0, period_ns, volts, per_datagram=per, sequence=seq)
    finally:
        sock.close()
    return t0, t0 + n * period_ns, n


def role(*args) -> list:
    return [sys.executable, "-m", "flexmove_ros.tools.bench", *map(str, args)]


def print_table(header, rows) -> None:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, *rows]:
        print("  ".join(str(c).rjust(w) for c, w in zip(r, widths)))


def percentiles(ms) -> list:
    v = np.asarray(ms)
    return [f"{np.percentile(v, 50):.2f}", f"{np.percentile(v, 99):.2f}", f"{v.max():.2f}"]
