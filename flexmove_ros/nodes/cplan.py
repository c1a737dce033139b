"""``nav_msgs/srv/GetPlan`` served and called through rcl's C API, the path filled from arrays.

A plan's path has one pose per setpoint: 3263 poses for the paper's 2.2 s move.  Through rclpy
that response costs about 15 ms to build as Python messages and 11 ms to convert back to C in the
server, and about 50 ms to decode into Python objects in an rclpy client.  Here the response is a
C ``GetPlan_Response`` whose pose array numpy writes in one pass, sent with ``rcl_send_response``;
the optional client takes responses into C the same way, as a C or C++ client would.

The service lives on the rclpy node (its ``rcl_node_t``), so names, namespaces and remapping are
rcl's own; a thread waits for requests and takes them, the node's executor plans (``handler``,
through a guard condition, so planning never runs beside the node's other callbacks), and the
thread sends the answer.  The C layouts below are those of ROS 2 Jazzy's generated headers;
``test_cplan`` compiles them against the installed headers and compares.  ``available()`` tells
whether the libraries load; the planner falls back to an rclpy service when they do not.
"""

from __future__ import annotations

import ctypes as C
import os
import queue
import threading
import time
from dataclasses import dataclass

import numpy as np

NS = 1_000_000_000
RCL_RET_OK, RCL_RET_TIMEOUT = 0, 2
RCL_RET_CLIENT_TAKE_FAILED, RCL_RET_SERVICE_TAKE_FAILED = 501, 601


# ----------------------------------------------------------------------------- C layouts
class Time(C.Structure):
    _fields_ = [("sec", C.c_int32), ("nanosec", C.c_uint32)]


class String(C.Structure):
    _fields_ = [("data", C.c_void_p), ("size", C.c_size_t), ("capacity", C.c_size_t)]


class Header(C.Structure):
    _fields_ = [("stamp", Time), ("frame_id", String)]


class Point(C.Structure):
    _fields_ = [("x", C.c_double), ("y", C.c_double), ("z", C.c_double)]


class Quaternion(C.Structure):
    _fields_ = [("x", C.c_double), ("y", C.c_double), ("z", C.c_double), ("w", C.c_double)]


class Pose(C.Structure):
    _fields_ = [("position", Point), ("orientation", Quaternion)]


class PoseStamped(C.Structure):
    _fields_ = [("header", Header), ("pose", Pose)]


class PoseStampedSequence(C.Structure):
    _fields_ = [("data", C.c_void_p), ("size", C.c_size_t), ("capacity", C.c_size_t)]


class Path(C.Structure):
    _fields_ = [("header", Header), ("poses", PoseStampedSequence)]


class GetPlanRequest(C.Structure):
    _fields_ = [("start", PoseStamped), ("goal", PoseStamped), ("tolerance", C.c_float)]


class GetPlanResponse(C.Structure):
    _fields_ = [("plan", Path)]


class RequestId(C.Structure):
    _fields_ = [("writer_guid", C.c_int8 * 16), ("sequence_number", C.c_int64)]


# rcl_service_options_t begins with its rmw_qos_profile_t, whose second field is the queue depth (size_t)
# after the history enum; test_cplan checks the offset against the installed headers
QOS_DEPTH_OFFSET = 8
SERVICE_QUEUE_DEPTH = 1000  # requests a burst may queue: none is dropped unanswered (rmw's default is 10)


class _Opaque(C.Structure):
    """Room for an rcl struct of more than 16 bytes (returned through memory) that this module only
    passes by pointer: a wait set, service or client options."""

    _fields_ = [("bytes", C.c_uint8 * 512)]


class _Handle(C.Structure):
    """``rcl_service_t`` and ``rcl_client_t``: one pointer (returned in a register)."""

    _fields_ = [("impl", C.c_void_p)]


class Allocator(C.Structure):
    _fields_ = [("allocate", C.c_void_p), ("deallocate", C.c_void_p), ("reallocate", C.c_void_p),
                ("zero_allocate", C.c_void_p), ("state", C.c_void_p)]


