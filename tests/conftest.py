"""Shared fixtures: an isolated Zenoh rendezvous per test, and real child processes that are
always stopped (SIGTERM, then SIGKILL) however the test ends."""

from __future__ import annotations

import itertools
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from retrace.bus.config import BusConfig
from retrace.bus.session import Bus
from retrace.launch.supervisor import stop_processes

ROOT = Path(__file__).resolve().parents[1]
_counter = itertools.count()
#: Fixtures that mean "this test runs real processes over a real bus, against the wall clock".
_LIVE_FIXTURES = {"bus_env", "processes", "bus"}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Live tests (real OS processes and Zenoh sessions timed by the wall clock) get one rerun:
    on a loaded 2-core CI machine a process can be starved for a second, which is not a defect.
    A real defect fails both runs; tests that set their own ``flaky`` keep it."""
    for item in items:
        if _LIVE_FIXTURES & set(getattr(item, "fixturenames", ())) and item.get_closest_marker("flaky") is None:
            item.add_marker(pytest.mark.flaky(reruns=1, reruns_delay=1))


def free_port() -> int:
    """A free TCP port on loopback."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def bus_env(monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """A private rendezvous port and robot namespace for this test (also set in os.environ)."""
    robot = f"t{os.getpid()}x{next(_counter)}"
    env = {
        "RETRACE_RENDEZVOUS": f"tcp/127.0.0.1:{free_port()}",
        "RETRACE_ROBOT": robot,
        "RETRACE_LOG_LEVEL": "INFO",
        "PYTHONUNBUFFERED": "1",
    }
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    return env


class Processes:
    """Starts ``python -m retrace …`` children and guarantees they are gone at teardown."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self.env = {**os.environ, **env}
        self.log_dir = log_dir
        self.procs: list[tuple[subprocess.Popen[bytes], Path]] = []

    def start(self, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
        """Start ``retrace ARGS`` as its own OS process; stdout+stderr go to a log file."""
        log = self.log_dir / f"proc{len(self.procs)}-{args[0]}.log"
        handle = log.open("wb")
        proc = subprocess.Popen([sys.executable, "-m", "retrace", *args], env={**self.env, **(env or {})},
                                stdout=handle, stderr=subprocess.STDOUT, cwd=ROOT)
        handle.close()
        self.procs.append((proc, log))
        return proc

    def log_of(self, proc: subprocess.Popen[bytes]) -> str:
        """What the process printed so far."""
        for p, log in self.procs:
            if p is proc:
                return log.read_text(errors="replace")
        raise KeyError(proc)

    def stop_all(self) -> None:
        """SIGTERM everything, wait briefly, SIGKILL the rest, reap all."""
        stop_processes([proc for proc, _ in self.procs], 5.0)


@pytest.fixture
def processes(bus_env: dict[str, str], tmp_path: Path) -> Iterator[Processes]:
    """Factory of real child processes sharing this test's namespace."""
    procs = Processes(bus_env, tmp_path)
    try:
        yield procs
    finally:
        procs.stop_all()


@pytest.fixture
def bus(bus_env: dict[str, str]) -> Iterator[Bus]:
    """A bus in the test process, in this test's namespace."""
    b = Bus(bus_env["RETRACE_ROBOT"], BusConfig())
    try:
        yield b
    finally:
        b.close()


def wait_for(predicate, timeout_s: float = 10.0, interval_s: float = 0.02) -> bool:
    """Poll ``predicate`` until true or the timeout; the last value."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(interval_s)
    return bool(predicate())


__all__ = ["ROOT", "free_port", "stop_processes", "wait_for"]
