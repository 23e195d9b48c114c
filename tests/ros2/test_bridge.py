"""``retrace ros2-bridge`` as its own OS process against an independent ROS 2 side (tests/ros2/peer.py:
rosbags' CDR, rmw_zenoh's attachment and tokens built from its design document, a raw Zenoh
router standing where the robot's rmw_zenohd stands)."""

from __future__ import annotations

import math
import re
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import msgpack
import numpy as np
import pytest

from retrace import messages
from retrace.bus import keys
from retrace.route.format import load_route
from tests.conftest import free_port, wait_for
from tests.ros2 import peer as ros

pytestmark = pytest.mark.slow

NS = "j100_0001"
CMD_KEY = ros.data_key(0, f"/{NS}/cmd_vel", "geometry_msgs/msg/TwistStamped")
ODOM_KEY = ros.data_key(0, f"/{NS}/platform/odom/filtered", "nav_msgs/msg/Odometry")
IMAGE_KEY = ros.data_key(0, f"/{NS}/camera/image", "sensor_msgs/msg/Image")
START_S = 60.0  # processes start slowly on a loaded 2-core machine


@pytest.fixture
def robot() -> Iterator[tuple[ros.Peer, str]]:
    """The robot's side: a Zenoh router (its rmw_zenohd) in this process, and its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    side = ros.Peer(endpoint)
    try:
        yield side, endpoint
    finally:
        side.close()


def counters(bus, kind: str = "ros2_bridge") -> dict[str, int]:
    replies = bus.request(bus.keys.service_pattern("status", kind), messages.ProcessStatus, timeout_s=2.0)
    return replies[0].counters if replies else {}


def commanded(samples: list[ros.Received]) -> list[tuple[float, float, int]]:
    """(vx, ω, header stamp ns) of TwistStamped samples."""
    out = []
    for s in samples:
        m = s.message("geometry_msgs/msg/TwistStamped")
        out.append((m.twist.linear.x, m.twist.angular.z, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec))
    return out


def test_commands_out_odometry_in_and_the_graph(robot, processes, bus) -> None:
    side, endpoint = robot
    heard = side.listen(CMD_KEY)
    bridge = processes.start("ros2-bridge", "--ros2-connect", endpoint, "--namespace", NS)
    # before any command the robot hears explicit zeros, stamped now
    assert wait_for(lambda: len(heard) >= 5, START_S), processes.log_of(bridge)
    first = commanded(side.snapshot(CMD_KEY)[:5])
    assert all(vx == 0.0 and omega == 0.0 and abs(stamp - time.time_ns()) < 30e9 for vx, omega, stamp in first)

    pub = bus.publisher(keys.CMD_VEL, messages.VelocityCommand, command=True)
    sent_stamps = []
    for _ in range(50):
        stamp = time.time_ns()
        sent_stamps.append(stamp)
        pub.put(messages.VelocityCommand(pub.next_seq(), stamp, "base_link", 0.4, 0.2, "test"))
        time.sleep(0.02)
    assert wait_for(lambda: sum(1 for vx, _, _ in commanded(side.snapshot(CMD_KEY)) if vx == 0.4) >= 45, 10)
    samples = side.snapshot(CMD_KEY)
    moving = [(s, c) for s, c in zip(samples, commanded(samples), strict=True) if c[0] == 0.4]
    # every forwarded command carries its own stamp as header.stamp, exactly, and the twist as sent
    assert {c[2] for _, c in moving} <= set(sent_stamps)
    assert all(c[1] == 0.2 for _, c in moving)
    sample = moving[0][0]
    assert sample.key == CMD_KEY
    message = sample.message("geometry_msgs/msg/TwistStamped")
    assert message.header.frame_id == "base_link" and message.twist.linear.y == 0.0
    # the attachment: 33 bytes, sequence numbers one apart, one GID, the publisher's wall clock
    unpacked = [ros.unpack_attachment(s.attachment) for s in samples]
    sequences = [u[0] for u in unpacked]
    assert sequences == list(range(sequences[0], sequences[0] + len(sequences)))
    assert len({u[2] for u in unpacked}) == 1
    assert all(abs(u[1] - s.wall_ns) < 5e9 for u, s in zip(unpacked, samples, strict=True))

    # the graph: node, publisher and subscription tokens as rmw_zenoh's graph cache parses them
    tokens = side.tokens()
    fields = [ros.split_token(t) for t in tokens]
    node = [f for f in fields if f["entity_kind"] == "NN"]
    assert len(node) == 1 and node[0]["node_name"] == "retrace_bridge" and node[0]["mangled_namespace"] == f"%{NS}"
    # the zid as Zenoh prints it (rmw_zenoh's zid.to_string()): hex without leading zeros, so
    # about one session in sixteen has fewer than 32 digits
    assert re.fullmatch(r"[1-9a-f][0-9a-f]{0,31}", node[0]["session_id"]), node[0]["session_id"]
    assert node[0]["node_id"] == node[0]["entity_id"] == "0"
    by_topic = {(f["entity_kind"], f["mangled_qualified_name"]): (t, f) for t, f in zip(tokens, fields, strict=True)
                if f["entity_kind"] != "NN"}
    token, pub_fields = by_topic[("MP", f"%{NS}%cmd_vel")]
    assert pub_fields["type_name"] == "geometry_msgs::msg::dds_::TwistStamped_"
    assert pub_fields["type_hash"] == ros.PUBLISHED_HASHES["geometry_msgs/msg/TwistStamped"]
    assert pub_fields["qos"] == ros.QOS_KEEP_LAST_10 and pub_fields["session_id"] == node[0]["session_id"]
    assert unpacked[0][2] == ros.token_gid(token)  # the samples' GID is the publisher's, as rmw_zenoh derives it
    odom_token = by_topic[("MS", f"%{NS}%platform%odom%filtered")][1]
    assert odom_token["type_hash"] == ros.PUBLISHED_HASHES["nav_msgs/msg/Odometry"]
    assert ("MS", f"%{NS}%platform%emergency_stop") in by_topic and ("MS", f"%{NS}%platform%bms%state") in by_topic

    # odometry in rmw_zenoh form reaches retrace's odom with its header stamp
    odoms: list[messages.WheelOdometry] = []
    statuses: list[messages.RobotStatus] = []
    bus.subscribe(keys.ODOM, messages.WheelOdometry, odoms.append)
    bus.subscribe(keys.STATUS, messages.RobotStatus, statuses.append)
    time.sleep(0.5)
    odom_token = side.announce(0, f"/{NS}", "ekf_node", "MP", f"/{NS}/platform/odom/filtered",
                               "nav_msgs/msg/Odometry", 1)
    gid = ros.token_gid(odom_token)
    stamps = []
    for i in range(20):
        stamp = time.time_ns()
        stamps.append(stamp)
        side.put(ODOM_KEY, ros.odometry(stamp, 0.05 * i, 0.01 * i, 0.02 * i, 0.5, 0.1), gid)
        time.sleep(0.02)
    assert wait_for(lambda: len(odoms) >= 20, 10), counters(bus)
    assert [o.stamp_ns for o in odoms[:20]] == stamps
    last = odoms[19]
    assert (last.x_m, last.y_m, last.frame_id) == (pytest.approx(0.95), pytest.approx(0.19), "odom")
    assert last.yaw_rad == pytest.approx(0.38) and (last.vx_mps, last.omega_radps) == (0.5, 0.1)
    assert wait_for(lambda: any(s.mcu_connected and s.mode == "ros2" for s in statuses), 5)

    # samples rmw_zenoh would drop, and bytes that are not Odometry: dropped, counted, nothing published
    side.put(ODOM_KEY, ros.odometry(time.time_ns(), 9.0, 0, 0, 0, 0), gid=None)  # no attachment
    side.put(ODOM_KEY, ros.odometry(time.time_ns(), 9.0, 0, 0, 0, 0), None, attachment=b"\x01" * 20)  # too short
    side.put(ODOM_KEY, ros.odometry(time.time_ns(), math.nan, 0, 0, 0, 0), gid)  # NaN
    side.session.put(ODOM_KEY, b"\x00\x01\x00\x00garbage", attachment=ros.pack_attachment(99, 1, gid))
    assert wait_for(lambda: counters(bus).get("ros2_rejected", 0) >= 2 and counters(bus).get("ros2_no_attachment", 0)
                    >= 1 and counters(bus).get("ros2_bad_attachment", 0) >= 1, 10), counters(bus)
    time.sleep(0.3)
    assert len(odoms) == 20 and all(o.x_m < 1.0 for o in odoms)
    assert bridge.poll() is None


def test_odometry_and_images_through_the_bridge_drive_the_planner(robot, processes, bus, tmp_path: Path) -> None:
    """Teach over the bridge: the peer's Odometry and Image give keyframes at its poses and stamps."""
    side, endpoint = robot
    route = tmp_path / "route"
    processes.start("ros2-bridge", "--ros2-connect", endpoint, "--namespace", NS, "--image-topic", "camera/image")
    planner = processes.start("teach", str(route))
    states: list[messages.PlannerState] = []
    bus.subscribe(keys.PLANNER_STATE, messages.PlannerState, states.append)
    odom_gid = ros.token_gid(side.announce(0, f"/{NS}", "ekf_node", "MP", f"/{NS}/platform/odom/filtered",
                                           "nav_msgs/msg/Odometry", 1))
    image_gid = ros.token_gid(side.announce(0, f"/{NS}", "camera", "MP", f"/{NS}/camera/image",
                                            "sensor_msgs/msg/Image", 2))
    assert wait_for(lambda: any(s.state == "teaching" for s in states), START_S), processes.log_of(planner)
    assert wait_for(lambda: any("%camera%image" in t and "/MS/" in t for t in side.tokens()), START_S)
    rng = np.random.default_rng(4)
    scene = rng.integers(0, 255, (44, 640, 3), dtype=np.uint8)
    image_stamps = []
    t0 = time.time_ns()
    # 5 s at 50 Hz, 0.3 m/s along x; a camera frame every 5th step, sent 0.1 s after the odometry of
    # its stamp (a camera's frames trail the odometry), so that the planner has the poses around it
    # (the two streams are separate subscriptions, in no common order)
    lag = 5
    for i in range(250 + lag):
        stamp = t0 + i * 20_000_000
        side.put(ODOM_KEY, ros.odometry(stamp, 0.3 * i * 0.02, 0.0, 0.0, 0.3, 0.0), odom_gid)
        if i >= lag and (i - lag) % 5 == 0:
            shot = stamp - lag * 20_000_000
            image_stamps.append(shot)
            side.put(IMAGE_KEY, ros.image(shot, np.ascontiguousarray(scene[:, 2 * i: 2 * i + 115])), image_gid)
        time.sleep(max(0.0, (stamp + 20_000_000 - time.time_ns()) / 1e9))
    assert wait_for(lambda: states and states[-1].keyframe_count >= 10, 10), (states[-1:], counters(bus))
    planner.terminate()
    planner.wait(30)
    taught = load_route(route)
    # a keyframe every 0.1 m of the peer's odometry, each at one of its image stamps and the pose there
    assert len(taught.keyframes) >= 10
    assert all(k.stamp_ns in image_stamps for k in taught.keyframes)
    start = taught.keyframes[0].stamp_ns  # keyframe poses are relative to the first one
    for k in taught.keyframes:
        assert k.x_m == pytest.approx(0.3 * (k.stamp_ns - start) / 1e9, abs=1e-6) and k.y_m == 0.0
    steps = np.diff([k.x_m for k in taught.keyframes])
    # 0.1 m apart or a frame more (frames come every 3 cm; the planner takes the newest, so a
    # loaded machine may skip one)
    assert np.all(steps >= 0.1 - 1e-9) and np.all(steps <= 0.25)
    assert (taught.keyframes[0].width, taught.keyframes[0].height) == (115, 44)


