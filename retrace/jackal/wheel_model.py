"""The seam between the emulated MCU and whatever moves its wheels.

The MCU emulator never integrates motion itself: it hands the drive targets it receives to a
:class:`WheelModel` and asks it what the wheels did when it builds a ``Feedback``. Standalone
(tests, ``retrace mcu-emulator``) that is :class:`FirstOrderWheels`; in simulation it is the
simulated robot, whose wheels see the model velocities but not the slip.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from typing import Protocol


@dataclasses.dataclass(frozen=True)
class WheelReading:
    """What the MCU's encoders report per side: cumulative angle (rad) and speed (rad/s)."""

    left_travel_rad: float
    right_travel_rad: float
    left_velocity_radps: float
    right_velocity_radps: float


class WheelModel(Protocol):
    """Anything that turns wheel-speed targets into wheel motion."""

    def set_targets(self, left_radps: float, right_radps: float) -> None:
        """The latest velocity-mode targets (rad/s per side; 0, 0 when stopped or e-stopped)."""
        ...

    def read(self, now_s: float) -> WheelReading:
        """Encoder state at ``now_s`` (seconds on the emulator's clock)."""
        ...


@dataclasses.dataclass
class FirstOrderWheels:
    """Each wheel's speed follows its target with a first-order lag τ; travel integrates speed.

    Pure state advanced by :meth:`advance`; :meth:`read` advances to the time asked for, so the
    emulator's clock (wall or sim) drives it.
    """

    tau_s: float = 0.05
    left_velocity_radps: float = 0.0
    right_velocity_radps: float = 0.0
    left_travel_rad: float = 0.0
    right_travel_rad: float = 0.0
    left_target_radps: float = 0.0
    right_target_radps: float = 0.0
    last_s: float | None = None

    def __post_init__(self) -> None:
        self._lock = threading.Lock()

    def set_targets(self, left_radps: float, right_radps: float) -> None:
        """Store new targets (non-finite targets become 0: NaN never reaches a wheel)."""
        with self._lock:
            self.left_target_radps = left_radps if math.isfinite(left_radps) else 0.0
            self.right_target_radps = right_radps if math.isfinite(right_radps) else 0.0

    def advance(self, dt_s: float) -> None:
        """Integrate ``dt_s`` seconds exactly (exponential lag, trapezoidal travel)."""
        if dt_s <= 0:
            return
        a = math.exp(-dt_s / self.tau_s)
        for side in ("left", "right"):
            v0 = getattr(self, f"{side}_velocity_radps")
            target = getattr(self, f"{side}_target_radps")
            v1 = target + (v0 - target) * a
            # exact integral of the lag over dt
            travel = target * dt_s + (v0 - target) * self.tau_s * (1.0 - a)
            setattr(self, f"{side}_velocity_radps", v1)
            setattr(self, f"{side}_travel_rad", getattr(self, f"{side}_travel_rad") + travel)

    def read(self, now_s: float) -> WheelReading:
        """Advance to ``now_s`` and report the encoders."""
        with self._lock:
            if self.last_s is not None:
                self.advance(now_s - self.last_s)
            self.last_s = now_s
            return WheelReading(self.left_travel_rad, self.right_travel_rad,
                                self.left_velocity_radps, self.right_velocity_radps)
