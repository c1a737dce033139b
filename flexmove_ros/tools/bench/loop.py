"""``flexmove bench loop``: what the whole loop costs this machine, and whether anything was lost.

It starts the demo's node set (planner with its stream process, the simulated accelerometer rig,
monitor, recorder), streams the paper's move (0.41 m, n = 2) back and forth for ``stream_s``, then
leaves the nodes idle for ``idle_s``.  For each node it prints its share of one core (utime + stime
from ``/proc``, child processes included) while streaming and while idle; then what was lost per
topic (the recorder's sequence gaps, and the bag against what the publishers say they sent), the
simulated robot's late and lost setpoints and its largest lag.  Beside it, in the same run: a bare
1.5 kHz raw publisher/subscriber pair of rclpy, the floor of transport here.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from ...io import diagnostics as names
from ..procs import Proc
from .common import cpu_seconds, isolated_env, print_table, role

TARGET_IDLE = 0.30  # of one core: the three nodes idle, together
TARGET_STREAMING = 0.80  # of one core: the whole loop while streaming, recorder included
NODES = ("planner", "accelerometer", "monitor", "recorder")


def baseline(seconds: float, rate: float = 1500.0) -> dict:
    """A bare raw publisher/subscriber pair at ``rate``: their CPU (share of one core, both
    processes) while publishing, and what arrived."""
    env = isolated_env()
    sub = Proc(role("raw-pair", rate, seconds + 3.0, "sub"), env)
    sub.proc.stdout.readline()  # ready
    pub = Proc(role("raw-pair", rate, seconds, "pub"), env)
    time.sleep(1.2)  # its discovery pause
    pids = (pub.pid, sub.pid)
    c0, t0 = sum(cpu_seconds(p) for p in pids), time.monotonic()
    time.sleep(seconds * 0.9)
    c1, t1 = sum(cpu_seconds(p) for p in pids), time.monotonic()
    sent = json.loads(pub.finish(seconds + 30.0).strip().splitlines()[-1])["published"]
    got = json.loads(sub.finish(30.0).strip().splitlines()[-1])
    return {"cpu": (c1 - c0) / (t1 - t0), "published": sent, "received": got["received"], "lost": got["lost"]}


class _Loop:
    """The node set, a client node in this process, and the diagnostics it has seen."""

    def __init__(self, out: Path):
        import rclpy

        from ..client import NodeClient
        from ..demo import Nodes

        self.nodes = Nodes(out, 0.41, 0.005, 0.002)
        rclpy.init()
        self.node = rclpy.create_node("flexmove_bench_loop")
        self.client = NodeClient(self.node, check=self.nodes.check)
        self.watch = self.client.watch

    def values(self, part: str) -> dict:
        return self.watch.values(part)

    def cpu(self) -> dict:
        return {name: cpu_seconds(p.pid) for name, p in self.nodes.procs.items()}

    def wait_ready(self) -> None:
        n, spin = self.node, self.client.spin_until
        spin(lambda: n.count_publishers("/accel") > 0 and n.count_subscribers("/accel") >= 2, 60.0, "the nodes")
        spin(lambda: n.count_subscribers("/joint_trajectory") >= 2, 30.0, "the rig and the recorder to subscribe")
        spin(
            lambda: (
                self.values(names.STREAM).get("joint_states_fresh") == "true"
                and int(self.values(names.STREAM).get("planned_trajectory_subscribers", 0)) >= 2
            ),
            30.0,
            "the planner to see the rig and its subscribers",
        )

    def move(self, goal) -> int:
        """One move to ``goal``, waited for to its end; the stream's published count."""
        from ...core.units import stamp_ns
        from ...io.move_info import move_name

        resp = self.client.plan_move(goal, "the paper's move")
        start = stamp_ns(resp.plan.poses[0].header.stamp)
        record = lambda: self.watch.moves.get(move_name(start))
        self.client.spin_until(lambda: record() is not None, 10.0, "the move's record")
        end = record().end_ns
        self.client.spin_until(
            lambda: time.time_ns() > end + 300_000_000 and self.values(names.STREAM).get("streaming") == "false",
            60.0,
            "the move to end",
        )
        return int(float(self.values(names.STREAM).get("published", "0")))

    def idle(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        self.client.spin_until(lambda: time.monotonic() >= end, seconds + 5.0, "the idle phase")

    def close(self):
        from ..demo import close_session

        return close_session(self.node, self.nodes)


def _share(a: dict, b: dict, seconds: float) -> dict:
    return {k: (b[k] - a[k]) / seconds for k in a}


def bench_loop(stream_s: float = 20.0, idle_s: float = 10.0, baseline_s: float = 10.0) -> int:
    print(
        f"flexmove bench loop: baseline (bare raw publisher/subscriber pair at 1.5 kHz, {baseline_s:g} s) ...",
        flush=True,
    )
    base = baseline(baseline_s)
    out = Path(tempfile.mkdtemp(prefix="flexmove-bench-loop-"))
    print(
        f"the demo's node set (session {out}): the paper's move back and forth for {stream_s:g} s, then idle "
        f"{idle_s:g} s ...",
        flush=True,
    )
    loop = _Loop(out)
    try:
        run = _measure(loop, stream_s, idle_s)
    finally:
        rec = loop.close()
    _print_shares(run, base)
    return _print_losses(run, base, out, rec)


def _measure(loop: _Loop, stream_s: float, idle_s: float) -> dict:
    """The nodes' CPU while the paper's move goes back and forth for ``stream_s`` and then while idle,
    the setpoints published, and what the rig, the recorder and the monitor say at the end."""
    loop.wait_ready()
    loop.idle(2.0)  # start-up's own work done
    published, moves = 0, 0
    c0, t0 = loop.cpu(), time.monotonic()
    at = 0.205
    while time.monotonic() - t0 < stream_s:
        published += loop.move([at, 0.0, 0.0])
        moves, at = moves + 1, -at
    c1, t1 = loop.cpu(), time.monotonic()
    loop.idle(idle_s)
    c2, t2 = loop.cpu(), time.monotonic()
    return {
        "streaming": _share(c0, c1, t1 - t0),
        "idle": _share(c1, c2, t2 - t1),
        "published": published,
        "moves": moves,
        "rig": loop.values(names.SAMPLES),
        "recorder": loop.values(names.BAG),
        "monitor": loop.values(names.OBJECT_STATE),
    }


THREE = ("planner", "accelerometer", "monitor")


def _print_shares(run: dict, base: dict) -> None:
    streaming, idle = run["streaming"], run["idle"]
    rows = [
        [name + (" (+stream)" if name == "planner" else ""), f"{100 * streaming[name]:.1f}", f"{100 * idle[name]:.1f}"]
        for name in NODES
    ]
    rows.append(
        ["three nodes", f"{100 * sum(streaming[n] for n in THREE):.1f}", f"{100 * sum(idle[n] for n in THREE):.1f}"]
    )
    rows.append(["whole loop", f"{100 * sum(streaming.values()):.1f}", f"{100 * sum(idle.values()):.1f}"])
    rows.append(["baseline: raw pair 1.5 kHz", f"{100 * base['cpu']:.1f}", ""])
    print()
    print_table(["process", "streaming [% of a core]", "idle [% of a core]"], rows)
    ratio = sum(streaming.values()) / base["cpu"] if base["cpu"] > 0 else float("nan")
    print(
        f"\nwhole loop while streaming / baseline pair: {ratio:.2f}x ({run['moves']} moves, "
        f"{run['published']} setpoints)"
    )
    idle_three = sum(idle[n] for n in THREE)
    print(
        f"targets: three nodes idle {100 * idle_three:.1f} % <= {100 * TARGET_IDLE:.0f} %: "
        f"{'met' if idle_three <= TARGET_IDLE else 'NOT met'}; whole loop streaming "
        f"{100 * sum(streaming.values()):.1f} % <= {100 * TARGET_STREAMING:.0f} %: "
        f"{'met' if sum(streaming.values()) <= TARGET_STREAMING else 'NOT met'}"
    )


def _print_losses(run: dict, base: dict, out: Path, rec) -> int:
    """What was lost or late on the way, and the bag read back; 1 if anything was."""
    from ...io.bags import BagError, verify_bag

    rig, recorder, monitor, published = run["rig"], run["recorder"], run["monitor"], run["published"]
    lost = {k[len("lost ") :]: v for k, v in recorder.items() if k.startswith("lost ")}
    print(
        f"lost per topic (recorder's sequence gaps): {lost or 'none'}; baseline pair lost {base['lost']} of "
        f"{base['published']}"
    )
    print(
        f"simulated robot: {rig.get('setpoints_late', '?')} setpoints late, {rig.get('setpoints_lost', '?')} lost "
        f"in transport, {rig.get('setpoints_received', '?')} received; largest lag {rig.get('max_lag_s', '?')} s; "
        f"monitor: {monitor.get('samples_lost', '?')} samples lost"
    )
    bad = bool(lost) or rig.get("setpoints_late", "0") != "0" or rig.get("setpoints_lost", "0") != "0"
    try:
        counts = verify_bag(out / "bag")
    except BagError as exc:
        print(f"bag: {exc}")
        return 1
    held = counts.get("/joint_trajectory", 0)
    print(
        f"bag: {sum(counts.values())} messages read back whole by rosbags and mcap; /joint_trajectory holds {held} "
        f"of the {published} setpoints published (recorder exit {rec})"
    )
    return 1 if bad or held < published else 0
