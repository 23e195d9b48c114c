"""``retrace sim --ros2``: the simulator as a ROS 2 Jazzy Jackal, driven by the independent peer
(tests/ros2/peer.py) as a ROS 2 node on the robot's router would drive it."""

from __future__ import annotations

import itertools
import time

import pytest

from retrace import messages
from retrace.bus import keys
from tests.conftest import free_port, wait_for
from tests.ros2 import peer as ros

pytestmark = pytest.mark.slow

NS = "j100_0000"
CMD_KEY = ros.data_key(0, f"/{NS}/cmd_vel", "geometry_msgs/msg/TwistStamped")
ODOM_KEY = ros.data_key(0, f"/{NS}/platform/odom/filtered", "nav_msgs/msg/Odometry")
STEP_NS = 20_000_000  # the simulator's odometry period


def test_simulated_ros2_jackal(processes, bus) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sim = processes.start("sim", "--ros2", endpoint, "--ros2-namespace", NS, "--rate", "1")
    side = None
    deadline = time.monotonic() + 60
    while side is None:  # a client needs the robot's router up
        try:
            side = ros.Peer(endpoint, mode="client")
        except Exception:
            assert time.monotonic() < deadline and sim.poll() is None, processes.log_of(sim)
            time.sleep(0.5)
    try:
        clock: list[int] = []
        truth: list[messages.GroundTruth] = []
        bus.subscribe(keys.SIM_CLOCK, messages.Clock, lambda c: clock.append(c.stamp_ns))
        bus.subscribe(keys.SIM_GROUND_TRUTH, messages.GroundTruth, truth.append)
        odometry = side.listen(ODOM_KEY)
        assert wait_for(lambda: len(odometry) >= 10 and clock and truth, 30)

        # odometry in rmw_zenoh form: consecutive sequence numbers, stamps on the simulator's 20 ms grid
        samples = side.snapshot(ODOM_KEY)
        sequences = [ros.unpack_attachment(s.attachment)[0] for s in samples]
        assert sequences == list(range(sequences[0], sequences[0] + len(sequences)))
        stamps = [ros_stamp(s.message("nav_msgs/msg/Odometry")) for s in samples]
        assert all(b - a == STEP_NS for a, b in itertools.pairwise(stamps)) and stamps[0] % STEP_NS == 0
        tokens = [ros.split_token(t) for t in side.tokens()]
        mine = {(t["entity_kind"], t.get("mangled_qualified_name", "")) for t in tokens
                if t["node_name"] == "jackal_sim"}
        assert {("NN", ""), ("MP", f"%{NS}%platform%odom%filtered"), ("MS", f"%{NS}%cmd_vel")} <= mine
        gid = ros.token_gid(side.announce(0, f"/{NS}", "teleop", "MP", f"/{NS}/cmd_vel",
                                          "geometry_msgs/msg/TwistStamped", 1))

        def drive(vx: float, seconds: float, stamp_offset_ns: int = 0, attach: bool = True) -> None:
            """Commands at 50 Hz of wall time for ``seconds`` of sim time, stamped on the sim clock."""
            end = clock[-1] + seconds * 1e9
            while clock[-1] < end:
                message = ros.twist_stamped(clock[-1] + stamp_offset_ns, vx, 0.0)
                side.put(CMD_KEY, message, gid if attach else None)
                time.sleep(0.02)

        def sim_wait(seconds: float) -> None:
            end = clock[-1] + seconds * 1e9
            assert wait_for(lambda: clock[-1] >= end, 10 * seconds + 10)

        x0 = truth[-1].x_m
        drive(0.5, 1.5)  # fresh stamps: it drives
        assert truth[-1].x_m - x0 > 0.4 and truth[-1].vx_mps == pytest.approx(0.5, abs=0.1)
        moving = side.snapshot(ODOM_KEY)[-1].message("nav_msgs/msg/Odometry")
        assert moving.twist.twist.linear.x == pytest.approx(0.5, abs=0.1)
        sim_wait(2.0)  # silence: the controller brakes once the newest command is 0.5 s old
        assert abs(truth[-1].vx_mps) < 0.01
        x1 = truth[-1].x_m
        drive(0.5, 1.0, stamp_offset_ns=-10**9)  # stamped a second before the robot's clock: ignored
        drive(0.5, 0.5, attach=False)  # without rmw_zenoh's attachment: dropped
        sim_wait(0.3)
        assert abs(truth[-1].x_m - x1) < 0.005
        status = bus.request(bus.keys.service_pattern("status", "sim"), messages.ProcessStatus)[0].counters
        assert status["ros2_commands_ignored"] >= 20 and status["ros2_no_attachment"] >= 10
        assert status["ros2_commands"] >= 50
    finally:
        side.close()
    assert sim.poll() is None


def ros_stamp(message) -> int:
    return message.header.stamp.sec * 10**9 + message.header.stamp.nanosec
