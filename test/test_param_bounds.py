"""String and array parameters are bounded, names never empty: refused with the reason at set time and
at start-up, on every node (one rule, params.oversized)."""

import subprocess
import sys

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rosutil import NodeProcess

from flexmove_ros.nodes.params import MAX_ITEMS, MAX_STRING_CHARS, oversized

pytestmark = pytest.mark.timeout(240)


def test_the_rule():
    assert oversized("", 1.0) == "a parameter name must not be empty"
    assert oversized("frame_id", "x" * MAX_STRING_CHARS) is None
    assert "characters" in oversized("frame_id", "x" * (MAX_STRING_CHARS + 1))
    assert "items" in oversized("home", [0.0] * (MAX_ITEMS + 1))
    assert "an item" in oversized("joint_names", ["a", "b" * (MAX_STRING_CHARS + 1)])


def _string(name, value):
    return ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value))


NODES = {
    "accelerometer": "flexmove_ros.nodes.accelerometer",
    "planner": "flexmove_ros.nodes.planner",
    "monitor": "flexmove_ros.nodes.monitor",
}


def test_a_megabyte_frame_id_or_an_empty_name_is_refused(probe, tmp_path):
    procs = {node: NodeProcess(module, [], log_path=tmp_path / f"{node}.log") for node, module in NODES.items()}
    try:
        for node, proc in procs.items():
            client = probe.create_client(SetParameters, f"/{node}/set_parameters")
            assert client.wait_for_service(60), proc.log()
            probe.destroy_client(client)
            res = probe.call(
                SetParameters,
                f"/{node}/set_parameters",
                SetParameters.Request(parameters=[_string("frame_id", "f" * 1_000_000), _string("", "x")]),
                timeout=30,
            )
            assert [r.successful for r in res.results] == [False, False], (node, res.results)
            assert "more than" in res.results[0].reason and "must not be empty" in res.results[1].reason
            res = probe.call(
                SetParametersAtomically,
                f"/{node}/set_parameters_atomically",
                SetParametersAtomically.Request(parameters=[_string("frame_id", "f" * 1_000_000)]),
                timeout=30,
            )
            assert not res.result.successful and "more than" in res.result.reason, node
            assert proc.alive(), node
    finally:
        for proc in procs.values():
            proc.stop()


def test_an_oversized_string_on_the_command_line_exits_1_with_the_reason(probe):  # (probe: an isolated domain)
    proc = subprocess.run(
        [sys.executable, "-m", "flexmove_ros.nodes.accelerometer", "--ros-args", "-p", f"frame_id:={'f' * 5000}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1, proc.stderr[-500:]
    assert "frame_id: a string of 5000 characters" in proc.stderr
