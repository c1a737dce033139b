"""Finding and reading the package's parameter files (ROS 2 ``--params-file`` format).

The files live in ``config/`` of the source tree and install to ``share/flexmove_ros/config/``.  They
are found through the ament index when it is set up (a colcon install), else beside the source tree,
else under ``sys.prefix/share`` (a pip install), so that nothing depends on ``AMENT_PREFIX_PATH``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import yaml

from ..core.lookahead import LookAhead
from ..core.orthoglide import Orthoglide
from ..core.planning import Limits

PACKAGE = "flexmove_ros"
ROBOT_KEYS = (
    "robot.leg_length",
    "robot.workspace_min",
    "robot.workspace_max",
    "robot.stroke_min",
    "robot.stroke_max",
    "robot.transmission_min",
    "robot.transmission_max",
)
LIMIT_KEYS = (
    "limits.max_velocity",
    "limits.max_acceleration",
    "limits.max_jerk",
    "limits.actuator_max_velocity",
    "limits.actuator_max_acceleration",
)


def config_dirs() -> list[Path]:
    """Candidate config folders, most specific first."""
    dirs = []
    try:
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory(PACKAGE)) / "config")
    except Exception:  # noqa: BLE001, S110 - not installed with ament, or no ament index at all
        pass
    dirs.append(Path(__file__).resolve().parents[2] / "config")
    dirs.append(Path(sys.prefix) / "share" / PACKAGE / "config")
    return dirs


def find_config(name: str) -> Path:
    """Path of the packaged config file ``name``; ``FileNotFoundError`` naming where it looked."""
    for folder in config_dirs():
        path = folder / name
        if path.is_file():
            return path
    raise FileNotFoundError(f"{name} not found in " + ", ".join(os.fspath(d) for d in config_dirs()))


def _flatten(tree: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def read_params(path, node_name: str) -> dict:
    """Flat ``{"robot.leg_length": 0.5, ...}`` parameters for ``node_name`` from a params file:
    the ``/**`` section, then the node's own section (which wins)."""
    with open(path, encoding="utf-8") as fh:
        try:
            doc = yaml.safe_load(fh) or {}
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
            problem = getattr(exc, "problem", None) or type(exc).__name__
            raise ValueError(f"{path}: not valid YAML ({problem}{where})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: not a ROS 2 parameter file")
    params = {}
    for section in ("/**", node_name, "/" + node_name):
        body = doc.get(section)
        if isinstance(body, dict):
            params.update(_flatten(body.get("ros__parameters") or {}))
    return params


def default_params(node_name: str, files=("orthoglide.yaml",)) -> dict:
    """Defaults of ``node_name`` from the packaged files, later files overriding earlier ones."""
    params = {}
    for name in files:
        params.update(read_params(find_config(name), node_name))
    return params


def robot_from_params(params: dict) -> Orthoglide:
    return Orthoglide(
        leg_length=float(params["robot.leg_length"]),
        workspace_min=tuple(params["robot.workspace_min"]),
        workspace_max=tuple(params["robot.workspace_max"]),
        stroke_min=tuple(params["robot.stroke_min"]),
        stroke_max=tuple(params["robot.stroke_max"]),
        transmission_min=float(params["robot.transmission_min"]),
        transmission_max=float(params["robot.transmission_max"]),
    )


def limits_from_params(params: dict) -> Limits:
    return Limits(**{name: float(params[f"limits.{name}"]) for name in Limits.__dataclass_fields__})


LOOKAHEAD_KEYS = ("lookahead_points", "lookahead_tail_points", "lookahead_tail_step")


def lookahead_from_params(params: dict) -> LookAhead:
    """The stream messages' look-ahead the planner's parameters set."""
    return LookAhead(*(int(params[name]) for name in LOOKAHEAD_KEYS))
