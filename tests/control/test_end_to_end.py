"""The safety chain and switching on the real stack: controllers → selector → jackal-driver →
rosserial over a real pty → the emulated MCU (in this process), and the same with the
simulator's MCU. Wheel targets are measured where the motors would get them: at the emulator."""

from __future__ import annotations

import itertools
import math
import signal
import threading
import time
from pathlib import Path

import pytest

from retrace import messages
from retrace.bus import keys
from retrace.bus.service_params import pack_params
from retrace.jackal.emulator import McuEmulator
from retrace.jackal.wheel_model import FirstOrderWheels
from tests.conftest import wait_for

pytestmark = pytest.mark.slow

ACCEL_MPS2, YAW_ACCEL_RADPS2 = 1.0, 2.0


class LineReference:
    """Publishes a straight-line reference starting ``lead_m`` ahead of the first odometry pose."""

    def __init__(self, bus, speed_mps: float = 0.3, lead_m: float = 0.5) -> None:
        self.speed, self.lead = speed_mps, lead_m
        self.pub = bus.publisher(keys.PLANNER_REFERENCE, messages.Reference)
        self.lock = threading.Lock()
        self.odom: list[messages.WheelOdometry] = []
        self.odom_at: list[float] = []  # monotonic arrival times
        self.cmd: list[tuple[float, messages.VelocityCommand]] = []
        bus.subscribe(keys.ODOM, messages.WheelOdometry, self._on_odom)
        bus.subscribe(keys.CMD_VEL, messages.VelocityCommand, self._on_cmd)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _on_odom(self, m: messages.WheelOdometry) -> None:
        with self.lock:
            self.odom.append(m)
            self.odom_at.append(time.monotonic())

    def _on_cmd(self, m: messages.VelocityCommand) -> None:
        with self.lock:
            self.cmd.append((time.monotonic(), m))

    def _run(self) -> None:
        start = None
        while not self._stop.wait(0.02):
            with self.lock:
                if not self.odom:
                    continue
                if start is None:
                    o = self.odom[0]
                    start = (o.x_m, o.y_m, o.yaw_rad, time.monotonic())
            x0, y0, yaw, t0 = start
            s = self.lead + self.speed * (time.monotonic() - t0)
            self.pub.put(messages.Reference(self.pub.next_seq(), time.time_ns(), "odom",
                                            x0 + s * math.cos(yaw), y0 + s * math.sin(yaw), yaw,
                                            self.speed, 0.0, 0.0, 0.0, 0, 0.0))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)


def _select(bus, name: str) -> messages.ServiceReply:
    replies = bus.request(bus.keys.singleton_service("control", "select"), messages.ServiceReply,
                          payload=pack_params({"name": name}), timeout_s=3.0)
    return replies[0] if replies else messages.ServiceReply(0, 0, "", False, "no reply")


def _start_control(processes):
    limits = ("--max-accel-mps2", str(ACCEL_MPS2), "--max-yaw-accel-radps2", str(YAW_ACCEL_RADPS2))
    procs = {law: processes.start("controller", "--law", law, *limits) for law in ("smc", "baseline")}
    processes.start("control-selector")
    return procs


def test_sigkill_of_the_active_controller_zeroes_the_wheels_on_the_mcu(processes, bus, tmp_path: Path) -> None:
    emu = McuEmulator(FirstOrderWheels())
    link = tmp_path / "jackal"
    emu.open(str(link))
    emu.run_in_thread(time.monotonic, 0.002)
    ref = LineReference(bus)
    try:
        processes.start("jackal-driver", "--port", str(link))
        procs = _start_control(processes)
        assert wait_for(lambda: _select(bus, "smc").ok, 40), "smc never became selectable"
        assert wait_for(lambda: any(a.left_radps > 1.0 and a.right_radps > 1.0 for a in emu.applied_targets()
                                    if a.time_s > time.monotonic() - 0.2), 20), "the wheels never turned"
        t_kill = time.monotonic()
        procs["smc"].send_signal(signal.SIGKILL)
        assert wait_for(lambda: any(a.left_radps == 0.0 and a.right_radps == 0.0
                                    for a in emu.applied_targets() if a.time_s > t_kill), 3)
        t_zero = next(a.time_s for a in emu.applied_targets()
                      if a.time_s > t_kill and a.left_radps == 0.0 and a.right_radps == 0.0)
        print(f"\nSIGKILL of the active controller → zero wheel targets at the MCU after "
              f"{(t_zero - t_kill) * 1e3:.1f} ms")
        assert t_zero - t_kill < 0.25
        time.sleep(0.5)  # and they stay at zero
        assert all(a.left_radps == 0.0 and a.right_radps == 0.0 for a in emu.applied_targets() if a.time_s > t_zero)
    finally:
        ref.stop()
        emu.stop()


def test_switching_while_driving_in_the_simulator_is_bumpless(processes, bus, tmp_path: Path) -> None:
    link = tmp_path / "jackal"
    processes.start("sim", "--pty-link", str(link), "--terrain", "hard-floor")
    assert wait_for(link.exists, 40), "the simulator did not create its pty"
    processes.start("jackal-driver", "--port", str(link))
    ref = LineReference(bus, lead_m=0.6)
    try:
        _start_control(processes)
        assert wait_for(lambda: _select(bus, "smc").ok, 40), "smc never became selectable"
        assert wait_for(lambda: bool(ref.odom) and ref.odom[-1].vx_mps > 0.3, 20), "the robot never drove"
        t_switch = time.monotonic()
        for name in ("baseline", "smc", "baseline"):
            assert _select(bus, name).ok
            time.sleep(1.0)
        with ref.lock:
            cmds = [m for t, m in ref.cmd if t > t_switch - 0.1]
            odom_after = [o for t, o in zip(ref.odom_at, ref.odom, strict=True) if t > t_switch]
        sources = [m.source for m in cmds]
        assert sum(a != b for a, b in itertools.pairwise(sources)) >= 3
        # each step over the stamps between the two commands (a controller that took the newer of
        # two odometry messages steps over 40 ms, within its acceleration limit), 20 ms at least
        steps = [(abs(b.vx_mps - a.vx_mps), abs(b.omega_radps - a.omega_radps),
                  max((b.stamp_ns - a.stamp_ns) * 1e-9, 0.02)) for a, b in itertools.pairwise(cmds)]
        accel = max(dv / dt for dv, _, dt in steps)
        yaw_accel = max(dw / dt for _, dw, dt in steps)
        slowest = min(o.vx_mps for o in odom_after)
        big = max(steps)
        print(f"\nsim: largest command step {big[0]:.3f} m/s over {big[2] * 1e3:.0f} ms of stamps, "
              f"{max(s[1] for s in steps):.3f} rad/s; acceleration {accel:.2f} m/s² {yaw_accel:.2f} rad/s²; "
              f"slowest odometry speed during the switches {slowest:.3f} m/s")
        assert accel <= ACCEL_MPS2 * 1.6 and yaw_accel <= YAW_ACCEL_RADPS2 * 1.6  # no jump
        assert slowest > 0.25  # no stop
    finally:
        ref.stop()
