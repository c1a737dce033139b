"""Declaring parameters with descriptors, ranges and units (a thin layer over rclpy)."""

from __future__ import annotations

import inspect
import signal
from dataclasses import dataclass

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult


def declare(node, name: str, default, description: str, *, lo=None, hi=None, read_only=False):
    """Declare ``name`` with ``default`` and a descriptor; ``lo``/``hi`` give an inclusive range."""
    desc = ParameterDescriptor(name=name, description=description, read_only=read_only)
    if lo is not None or hi is not None:
        if isinstance(default, bool):
            pass
        elif isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        elif isinstance(default, float):
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    return node.declare_parameter(name, default, desc)


@dataclass(frozen=True)
class Spec:
    """One parameter of a node's table: ``kind`` is float, int, bool, str, list (of strings) or
    "floats" (a list of floats); ``lo``/``hi`` an inclusive range for numbers."""

    name: str
    kind: object
    description: str
    lo: float | None = None
    hi: float | None = None
    read_only: bool = False

    def default(self, value):
        """The value of a parameter file as this parameter's type."""
        if self.kind == "floats":
            return [float(x) for x in value]
        if self.kind is list:
            return list(value)
        return self.kind(value)


def declare_table(node, defaults: dict, table) -> None:
    """Declare every parameter of ``table`` (Specs) with its default from ``defaults``."""
    for spec in table:
        declare(
            node,
            spec.name,
            spec.default(defaults[spec.name]),
            spec.description,
            lo=spec.lo,
            hi=spec.hi,
            read_only=spec.read_only,
        )


def values(node, names) -> dict:
    """Current values of ``names`` as a flat dict."""
    return {name: node.get_parameter(name).value for name in names}


def merged(node, names, changes) -> dict:
    """Current values with the pending ``changes`` (a set-parameters request) applied."""
    current = values(node, names)
    for p in changes:
        current[p.name] = p.value
    return current


def refuse(reason: str) -> SetParametersResult:
    return SetParametersResult(successful=False, reason=reason)


def accept() -> SetParametersResult:
    return SetParametersResult(successful=True)


BEAM_SHAPE = ("length", "width", "thickness", "youngs_modulus", "density")


def beam_specs(prefix: str) -> tuple:
    """The beam's geometry and material (SI) and its tip's rotary inertia, as parameters under ``prefix``."""
    return (
        *(Spec(f"{prefix}{name}", float, f"beam {name} (SI)", 1e-12, 1e15) for name in BEAM_SHAPE),
        Spec(f"{prefix}tip_inertia", float, "the tip mass's rotary inertia about its centre (kg m^2)", 0.0, 1e3),
    )


def beam_values(p: dict, prefix: str, tip_mass: float) -> tuple:
    """``(length, width, thickness, youngs_modulus, density, tip_mass, tip_inertia)`` of the ``beam_specs``
    values in ``p``: a ``core.beam.CantileverBeam``'s fields, in order."""
    return (*(float(p[f"{prefix}{name}"]) for name in BEAM_SHAPE), float(tip_mass), float(p[f"{prefix}tip_inertia"]))


def declare_robot(node, defaults: dict, read_only: bool) -> None:
    """Declare the Orthoglide geometry parameters (``robot.*``) with ``defaults``."""
    from ..io.config import ROBOT_KEYS

    for name in ROBOT_KEYS:
        value = defaults[name]
        declare(
            node,
            name,
            [float(x) for x in value] if isinstance(value, list) else float(value),
            "Orthoglide geometry (m; transmission bounds unitless), see config/orthoglide.yaml",
            read_only=read_only,
        )


MAX_STRING_CHARS = 1024  # a string parameter, or one item of a string array (a frame id, a path)
MAX_ITEMS = 1024  # items of an array parameter


def oversized(name: str, value) -> str | None:
    """Why a parameter (name, value) is refused whatever node it is for: an empty name, a string or
    an array beyond the bounds above (a 1 MB frame_id made every Imu message 1 MB); None when fine."""
    if not name:
        return "a parameter name must not be empty"
    if isinstance(value, str) and len(value) > MAX_STRING_CHARS:
        return f"{name}: a string of {len(value)} characters, more than {MAX_STRING_CHARS}"
    if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
        if len(value) > MAX_ITEMS:
            return f"{name}: {len(value)} items, more than {MAX_ITEMS}"
        for item in value:
            if isinstance(item, str) and len(item) > MAX_STRING_CHARS:
                return f"{name}: an item of {len(item)} characters, more than {MAX_STRING_CHARS}"
    return None


def check_declared(node) -> None:
    """ValueError when a parameter the node started with is ``oversized`` (a command line or file)."""
    for name, param in node._parameters.items():
        why = oversized(name, param.value)
        if why is not None:
            raise ValueError(why)