class _ErrorString(C.Structure):
    _fields_ = [("str", C.c_char * 1024)]


#: one C PoseStamped as a numpy record (88 bytes), for writing and reading pose arrays in one pass
POSE_DTYPE = np.dtype({
    "names": ["sec", "nanosec", "frame_data", "frame_size", "frame_capacity", "position", "orientation"],
    "formats": [np.int32, np.uint32, np.uintp, np.uintp, np.uintp, (np.float64, 3), (np.float64, 4)],
    "offsets": [PoseStamped.header.offset + Header.stamp.offset,
                PoseStamped.header.offset + Header.stamp.offset + Time.nanosec.offset,
                PoseStamped.header.offset + Header.frame_id.offset,
                PoseStamped.header.offset + Header.frame_id.offset + String.size.offset,
                PoseStamped.header.offset + Header.frame_id.offset + String.capacity.offset,
                PoseStamped.pose.offset, PoseStamped.pose.offset + Pose.orientation.offset],
    "itemsize": C.sizeof(PoseStamped),
})


@dataclass
class PathReply:
    """A ``nav_msgs/Path`` as arrays: header frame and stamp, one stamp (ns) and position (m) per pose."""

    frame_id: str
    stamp_ns: int
    stamps_ns: np.ndarray  # (n,) int64
    positions: np.ndarray  # (n, 3) float

    @classmethod
    def empty(cls, frame_id: str, stamp_ns: int) -> "PathReply":
        return cls(frame_id, int(stamp_ns), np.zeros(0, dtype=np.int64), np.zeros((0, 3)))

    def __len__(self) -> int:
        return int(self.stamps_ns.size)


# ----------------------------------------------------------------------------- libraries
class _Libs:
    def __init__(self):
        d = _library_dir()

        def lib(name):
            return C.CDLL(os.path.join(d, name) if d else name)

        rcl, rcutils = lib("librcl.so"), lib("librcutils.so")
        nav, geo = lib("libnav_msgs__rosidl_generator_c.so"), lib("libgeometry_msgs__rosidl_generator_c.so")
        nav_ts, rt = lib("libnav_msgs__rosidl_typesupport_c.so"), lib("librosidl_runtime_c.so")
        P, V, I = C.c_void_p, None, C.c_int

        def fn(library, name, restype, *argtypes):
            f = getattr(library, name)
            f.restype, f.argtypes = restype, list(argtypes)
            setattr(self, name, f)

        fn(nav_ts, "rosidl_typesupport_c__get_service_type_support_handle__nav_msgs__srv__GetPlan", P)
        fn(rcl, "rcl_get_zero_initialized_service", _Handle)
        fn(rcl, "rcl_service_get_default_options", _Opaque)
        fn(rcl, "rcl_service_init", I, P, P, P, C.c_char_p, P)
        fn(rcl, "rcl_service_fini", I, P, P)
        fn(rcl, "rcl_take_request", I, P, P, P)
        fn(rcl, "rcl_send_response", I, P, P, P)
        fn(rcl, "rcl_get_zero_initialized_client", _Handle)
        fn(rcl, "rcl_client_get_default_options", _Opaque)
        fn(rcl, "rcl_client_init", I, P, P, P, C.c_char_p, P)
        fn(rcl, "rcl_client_fini", I, P, P)
        fn(rcl, "rcl_send_request", I, P, P, C.POINTER(C.c_int64))
        fn(rcl, "rcl_take_response", I, P, P, P)
        fn(rcl, "rcl_service_server_is_available", I, P, P, C.POINTER(C.c_bool))
        fn(rcl, "rcl_get_zero_initialized_wait_set", _Opaque)
        fn(rcl, "rcl_wait_set_init", I, P, C.c_size_t, C.c_size_t, C.c_size_t, C.c_size_t, C.c_size_t,
           C.c_size_t, P, Allocator)
        fn(rcl, "rcl_wait_set_fini", I, P)
        fn(rcl, "rcl_wait_set_clear", I, P)
        fn(rcl, "rcl_wait_set_add_service", I, P, P, P)
        fn(rcl, "rcl_wait_set_add_client", I, P, P, P)
        fn(rcl, "rcl_wait", I, P, C.c_int64)
        fn(rcutils, "rcutils_get_default_allocator", Allocator)
        fn(rcutils, "rcutils_get_error_string", _ErrorString)
        fn(rcutils, "rcutils_reset_error", V)
        fn(nav, "nav_msgs__srv__GetPlan_Request__create", C.POINTER(GetPlanRequest))
        fn(nav, "nav_msgs__srv__GetPlan_Request__destroy", V, C.POINTER(GetPlanRequest))
        fn(nav, "nav_msgs__srv__GetPlan_Response__create", C.POINTER(GetPlanResponse))
        fn(nav, "nav_msgs__srv__GetPlan_Response__destroy", V, C.POINTER(GetPlanResponse))
        fn(geo, "geometry_msgs__msg__PoseStamped__Sequence__init", C.c_bool, C.POINTER(PoseStampedSequence),
           C.c_size_t)
        fn(geo, "geometry_msgs__msg__PoseStamped__Sequence__fini", V, C.POINTER(PoseStampedSequence))
        fn(rt, "rosidl_runtime_c__String__assign", C.c_bool, C.POINTER(String), C.c_char_p)
        self.type_support = self.rosidl_typesupport_c__get_service_type_support_handle__nav_msgs__srv__GetPlan()

    def check(self, ret: int, what: str) -> None:
        if ret != RCL_RET_OK:
            text = self.rcutils_get_error_string().str.decode(errors="replace")
            self.rcutils_reset_error()
            raise RclError(f"{what} failed ({ret}): {text}")


