import functools
import os
from pathlib import Path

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
    parser.addoption(
        "--no-ros",
        action="store_true",
        help="only the modules that need no ROS at all (the core's own tests; what mutation testing runs)",
    )


def pytest_ignore_collect(collection_path, config):
    """With --no-ros, a test module that names ROS, starts nodes (``starts_nodes``, ``LIGHT``) or runs
    other programs (colcon) is not collected."""
    if not config.getoption("--no-ros") or not collection_path.name.startswith("test_"):
        return None
    path = str(collection_path)
    needs_more = collection_path.stem in LIGHT or starts_nodes(path) or "subprocess" in Path(path).read_text()
    return True if needs_more else None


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
    "test_faults",
    "test_session",
    "test_calibrate_e2e",
    "test_ringing_e2e",
    "test_tuning_e2e",
    "test_honest_loop",
    "test_accelerometer_node",
    "test_busy_rig",
)
# what a module that starts nodes (or a tool that starts them) says somewhere in its source
_NODE_MARKS = (
    "rclpy",
    "rosutil",
    "probe",
    "NodeProcess",
    "flexmove_ros.nodes",
    "flexmove_ros.tools.bench",
    '"demo"',
    '"record"',
    '"calibrate"',
    '"bench"',
)


# modules that name ROS or start nodes but stream nothing in real time (parameters, refusals, documents,
# message builders, bags written in-process): they may run beside two sets of streaming nodes
LIGHT = (
    "test_bags",
    "test_cli",
    "test_convert",
    "test_docs",
    "test_k_range",
    "test_launch",
    "test_param_bounds",
    "test_purity",
    "test_ringing_rules",
)


@functools.cache
def starts_nodes(path: str) -> bool:
    """Whether the test module at ``path`` starts ROS nodes that work in real time (streams, samples),
    or runs something that does."""
    if Path(path).stem in LIGHT:
        return False
    text = Path(path).read_text()
    return any(mark in text for mark in _NODE_MARKS)


def pytest_collection_modifyitems(session, config, items):
    """The longest modules first, then the others that start nodes, the pure ones last: the workers take
    whole modules in this order (xdist's own reordering by test count is off in setup.cfg), so the long
    ones are spread over them early and the short ones even out the end."""

    def rank(item):
        name = item.module.__name__.rpartition(".")[2]
        if name in LONGEST_FIRST:
            return 0, LONGEST_FIRST.index(name)
        return (1 if starts_nodes(str(item.path)) else 2), 0

    order = {}
    for item in items:
        order.setdefault(item.module.__name__, (*rank(item), len(order)))
    items.sort(key=lambda item: order[item.module.__name__])


def _pure_worker(count: int) -> str | None:
    """The worker that takes only modules that start no node, with three workers or more: the last."""
    return f"gw{count - 1}" if count >= 3 else None


def pytest_configure(config):
    """The worker of pure modules runs at the lowest priority: the nodes' real-time work on the other
    workers always comes first, and the pure tests take the CPU the waiting end-to-end tests leave."""
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
    if _pure_worker(count) is not None and os.environ.get("PYTEST_XDIST_WORKER") == _pure_worker(count):
        os.nice(19)


def pytest_xdist_make_scheduler(config, log):
    """With three workers or more: whole modules, as --dist loadfile, but the modules that start nodes
    go to all workers but the last, and the last takes only pure ones.  Two node sets at once fit this
    2-core machine; a third made the streams fall behind their look-ahead."""
    from xdist.scheduler import LoadFileScheduling

    if config.getoption("dist") != "loadfile" or _pure_worker(config.getoption("numprocesses") or 0) is None:
        return None
    pure_id = _pure_worker(config.getoption("numprocesses"))
    root = Path(config.rootpath)

    class PureApart(LoadFileScheduling):
        def _assign_work_unit(self, node):
            pure = node.gateway.id == pure_id
            kind = {scope: starts_nodes(str(root / scope)) for scope in self.workqueue}
            for scope in self.workqueue:
                if (not kind[scope]) if (pure or not any(kind.values())) else kind[scope]:
                    self.workqueue[scope] = self.workqueue.pop(scope)  # to the end: popitem(last=True)
                    break
            else:
                return  # nothing this worker may take: it waits for the end of the run
            scope, work_unit = self.workqueue.popitem(last=True)
            self.assigned_work.setdefault(node, {})[scope] = work_unit
            collection = self.registered_collections[node]
            node.send_runtest_some([collection.index(nodeid) for nodeid, done in work_unit.items() if not done])

    return PureApart(config, log)
