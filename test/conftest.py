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


def pytest_addoption(parser):
    parser.addoption(
        "--busy",
        action="store_true",
        help="run the tests with one CPU-bound process competing for the machine (a busy lab PC)",
    )


@pytest.fixture(scope="session", autouse=True)
def _busy_machine(request):
    """With --busy, one CPU-bound process (a pure-Python busy loop) runs for the whole session, as
    the other work on a lab PC would; it is ended when the session ends."""
    if not request.config.getoption("--busy"):
        yield None
        return
    import subprocess
    import sys

    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        yield hog
    finally:
        hog.kill()
        hog.wait()


# the longest modules (about 40-100 s each on 2 cores), longest first
LONGEST_FIRST = (
    "test_monitor_e2e",
    "test_calibrate_e2e",
    "test_faults",
    "test_ringing_e2e",
    "test_session",
    "test_tuning_e2e",
    "test_honest_loop",
    "test_accelerometer_node",
    "test_busy_rig",
)


def pytest_collection_modifyitems(session, config, items):
    """The longest modules first, then the others that start nodes, the pure ones last: the workers take
    whole modules in this order, so the long ones are spread over them early and the short ones even out
    the end (alphabetical order left a 55 s module for last)."""

    def rank(item):
        name = item.module.__name__.rpartition(".")[2]
        if name in LONGEST_FIRST:
            return 0, LONGEST_FIRST.index(name)
        nodes = "probe" in getattr(item, "fixturenames", ()) or "NodeProcess" in vars(item.module)
        return (1 if nodes else 2), 0

    order = {}
    for item in items:
        order.setdefault(item.module.__name__, (*rank(item), len(order)))
    items.sort(key=lambda item: order[item.module.__name__])