class RclError(RuntimeError):
    """An rcl call that returned an error."""


def _library_dir() -> str | None:
    """The folder of the librcl.so that rclpy loaded (a venv's lib/, /opt/ros/<distro>/lib, ...)."""
    import rclpy.impl.implementation_singleton  # noqa: F401 (loads librcl)

    try:
        with open("/proc/self/maps") as fh:
            for line in fh:
                path = line.split(maxsplit=5)[-1].strip()
                if os.path.basename(path) == "librcl.so":
                    return os.path.dirname(path)
    except OSError:
        pass
    return None


_LIBS: _Libs | None = None
_LIBS_ERROR: str | None = None


def libs() -> _Libs:
    global _LIBS, _LIBS_ERROR
    if _LIBS is None and _LIBS_ERROR is None:
        try:
            _LIBS = _Libs()
        except (OSError, AttributeError) as exc:
            _LIBS_ERROR = str(exc)
    if _LIBS is None:
        raise RclError(f"rcl's C libraries are not usable here: {_LIBS_ERROR}")
    return _LIBS


def available() -> str | None:
    """None when the C path works here, else why not."""
    try:
        libs()
    except RclError as exc:
        return str(exc)
    return None


# ----------------------------------------------------------------------------- messages
def _string(s: String) -> str:
    return C.string_at(s.data, s.size).decode("utf-8", errors="replace") if s.data and s.size else ""


def request_to_python(req: GetPlanRequest):
    """The rclpy ``GetPlan.Request`` of a C request (two poses and a float)."""
    from builtin_interfaces.msg import Time as PyTime
    from geometry_msgs.msg import Point as PyPoint, Pose as PyPose, PoseStamped as PyPoseStamped
    from geometry_msgs.msg import Quaternion as PyQuaternion
    from nav_msgs.srv import GetPlan
    from std_msgs.msg import Header as PyHeader

    def pose(ps: PoseStamped):
        p, q = ps.pose.position, ps.pose.orientation
        return PyPoseStamped(
            header=PyHeader(stamp=PyTime(sec=ps.header.stamp.sec, nanosec=ps.header.stamp.nanosec),
                            frame_id=_string(ps.header.frame_id)),
            pose=PyPose(position=PyPoint(x=p.x, y=p.y, z=p.z), orientation=PyQuaternion(x=q.x, y=q.y, z=q.z, w=q.w)))

    return GetPlan.Request(start=pose(req.start), goal=pose(req.goal), tolerance=float(req.tolerance))


