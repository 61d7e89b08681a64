"""Fixtures for topic-level tests: real processes from the entry points, and an rclpy context.

Processes inherit the root conftest's environment (LOCALHOST discovery, a test ROS domain).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


def entry_point(name: str) -> str:
    """Absolute path of an installed console script (in the venv that runs the tests)."""
    path = BIN / name
    if path.exists():
        return str(path)
    found = shutil.which(name)
    if not found:
        pytest.fail(f'entry point {name!r} is not installed (make setup)')
    return found


class Processes:
    """Starts entry points as child processes; stops them (and their groups) at teardown."""

    def __init__(self, logdir: Path):
        self.logdir = logdir
        self.children: list[tuple[str, subprocess.Popen]] = []

    def start(self, name: str, *args: str, label: str | None = None,
              env: dict | None = None) -> subprocess.Popen:
        label = label or name
        out = open(self.logdir / f'{label}.log', 'wb')  # noqa: SIM115 (closed by the OS at exit)
        proc = subprocess.Popen([entry_point(name), *args], stdout=out, stderr=subprocess.STDOUT,
                                env={**os.environ, **(env or {})}, start_new_session=True)
        self.children.append((label, proc))
        return proc

    def log(self, label: str) -> str:
        return (self.logdir / f'{label}.log').read_text(errors='replace')

    def stop_all(self, timeout: float = 5.0) -> None:
        for _, proc in self.children:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        deadline = time.monotonic() + timeout
        for _, proc in self.children:
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


@pytest.fixture
def processes(tmp_path):
    procs = Processes(tmp_path)
    yield procs
    procs.stop_all()


@pytest.fixture
def ros_context():
    """An isolated rclpy context on the test domain; yields (rclpy, context)."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    try:
        yield rclpy, ctx
    finally:
        rclpy.try_shutdown(context=ctx)
