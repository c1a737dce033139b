"""``flexmove demo --scenario ringing``: moves that start from a ringing object, on the simulated
Orthoglide over real DDS (the same nodes as ``flexmove demo``).

A 0.2 m sine move with n = 2.5 leaves the object ringing.  The next move back is planned (a) from
rest, (b) with the planner's ``cancel_oscillation``; then the object is made to ring once more and
the planner's ``settle`` stills it where the robot is.  Before each ringing move the simulated object
is reset to rest, so that every case starts from the same ring.  The table shows each move's
duration and the monitor's residual; the report plots the monitor's estimate beside the rig's truth.
"""

from __future__ import annotations

import time
from pathlib import Path

from ..core.units import stamp_ns
from ..io.move_info import level_name, move_name, values_of
from .client import NodeClient
from .demo import DemoError, check_bag, close_session, open_session, planner_subscribers

K, ZETA, DISTANCE = 5.78, 0.005, 0.2
STEPS = (  # (label, what it does)
    ("ring", "sine n = 2.5 (leaves the object ringing)"),
    ("from rest", "optimal, planned from rest"),
    ("ring", "sine n = 2.5"),
    ("cancel_oscillation", "optimal, planned from the estimated swing"),
    ("ring", "sine n = 2.5"),
    ("settle", "settle: out and back along x"),
)


def run(out=None, noise: float = 0.002, report: bool = True, quiet: bool = False) -> tuple[list[dict], Path]:
    from diagnostic_msgs.msg import DiagnosticStatus

    from ..nodes import qos

    out, nodes, node, statuses = open_session(
        out, "ringing-%Y%m%d-%H%M%S", "flexmove_demo_ringing", DISTANCE, ZETA, noise=noise
    )
    t_start = time.monotonic()
    records: dict[str, dict] = {}
    node.create_subscription(
        DiagnosticStatus, "planned_move", lambda s: records.__setitem__(s.name, values_of(s)), qos.RECORDS
    )
    echo = (lambda *a, **k: None) if quiet else (lambda text="", end="\n": print(text, end=end, flush=True))
    client = NodeClient(node, check=nodes.check, error=DemoError)
    rows: list[dict] = []
    try:
        echo(f"flexmove demo --scenario ringing: {DISTANCE:g} m moves, k = {K} rad/s, zeta = {ZETA}; session in {out}")
        _ready(node, client)
        at = -DISTANCE / 2
        for i, (label, what) in enumerate(STEPS):
            echo(f"[{i + 1}/{len(STEPS)}] {label}: {what} ...", end="")
            if label != "settle":
                at = -at
            name = _step(client, label, at, records, nodes)
            client.spin_until(lambda: name in statuses, 60.0, f"the monitor's report of {name}")
            v = values_of(statuses[name])
            rows.append(
                {
                    "step": label,
                    "move": what,
                    "duration_s": float(v["move_duration_s"]),
                    "residual_mm": float(v["amplitude_mm"]),
                    "level": level_name(statuses[name].level),
                    "start_state": records.get(name, {}).get("start_state", ""),
                }
            )
            echo(f" ±{rows[-1]['residual_mm']:.3g} mm ({rows[-1]['duration_s']:.3f} s)")
    finally:
        rec = close_session(node, nodes)
    check_bag(out / "bag", rec, nodes, echo)
    _finish(rows, out, report, echo)
    echo(f"\nsession: {out}; {time.monotonic() - t_start:.0f} s")
    return rows, out


def _ready(node, client) -> None:
    """Until the nodes are up and see each other; the rig, the monitor and the planner set to this k."""
    client.spin_until(
        lambda: node.count_publishers("/accel") > 0 and node.count_subscribers("/accel") >= 2,
        60.0,
        "the nodes to come up",
    )
    seen, measured = planner_subscribers(client, 2)
    if seen < 2 or not measured:
        raise DemoError("the planner does not see the monitor, the recorder and the robot after 30 s")
    client.spin_until(lambda: node.count_subscribers("/joint_trajectory") >= 2, 30.0, "the stream's subscribers")
    client.set_params("accelerometer", **{"sim.natural_frequency": K, "sim.damping_ratio": ZETA})
    client.set_params("monitor", natural_frequency=K)
    client.set_params(
        "planner", natural_frequency=K, damping_ratio=ZETA, frequency_uncertainty=0.0, residual_tolerance_mm=0.5
    )


def _step(client, label: str, at: float, records: dict, nodes) -> str:
    """One step of the scenario, started: settle where the robot is, or a move to ``at`` on x (from rest
    with a non-integer sine, or optimal, with or without cancel_oscillation); the move's name."""
    from std_srvs.srv import Trigger

    if label == "settle":
        resp = client.call(Trigger, "settle", Trigger.Request())
        if not resp.success:
            raise DemoError(f"settle refused: {resp.message}")
        return _newest(client, records, "settle")
    if label == "ring":
        client.set_params("accelerometer", **{"sim.seed": 0})  # the object at rest
        client.set_params("planner", profile="sine", periods=2.5, cancel_oscillation=False)
    else:
        client.set_params("planner", profile="optimal", cancel_oscillation=label == "cancel_oscillation")
    resp = client.plan_move([at, 0.0, 0.0], f"the move ({label})")
    return move_name(stamp_ns(resp.plan.poses[0].header.stamp))


def _finish(rows, out: Path, report: bool, echo) -> None:
    table = markdown(rows)
    (out / "table.md").write_text(table + "\n", encoding="utf-8")
    echo("\n" + table)
    if report:
        from .report import plot_object_state

        if plot_object_state(out / "bag", out / "report" / "object_state.png"):
            echo(f"the estimate beside the rig's truth: {out / 'report' / 'object_state.png'}")


def _newest(client, records: dict, profile: str) -> str:
    """The name of the newest planned_move record of ``profile``."""
    client.spin_until(
        lambda: any(v.get("profile") == profile for v in records.values()),
        10.0,
        f"the planner's record of the {profile} move",
    )
    return max((n for n, v in records.items() if v.get("profile") == profile), key=lambda n: records[n]["move_start"])


def markdown(rows) -> str:
    lines = [
        "| step | move | duration (s) | residual (mm, monitor) | level | planned from |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    lines += [
        f"| {r['step']} | {r['move']} | {r['duration_s']:.3f} | ±{r['residual_mm']:.3f} | {r['level']} | "
        f"{r['start_state'] or 'rest'} |"
        for r in rows
    ]
    return "\n".join(lines)