def _poses(seq: PoseStampedSequence) -> np.ndarray:
    if not seq.size:
        return np.zeros(0, dtype=POSE_DTYPE)
    raw = (C.c_uint8 * (seq.size * POSE_DTYPE.itemsize)).from_address(seq.data)
    return np.frombuffer(raw, dtype=POSE_DTYPE)


class _FilledResponse:
    """A C response holding ``reply``; every pose's frame_id borrows one shared buffer until closed."""

    def __init__(self, reply: PathReply):
        L = self._libs = libs()
        self.ptr = L.nav_msgs__srv__GetPlan_Response__create()
        if not self.ptr:
            raise MemoryError("GetPlan_Response__create failed")
        self._saved = None
        try:
            path = self.ptr.contents.plan
            frame = reply.frame_id.encode()
            if not L.rosidl_runtime_c__String__assign(C.byref(path.header.frame_id), frame):
                raise MemoryError("String__assign failed")
            path.header.stamp.sec, path.header.stamp.nanosec = divmod(int(reply.stamp_ns), NS)
            n = len(reply)
            if n and not L.geometry_msgs__msg__PoseStamped__Sequence__init(C.byref(path.poses), n):
                raise MemoryError(f"PoseStamped__Sequence__init({n}) failed")
            poses = _poses(path.poses)
            sec, nanosec = np.divmod(np.asarray(reply.stamps_ns, dtype=np.int64), NS)
            poses["sec"], poses["nanosec"] = sec, nanosec
            poses["position"] = reply.positions
            poses["orientation"] = (0.0, 0.0, 0.0, 1.0)
            # the pose frame_ids: the strings that init allocated are put aside, and all poses point
            # at one buffer while the response is sent; close() puts them back before destroy frees them
            self._frame = C.create_string_buffer(frame)
            self._saved = poses[["frame_data", "frame_size", "frame_capacity"]].copy()
            self._poses = poses
            poses["frame_data"] = C.addressof(self._frame)
            poses["frame_size"], poses["frame_capacity"] = len(frame), len(frame) + 1
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        if self.ptr is None:
            return
        if self._saved is not None:
            for name in ("frame_data", "frame_size", "frame_capacity"):
                self._poses[name] = self._saved[name]
            self._saved = self._poses = None
        self._libs.nav_msgs__srv__GetPlan_Response__destroy(self.ptr)
        self.ptr = None


def read_response(resp: GetPlanResponse) -> PathReply:
    """The arrays of a C response (copies)."""
    path = resp.plan
    poses = _poses(path.poses)
    frame = _string(path.header.frame_id)
    stamps = poses["sec"].astype(np.int64) * NS + poses["nanosec"].astype(np.int64)
    return PathReply(frame, path.header.stamp.sec * NS + path.header.stamp.nanosec, stamps,
                     poses["position"].copy())


def pose_frames(resp: GetPlanResponse) -> set:
    """The distinct frame_ids of a C response's poses (for checks; one string read per pose)."""
    return {_string(PoseStamped.from_address(resp.plan.poses.data + i * C.sizeof(PoseStamped)).header.frame_id)
            for i in range(resp.plan.poses.size)}


# ----------------------------------------------------------------------------- service
class _WaitSet:
    def __init__(self, node, clients: int = 0, services: int = 0):
        L = self._libs = libs()
        self.ws = L.rcl_get_zero_initialized_wait_set()
        L.check(L.rcl_wait_set_init(C.byref(self.ws), 0, 0, 0, clients, services, 0,
                                    C.c_void_p(node.context.handle.pointer), L.rcutils_get_default_allocator()),
                "rcl_wait_set_init")

    def wait(self, add, handle, timeout_s: float) -> bool:
        """True when ``handle`` (added with ``add``) is ready within ``timeout_s``."""
        L = self._libs
        L.check(L.rcl_wait_set_clear(C.byref(self.ws)), "rcl_wait_set_clear")
        L.check(add(C.byref(self.ws), C.byref(handle), None), "rcl_wait_set_add")
        ret = L.rcl_wait(C.byref(self.ws), int(timeout_s * 1e9))
        if ret == RCL_RET_TIMEOUT:
            return False
        L.check(ret, "rcl_wait")
        return True

    def close(self) -> None:
        if self.ws is not None:
            self._libs.rcl_wait_set_fini(C.byref(self.ws))
            self.ws = None