def _set_parameters(node, request, response):
    """``set_parameters``, one result per parameter whatever the request holds: a value that is not a
    parameter value (an unknown type, say) is refused with the reason instead of failing the call."""
    from rclpy.exceptions import ParameterNotDeclaredException
    from rclpy.parameter import Parameter

    for msg in request.parameters:
        try:
            param = Parameter.from_parameter_msg(msg)
            why = oversized(msg.name, param.value)
            result = (
                SetParametersResult(successful=False, reason=why) if why else node.set_parameters_atomically([param])
            )
        except (ParameterNotDeclaredException, ValueError, TypeError) as exc:
            result = SetParametersResult(successful=False, reason=f"{msg.name}: {exc}")
        response.results.append(result)
    return response


def _set_parameters_atomically(node, request, response):
    from rclpy.exceptions import ParameterNotDeclaredException
    from rclpy.parameter import Parameter

    try:
        params = [Parameter.from_parameter_msg(m) for m in request.parameters]
        why = next((w for w in (oversized(p.name, p.value) for p in params) if w), None)
        response.result = (
            SetParametersResult(successful=False, reason=why) if why else node.set_parameters_atomically(params)
        )
    except (ParameterNotDeclaredException, ValueError, TypeError) as exc:
        response.result = SetParametersResult(successful=False, reason=str(exc))
    return response


def guard_services(node) -> None:
    """Every service of ``node`` answers every request.  The parameter services take malformed values
    one by one (refused with the reason); any other callback that fails is logged with its cause and
    answered with the service's empty response, which for this package's services is a refusal
    (``GetPlan``: an empty path; ``Trigger``: ``success`` false, the cause in ``message``)."""
    for srv in list(node.services):
        name = srv.service_name
        if name.endswith("/set_parameters"):
            srv.callback = lambda req, resp, node=node: _set_parameters(node, req, resp)
        elif name.endswith("/set_parameters_atomically"):
            srv.callback = lambda req, resp, node=node: _set_parameters_atomically(node, req, resp)
        srv.callback = _answering(node, srv, srv.callback)


def _answering(node, srv, callback):
    def refusal(exc):
        node.get_logger().error(f"{srv.service_name}: request failed and was refused: {type(exc).__name__}: {exc}")
        fresh = srv.srv_type.Response()
        if hasattr(fresh, "success"):
            fresh.success = False
        if hasattr(fresh, "message"):
            fresh.message = f"refused: {type(exc).__name__}: {exc}"
        return fresh

    if inspect.iscoroutinefunction(callback):  # answered when it is done; the executor goes on meanwhile

        async def call_async(request, response):
            try:
                return await callback(request, response)
            except Exception as exc:  # noqa: BLE001 - a failing request must not end the node
                return refusal(exc)

        return call_async

    def call(request, response):
        try:
            return callback(request, response)
        except Exception as exc:  # noqa: BLE001 - a failing request must not end the node
            return refusal(exc)

    return call


def spin_guarded(node, executor) -> None:
    """Spin until shutdown; a callback that fails (a subscription, a timer) is logged with its cause
    and the node goes on.  ``SystemExit`` (a node that decides it cannot go on) still ends it."""
    while True:
        try:
            executor.spin_once(timeout_sec=0.5)
        except Exception as exc:
            from rclpy.executors import ExternalShutdownException

            if isinstance(exc, ExternalShutdownException):
                raise
            import rclpy

            if not rclpy.ok():
                return
            node.get_logger().error(f"a callback failed and was dropped: {type(exc).__name__}: {exc}")


def _ignore_sigint() -> None:
    """SIGINT ignored from now on, even when one arrives while it is being set (the handler then raises
    KeyboardInterrupt inside ``signal.signal`` itself, before the new disposition is in place).  Nothing
    else runs here: ``signal`` is imported with the module, since an import here could be cut short."""
    while True:
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            return
        except KeyboardInterrupt:
            continue


def run_node(factory, name: str, args=None) -> None:
    """``main()`` of a node: init, spin until Ctrl-C or an external shutdown, then the node's own
    ``close()`` and shutdown.  A configuration that cannot work exits 1 with a one-line reason at
    start-up; after that no input ends the node (``guard_services``, ``spin_guarded``)."""
    import sys

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from .qos import deep_queues

    deep_queues()
    rclpy.init(args=args)
    node = None
    try:
        try:
            try:
                node = factory()
                check_declared(node)
            except (ValueError, OSError, RuntimeError) as exc:
                print(f"{name}: error: {exc}", file=sys.stderr)
                raise SystemExit(1) from None
            guard_services(node)
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            spin_guarded(node, executor)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
    except KeyboardInterrupt:  # a second Ctrl-C while the first one was unwinding
        pass
    finally:
        # ending: a second Ctrl-C (ros2 launch sends one to each process) must not cut the clean-up
        # short with a traceback; it is bounded (a move brought to rest, threads joined, the bag closed)
        _ignore_sigint()
        if node is not None:
            try:
                node.close()
            except KeyboardInterrupt:  # one already on its way when SIGINT was ignored
                pass
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001, S110 - the context is already gone: nothing left to release
                pass
        rclpy.try_shutdown()
