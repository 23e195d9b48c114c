"""Shared pieces of the recording tests: run the traffic source, wait for a process state,
collect what arrives on a namespace."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from retrace import messages
from retrace.bus import Bus

TRAFFIC = Path(__file__).with_name("traffic.py")


def run_traffic(env: dict[str, str], log: Path, *args: str, timeout_s: float = 60.0) -> list[dict]:
    """Run the traffic source to completion; what it published, in order."""
    subprocess.run([sys.executable, str(TRAFFIC), "--log", str(log), *args], env={**os.environ, **env},
                   check=True, timeout=timeout_s)
    return [json.loads(line) for line in log.read_text().splitlines()]


def start_traffic(env: dict[str, str], log: Path, *args: str) -> subprocess.Popen[bytes]:
    """Start the traffic source in the background (the caller waits for or kills it)."""
    return subprocess.Popen([sys.executable, str(TRAFFIC), "--log", str(log), *args], env={**os.environ, **env})


def process_state(bus: Bus, kind: str) -> str | None:
    """The state a live process of ``kind`` reports in its status (None if none answers)."""
    replies = bus.request(bus.keys.service_pattern("status", kind), messages.ProcessStatus, timeout_s=0.5)
    return replies[0].state if replies else None


class Collector:
    """Everything that arrives on a key expression: (key, payload, receive time ns), in order."""

    def __init__(self, bus: Bus, key_expr: str) -> None:
        self.items: list[tuple[str, bytes, int]] = []
        self._lock = threading.Lock()
        bus.subscribe_raw(key_expr, self._on)

    def _on(self, key: str, payload: bytes, _encoding: str) -> None:
        with self._lock:
            self.items.append((key, payload, time.time_ns()))

    def snapshot(self, exclude_suffix: str = "/sim/clock") -> list[tuple[str, bytes, int]]:
        """What arrived so far, without the replay clock."""
        with self._lock:
            return [i for i in self.items if not i[0].endswith(exclude_suffix)]

    def count(self, exclude_suffix: str = "/sim/clock") -> int:
        return len(self.snapshot(exclude_suffix))
