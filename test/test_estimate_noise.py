"""The monitor's estimate works with the sensor it watches: its white noise is measured, not assumed."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rosutil import NodeProcess, latest_status
from sensor_msgs.msg import JointState

pytestmark = pytest.mark.timeout(120)


@pytest.mark.parametrize("noise", [0.02])
def test_a_noisier_sensor_than_assumed_still_gives_object_state(probe, tmp_path, noise):
    """With 0.002 m/s^2 assumed, a 0.02 m/s^2 sensor kept the filter's consistency near 100 and
    object_state was never published; measured, it is published and consistent."""
    accel = NodeProcess(
        "flexmove_ros.nodes.accelerometer", ["-p", f"sim.noise_std:={noise}"], log_path=tmp_path / "accel.log"
    )
    monitor = NodeProcess("flexmove_ros.nodes.monitor", [], log_path=tmp_path / "monitor.log")
    try:
        states = probe.record(JointState, "object_state")
        diags = probe.record(DiagnosticArray, "/diagnostics")
        assert probe.spin_until(lambda: len(states) > 20, 30), monitor.log()[-2000:]

        def measured():
            st = latest_status(diags, lambda n: n.endswith("object state"))
            return {} if st is None else {kv.key: kv.value for kv in st.values}

        # the diagnostics of a period after the noise was measured (once a second)
        assert probe.spin_until(lambda: "accel_noise_std" in measured(), 5), measured()
        values = measured()
        assert float(values["accel_noise_std"]) == pytest.approx(noise, rel=0.1)
        assert float(values["consistency"]) < 3.0
    finally:
        monitor.stop()
        accel.stop()