class CpuHog:
    """Busy processes, so that timings are measured on a loaded machine."""

    def __init__(self, n: int = 1) -> None:
        self.procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]

    def stop(self) -> None:
        for proc in self.procs:
            proc.kill()
            proc.wait()


def test_silence_nan_and_stale_commands_become_explicit_zeros(robot, processes, bus, bus_env) -> None:
    side, endpoint = robot
    heard = side.listen(CMD_KEY)
    bridge = processes.start("ros2-bridge", "--ros2-connect", endpoint, "--namespace", NS)
    assert wait_for(lambda: len(heard) >= 3, START_S), processes.log_of(bridge)
    pub = bus.publisher(keys.CMD_VEL, messages.VelocityCommand, command=True)
    hog = CpuHog()
    latencies = []
    try:
        for _ in range(3):
            sending = threading.Event()
            sending.set()
            last_sent = [0.0]

            def stream(flag: threading.Event = sending, last: list[float] = last_sent) -> None:
                while flag.is_set():
                    pub.put(messages.VelocityCommand(pub.next_seq(), time.time_ns(), "base_link", 0.5, 0.0, "test"))
                    last[0] = time.time_ns()
                    time.sleep(0.02)

            thread = threading.Thread(target=stream)
            thread.start()
            assert wait_for(lambda: commanded(side.snapshot(CMD_KEY)[-1:])[0][0] == 0.5, 10)
            time.sleep(0.3)
            sending.clear()
            thread.join()
            quiet_ns = last_sent[0]
            assert wait_for(lambda q=quiet_ns: any(s.wall_ns > q and commanded([s])[0][0] == 0.0
                                                   for s in side.snapshot(CMD_KEY)), 3)
            zero_at = min(s.wall_ns for s in side.snapshot(CMD_KEY) if s.wall_ns > quiet_ns
                          and commanded([s])[0][0] == 0.0)
            latencies.append((zero_at - quiet_ns) / 1e9)
            time.sleep(0.3)
    finally:
        hog.stop()
    print(f"last command → zero at the robot (s, CPU hog running): {[round(x, 3) for x in latencies]}")
    assert min(latencies) > 0.2  # fresh commands did not trip it
    assert statistics.median(latencies) < 0.25
    assert max(latencies) < 0.4  # a starved process may be late once

    # NaN cannot be put through retrace's codec, so send the raw bytes: refused, the robot gets zeros
    mark = time.time_ns()
    body = {"type": "retrace.VelocityCommand", "v": 1, "seq": 10**6, "stamp_ns": time.time_ns(), "frame_id": "",
            "vx_mps": float("nan"), "omega_radps": 0.0, "source": "evil"}
    for _ in range(10):
        bus.session.put(bus.keys.data(keys.CMD_VEL), msgpack.packb(body))
        time.sleep(0.02)
    # a command stamped a second ago is stale: refused, not forwarded
    for _ in range(10):
        pub.put(messages.VelocityCommand(pub.next_seq(), time.time_ns() - 10**9, "base_link", 0.7, 0.0, "late"))
        time.sleep(0.02)
    time.sleep(0.5)
    after = commanded([s for s in side.snapshot(CMD_KEY) if s.wall_ns > mark])
    assert len(after) >= 20 and all(vx == 0.0 and omega == 0.0 for vx, omega, _ in after)
    assert all(math.isfinite(vx) for vx, _, _ in commanded(side.snapshot(CMD_KEY)))
    assert counters(bus).get("rejected_commands", 0) >= 10 and counters(bus).get("watchdog_trips", 0) >= 3
    assert bridge.poll() is None


