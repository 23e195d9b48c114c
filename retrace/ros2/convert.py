"""retrace messages ↔ ROS 2 messages (rosbags objects), both ways, refusing what must not cross.

Stamps map exactly: ``stamp_ns`` ↔ ``header.stamp`` (``sec``, ``nanosec``). A non-finite number
raises :class:`~retrace.ros2.types.Ros2Error` in either direction, so NaN never crosses. Poses are
planar: yaw ↔ a rotation about z.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import cv2
import numpy as np

from retrace import messages
from retrace.jackal.kinematics import WHEEL_RADIUS_M, wheel_speeds_from_twist
from retrace.ros2 import types
from retrace.ros2.types import Ros2Error

NS_PER_S = 1_000_000_000
#: builtin_interfaces/Time holds an int32 of seconds.
MAX_STAMP_NS = (2**31 - 1) * NS_PER_S
BASE_FRAME, ODOM_FRAME = "base_link", "odom"
#: A jump back in odometry stamps larger than this is a restarted robot, not a reordered sample.
ODOMETRY_RESTART_S = 1.0


def _finite(what: str, *values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise Ros2Error(f"{what}: non-finite value in {values}")


# ------------------------------------------------------------------------------------------ time
def ros_time(stamp_ns: int) -> Any:
    """A ``builtin_interfaces/Time`` of ``stamp_ns`` ns since the epoch (sim time: since its start)."""
    if not 0 <= stamp_ns <= MAX_STAMP_NS:
        raise Ros2Error(f"stamp {stamp_ns} ns outside builtin_interfaces/Time's range")
    return types.new("builtin_interfaces/msg/Time", sec=stamp_ns // NS_PER_S, nanosec=stamp_ns % NS_PER_S)


def stamp_ns(time: Any) -> int:
    """ns of a ``builtin_interfaces/Time``."""
    if time.sec < 0 or not 0 <= time.nanosec < NS_PER_S:
        raise Ros2Error(f"stamp {time.sec} s {time.nanosec} ns is not a valid time")
    return int(time.sec) * NS_PER_S + int(time.nanosec)


def header(stamp: int, frame_id: str) -> Any:
    """A ``std_msgs/Header``."""
    return types.new("std_msgs/msg/Header", stamp=ros_time(stamp), frame_id=frame_id)


def quaternion(yaw_rad: float) -> Any:
    """The rotation by ``yaw_rad`` about z."""
    return types.new("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(yaw_rad / 2), w=math.cos(yaw_rad / 2))


def yaw_of(q: Any) -> float:
    """The heading (rotation about z) of a quaternion, normalised first."""
    _finite("quaternion", q.x, q.y, q.z, q.w)
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if norm < 1e-9:
        raise Ros2Error("quaternion of zero length")
    x, y, z, w = q.x / norm, q.y / norm, q.z / norm, q.w / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _vector(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
    return types.new("geometry_msgs/msg/Vector3", x=x, y=y, z=z)


def _twist(vx: float, omega: float) -> Any:
    return types.new(types.TWIST, linear=_vector(vx), angular=_vector(z=omega))


def _pose(x: float, y: float, yaw: float) -> Any:
    return types.new("geometry_msgs/msg/Pose", position=types.new("geometry_msgs/msg/Point", x=x, y=y, z=0.0),
                     orientation=quaternion(yaw))


# ------------------------------------------------------------------------------------------ commands
def twist_stamped(vx_mps: float, omega_radps: float, stamp: int, frame_id: str = BASE_FRAME) -> Any:
    """A ``geometry_msgs/TwistStamped`` command stamped ``stamp`` (the robot's clock)."""
    _finite("command", vx_mps, omega_radps)
    return types.new(types.TWIST_STAMPED, header=header(stamp, frame_id), twist=_twist(vx_mps, omega_radps))


def twist(vx_mps: float, omega_radps: float) -> Any:
    """A ``geometry_msgs/Twist`` command (Humble's unstamped ``cmd_vel``)."""
    _finite("command", vx_mps, omega_radps)
    return _twist(vx_mps, omega_radps)


def command_to_ros(command: messages.VelocityCommand, stamped: bool = True) -> Any:
    """A retrace command as ``TwistStamped`` (stamped with the command's stamp) or ``Twist``."""
    if stamped:
        return twist_stamped(command.vx_mps, command.omega_radps, command.stamp_ns, command.frame_id or BASE_FRAME)
    return twist(command.vx_mps, command.omega_radps)


@dataclasses.dataclass(frozen=True)
class BodyTwist:
    """What a robot takes from its ``cmd_vel``: forward speed, yaw rate, header stamp (None: Twist)."""

    vx_mps: float
    omega_radps: float
    stamp_ns: int | None


def twist_from_ros(message: Any) -> BodyTwist:
    """The planar command in a ``Twist`` or ``TwistStamped`` (other components are ignored)."""
    stamped = message.__msgtype__ == types.TWIST_STAMPED
    body = message.twist if stamped else message
    _finite("command", body.linear.x, body.angular.z)
    return BodyTwist(float(body.linear.x), float(body.angular.z), stamp_ns(message.header.stamp) if stamped else None)


# ------------------------------------------------------------------------------------------ odometry
def odometry_to_ros(odom: messages.WheelOdometry, child_frame_id: str = BASE_FRAME) -> Any:
    """A ``nav_msgs/Odometry`` of a retrace odometry message (covariances zero: not estimated)."""
    _finite("odometry", odom.x_m, odom.y_m, odom.yaw_rad, odom.vx_mps, odom.omega_radps)
    zeros = np.zeros(36, dtype=np.float64)
    pose = types.new("geometry_msgs/msg/PoseWithCovariance", pose=_pose(odom.x_m, odom.y_m, odom.yaw_rad),
                     covariance=zeros)
    velocity = types.new("geometry_msgs/msg/TwistWithCovariance", twist=_twist(odom.vx_mps, odom.omega_radps),
                         covariance=zeros.copy())
    return types.new(types.ODOMETRY, header=header(odom.stamp_ns, odom.frame_id or ODOM_FRAME),
                     child_frame_id=child_frame_id, pose=pose, twist=velocity)


class OdometryFromRos:
    """``nav_msgs/Odometry`` → retrace odometry. ROS odometry has no wheels: the per-wheel speeds
    are the Jackal kinematics' for the body twist, and the travels their integral over the stamps."""

    def __init__(self) -> None:
        self._last_ns: int | None = None
        self._left_m = self._right_m = 0.0
        self._speeds = (0.0, 0.0)

    def convert(self, message: Any, seq: int) -> messages.WheelOdometry:
        """The retrace odometry of ``message``; Ros2Error if non-finite or not newer than the last."""
        stamp = stamp_ns(message.header.stamp)
        pose, velocity = message.pose.pose, message.twist.twist
        _finite("odometry", pose.position.x, pose.position.y, velocity.linear.x, velocity.angular.z)
        yaw = yaw_of(pose.orientation)
        left, right = (s * WHEEL_RADIUS_M for s in wheel_speeds_from_twist(velocity.linear.x, velocity.angular.z))
        if self._last_ns is not None:
            dt_s = (stamp - self._last_ns) / NS_PER_S
            if dt_s <= 0 and -dt_s < ODOMETRY_RESTART_S:
                raise Ros2Error(f"odometry stamped {stamp} ns, not after the previous {self._last_ns} ns")
            if dt_s > 0:  # trapezoid over the previous and this sample's wheel speeds
                self._left_m += 0.5 * (self._speeds[0] + left) * dt_s
                self._right_m += 0.5 * (self._speeds[1] + right) * dt_s
        self._last_ns, self._speeds = stamp, (left, right)
        return messages.WheelOdometry(seq, stamp, ODOM_FRAME, float(pose.position.x), float(pose.position.y), yaw,
                                      float(velocity.linear.x), float(velocity.angular.z), self._left_m,
                                      self._right_m, left, right)


# ------------------------------------------------------------------------------------------ images
#: ROS raw encodings taken, with their channel count.
RAW_ENCODINGS = {"mono8": 1, "8UC1": 1, "bgr8": 3, "8UC3": 3, "rgb8": 3, "bgra8": 4, "rgba8": 4}


def image_from_ros(message: Any, seq: int) -> messages.Image:
    """A ``sensor_msgs/Image`` (8-bit grey or colour) → retrace ``mono8``/``bgr8``, row padding removed."""
    channels = RAW_ENCODINGS.get(message.encoding)
    if channels is None:
        raise Ros2Error(f"image encoding {message.encoding!r} not one of {sorted(RAW_ENCODINGS)}")
    width, height, step = int(message.width), int(message.height), int(message.step)
    if width <= 0 or height <= 0 or step < width * channels or len(message.data) < step * height:
        raise Ros2Error(f"image {width}x{height} step {step} with {len(message.data)} B is inconsistent")
    rows = np.asarray(message.data, dtype=np.uint8)[: step * height].reshape(height, step)
    pixels = rows[:, : width * channels].reshape(height, width, channels)
    if channels == 1:
        frame, encoding = pixels[:, :, 0], "mono8"
    elif message.encoding.startswith("rgb"):
        frame, encoding = pixels[:, :, 2::-1], "bgr8"
    else:
        frame, encoding = pixels[:, :, :3], "bgr8"
    return messages.Image(seq, stamp_ns(message.header.stamp), message.header.frame_id or "camera", width, height,
                          encoding, np.ascontiguousarray(frame).tobytes())


def compressed_image_from_ros(message: Any, seq: int) -> messages.Image:
    """A ``sensor_msgs/CompressedImage``: JPEG passes as it is; other formats OpenCV decodes become raw."""
    data = bytes(np.asarray(message.data, dtype=np.uint8))
    frame = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if frame is None or frame.dtype != np.uint8:
        raise Ros2Error(f"compressed image ({message.format!r}, {len(data)} B) does not decode to 8-bit pixels")
    height, width = frame.shape[:2]
    stamp, frame_id = stamp_ns(message.header.stamp), message.header.frame_id or "camera"
    if "jpeg" in message.format.lower() or "jpg" in message.format.lower():
        return messages.Image(seq, stamp, frame_id, width, height, "jpeg", data)
    if frame.ndim == 2:
        return messages.Image(seq, stamp, frame_id, width, height, "mono8", frame.tobytes())
    return messages.Image(seq, stamp, frame_id, width, height, "bgr8", np.ascontiguousarray(frame[:, :, :3]).tobytes())


def image_to_ros(image: messages.Image) -> Any:
    """A retrace image as ``sensor_msgs/Image`` (raw) or ``sensor_msgs/CompressedImage`` (JPEG)."""
    head = header(image.stamp_ns, image.frame_id or "camera")
    data = np.frombuffer(image.data, dtype=np.uint8)
    if image.encoding == "jpeg":
        return types.new(types.COMPRESSED_IMAGE, header=head, format="jpeg", data=data)
    channels = messages.IMAGE_ENCODINGS[image.encoding]
    return types.new(types.IMAGE, header=head, height=image.height, width=image.width, encoding=image.encoding,
                     is_bigendian=0, step=image.width * channels, data=data)


# ------------------------------------------------------------------------------------------ poses
def pose_stamped(stamp: int, frame_id: str, x_m: float, y_m: float, yaw_rad: float) -> Any:
    """A ``geometry_msgs/PoseStamped`` of a planar pose."""
    _finite("pose", x_m, y_m, yaw_rad)
    return types.new(types.POSE_STAMPED, header=header(stamp, frame_id), pose=_pose(x_m, y_m, yaw_rad))


def path(stamp: int, frame_id: str, poses: list[Any]) -> Any:
    """A ``nav_msgs/Path`` of ``PoseStamped`` messages."""
    return types.new(types.PATH, header=header(stamp, frame_id), poses=poses)


# ------------------------------------------------------------------------------------------ status
def estop_from_ros(message: Any) -> bool:
    """``std_msgs/Bool`` on ``platform/emergency_stop``: True while the stop is engaged."""
    return bool(message.data)


def battery_voltage_from_ros(message: Any) -> float | None:
    """The voltage of a ``sensor_msgs/BatteryState``; None if not reported (NaN)."""
    voltage = float(message.voltage)
    return voltage if math.isfinite(voltage) and voltage >= 0 else None


def battery_state(stamp: int, voltage_v: float) -> Any:
    """A ``sensor_msgs/BatteryState`` that reports only a voltage (NaN is "not measured" there)."""
    nan = float("nan")
    return types.new(types.BATTERY_STATE, header=header(stamp, BASE_FRAME), voltage=voltage_v, temperature=nan,
                     current=nan, charge=nan, capacity=nan, design_capacity=nan, percentage=nan,
                     power_supply_status=0, power_supply_health=0, power_supply_technology=0, present=True,
                     cell_voltage=np.zeros(0, np.float32), cell_temperature=np.zeros(0, np.float32), location="",
                     serial_number="")
