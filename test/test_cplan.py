"""GetPlan through rcl's C API: the C layouts are the installed headers' own, and what a C client and
an rclpy client receive is exactly the reply, over real DDS."""

import ctypes
import os
import shutil
import subprocess
import threading
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.srv import GetPlan
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message

from flexmove_ros.nodes import convert, cplan
from rosutil import isolate

pytestmark = pytest.mark.timeout(120)

NAME = "/ns/plan_x"  # plan_move in namespace ns, remapped


def test_the_c_libraries_load_here():
    assert cplan.available() is None


# ----------------------------------------------------------------------------- layouts
C_TYPES = {
    cplan.Time: "builtin_interfaces__msg__Time",
    cplan.String: "rosidl_runtime_c__String",
    cplan.Header: "std_msgs__msg__Header",
    cplan.Point: "geometry_msgs__msg__Point",
    cplan.Quaternion: "geometry_msgs__msg__Quaternion",
    cplan.Pose: "geometry_msgs__msg__Pose",
    cplan.PoseStamped: "geometry_msgs__msg__PoseStamped",
    cplan.PoseStampedSequence: "geometry_msgs__msg__PoseStamped__Sequence",
    cplan.Path: "nav_msgs__msg__Path",
    cplan.GetPlanRequest: "nav_msgs__srv__GetPlan_Request",
    cplan.GetPlanResponse: "nav_msgs__srv__GetPlan_Response",
    cplan.RequestId: "rmw_request_id_t",
    cplan.Allocator: "rcutils_allocator_t",
}
HANDLES = ("rcl_service_t", "rcl_client_t")
OPAQUE = ("rcl_wait_set_t", "rcl_service_options_t", "rcl_client_options_t")


def test_c_layouts_match_the_installed_headers(tmp_path):
    gcc = shutil.which("gcc")
    include = os.path.join(os.path.dirname(cplan._library_dir() or ""), "include")
    if gcc is None or not os.path.isdir(include):
        pytest.skip("needs gcc and the ROS headers beside librcl.so")
    lines = ["#include <stdio.h>", "#include <stddef.h>", "#include <rcl/rcl.h>",
             "#include <nav_msgs/srv/detail/get_plan__struct.h>", "int main(void) {"]
    expected = {}
    for cls, ctype in C_TYPES.items():
        lines.append(f'printf("{ctype} %zu\\n", sizeof({ctype}));')
        expected[ctype] = ctypes.sizeof(cls)
        for field, _ in cls._fields_:
            key = f"{ctype}.{field}"
            lines.append(f'printf("{key} %zu\\n", offsetof({ctype}, {field}));')
            expected[key] = getattr(cls, field).offset
    for ctype in HANDLES:
        lines.append(f'printf("{ctype} %zu\\n", sizeof({ctype}));')
        expected[ctype] = ctypes.sizeof(cplan._Handle)
    for ctype in OPAQUE:
        lines.append(f'printf("fits {ctype} %d\\n", (int)(sizeof({ctype}) <= {len(cplan._Opaque().bytes)} '
                     f'&& sizeof({ctype}) > 16));')
        expected[f"fits {ctype}"] = 1
    lines.append(f'printf("depth %zu\\n", offsetof(rcl_service_options_t, qos.depth));')
    expected["depth"] = cplan.QOS_DEPTH_OFFSET
    lines.append("return 0; }")
    src = tmp_path / "layout.c"
    src.write_text("\n".join(lines))
    flags = [f"-I{os.path.join(include, d)}" for d in sorted(os.listdir(include))]
    subprocess.run([gcc, *flags, "-o", str(tmp_path / "layout"), str(src)], check=True, capture_output=True)
    out = subprocess.run([str(tmp_path / "layout")], check=True, capture_output=True, text=True).stdout
    got = {k: int(v) for k, v in (line.rsplit(" ", 1) for line in out.splitlines())}
    assert got == expected
    assert cplan.POSE_DTYPE.itemsize == got["geometry_msgs__msg__PoseStamped"]


# ----------------------------------------------------------------------------- over DDS
class Server:
    """A node in namespace ns with plan_move remapped to plan_x, serving whatever ``reply`` is."""

    def __init__(self):
        self.node = rclpy.create_node("server", namespace="ns",
                                      cli_args=["--ros-args", "-r", "plan_move:=plan_x"])
        self.requests, self.sent = [], []
        self.reply = None
        self.threads = set()
        self.service = cplan.PlanService(self.node, "plan_move", self.handle, after_reply=self.sent.append)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.spinner = threading.Thread(target=self.executor.spin, daemon=True)
        self.spinner.start()

    def handle(self, request):
        self.threads.add(threading.current_thread().name)
        self.requests.append(request)
        if isinstance(self.reply, Exception):
            raise self.reply
        return self.reply

    def close(self):
        self.service.close()
        self.executor.shutdown()
        self.spinner.join(5)
        self.node.destroy_node()


