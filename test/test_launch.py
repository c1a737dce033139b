"""launch/flexmove.launch.py: the nodes it starts, with which executables and parameter files.

Where launch_ros is importable, the launch file is loaded and run for a few seconds by launch itself.
Without it (a PyPI-only machine), the file's generate_launch_description() runs against small
stand-ins of the launch classes that record what they were given, and that is checked against the
package: every executable is one that setup.py installs, every parameter file is one of config/, and
use_sim_rig chooses the accelerometer's source."""

import importlib.util
import re
import sys
import types
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "launch" / "flexmove.launch.py"


def _console_scripts() -> set:
    return set(re.findall(r'"(\w+) = flexmove_ros[\w.]*:main"', (ROOT / "setup.py").read_text()))


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _stand_ins(share: Path) -> dict:
    """Modules that stand in for launch, launch_ros and ament_index_python; substitutions evaluate
    against ``context`` (launch argument values)."""

    class LaunchConfiguration(_Recorded):
        def value(self, context):
            return context[self.args[0]]

    class PathJoinSubstitution(_Recorded):
        def value(self, context):
            return str(Path(*(_value(part, context) for part in self.args[0])))

    class PythonExpression(_Recorded):
        def value(self, context):
            return eval("".join(_value(part, context) for part in self.args[0]))

    modules = {
        "launch": {"LaunchDescription": _Recorded},
        "launch.actions": {"DeclareLaunchArgument": _Recorded},
        "launch.conditions": {"IfCondition": _Recorded},
        "launch.substitutions": {
            "LaunchConfiguration": LaunchConfiguration,
            "PathJoinSubstitution": PathJoinSubstitution,
            "PythonExpression": PythonExpression,
        },
        "launch_ros": {},
        "launch_ros.actions": {"Node": _Recorded},
        "ament_index_python": {},
        "ament_index_python.packages": {"get_package_share_directory": lambda name: str(share)},
    }
    out = {}
    for name, attrs in modules.items():
        mod = types.ModuleType(name)
        mod.__dict__.update(attrs)
        out[name] = mod
    return out


def _value(thing, context):
    return thing if isinstance(thing, str) else thing.value(context)


def _description(monkeypatch, share: Path):
    for name, mod in _stand_ins(share).items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("flexmove_launch", LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def test_the_launch_file_names_installed_executables_and_the_packages_config_files(monkeypatch):
    desc = _description(monkeypatch, ROOT)  # the share folder holds config/ as the source tree does
    (entities,) = desc.args
    arguments = {e.args[0]: e.kwargs for e in entities if not e.kwargs.get("executable")}
    nodes = {e.kwargs["executable"]: e.kwargs for e in entities if e.kwargs.get("executable")}
    assert set(nodes) == {"planner", "accelerometer", "monitor", "recorder"}
    assert set(nodes) <= _console_scripts()
    assert all(n["package"] == "flexmove_ros" and n["name"] == exe for exe, n in nodes.items())
    assert {"use_sim_rig", "record", "config_dir", "bag"} <= set(arguments)
    defaults = {name: a["default_value"] for name, a in arguments.items()}
    assert defaults["use_sim_rig"] == "true" and defaults["record"] == "false"
    # only the recorder is optional, on `record`
    assert [exe for exe, n in nodes.items() if "condition" in n] == ["recorder"]
    assert nodes["recorder"]["condition"].args[0].args[0] == "record"
    for use_sim_rig, source in (("true", "simulated"), ("false", "udp"), ("True", "simulated")):
        context = {**defaults, "use_sim_rig": use_sim_rig}
        for exe in ("planner", "accelerometer", "monitor"):
            files = [_value(p, context) for p in nodes[exe]["parameters"] if not isinstance(p, dict)]
            # the robot's file, then the node's own: each names the node's parameters under its name
            assert [Path(f).name for f in files] == ["orthoglide.yaml", f"{exe}.yaml"]
            for f in files:
                assert Path(f).is_file(), f
            own = yaml.safe_load(Path(files[1]).read_text())
            assert exe in own and "ros__parameters" in own[exe]
        overrides = {
            k: _value(v, context)
            for p in nodes["accelerometer"]["parameters"]
            if isinstance(p, dict)
            for k, v in p.items()
        }
        assert overrides == {"source": source}
    assert {k: _value(v, defaults) for k, v in nodes["recorder"]["parameters"][0].items()} == {"out": ""}


def test_the_launch_file_runs_under_launch_where_it_is_installed():
    pytest.importorskip("launch_ros", reason="launch_ros is not on PyPI: the stand-in test checks the file")
    import launch
    from launch.actions import EmitEvent, IncludeLaunchDescription, RegisterEventHandler, TimerAction
    from launch.event_handlers import OnProcessStart
    from launch.events import Shutdown
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    from rosutil import isolate

    isolate()
    started = []
    service = launch.LaunchService()
    service.include_launch_description(
        launch.LaunchDescription(
            [
                RegisterEventHandler(OnProcessStart(on_start=lambda event, _ctx: started.append(event.process_name))),
                IncludeLaunchDescription(PythonLaunchDescriptionSource(str(LAUNCH))),
                TimerAction(period=8.0, actions=[EmitEvent(event=Shutdown(reason="test over"))]),
            ]
        )
    )
    assert service.run() == 0
    assert sorted(name.split("-")[0] for name in started) == ["accelerometer", "monitor", "planner"], started
