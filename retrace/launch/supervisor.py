"""Runs one host's processes of a launch file, restarts or reports those that die, stops all.

The supervisor is itself a retrace process (``kind=launcher``): its Zenoh session runs in router
mode on the host's endpoints, so that the robot/laptop split is one link between two
launchers, and the children connect to it on a loopback port. Children get SIGTERM if the
supervisor dies (PR_SET_PDEATHSIG), so a killed launcher never leaves orphans.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time

from retrace.launch.launch_file import LaunchFile, ProcessSpec

log = logging.getLogger("retrace.launch")
_PR_SET_PDEATHSIG = 1


def free_loopback_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def die_with_parent() -> None:
    """preexec_fn for children: SIGTERM when the parent dies; own process group (Ctrl-C goes to the parent)."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    os.setpgrp()  # Ctrl-C in the terminal goes to the supervisor, which stops children in order


def wait_exit(proc: subprocess.Popen, timeout_s: float, hurry: threading.Event | None = None) -> bool:
    """Wait until ``proc`` exits (True), ``timeout_s`` passes or ``hurry`` is set (False)."""
    end = time.monotonic() + timeout_s
    while True:
        try:
            proc.wait(min(0.02, max(0.0, end - time.monotonic())))
            return True
        except subprocess.TimeoutExpired:
            if time.monotonic() >= end or (hurry is not None and hurry.is_set()):
                return False


def kill(proc: subprocess.Popen) -> None:
    """SIGKILL ``proc`` (if still there) and reap it."""
    with contextlib.suppress(ProcessLookupError):
        proc.kill()
    proc.wait()


def stop_processes(procs: list[subprocess.Popen], grace_s: float = 5.0,
                   hurry: threading.Event | None = None) -> None:
    """SIGTERM every running process of ``procs``, then SIGKILL whatever is left after ``grace_s``
    (at once once ``hurry`` is set: a second Ctrl-C)."""
    for proc in procs:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)
    end = time.monotonic() + grace_s
    for proc in procs:
        if not wait_exit(proc, max(0.0, end - time.monotonic()), hurry):
            log.warning("pid %d still running after SIGTERM; killing it", proc.pid)
            kill(proc)


@dataclasses.dataclass
class Child:
    """A supervised process and its restart bookkeeping."""

    spec: ProcessSpec
    proc: subprocess.Popen[bytes] | None = None
    restarts: int = 0
    state: str = "starting"
    next_start: float = 0.0
    last_rc: int | None = None


class Supervisor:
    """Starts, watches and stops one host's children."""

    def __init__(self, launch: LaunchFile, host: str, child_connect: str, extra_env: dict[str, str] | None = None):
        self.launch, self.host = launch, host
        self.children = [Child(spec) for spec in launch.for_host(host)]
        self.child_connect = child_connect
        self.extra_env = extra_env or {}
        self.lock = threading.Lock()

    def _spawn(self, child: Child) -> None:
        env = dict(os.environ)
        env.update(self.extra_env)
        env.update(dict(child.spec.env))
        env["RETRACE_ROBOT"] = self.launch.robot
        env["RETRACE_CONNECT"] = self.child_connect
        env.pop("RETRACE_LISTEN", None)
        # Children hang off the launcher (a router), never off the host rendezvous: a child
        # holding the rendezvous would make tools that join it an island cut off from the router.
        env["RETRACE_RENDEZVOUS"] = "off"
        argv = [sys.executable, "-m", "retrace", *child.spec.command, "--name", child.spec.name]
        child.proc = subprocess.Popen(argv, env=env, preexec_fn=die_with_parent)
        child.state = "running"
        log.info("started %s (pid %d): %s", child.spec.name, child.proc.pid, " ".join(child.spec.command))

    def start(self) -> None:
        """Start every child of this host."""
        with self.lock:
            for child in self.children:
                self._spawn(child)

    def poll(self, now: float) -> list[str]:
        """Reap dead children, restart them by policy; return one line per event."""
        events: list[str] = []
        with self.lock:
            for child in self.children:
                if child.state == "running" and child.proc is not None and child.proc.poll() is not None:
                    rc = child.proc.returncode
                    child.last_rc = rc
                    policy = child.spec.restart
                    wants = policy == "always" or (policy == "on-failure" and rc != 0)
                    if wants and child.restarts < child.spec.max_restarts:
                        delay = min(5.0, 0.5 * 2 ** child.restarts)
                        child.state, child.next_start = "restarting", now + delay
                        events.append(f"{child.spec.name} exited with {rc}; restarting in {delay:.1f} s")
                    else:
                        child.state = "exited" if rc == 0 else "failed"
                        why = f"gave up after {child.restarts} restarts" if wants else f"restart={policy}"
                        events.append(f"{child.spec.name} exited with {rc}; not restarted ({why})")
                elif child.state == "restarting" and now >= child.next_start:
                    child.restarts += 1
                    self._spawn(child)
                    events.append(f"{child.spec.name} restarted (restart {child.restarts})")
        return events

    def summary(self) -> dict[str, str]:
        """name → "state pid=… restarts=… rc=…" for the status service."""
        with self.lock:
            return {
                c.spec.name: f"{c.state} pid={c.proc.pid if c.proc else '-'} restarts={c.restarts} rc={c.last_rc}"
                for c in self.children
            }

    def stop(self, grace_s: float = 5.0, hurry: threading.Event | None = None) -> None:
        """SIGTERM every child, then SIGKILL whatever is left after ``grace_s`` (or once ``hurry``)."""
        with self.lock:
            procs = [c.proc for c in self.children if c.proc is not None and c.proc.poll() is None]
            for c in self.children:
                c.state = "stopped" if c.state != "failed" else c.state
        stop_processes(procs, grace_s, hurry)
