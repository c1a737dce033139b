"""Child processes of the tools (demo, benchmarks): started in a session of their own, ended with
SIGINT and, after a grace period, SIGKILL to the whole session, so that no node outlives its tool."""

from __future__ import annotations

import os
import signal
import subprocess


def end(p: subprocess.Popen, timeout: float = 10.0) -> int:
    """End ``p`` (SIGINT, up to ``timeout`` s, then SIGKILL to its session); its return code."""
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            pass
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    return p.wait()


def node_command(module: str, params=(), python: str | None = None) -> list:
    """``python -m module --ros-args -p name:=value ...``."""
    import sys

    args = [python or sys.executable, "-m", module, "--ros-args"]
    for p in params:
        args += ["-p", p]
    return args


class Proc:
    """A child process whose output is captured (or discarded)."""

    def __init__(self, args, env, capture=True):
        self.p = subprocess.Popen(
            args,
            env=env,
            stdout=subprocess.PIPE if capture else subprocess.DEVNULL,
            stderr=subprocess.PIPE if capture else subprocess.DEVNULL,
            text=True,
            start_new_session=True,
        )

    def finish(self, timeout=30.0) -> str:
        """Wait up to ``timeout`` s (then end it); its stdout.  RuntimeError with its stderr if it failed."""
        try:
            out, err = self.p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.end()
            out, err = self.p.communicate()
        if self.p.returncode not in (0, -signal.SIGINT):
            raise RuntimeError(f"{self.p.args[2:4]} failed ({self.p.returncode}): {(err or '')[-2000:]}")
        return out or ""

    def end(self) -> None:
        end(self.p)
