"""The package builds with colcon (from PyPI) like any ament_python package."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.timeout(600)
def test_colcon_build_installs_runnable_executables(tmp_path):
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        colcon = shutil.which("colcon")
    assert colcon, "colcon is a test dependency: pip install -e '.[test]'"
    src = tmp_path / "ws" / "src" / "flexmove_ros"
    shutil.copytree(
        ROOT,
        src,
        ignore=shutil.ignore_patterns(
            ".venv", ".git", "build", "install", "log", "__pycache__", "*.egg-info", ".pytest_cache", "flexmove_session"
        ),
    )
    ws = tmp_path / "ws"
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    proc = subprocess.run(
        [str(colcon), "build", "--event-handlers", "console_direct-"],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=540,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    lib = ws / "install" / "flexmove_ros" / "lib" / "flexmove_ros"
    share = ws / "install" / "flexmove_ros" / "share" / "flexmove_ros"
    assert (share / "package.xml").is_file()
    assert (share / "config" / "orthoglide.yaml").is_file()
    assert (share / "launch" / "flexmove.launch.py").is_file()
    assert (
        ws / "install" / "flexmove_ros" / "share" / "ament_index" / "resource_index" / "packages" / "flexmove_ros"
    ).is_file()
    for exe_name in ("planner", "accelerometer", "monitor", "recorder"):
        assert (lib / exe_name).is_file(), exe_name
    exe = lib / "flexmove"
    assert exe.is_file() and os.access(exe, os.X_OK)
    # run it the way `ros2 run` would, after sourcing the install's setup
    run = subprocess.run(
        ["bash", "-c", f"source {ws}/install/setup.bash && {exe} --help"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert "plan" in run.stdout
    # the installed package reads its config from the install's share/ through the ament index
    run = subprocess.run(
        ["bash", "-c", f"source {ws}/install/setup.bash && {exe} plan --distance 0.41 --frequency 5.78"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert "n = 2" in run.stdout