def _endpoint(L: _Libs, kind: str, node, name: str):
    """A GetPlan rcl ``kind`` ("service" or "client") called ``name`` on an rclpy node, with rmw's
    services QoS (a service's queue ``SERVICE_QUEUE_DEPTH`` deep); its handle and the node's pointer."""
    handle = getattr(L, f"rcl_get_zero_initialized_{kind}")()
    options = getattr(L, f"rcl_{kind}_get_default_options")()
    if kind == "service":  # a deep request queue, so that a burst of requests is answered, not dropped
        C.c_size_t.from_buffer(options, QOS_DEPTH_OFFSET).value = SERVICE_QUEUE_DEPTH
    node_ptr = C.c_void_p(node.handle.pointer)
    init = getattr(L, f"rcl_{kind}_init")
    L.check(init(C.byref(handle), node_ptr, C.c_void_p(L.type_support), name.encode(), C.byref(options)),
            f"rcl_{kind}_init({name!r})")
    return handle, node_ptr


class PlanService:
    """``GetPlan`` service ``name`` on an rclpy ``node``: ``handler(request)`` (an rclpy
    ``GetPlan.Request``) runs in the node's executor and returns a ``PathReply``; ``after_reply(reply)``
    runs in the service's thread once the response is sent (or sending failed).  ``close()`` before the
    node is destroyed.
    """

    def __init__(self, node, name: str, handler, after_reply=None):
        L = self._libs = libs()
        self._node, self._name, self._handler, self._after_reply = node, name, handler, after_reply
        self._srv, self._node_ptr = _endpoint(L, "service", node, name)
        self._waits = _WaitSet(node, services=1)
        self._pending: queue.SimpleQueue = queue.SimpleQueue()
        self._wake = node.create_guard_condition(self._serve)
        self._closing = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"service {name}", daemon=True)
        self._thread.start()

    def _serve(self) -> None:  # in the executor
        while True:
            try:
                job = self._pending.get_nowait()
            except queue.Empty:
                return
            try:
                job["reply"] = self._handler(job["request"])
            except Exception as exc:  # the handler refuses by replying; this is a bug, but answer
                self._node.get_logger().error(f"{self._name} failed: {exc!r}; answering an empty path")
                job["reply"] = PathReply.empty("", time.time_ns())
            job["done"].set()

    def _run(self) -> None:
        L, log = self._libs, self._node.get_logger()
        while not self._closing.is_set():
            try:
                if not self._waits.wait(L.rcl_wait_set_add_service, self._srv, 0.1):
                    continue
                self._take_all()
            except Exception as exc:  # an rcl error, or a reply that does not fit: log, serve on
                if self._closing.is_set() or not self._node.context.ok():
                    return  # closing, or rclpy shut down under it
                log.error(f"service {self._name}: {exc!r}")
                self._closing.wait(0.1)

    def _take_all(self) -> None:
        L = self._libs
        while not self._closing.is_set():
            req = L.nav_msgs__srv__GetPlan_Request__create()
            rid = RequestId()
            try:
                ret = L.rcl_take_request(C.byref(self._srv), C.byref(rid), req)
                if ret == RCL_RET_SERVICE_TAKE_FAILED:
                    return
                L.check(ret, "rcl_take_request")
                request = request_to_python(req.contents)
            finally:
                L.nav_msgs__srv__GetPlan_Request__destroy(req)
            job = {"request": request, "done": threading.Event(), "reply": None}
            self._pending.put(job)
            self._wake.trigger()
            while not job["done"].wait(0.1):
                if self._closing.is_set():
                    return
            self.send(rid, job["reply"])

    def send(self, rid: RequestId, reply: PathReply) -> None:
        """Answer request ``rid``; ``after_reply`` runs even when sending failed (the planner's move
        may already be streaming, and its planned_trajectory must follow)."""
        try:
            try:
                response = _FilledResponse(reply)
            except (ValueError, TypeError, AttributeError) as exc:  # a reply that does not fit: a bug
                self._node.get_logger().error(f"{self._name}: reply refused ({exc!r}); answering an empty path")
                response = _FilledResponse(PathReply.empty("", time.time_ns()))
            try:
                self._libs.check(self._libs.rcl_send_response(C.byref(self._srv), C.byref(rid), response.ptr),
                                 "rcl_send_response")
            finally:
                response.close()
        finally:
            if self._after_reply is not None:
                self._after_reply(reply)

    def close(self) -> None:
        if self._thread is None:
            return
        self._closing.set()
        self._thread.join(timeout=5.0)
        self._thread = None
        self._waits.close()
        self._libs.rcl_service_fini(C.byref(self._srv), self._node_ptr)
        self._node.destroy_guard_condition(self._wake)


