"""The simulator's ROS 2 face (``retrace sim --ros2 ENDPOINT``): the simulated Jackal as a ROS 2
Jazzy Jackal looks over rmw_zenoh, in place of the MCU on a pty.

It is a Zenoh router on ENDPOINT (the robot's rmw_zenohd) and a node ``jackal_sim`` in
``--ros2-namespace`` that publishes nav_msgs/Odometry on ``platform/odom/filtered`` (50 Hz, the
odometry the simulator's wheels and gyro give), ``platform/emergency_stop`` and
``platform/bms/state`` (1 Hz), with rmw_zenoh's attachments and graph tokens, and takes
geometry_msgs/TwistStamped on ``cmd_vel`` as Jazzy's diff_drive_controller does: a command
stamped 0.5 s before the sim clock is ignored, and the wheels brake once the newest one is that
old. Commands then pass the Jackal's acceleration limits and wheel deadband, as on the driver path.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import zenoh

from retrace import messages
from retrace.bus.ros2_node import Ros2Node, open_ros2_session
from retrace.core.ssmr import JACKAL_LIMITS
from retrace.jackal.drive import TwistLimiter, wheel_targets
from retrace.ros2 import convert, types
from retrace.ros2.attachment import Attachment
from retrace.ros2.drive_controller import StampedCommands
from retrace.runtime.process import ProcessRuntime
from retrace.sim.wheels import SimulatedWheels

NODE_NAME = "jackal_sim"
STATUS_PERIOD_NS = 1_000_000_000
BATTERY_V = 28.8


class _OdometryOut:
    """Stands where the simulator's odom publisher stands: WheelOdometry in, ROS 2 Odometry out."""

    def __init__(self, node: Ros2Node) -> None:
        self._pub = node.publisher("platform/odom/filtered", types.ODOMETRY)
        self._seq = 0

    def next_seq(self) -> int:
        self._seq += 1
        return self._seq

    def put(self, odom: messages.WheelOdometry) -> None:
        self._pub.put(convert.odometry_to_ros(odom))


class Ros2Robot:
    """Commands from ROS 2 to the simulated wheels, odometry and status back to ROS 2."""

    def __init__(self, wheels: SimulatedWheels, runtime: ProcessRuntime, endpoint: str, namespace: str,
                 on_command: Callable[[int], None] | None = None) -> None:
        self.wheels, self.runtime = wheels, runtime
        self.on_command_stamp = on_command  # lockstep: the stamp of each command taken
        try:
            self.session = open_ros2_session("router", (), (endpoint,))
        except zenoh.ZError as exc:  # a malformed endpoint, or its port taken
            raise ValueError(f"cannot be a Zenoh router on {endpoint!r}: {str(exc).split(' at ')[0]}") from None
        self.node = Ros2Node(self.session, runtime.counters, namespace=namespace, node_name=NODE_NAME)
        self.commands = StampedCommands()
        self.limiter = TwistLimiter(JACKAL_LIMITS)
        self._lock = threading.Lock()
        self._now_ns = 0
        self._last_s: float | None = None
        self._next_status_ns = 0
        self.odometry = _OdometryOut(self.node)
        self._estop = self.node.publisher("platform/emergency_stop", types.BOOL)
        self._battery = self.node.publisher("platform/bms/state", types.BATTERY_STATE)
        self.node.subscribe("cmd_vel", types.TWIST_STAMPED, self._on_command)
        runtime.info["ros2"] = f"{endpoint} {self.node.namespace}"
        runtime.log.info("ROS 2 Jackal %s/%s on %s", self.node.namespace.rstrip("/"), NODE_NAME, endpoint)

    def _on_command(self, message: Any, _attached: Attachment | None) -> None:
        command = convert.twist_from_ros(message)
        with self._lock:
            taken = self.commands.receive(command, self._now_ns)
        self.runtime.counters.add("ros2_commands" if taken else "ros2_commands_ignored")
        if taken and self.on_command_stamp is not None and command.stamp_ns is not None:
            self.on_command_stamp(command.stamp_ns)

    def apply(self, now_s: float) -> None:
        """Drive the wheels with what the controller makes of the commands at sim time ``now_s``."""
        now_ns = round(now_s * 1e9)
        with self._lock:
            self._now_ns = now_ns
            out = self.commands.output(now_ns)
        dt_s = 0.0 if self._last_s is None else now_s - self._last_s
        self._last_s = now_s
        vx, omega = self.limiter.step(out.vx_mps, out.omega_radps, dt_s)
        self.wheels.set_targets(*wheel_targets(vx, omega))
        if now_ns >= self._next_status_ns:
            self._next_status_ns = now_ns + STATUS_PERIOD_NS
            self._estop.put(types.new(types.BOOL, data=False))
            self._battery.put(convert.battery_state(now_ns, BATTERY_V))

    def close(self) -> None:
        """Leave the graph and close the router."""
        self.node.close()
        self.session.close()

