"""retrace ↔ ROS 2 message conversion, through real CDR bytes, and the robot-side command judge."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from retrace import messages
from retrace.ros2 import convert, types
from retrace.ros2.drive_controller import DriveOutput, StampedCommands
from retrace.ros2.types import Ros2Error
from tests.ros2 import peer


def through_cdr(message, msgtype: str | None = None):
    """``message`` serialized by retrace and read back by rosbags (the peer's typestore)."""
    return peer.STORE.deserialize_cdr(types.serialize(message), msgtype or message.__msgtype__)


def test_command_becomes_twist_stamped_with_its_own_stamp() -> None:
    command = messages.VelocityCommand(7, 1_700_000_123_456_789_012, "base_link", 0.35, -0.2, "smc")
    ros = through_cdr(convert.command_to_ros(command))
    assert (ros.header.stamp.sec, ros.header.stamp.nanosec) == (1_700_000_123, 456_789_012)
    assert ros.header.frame_id == "base_link"
    assert (ros.twist.linear.x, ros.twist.angular.z) == (0.35, -0.2)
    assert (ros.twist.linear.y, ros.twist.linear.z, ros.twist.angular.x) == (0.0, 0.0, 0.0)
    plain = through_cdr(convert.command_to_ros(command, stamped=False))
    assert plain.__msgtype__ == types.TWIST and plain.linear.x == 0.35
    back = convert.twist_from_ros(ros)
    assert back == convert.BodyTwist(0.35, -0.2, command.stamp_ns)
    assert convert.twist_from_ros(plain).stamp_ns is None


@pytest.mark.parametrize("vx, omega", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, 1.0)])
def test_non_finite_never_crosses_either_way(vx: float, omega: float) -> None:
    with pytest.raises(Ros2Error):
        convert.twist_stamped(vx, omega, 1)
    with pytest.raises(Ros2Error):
        convert.twist(vx, omega)
    incoming = peer.twist_stamped(1, vx, omega)
    with pytest.raises(Ros2Error):
        convert.twist_from_ros(incoming)
    assert not StampedCommands().receive(convert.BodyTwist(vx, omega, 1), 1)


def test_stamps_outside_builtin_time_are_refused() -> None:
    with pytest.raises(Ros2Error):
        convert.ros_time(-1)
    with pytest.raises(Ros2Error):
        convert.ros_time(2**31 * 10**9)
    assert convert.stamp_ns(convert.ros_time(convert.MAX_STAMP_NS)) == convert.MAX_STAMP_NS


def test_odometry_both_ways_keeps_pose_twist_and_stamp() -> None:
    odom = messages.WheelOdometry(3, 2_500_000_001, "odom", 1.25, -0.5, 2.9, 0.4, -0.3, 0.0, 0.0, 0.0, 0.0)
    ros = through_cdr(convert.odometry_to_ros(odom))
    assert ros.header.frame_id == "odom" and ros.child_frame_id == "base_link"
    assert convert.stamp_ns(ros.header.stamp) == odom.stamp_ns
    back = convert.OdometryFromRos().convert(ros, 1)
    assert (back.stamp_ns, back.frame_id) == (odom.stamp_ns, "odom")
    assert back.x_m == 1.25 and back.y_m == -0.5 and back.yaw_rad == pytest.approx(2.9, abs=1e-12)
    assert (back.vx_mps, back.omega_radps) == (0.4, -0.3)


