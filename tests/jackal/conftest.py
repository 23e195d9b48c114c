"""Fixtures for the Jackal tests: an MCU emulator on a real pty (in this process, own thread),
a 50 Hz command stream on the bus, and readers of the driver's odom, status and counters."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from retrace import messages
from retrace.bus import keys
from retrace.bus.session import Bus
from retrace.jackal.emulator import AppliedTarget, EmulatorConfig, McuEmulator
from retrace.jackal.wheel_model import FirstOrderWheels

#: Non-default topic ids: proves the driver learns them from the handshake.
ODD_IDS = EmulatorConfig(feedback_id=140, status_id=141, imu_id=142, nmea_id=143, cmd_drive_id=110,
                         wifi_id=111)


@pytest.fixture
def emulators(tmp_path: Path) -> Iterator[Callable[..., McuEmulator]]:
    """Factory: ``emulators(config)`` opens an emulator on a pty linked at ``tmp_path/jackal``."""
    made: list[McuEmulator] = []

    def make(config: EmulatorConfig | None = None, link: Path | None = None) -> McuEmulator:
        emu = McuEmulator(FirstOrderWheels(), config or ODD_IDS, seed=len(made))
        emu.open(str(link or tmp_path / "jackal"))
        emu.run_in_thread(time.monotonic, 0.002)
        made.append(emu)
        return emu

    try:
        yield make
    finally:
        for emu in made:
            emu.stop()


class CommandStream:
    """Publishes VelocityCommand at 50 Hz from a thread; ``set`` changes it, ``pause`` stops it."""

    def __init__(self, bus: Bus, source: str = "test", rate_hz: float = 50.0,
                 stamp: Callable[[], int] = time.time_ns) -> None:
        self.pub = bus.publisher(keys.CMD_VEL, messages.VelocityCommand, command=True)
        self.stamp = stamp  # commands carry the robot's clock
        self.source, self.period_s = source, 1.0 / rate_hz
        self.vx_mps = self.omega_radps = 0.0
        self.last_publish_s = 0.0
        self._running = threading.Event()
        self._quit = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def set(self, vx_mps: float, omega_radps: float = 0.0) -> None:
        self.vx_mps, self.omega_radps = vx_mps, omega_radps
        self._running.set()

    def pause(self) -> float:
        """Stop publishing; the monotonic time of the last command published."""
        with self._lock:
            self._running.clear()
            return self.last_publish_s

    def _loop(self) -> None:
        next_t = time.monotonic()
        while not self._quit.is_set():
            if self._running.wait(0.05):
                with self._lock:
                    if self._running.is_set():
                        self.pub.put(messages.VelocityCommand(
                            self.pub.next_seq(), self.stamp(), "", self.vx_mps, self.omega_radps,
                            self.source))
                        self.last_publish_s = time.monotonic()
                next_t += self.period_s
                delay = next_t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                else:
                    next_t = time.monotonic()

    def close(self) -> None:
        self._quit.set()
        self._running.clear()
        self._thread.join(2)


class DriverView:
    """What the driver publishes, collected in the test process."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self.odom: list[messages.WheelOdometry] = []
        self.status: list[messages.RobotStatus] = []
        bus.subscribe(keys.ODOM, messages.WheelOdometry, self.odom.append)
        bus.subscribe(keys.STATUS, messages.RobotStatus, self.status.append)

    def counters(self) -> dict[str, int]:
        """The driver's counters as `retrace status` shows them."""
        replies = self.bus.request(self.bus.keys.service_pattern("status", kind="jackal_driver"),
                                   messages.ProcessStatus, timeout_s=2.0)
        return replies[0].counters if replies else {}

    def latest_status(self) -> messages.RobotStatus | None:
        return self.status[-1] if self.status else None


@pytest.fixture
def commands(bus: Bus) -> Iterator[CommandStream]:
    stream = CommandStream(bus)
    try:
        yield stream
    finally:
        stream.close()


@pytest.fixture
def driver_view(bus: Bus) -> DriverView:
    return DriverView(bus)


def drives_after(emu: McuEmulator, t_s: float) -> list[AppliedTarget]:
    """Targets the emulator applied after monotonic time ``t_s``."""
    return [a for a in emu.applied_targets() if a.time_s > t_s]
