"""Every node ends on SIGINT without a traceback while its subscriptions are busy, as under `ros2 launch`
(which sends each process SIGINT on Ctrl-C)."""

import signal
import time

import numpy as np
import pytest
from nav_msgs.srv import GetPlan
from rosutil import NodeProcess, wait_planner_sees
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.timeout(240)


def test_sigint_ends_every_node_cleanly_mid_move(probe, tmp_path, twice=True):
    """SIGINT to each node mid-move, then a second one 50 ms later (a user pressing Ctrl-C again)."""
    home = "[-0.2, 0.0, 0.0]"
    nodes = {
        "planner": NodeProcess("flexmove_ros.nodes.planner", ["-p", f"home:={home}"], log_path=tmp_path / "p.log"),
        "accelerometer": NodeProcess(
            "flexmove_ros.nodes.accelerometer", ["-p", f"sim.home:={home}"], log_path=tmp_path / "a.log"
        ),
        "monitor": NodeProcess("flexmove_ros.nodes.monitor", [], log_path=tmp_path / "m.log"),
        "recorder": NodeProcess(
            "flexmove_ros.nodes.recorder", ["-p", f"out:={tmp_path / 'bag'}"], log_path=tmp_path / "r.log"
        ),
    }
    stream = probe.record_raw(JointTrajectory, "joint_trajectory")
    try:
        assert probe.spin_until(
            lambda: probe.count_subscribers("/accel") >= 2 and probe.count_subscribers("/joint_trajectory") >= 2, 60
        ), {k: n.log()[-300:] for k, n in nodes.items()}
        wait_planner_sees(probe, 2, stream=2)  # the monitor and the recorder; fresh joint_states from the rig
        req = GetPlan.Request()
        req.goal.pose.position.x = 0.2
        assert probe.call(GetPlan, "plan_move", req, timeout=30).plan.poses  # streaming, samples flowing
        probe.spin_for(0.8)
        for n in nodes.values():
            n.proc.send_signal(signal.SIGINT)
        if twice:
            time.sleep(0.05)
            for n in nodes.values():
                if n.alive():
                    n.proc.send_signal(signal.SIGINT)
        for name, n in nodes.items():
            n.proc.wait(20)
            log = n.log()
            assert "Traceback" not in log, f"{name}:\n{log[-3000:]}"
            assert n.proc.returncode in (0, -signal.SIGINT), (name, n.proc.returncode, log[-1500:])
        # the planner, stopped mid-move, had its stream bring the move to rest before it ended
        probe.spin_for(0.5)
        last = stream.messages()[-1].points[0]
        assert np.allclose(list(last.velocities), 0.0, atol=1e-12), list(last.velocities)
    finally:
        for n in nodes.values():
            n.stop()


def test_a_ctrl_c_while_sigint_is_being_ignored_is_ignored_too(monkeypatch):
    """The second Ctrl-C can land inside ``signal.signal`` itself (a node's clean-up began a moment
    before): the handler then raises there, before SIG_IGN is set; it is set again, no traceback."""
    import signal as sig

    from flexmove_ros.nodes import params

    real, calls = sig.signal, []

    def interrupted_once(num, handler):
        calls.append(handler)
        if len(calls) == 1:
            raise KeyboardInterrupt
        return real(num, handler)

    old = sig.getsignal(sig.SIGINT)
    monkeypatch.setattr(sig, "signal", interrupted_once)
    try:
        try:
            params._ignore_sigint()
        except KeyboardInterrupt:
            pytest.fail("a Ctrl-C while SIGINT was being ignored escaped")
        assert calls == [sig.SIG_IGN, sig.SIG_IGN] and sig.getsignal(sig.SIGINT) == sig.SIG_IGN
    finally:
        real(sig.SIGINT, old)
