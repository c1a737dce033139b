"""The math core and the I/O modules import neither rclpy nor ROS message packages."""

import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "flexmove_ros"
PURE = sorted(f"{pkg}.{p.stem}" for pkg in ("core", "io") for p in (PKG / pkg).glob("*.py") if p.stem != "__init__")


def test_core_and_io_modules_do_not_pull_in_ros():
    code = (
        "import sys\n"
        + "".join(f"import flexmove_ros.{name}\n" for name in PURE)
        + "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('rclpy', 'rosidl_runtime_py', 'trajectory_msgs', 'sensor_msgs', 'nav_msgs', 'std_msgs', "
        "'geometry_msgs', 'diagnostic_msgs', 'builtin_interfaces', 'std_srvs'))\n" + "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert sum(n.startswith("core.") for n in PURE) >= 5 and sum(n.startswith("io.") for n in PURE) >= 5
    assert out.strip() == ""


def test_the_tests_that_need_no_ros_run_without_it():
    """``--no-ros`` (what mutation testing runs) collects the core's tests and none that names ROS."""
    root = PKG.parent
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "--no-ros", "-n0", "--collect-only", "-q", "-p", "no:cacheprovider"],
        capture_output=True,
        text=True,
        cwd=root,
        check=True,
    ).stdout
    modules = {line.split("::")[0] for line in out.splitlines() if "::" in line}
    assert {"test/test_deadlines.py", "test/test_signal.py", "test/test_properties.py"} <= modules, modules
    for module in modules:
        text = (root / module).read_text()
        assert not any(mark in text for mark in ("rclpy", "rosutil", "NodeProcess", "subprocess")), module