def test_zenoh_bridge_ros2dds_profile(robot, processes, bus) -> None:
    """Humble through zenoh-bridge-ros2dds: keys are topic names, payloads plain CDR, no attachment."""
    side, endpoint = robot
    heard = side.listen(f"{NS}/cmd_vel")
    processes.start("ros2-bridge", "--ros2-connect", endpoint, "--namespace", NS, "--profile", "ros2dds",
                    "--unstamped")
    assert wait_for(lambda: len(heard) >= 3, START_S)
    pub = bus.publisher(keys.CMD_VEL, messages.VelocityCommand, command=True)
    for _ in range(10):
        pub.put(messages.VelocityCommand(pub.next_seq(), time.time_ns(), "base_link", 0.25, -0.1, "test"))
        time.sleep(0.02)
    assert wait_for(lambda: any(s.message("geometry_msgs/msg/Twist").linear.x == 0.25 for s in side.snapshot(
        f"{NS}/cmd_vel")), 10)
    samples = side.snapshot(f"{NS}/cmd_vel")
    assert all(s.attachment is None for s in samples)
    twist = next(m for m in (s.message("geometry_msgs/msg/Twist") for s in samples) if m.linear.x == 0.25)
    assert twist.angular.z == -0.1
    assert side.tokens() == []  # zenoh-bridge-ros2dds finds the ROS side through DDS, not tokens
    odoms: list[messages.WheelOdometry] = []
    bus.subscribe(keys.ODOM, messages.WheelOdometry, odoms.append)
    time.sleep(0.5)
    stamp = time.time_ns()
    side.put(f"{NS}/platform/odom/filtered", ros.odometry(stamp, 1.5, 0.0, 0.0, 0.0, 0.0), gid=None)
    assert wait_for(lambda: odoms, 10)
    assert odoms[0].stamp_ns == stamp and odoms[0].x_m == 1.5
