"""The real beam over real DDS: the simulated rig carries the paper's beam (three modes at large
deflection, its defaults), the planner plans optimal for it (beam.modes 3), and the monitor reads
mode 1's residual apart from mode 2 (mode1_ratio).  The truth is the rig's own model fed the setpoints
the stream sent, at the times it sent them: mode 1's free swing after the move over the monitor's window."""

import math

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rosutil import NodeProcess, isolate, loop_probe
from test_monitor_e2e import move  # the same move and checks

from flexmove_ros.core.beam import CantileverBeam
from flexmove_ros.core.simulation import RigConfig, VirtualRig
from flexmove_ros.io.config import default_params, robot_from_params

pytestmark = pytest.mark.timeout(400)
BEAM = CantileverBeam(tip_mass=0.09)
K = BEAM.natural_frequency
ZETA = 0.005
A, B = [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0]
WINDOW_PERIODS = 3.0


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    isolate()
    rclpy.init()
    logs = tmp_path_factory.mktemp("beam")
    procs = {
        "planner": NodeProcess(
            "flexmove_ros.nodes.planner",
            [
                "-p",
                f"home:={A}",
                "-p",
                f"natural_frequency:={K}",
                "-p",
                f"damping_ratio:={ZETA}",
                "-p",
                "profile:=optimal",
                "-p",
                "beam.modes:=3",
            ],
            log_path=logs / "planner.log",
        ),
        "accelerometer": NodeProcess(
            "flexmove_ros.nodes.accelerometer",
            ["-p", f"sim.damping_ratio:={ZETA}", "-p", "sim.noise_std:=0.001", "-p", f"sim.home:={A}"],
            log_path=logs / "accel.log",
        ),
        "monitor": NodeProcess(
            "flexmove_ros.nodes.monitor",
            ["-p", f"natural_frequency:={K}", "-p", f"window_periods:={WINDOW_PERIODS}"],
            log_path=logs / "monitor.log",
        ),
    }
    with loop_probe(procs) as (probe, statuses, state):
        state.update(at=A)
        yield probe, statuses, state


def _truth_mm(state, since: int) -> tuple:
    """Mode 1's half peak-to-peak (mm) over the monitor's window after the move, from the rig's model of
    the setpoints sent since the ``since``-th message."""
    box = state["stream"]
    sent = box.sent_ns()[since:]
    model = VirtualRig(
        robot_from_params(default_params("planner")),
        RigConfig(natural_frequency=K, damping_ratio=ZETA, beam=BEAM, modes=3, large_deflection=True),
    )
    model.samples(np.array([sent[0] - 10**7]))
    model.follow(sent, box.setpoints(since))
    model.samples(sent[0] + np.arange(0, int(((sent[-1] - sent[0]) * 1e-9 + 0.3) * 1500)) * 666_667)
    large = model.plant.large
    q, v = model.plant.q, model.plant.qd
    h, xs = 1.0 / 1500, [float(q[0, 0])]
    for _ in range(int(WINDOW_PERIODS * 2 * math.pi / K * 1500)):  # the free swing, mode 1's share
        q, v = large.step(q, v, 0.0, 0.0, h)
        xs.append(float(q[0, 0]))
    return 0.5 * (max(xs) - min(xs)) * 1e3


def test_optimal_on_the_beam_holds_and_the_monitor_reads_mode_1(rig):
    _, _, state = rig
    for _ in range(3):  # a stream held back beyond its look-ahead on a busy machine: invalid, said so; again
        since = len(state["stream"].sent_ns())
        status, values = move(rig)  # nothing lost or late on the way (the rig's counts), checked there
        if "beyond its look-ahead" not in status.message:
            break
        assert status.level == DiagnosticStatus.ERROR and values["amplitude_mm"] == "nan"
    else:
        pytest.fail("the stream stalled beyond its look-ahead in 3 moves in a row")
    assert status.level in (DiagnosticStatus.OK, DiagnosticStatus.WARN), status.message
    assert "mode 1, higher modes" in status.message, status.message
    truth = _truth_mm(state, since)
    # the plan's claim holds on the rig, and the monitor reads mode 1 within 5 %
    assert truth <= 1.0, truth
    assert float(values["amplitude_mm"]) == pytest.approx(truth, rel=0.05, abs=0.02), (values["amplitude_mm"], truth)
