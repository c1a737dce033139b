"""Declaring parameters with descriptors, ranges and units (a thin layer over rclpy)."""

from __future__ import annotations

import math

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


def positive(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


def declare_robot(node, defaults: dict, read_only: bool) -> None:
    """Declare the Orthoglide geometry parameters (``robot.*``) with ``defaults``."""
    from ..io.config import ROBOT_KEYS

    for name in ROBOT_KEYS:
        value = defaults[name]
        declare(node, name, [float(x) for x in value] if isinstance(value, list) else float(value),
                "Orthoglide geometry (m; transmission bounds unitless), see config/orthoglide.yaml",
                read_only=read_only)


def run_node(factory, name: str, args=None) -> None:
    """``main()`` of a node: init, spin until Ctrl-C or an external shutdown, then the node's own
    ``close()`` and shutdown; a configuration that cannot work exits 1 with a one-line reason."""
    import sys

    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError, RuntimeError) as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
