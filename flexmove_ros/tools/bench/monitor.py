"""``flexmove bench monitor``: the streaming filter against offline filtering, and the monitor node's
throughput and CPU at the sensor's rate."""

from __future__ import annotations

import json
import time

import numpy as np

from ..procs import Proc, node_command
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


def bench_monitor(seconds: float) -> int:
    _offline()
    rows = [_live(rate, seconds) for rate in (1500.0, 3000.0)]
    print(f"live pipeline, {seconds:g} s per rate: UDP -> accelerometer -> monitor -> accel_filtered subscriber")
    print_table(["rate", "samples sent", "filtered received", "monitor CPU", "accelerometer CPU"], rows)
    print("target: keeps up at 3 kHz with under half a core")
    return 0


def _offline() -> None:
    """The filter and the metrics in this process, batched as the node runs them, against one scipy
    call per sample."""
    from scipy import signal as sps

    from ...core.signal import SampleRing, StreamingFilter, butter_lowpass, residual_metrics

    fs = 1500.0
    n = int(60 * fs)
    t = (np.arange(n) * round(1e9 / fs)).astype(np.int64)
    x = 0.2 * np.sin(2 * np.pi * 0.92 * t * 1e-9) + np.random.default_rng(0).normal(0, 0.002, n)
    sos = butter_lowpass(4, 20.0, fs)
    batch = 30  # what the node filters every 20 ms at 1.5 kHz

    def ours():
        f, ring = StreamingFilter(sos), SampleRing(int(120 * fs))
        for i in range(0, n, batch):
            ring.extend(t[i : i + batch], x[i : i + batch], f.process(x[i : i + batch]))
            if i % int(6 * fs) == 0 and i:  # one move evaluated every 6 s
                wt, _, wy = ring.window(int(t[i] - 3.3e9), int(t[i]))
                residual_metrics(wt * 1e-9, wy, 5.78)

    def per_sample():  # the baseline: one scipy call per sample
        zi = sps.sosfilt_zi(sos) * x[0]
        m = n // 10
        for i in range(m):
            _, zi = sps.sosfilt(sos, x[i : i + 1], zi=zi)
        return m

    t0 = time.perf_counter()
    ours()
    rate_ours = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    m = per_sample()
    rate_base = m / (time.perf_counter() - t0)
    print("flexmove bench monitor: in-process filter + metrics on 60 s of 1.5 kHz data")
    print_table(
        ["method", "samples/s", "x real time at 1.5 kHz"],
        [
            ["batched sosfilt (20 ms) + ring + metrics per move", f"{rate_ours:,.0f}", f"{rate_ours / fs:,.0f}"],
            ["one sosfilt call per sample (baseline)", f"{rate_base:,.0f}", f"{rate_base / fs:,.0f}"],
        ],
    )
    print(f"ratio batched / per-sample: {rate_ours / rate_base:.1f}")


def _live(rate: float, seconds: float) -> list:
    """UDP datagrams at ``rate`` to an accelerometer, its samples through the monitor to a subscriber:
    its table row (sent, received, the monitor's and the accelerometer's CPU)."""
    env = isolated_env()
    port = free_udp_port()
    accel = udp_accelerometer(env, port)
    mon = Proc(node_command("flexmove_ros.nodes.monitor"), env, capture=False)
    sub = Proc(role("subscribe", "accel_filtered", seconds + 9.0, "imu"), env)
    try:
        sub.proc.stdout.readline()
        time.sleep(2.0)
        cpu0, cpu_a0, wall0 = cpu_seconds(mon.pid), cpu_seconds(accel.pid), time.perf_counter()
        t0, t1, count = send_measured(port, rate, seconds)
        time.sleep(0.5)
        wall = time.perf_counter() - wall0
        cpu = (cpu_seconds(mon.pid) - cpu0) / wall
        cpu_a = (cpu_seconds(accel.pid) - cpu_a0) / wall
        got = json.loads(sub.finish(timeout=seconds + 30).strip().splitlines()[-1])
        got["received"] = received_between(got, t0, t1)
    finally:
        for p in (accel, mon, sub):
            p.end()
    return [f"{rate / 1000:g} kHz", str(count), str(got["received"]), f"{100 * cpu:.0f}%", f"{100 * cpu_a:.0f}%"]
