import pytest

from flexmove_ros.io.config import default_params, limits_from_params, robot_from_params


@pytest.fixture(scope="module", autouse=True)
def _end_node_processes():
    """After each module, every node process it started is ended, whatever its fixtures did."""
    yield
    import rosutil

    rosutil.stop_all()


@pytest.fixture(scope="session")
def robot():
    return robot_from_params(default_params("planner"))


@pytest.fixture(scope="session")
def limits():
    return limits_from_params(default_params("planner"))


@pytest.fixture(scope="module")
def probe():
    """A test-side node on a random local ROS domain, for one test module."""
    import rclpy
    from rosutil import Probe, isolate

    isolate()
    rclpy.init()
    node = Probe()
    yield node
    node.destroy_node()
    rclpy.shutdown()
