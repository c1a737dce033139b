"""``flexmove bench accel``: the accelerometer node's UDP source at several rates, what a subscriber
in another process receives, latency and CPU."""

from __future__ import annotations

import json
import time

from ..procs import Proc
from .common import (
    cpu_seconds,
    free_udp_port,
    isolated_env,
    print_table,
    received_between,
    role,
    send_measured,
    udp_accelerometer,
)


def bench_accel(rates_hz, seconds: float) -> int:

    print(
        f"flexmove bench accel: UDP source, {seconds:g} s per rate, 100 datagrams/s, subscriber in another "
        "process; baseline: the samples sent"
    )
    rows = []
    for rate in rates_hz:
        env = isolated_env()
        port = free_udp_port()
        node = udp_accelerometer(env, port)
        sub = Proc(role("subscribe", "accel", seconds + 9.0, "imu"), env)
        try:
            sub.proc.stdout.readline()
            time.sleep(2.0)  # node up
            cpu0, wall0 = cpu_seconds(node.pid), time.perf_counter()
            t0, t1, n = send_measured(port, rate, seconds)
            time.sleep(0.5)
            cpu = (cpu_seconds(node.pid) - cpu0) / (time.perf_counter() - wall0)
            got = json.loads(sub.finish(timeout=seconds + 30).strip().splitlines()[-1])
            got["received"] = received_between(got, t0, t1)
        finally:
            node.end()
            sub.end()
        lost = n - got["received"]
        rows.append(
            [
                f"{rate / 1000:g} kHz",
                str(n),
                str(got["received"]),
                str(lost),
                f"{100 * lost / n:.3f}%",
                f"{(got['latency_p50'] or float('nan')) * 1e3:.2f}",
                f"{(got['latency_p99'] or float('nan')) * 1e3:.2f}",
                f"{100 * cpu:.0f}%",
            ]
        )
    print_table(["rate", "sent", "received", "lost", "lost %", "latency p50 ms", "latency p99 ms", "CPU"], rows)
    print(
        "latency: from the sample's own time to its arrival, so it includes the datagram's 10 ms of batching; "
        "target: zero lost at 3 kHz"
    )
    return 0
