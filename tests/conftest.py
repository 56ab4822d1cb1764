"""Shared fixtures of the teg_ros tests.

ROS isolation: a test that starts ROS 2 processes takes ``ros_domain_id`` (or
``isolated_ros_env``, the environment to give them). The id is unique on this machine
while the test runs -- across pytest-xdist workers and across concurrent pytest sessions --
because it is leased with a file lock (teg_ros.ros_env.DomainLease), starting from an id
derived from the xdist worker and a per-worker counter. Module- or session-scoped fixtures
use ``ros_domain_lease`` (a factory; its leases end with the session).

Processes: ``ros_processes`` is a factory of :class:`RosProcesses`, a context manager that
starts helper scripts (tests/helpers/) with the venv's Python and a timeout, keeps their
output in files, and kills whatever is still running when it exits.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from teg_ros.ros_env import DOMAIN_ID_MAX, DOMAIN_ID_MIN, DomainLease, isolated_env

REPO_ROOT = Path(__file__).resolve().parent.parent
HELPERS_DIR = Path(__file__).resolve().parent / "helpers"


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "slow: takes more than ~20 s; still part of the default test run"
    )


def _venv_python() -> str:
    candidate = REPO_ROOT / ".venv" / "bin" / "python"
    return str(candidate) if candidate.exists() else sys.executable


def _worker() -> tuple[int, int]:
    """(index, count) of this pytest-xdist worker; (0, 1) without xdist."""
    name = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    try:
        index = int(name.removeprefix("gw"))
    except ValueError:
        index = 0
    return index, max(count, 1)


_counter = itertools.count()


def _preferred_domain_id() -> int:
    """Worker w of n starts its ids in its own slice of 1..232, one more per lease."""
    index, count = _worker()
    span = DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1
    stride = max(span // count, 1)
    return DOMAIN_ID_MIN + (index * stride + next(_counter) % stride) % span


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def venv_python() -> str:
    """The venv's Python (the processes of the node graph run on it)."""
    return _venv_python()


@pytest.fixture(scope="session")
def helpers_dir() -> Path:
    return HELPERS_DIR


@pytest.fixture(scope="session")
def ros_domain_lease():
    """Factory: ``ros_domain_lease()`` -> a domain id leased until the end of the session."""
    leases: list[DomainLease] = []

    def lease() -> int:
        held = DomainLease(preferred=_preferred_domain_id())
        leases.append(held)
        return held.domain_id

    yield lease
    for held in leases:
        held.release()


@pytest.fixture
def ros_domain_id():
    """A ROS_DOMAIN_ID used by no other test or pytest session while this test runs."""
    with DomainLease(preferred=_preferred_domain_id()) as domain_id:
        yield domain_id


@pytest.fixture
def isolated_ros_env(ros_domain_id) -> dict[str, str]:
    """Environment for the ROS 2 processes of one test (see teg_ros.ros_env.isolated_env)."""
    return isolated_env(ros_domain_id)


class RosProcesses:
    """Helper processes of one test: started with a timeout, always reaped.

    ``start(name, script, *args, env=...)`` runs ``tests/helpers/<script>`` (or any path)
    with the venv's Python, stdout/stderr to ``<log_dir>/<name>.out|.err``. ``wait(timeout)``
    waits for all of them; on leaving the context every process still alive gets SIGTERM,
    then SIGKILL after 3 s (and Fast DDS's stale shared-memory files are then cleaned).
    """

    def __init__(self, log_dir: Path, python: str | None = None) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.python = python or _venv_python()
        self.procs: dict[str, subprocess.Popen] = {}
        self._files: list = []

    def start(self, name: str, script: str | Path, *args: str, env: dict[str, str]) -> subprocess.Popen:
        path = Path(script)
        if not path.is_absolute():
            path = HELPERS_DIR / path
        out = open(self.log_dir / f"{name}.out", "w")
        err = open(self.log_dir / f"{name}.err", "w")
        self._files += [out, err]
        proc = subprocess.Popen(
            [self.python, str(path), *args],
            env=env, stdout=out, stderr=err, stdin=subprocess.DEVNULL, cwd=str(path.parent),
        )
        self.procs[name] = proc
        return proc

    def wait(self, timeout: float) -> dict[str, int | None]:
        """Exit codes by name; None for a process still running at the deadline."""
        deadline = time.monotonic() + timeout
        codes: dict[str, int | None] = {}
        for name, proc in self.procs.items():
            try:
                codes[name] = proc.wait(timeout=max(deadline - time.monotonic(), 0.01))
            except subprocess.TimeoutExpired:
                codes[name] = None
        return codes

    def output(self, name: str) -> str:
        for f in self._files:
            f.flush()
        return (self.log_dir / f"{name}.out").read_text()

    def errors(self, name: str) -> str:
        for f in self._files:
            f.flush()
        return (self.log_dir / f"{name}.err").read_text()

    def __enter__(self) -> "RosProcesses":
        return self

    def __exit__(self, *exc: object) -> None:
        killed = False
        alive = [p for p in self.procs.values() if p.poll() is None]
        for proc in alive:
            proc.send_signal(signal.SIGTERM)
        for proc in alive:
            try:
                proc.wait(timeout=3)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                killed = True
        for f in self._files:
            f.close()
        if killed:
            from teg_ros.graph import clean_stale_shm

            clean_stale_shm(self.python)


@pytest.fixture(scope="session")
def ros_processes(venv_python):
    """Factory of :class:`RosProcesses`: ``with ros_processes(log_dir) as procs: ...``."""

    def make(log_dir: Path) -> RosProcesses:
        return RosProcesses(log_dir, venv_python)

    return make