@pytest.fixture(scope="module")
def dds():
    isolate()
    rclpy.init()
    server = Server()
    client_node = rclpy.create_node("client")
    c_client = cplan.PlanClient(client_node, NAME)
    py_client = client_node.create_client(GetPlan, NAME)
    end = time.monotonic() + 20
    while not (c_client.service_is_ready() and py_client.service_is_ready()):
        assert time.monotonic() < end, "the service was not discovered"
        time.sleep(0.05)
    yield {"server": server, "node": client_node, "c": c_client, "py": py_client}
    c_client.close()
    client_node.destroy_node()
    server.close()
    rclpy.shutdown()


def py_call(dds, request):
    fut = dds["py"].call_async(request)
    rclpy.spin_until_future_complete(dds["node"], fut, timeout_sec=10)
    assert fut.done(), "no answer"
    return fut.result()


def a_reply(n, seed=0):
    rng = np.random.default_rng(seed)
    start = 1_797_000_000_987_654_321
    stamps = start + np.cumsum(rng.integers(1, 10**9, size=n))
    return cplan.PathReply("wörld", start, stamps.astype(np.int64), rng.normal(size=(n, 3)))


def test_remapped_name_is_rcls_own(dds):
    assert dds["server"].node.resolve_service_name("plan_move") == NAME


@pytest.mark.parametrize("n", [3263, 1, 0])
def test_both_clients_receive_exactly_the_reply(dds, n):
    reply = dds["server"].reply = a_reply(n, seed=n)
    got, frames = dds["c"].call([0.1, 0.2, 0.3], frame_id="world", frames=True)
    assert got.frame_id == reply.frame_id and got.stamp_ns == reply.stamp_ns
    assert np.array_equal(got.stamps_ns, reply.stamps_ns)
    assert np.array_equal(got.positions, reply.positions)
    assert frames == ({reply.frame_id} if n else set())
    # an rclpy client decodes the same message as one built from Python messages (compared field by
    # field: the middleware leaves CDR padding bytes as they were, so the wire bytes may differ)
    response = py_call(dds, GetPlan.Request())
    assert response == GetPlan.Response(plan=convert.path_from_reply(reply))
    assert len(response.plan.poses) == n
    assert dds["server"].sent[-1] is reply


def test_requests_reach_the_handler_unchanged(dds):
    server = dds["server"]
    server.reply = a_reply(3)
    req = GetPlan.Request(tolerance=0.25)
    req.start.header.frame_id, req.goal.header.frame_id = "wörld", "base"
    req.start.header.stamp.sec, req.start.header.stamp.nanosec = 12, 345
    req.start.pose.position.x, req.goal.pose.position.z = -0.1, float("nan")
    req.goal.pose.orientation.w, req.goal.pose.orientation.x = 0.5, float("inf")
    py_call(dds, req)
    assert serialize_message(server.requests[-1]) == serialize_message(req)
    dds["c"].call([0.1, 0.2, 0.3], start=[0.0, -0.05, 0.01], frame_id="world", tolerance=0.5)
    got = server.requests[-1]
    assert [got.goal.pose.position.x, got.goal.pose.position.y, got.goal.pose.position.z] == [0.1, 0.2, 0.3]
    assert [got.start.pose.position.x, got.start.pose.position.y, got.start.pose.position.z] == [0.0, -0.05, 0.01]
    assert got.goal.header.frame_id == got.start.header.frame_id == "world" and got.tolerance == 0.5
    dds["c"].call([0.1, 0.2, 0.3])
    assert server.requests[-1].start.header.frame_id == "" and isinstance(server.requests[-1].start, PoseStamped)


def test_handler_runs_in_the_executor_not_the_service_thread(dds):
    server = dds["server"]
    server.reply, server.threads = a_reply(2), set()
    dds["c"].call([0.0, 0.0, 0.0])
    assert server.threads and not any(name.startswith("service ") for name in server.threads)


def test_a_failing_handler_answers_an_empty_path_and_the_service_goes_on(dds):
    server = dds["server"]
    server.reply = RuntimeError("boom")
    got = dds["c"].call([0.0, 0.0, 0.0], timeout=5)
    assert got is not None and len(got) == 0
    server.reply = a_reply(5)
    assert len(dds["c"].call([0.0, 0.0, 0.0])) == 5
    # so is a reply that cannot be written (stamps and positions of different lengths)
    bad = a_reply(4)
    server.reply = cplan.PathReply(bad.frame_id, bad.stamp_ns, bad.stamps_ns[:2], bad.positions)
    got = dds["c"].call([0.0, 0.0, 0.0], timeout=5)
    assert got is not None and len(got) == 0
    server.reply = a_reply(6)
    assert len(dds["c"].call([0.0, 0.0, 0.0])) == 6


def test_many_long_replies_in_a_row(dds):
    """Each response borrows one frame_id buffer for all its poses and gives the strings back
    before it is freed: a mistake there corrupts the heap within a few calls."""
    server = dds["server"]
    for i in range(40):
        server.reply = a_reply(3263, seed=i)
        got = dds["c"].call([0.0, 0.0, 0.0])
        assert np.array_equal(got.positions, server.reply.positions)
