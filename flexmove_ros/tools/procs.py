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


def node_command(module: str, params=(), ros_args=(), python: str | None = None) -> list:
    """``python -m module --ros-args -p name:=value ... ros_args...``: ``params`` as ``name:=value``
    texts, ``ros_args`` any further ROS arguments (``-r __ns:=/x``, ``-p ...``)."""
    import sys

    args = [python or sys.executable, "-m", module, "--ros-args"]
    for p in params:
        args += ["-p", p]
    return args + list(ros_args)


class Proc:
    """A child process in a session of its own, its output captured (``capture``), written to
    ``log_path`` or discarded; ``end`` ends it and everything it started."""

    def __init__(self, args, env=None, capture=True, log_path=None):
        self.log_path = log_path
        self._log = open(log_path, "w") if log_path else None  # noqa: SIM115 - open for as long as the process runs
        out = subprocess.PIPE if capture else (self._log or subprocess.DEVNULL)
        self.proc = subprocess.Popen(
            args,
            env=env,
            stdout=out,
            stderr=subprocess.PIPE if capture else (subprocess.STDOUT if self._log else subprocess.DEVNULL),
            text=True,
            start_new_session=True,
        )

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log(self) -> str:
        """What it has written to ``log_path`` so far ("" without one)."""
        if not self.log_path:
            return ""
        with open(self.log_path) as fh:
            return fh.read()

    def finish(self, timeout=30.0) -> str:
        """Wait up to ``timeout`` s (then end it); its stdout.  RuntimeError with its stderr if it failed."""
        try:
            out, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.end()
            out, err = self.proc.communicate()
        if self.proc.returncode not in (0, -signal.SIGINT):
            raise RuntimeError(f"{self.proc.args[2:4]} failed ({self.proc.returncode}): {(err or '')[-2000:]}")
        return out or ""

    def end(self, timeout: float = 10.0) -> int:
        """SIGINT, up to ``timeout`` s, then SIGKILL to its session; its return code."""
        code = end(self.proc, timeout)
        if self._log is not None:
            self._log.close()
            self._log = None
        return code
