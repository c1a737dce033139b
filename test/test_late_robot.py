"""A robot whose drive comes up (or whose link to the stream is matched) after a move has begun: it
never gets that move's first setpoints, holds, then jumps, and it must say so."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.srv import GetPlan
from rosutil import NodeProcess, wait_planner_sees

from flexmove_ros.io.diagnostics import SAMPLES, latest
from flexmove_ros.io.move_info import move_name, values_of
from flexmove_ros.nodes import qos
from flexmove_ros.tools.client import plan_request

HALF = 0.205


def test_a_rig_that_joins_a_move_late_counts_what_it_missed(probe, tmp_path):
    """A robot whose drive comes up (or whose link is matched) after a move has begun never gets that
    move's first setpoints: it holds, then jumps.  It counts them as lost, from the move's announced
    start, and the move's result is invalid."""
    home = f"[{-HALF / 2}, 0.0, 0.0]"
    planner = NodeProcess(
        "flexmove_ros.nodes.planner",
        ["-p", f"home:={home}", "-p", "start_at_home:=true", "-p", "periods:=7.0"],  # a 7.6 s move
        log_path=tmp_path / "planner.log",
    )
    monitor = NodeProcess("flexmove_ros.nodes.monitor", log_path=tmp_path / "monitor.log")
    accel = None
    try:
        statuses = {}
        probe.create_subscription(
            DiagnosticStatus, "residual_oscillation", lambda s: statuses.__setitem__(s.name, s), qos.RECORDS
        )
        diags = probe.record(DiagnosticArray, "/diagnostics")
        wait_planner_sees(probe, 1, measured=False)  # the monitor
        resp = probe.call(GetPlan, "/plan_move", plan_request([HALF / 2, 0.0, 0.0]))
        assert resp.plan.poses, planner.log()[-1000:]
        stamp = resp.plan.poses[0].header.stamp
        name = move_name(stamp.sec * 10**9 + stamp.nanosec)
        probe.spin_for(1.5)  # the move streams; no robot yet
        accel = NodeProcess(
            "flexmove_ros.nodes.accelerometer", ["-p", f"sim.home:={home}"], log_path=tmp_path / "accel.log"
        )
        assert probe.spin_until(lambda: name in statuses, 40.0), f"no report of {name}"
        # no residual is given as a result: invalid (ERROR), or not evaluated when the rig's samples
        # begin after the window's start (the monitor cannot tell that from its own late start)
        report = statuses[name]
        assert report.level == DiagnosticStatus.ERROR or values_of(report)["amplitude_mm"] == "nan", report.message
        probe.spin_for(1.5)  # a diagnostics period
        rig = values_of(latest(diags, SAMPLES))
        assert int(rig["setpoints_lost"]) >= 1.5 * 1500, rig  # at least the 1.5 s before it was started
    finally:
        for node in (accel, monitor, planner):
            if node is not None:
                node.stop()