def test_odometry_from_ros_wheels_stamps_and_bad_values() -> None:
    convert_ = convert.OdometryFromRos()
    first = convert_.convert(peer.odometry(10**9, 0.0, 0.0, 0.0, 0.5, 0.0), 1)
    second = convert_.convert(peer.odometry(2 * 10**9, 0.5, 0.0, 0.0, 0.5, 0.0), 2)
    assert first.left_travel_m == 0.0 and second.left_travel_m == pytest.approx(0.5)
    assert second.left_speed_mps == pytest.approx(0.5) == second.right_speed_mps
    turning = convert_.convert(peer.odometry(3 * 10**9, 0.5, 0.0, 0.0, 0.0, 1.0), 3)
    assert turning.right_speed_mps == pytest.approx(-turning.left_speed_mps) and turning.right_speed_mps > 0
    with pytest.raises(Ros2Error, match="not after"):
        convert_.convert(peer.odometry(3 * 10**9, 0.6, 0.0, 0.0, 0.5, 0.0), 4)
    restarted = convert_.convert(peer.odometry(10**9 // 2, 0.0, 0.0, 0.0, 0.0, 0.0), 5)  # clock jumped back 2.5 s
    assert restarted.stamp_ns == 10**9 // 2
    with pytest.raises(Ros2Error):
        convert_.convert(peer.odometry(9 * 10**9, math.nan, 0.0, 0.0, 0.0, 0.0), 6)
    scaled = peer.odometry(10 * 10**9, 0.0, 0.0, 0.0, 0.0, 0.0)
    q = scaled.pose.pose.orientation
    q.z, q.w = 3 * math.sin(0.6), 3 * math.cos(0.6)  # not unit length: normalised
    assert convert_.convert(scaled, 7).yaw_rad == pytest.approx(1.2)
    scaled.header.stamp = peer.ros_time(11 * 10**9)
    q.z = q.w = 0.0
    with pytest.raises(Ros2Error, match="zero length"):
        convert_.convert(scaled, 8)


def test_raw_images_lose_padding_and_become_bgr() -> None:
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 255, (4, 5, 3), dtype=np.uint8)
    image = convert.image_from_ros(through_cdr(peer.image(123, rgb)), 9)
    assert (image.width, image.height, image.encoding, image.stamp_ns) == (5, 4, "bgr8", 123)
    assert np.array_equal(np.frombuffer(image.data, np.uint8).reshape(4, 5, 3), rgb[:, :, ::-1])
    bgr = convert.image_from_ros(peer.image(1, rgb, "bgr8"), 1)
    assert np.array_equal(np.frombuffer(bgr.data, np.uint8).reshape(4, 5, 3), rgb)
    grey = rng.integers(0, 255, (3, 6), dtype=np.uint8)
    mono = types.new(types.IMAGE, header=convert.header(5, "cam"), height=3, width=6, encoding="mono8",
                     is_bigendian=0, step=8, data=np.pad(grey, ((0, 0), (0, 2))).reshape(-1))
    out = convert.image_from_ros(through_cdr(mono), 1)
    assert out.encoding == "mono8" and out.data == grey.tobytes() and out.frame_id == "cam"
    wrong = types.new(types.IMAGE, header=convert.header(5, "cam"), height=3, width=6, encoding="16UC1",
                      is_bigendian=0, step=12, data=np.zeros(36, np.uint8))
    with pytest.raises(Ros2Error, match="encoding"):
        convert.image_from_ros(wrong, 1)
    short = types.new(types.IMAGE, header=convert.header(5, "cam"), height=3, width=6, encoding="mono8",
                      is_bigendian=0, step=6, data=np.zeros(10, np.uint8))
    with pytest.raises(Ros2Error, match="inconsistent"):
        convert.image_from_ros(short, 1)


def test_compressed_images_pass_as_jpeg_or_decode() -> None:
    frame = np.full((30, 40, 3), 90, np.uint8)
    jpeg = cv2.imencode(".jpg", frame)[1].reshape(-1)
    ros = types.new(types.COMPRESSED_IMAGE, header=convert.header(77, "cam"), format="rgb8; jpeg compressed bgr8",
                    data=jpeg)
    image = convert.compressed_image_from_ros(through_cdr(ros), 2)
    assert (image.encoding, image.width, image.height, image.stamp_ns) == ("jpeg", 40, 30, 77)
    assert image.data == jpeg.tobytes()
    png = types.new(types.COMPRESSED_IMAGE, header=convert.header(78, "cam"), format="png",
                    data=cv2.imencode(".png", frame)[1].reshape(-1))
    decoded = convert.compressed_image_from_ros(png, 3)
    assert decoded.encoding == "bgr8" and decoded.data == frame.tobytes()
    junk = types.new(types.COMPRESSED_IMAGE, header=convert.header(79, "cam"), format="jpeg",
                     data=np.frombuffer(b"not an image", np.uint8))
    with pytest.raises(Ros2Error, match="does not decode"):
        convert.compressed_image_from_ros(junk, 4)


def test_images_out_to_ros() -> None:
    raw = messages.Image(1, 55, "camera", 4, 2, "bgr8", bytes(range(24)))
    ros = through_cdr(convert.image_to_ros(raw))
    assert (ros.width, ros.height, ros.step, ros.encoding, bytes(ros.data)) == (4, 2, 12, "bgr8", raw.data)
    assert convert.image_from_ros(ros, 1).data == raw.data
    jpeg = messages.Image(2, 56, "camera", 40, 30, "jpeg",
                          cv2.imencode(".jpg", np.zeros((30, 40), np.uint8))[1].tobytes())
    compressed = through_cdr(convert.image_to_ros(jpeg))
    assert compressed.__msgtype__ == types.COMPRESSED_IMAGE and compressed.format == "jpeg"
    assert bytes(compressed.data) == jpeg.data


def test_poses_paths_and_status() -> None:
    pose = through_cdr(convert.pose_stamped(9, "world", 1.0, 2.0, -1.0))
    assert convert.yaw_of(pose.pose.orientation) == pytest.approx(-1.0) and pose.header.frame_id == "world"
    trail = through_cdr(convert.path(10, "odom", [convert.pose_stamped(i, "odom", i, 0, 0) for i in range(3)]))
    assert [p.pose.position.x for p in trail.poses] == [0, 1, 2]
    with pytest.raises(Ros2Error):
        convert.pose_stamped(1, "world", math.nan, 0, 0)
    assert convert.estop_from_ros(types.new(types.BOOL, data=True)) is True
    assert convert.battery_voltage_from_ros(through_cdr(convert.battery_state(1, 26.4))) == pytest.approx(26.4)
    assert convert.battery_voltage_from_ros(convert.battery_state(1, math.nan)) is None


def test_robot_side_ignores_stale_commands_and_brakes_on_silence() -> None:
    ms = 1_000_000
    judge = StampedCommands(0.5)
    assert judge.output(0).reason == "no command"
    assert judge.receive(convert.BodyTwist(0.3, 0.1, 1000 * ms), 1100 * ms)
    assert judge.output(1200 * ms) == DriveOutput(0.3, 0.1)
    assert judge.output(1500 * ms).vx_mps == 0.3  # 0.5 s after its stamp: still driven
    assert judge.output(1501 * ms).reason == "command timed out"
    # a command already 0.5 s old when it arrives is ignored; the last good one stays in force
    assert not judge.receive(convert.BodyTwist(0.9, 0.0, 1000 * ms), 1500 * ms) and judge.ignored_stale == 1
    # a stamp of zero counts as "now", as the controller does
    assert judge.receive(convert.BodyTwist(0.2, 0.0, 0), 2000 * ms)
    assert judge.output(2400 * ms).vx_mps == 0.2 and judge.output(2600 * ms).vx_mps == 0.0
    # an unstamped Twist counts from its arrival
    assert judge.receive(convert.BodyTwist(0.1, 0.0, None), 3000 * ms) and judge.output(3300 * ms).vx_mps == 0.1
