"""A :class:`~retrace.jackal.wheel_model.WheelModel` backed by the simulated robot.

The MCU emulator hands it the drive targets (rad/s per wheel) and asks it for the encoders; the
simulator loop turns the targets into the references (vx_r, ω_r) of eq. (2) with the Jackal's
kinematics and steps the :class:`~retrace.sim.robot.SimulatedRobot`. The encoders therefore
report wheel travel of the model velocities: they never see slip or skid.
"""

from __future__ import annotations

import math
import threading

from retrace.jackal.kinematics import twist_from_wheel_speeds
from retrace.jackal.wheel_model import WheelReading
from retrace.sim.robot import SimulatedRobot


class SimulatedWheels:
    """Wheel targets in, encoder readings of the simulated robot out (thread-safe)."""

    def __init__(self, robot: SimulatedRobot) -> None:
        self.robot = robot
        self._lock = threading.Lock()
        self._targets = (0.0, 0.0)

    def set_targets(self, left_radps: float, right_radps: float) -> None:
        """Latest velocity targets; non-finite values become 0 (NaN never reaches a wheel)."""
        left = left_radps if math.isfinite(left_radps) else 0.0
        right = right_radps if math.isfinite(right_radps) else 0.0
        with self._lock:
            self._targets = (left, right)

    def targets(self) -> tuple[float, float]:
        """(left, right) wheel-speed targets in rad/s."""
        with self._lock:
            return self._targets

    def reference_twist(self) -> tuple[float, float]:
        """The targets as the velocity references (vx_r, ω_r) of eq. (2)."""
        return twist_from_wheel_speeds(*self.targets())

    def read(self, now_s: float) -> WheelReading:
        """The encoders at the robot's latest step (the simulator steps it; ``now_s`` is its time)."""
        with self._lock:
            return self.robot.wheel_reading()

    def yaw_rate_radps(self, now_s: float) -> float:
        """What a gyro measures: the robot's true yaw rate (slip included) at its latest step, plus
        the robot's gyro bias."""
        with self._lock:
            return self.robot.ground_truth().omega_radps + self.robot.gyro_bias_radps

    def step(self, dt_s: float) -> None:
        """Advance the robot by ``dt_s`` under the current targets."""
        vx_ref, omega_ref = self.reference_twist()
        with self._lock:
            self.robot.step(vx_ref, omega_ref, dt_s)