# ----------------------------------------------------------------------------- client
class PlanClient:
    """A ``GetPlan`` client whose responses are taken into C and read as arrays, as a C or C++ client
    would (no per-pose Python objects).  Needs no executor: ``call`` waits on its own."""

    def __init__(self, node, name: str):
        L = self._libs = libs()
        self._cli, self._node_ptr = _endpoint(L, "client", node, name)
        self._waits = _WaitSet(node, clients=1)

    def service_is_ready(self) -> bool:
        ready = C.c_bool(False)
        self._libs.check(self._libs.rcl_service_server_is_available(self._node_ptr, C.byref(self._cli),
                                                                      C.byref(ready)), "is_available")
        return bool(ready.value)

    def call(self, goal, start=None, frame_id: str = "", tolerance: float = 0.0, timeout: float = 10.0,
             frames: bool = False):
        """Send a request (``start`` None: from the current position); the ``PathReply``, or None on
        timeout.  ``frames``: also return the set of the poses' frame_ids."""
        L = self._libs
        req = L.nav_msgs__srv__GetPlan_Request__create()
        try:
            r = req.contents
            r.goal.pose.position.x, r.goal.pose.position.y, r.goal.pose.position.z = (float(v) for v in goal)
            r.goal.pose.orientation.w = 1.0
            L.rosidl_runtime_c__String__assign(C.byref(r.goal.header.frame_id), frame_id.encode())
            if start is not None:
                r.start.pose.position.x, r.start.pose.position.y, r.start.pose.position.z = (float(v) for v in start)
                L.rosidl_runtime_c__String__assign(C.byref(r.start.header.frame_id), frame_id.encode())
            r.tolerance = float(tolerance)
            seq = C.c_int64()
            L.check(L.rcl_send_request(C.byref(self._cli), req, C.byref(seq)), "rcl_send_request")
        finally:
            L.nav_msgs__srv__GetPlan_Request__destroy(req)
        end = time.monotonic() + timeout
        while (left := end - time.monotonic()) > 0:
            if not self._waits.wait(L.rcl_wait_set_add_client, self._cli, left):
                continue
            resp = L.nav_msgs__srv__GetPlan_Response__create()
            try:
                rid = RequestId()
                ret = L.rcl_take_response(C.byref(self._cli), C.byref(rid), resp)
                if ret == RCL_RET_CLIENT_TAKE_FAILED:
                    continue
                L.check(ret, "rcl_take_response")
                if rid.sequence_number != seq.value:
                    continue  # an answer to an earlier call that timed out
                reply = read_response(resp.contents)
                return (reply, pose_frames(resp.contents)) if frames else reply
            finally:
                L.nav_msgs__srv__GetPlan_Response__destroy(resp)
        return None

    def close(self) -> None:
        if self._waits is None:
            return
        self._waits.close()
        self._waits = None
        self._libs.rcl_client_fini(C.byref(self._cli), self._node_ptr)
