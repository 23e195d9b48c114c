"""Two Linux network namespaces joined by a veth pair: a "robot" and a "laptop" host on one
machine, for tests of what crosses a real network link. Needs root and iproute2.

Everything is removed on exit, whatever happened: processes left in a namespace are killed,
then the namespaces (and with them the veth pair) are deleted.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator


def netns_available() -> bool:
    """True if this process may create network namespaces."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        return False
    probe = f"rtprobe{os.getpid()}"
    ok = subprocess.run(["ip", "netns", "add", probe], capture_output=True).returncode == 0
    if ok:
        subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return ok


def _ip(*args: str) -> None:
    result = subprocess.run(["ip", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {result.stderr.strip()}")


@dataclasses.dataclass
class TwoHosts:
    """Names and addresses of the two namespaces, and the link between them."""

    robot_ns: str
    laptop_ns: str
    robot_ip: str
    laptop_ip: str
    robot_if: str
    laptop_if: str

    def prefix(self, host: str) -> list[str]:
        """Command prefix that runs a program inside ``host`` ("robot" or "laptop")."""
        return ["ip", "netns", "exec", self.robot_ns if host == "robot" else self.laptop_ns]

    def cut(self) -> None:
        """Take the link down on both ends (like pulling the Wi-Fi)."""
        _ip("-n", self.robot_ns, "link", "set", self.robot_if, "down")
        _ip("-n", self.laptop_ns, "link", "set", self.laptop_if, "down")

    def restore(self) -> None:
        """Bring the link back up."""
        _ip("-n", self.robot_ns, "link", "set", self.robot_if, "up")
        _ip("-n", self.laptop_ns, "link", "set", self.laptop_if, "up")


def _kill_namespace_processes(ns: str) -> None:
    result = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True)
    pids = [int(p) for p in result.stdout.split() if p.strip().isdigit()]
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    end = time.monotonic() + 5
    while pids and time.monotonic() < end:
        result = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True)
        pids = [int(p) for p in result.stdout.split() if p.strip().isdigit()]
        time.sleep(0.05)


@contextlib.contextmanager
def two_hosts(tag: str | None = None) -> Iterator[TwoHosts]:
    """Create robot and laptop namespaces linked by veth with 10.23x.y.1/.2; remove on exit."""
    tag = tag or f"{os.getpid() % 100000}"
    subnet = 1 + os.getpid() % 250
    hosts = TwoHosts(f"rtr{tag}", f"rtl{tag}", f"10.231.{subnet}.1", f"10.231.{subnet}.2",
                     f"rtvr{tag}", f"rtvl{tag}")
    created: list[str] = []
    try:
        for ns in (hosts.robot_ns, hosts.laptop_ns):
            _ip("netns", "add", ns)
            created.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        _ip("link", "add", hosts.robot_if, "type", "veth", "peer", "name", hosts.laptop_if)
        _ip("link", "set", hosts.robot_if, "netns", hosts.robot_ns)
        _ip("link", "set", hosts.laptop_if, "netns", hosts.laptop_ns)
        _ip("-n", hosts.robot_ns, "addr", "add", f"{hosts.robot_ip}/24", "dev", hosts.robot_if)
        _ip("-n", hosts.laptop_ns, "addr", "add", f"{hosts.laptop_ip}/24", "dev", hosts.laptop_if)
        hosts.restore()
        yield hosts
    finally:
        for ns in created:
            _kill_namespace_processes(ns)
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        subprocess.run(["ip", "link", "del", hosts.robot_if], capture_output=True)  # if never moved
