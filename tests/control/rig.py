"""A test-side robot for the control processes: integrates the applied ``cmd_vel`` through the
model (eqs. 1–2) and publishes ``odom`` and a straight-line ``planner/reference`` at 50 Hz,
recording every command that reaches ``cmd_vel`` with its arrival time."""

from __future__ import annotations

import itertools
import math
import threading
import time

from retrace import messages
from retrace.bus import keys
from retrace.bus.session import Bus
from retrace.core import ssmr

PERIOD_S = 0.02


class LoopRig:
    """Closed loop across processes: commands in, odometry and reference out, on the wall clock."""

    def __init__(self, bus: Bus, speed_mps: float = 0.3, offset_m: tuple[float, float] = (0.15, 0.1)) -> None:
        self.bus, self.speed = bus, speed_mps
        self.state = ssmr.State(-offset_m[0], -offset_m[1], 0.0, 0.0, 0.0)
        self.lock = threading.Lock()
        self.applied = (0.0, 0.0)
        self.received: list[tuple[float, messages.VelocityCommand]] = []  # (monotonic, message)
        self.active: list[messages.ActiveController] = []
        self.reference_age_s = 0.0  # stamp references this far in the past (bad-input tests)
        self.absurd_odometry = False  # publish an odometry x of 1e6 m (bad-input tests)
        self.publishing = threading.Event()
        self.publishing.set()
        self._stop = threading.Event()
        self.odom = bus.publisher(keys.ODOM, messages.WheelOdometry)
        self.reference = bus.publisher(keys.PLANNER_REFERENCE, messages.Reference)
        bus.subscribe(keys.CMD_VEL, messages.VelocityCommand, self._on_cmd)
        bus.subscribe(keys.CONTROL_ACTIVE, messages.ActiveController, self._on_active)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.t0 = time.monotonic()

    def _on_cmd(self, message: messages.VelocityCommand) -> None:
        with self.lock:
            self.received.append((time.monotonic(), message))
            self.applied = (message.vx_mps, message.omega_radps)

    def _on_active(self, message: messages.ActiveController) -> None:
        with self.lock:
            self.active.append(message)

    def start(self) -> LoopRig:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)

    def commands(self, since: float = 0.0) -> list[tuple[float, messages.VelocityCommand]]:
        with self.lock:
            return [(t, m) for t, m in self.received if t >= since]

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            with self.lock:
                vx_r, w_r = self.applied
            self.state = ssmr.step_rk4(self.state, vx_r, w_r, ssmr.PLANT_PARAMS, ssmr.NOMINAL_X0_M, PERIOD_S)
            t = time.monotonic() - self.t0
            now = time.time_ns()
            s = self.state
            if self.publishing.is_set():
                x = 1e6 if self.absurd_odometry else s.x_m
                self.odom.put(messages.WheelOdometry(self.odom.next_seq(), now, "odom", x, s.y_m, s.yaw_rad,
                                                     s.vx_mps, s.omega_radps, 0.0, 0.0, 0.0, 0.0))
                ref_stamp = now - int(self.reference_age_s * 1e9)
                self.reference.put(messages.Reference(self.reference.next_seq(), ref_stamp, "odom",
                                                      self.speed * t, 0.0, 0.0, self.speed, 0.0, 0.0, 0.0, 0, 0.0))
            next_t += PERIOD_S
            delay = next_t - time.monotonic()
            if delay < -PERIOD_S:
                next_t, delay = time.monotonic(), 0.0
            if delay > 0:
                self._stop.wait(delay)


def max_steps(commands: list[messages.VelocityCommand], period_s: float = 0.02) -> tuple[float, float]:
    """Largest change of vx and of ω between consecutive commands, per ``period_s`` of stamp time.

    A tick that comes late on a busy machine legitimately ramps over the longer interval, so
    each step is scaled to one nominal period: the acceleration limit, not the tick, is checked.
    """
    def per_period(a: messages.VelocityCommand, b: messages.VelocityCommand) -> float:
        return period_s / max(period_s, (b.stamp_ns - a.stamp_ns) / 1e9)

    pairs = list(itertools.pairwise(commands))
    dv = max((abs(b.vx_mps - a.vx_mps) * per_period(a, b) for a, b in pairs), default=0.0)
    dw = max((abs(b.omega_radps - a.omega_radps) * per_period(a, b) for a, b in pairs), default=0.0)
    return dv, dw


def distance(a: tuple[float, float], b: tuple[float, float]) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])
