"""ROS 2 bridge benchmark: latency from a retrace command to the ROS 2 sample at the robot's side.

This process publishes a VelocityCommand on ``cmd_vel`` every 20 ms; ``retrace ros2-bridge`` (its own
process) turns each into a TwistStamped on the rmw_zenoh key; a Zenoh router in this process,
standing where the robot's rmw_zenohd stands, receives it. Latency = arrival − the command's
stamp (one clock: same host). For comparison, in the same run and interleaved with the
commands, a Ping goes to ``retrace pong`` and its Pong comes back: the same two process hops on
plain retrace keys (msgpack both ways, no CDR, no attachment, no router).

Run:  python benchmarks/bench_ros2_bridge.py [--count 1000]     (about count × 20 ms)
Numbers are for this machine under its current load; compare the two lines of one run.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import threading
import time

import zenoh

from retrace import messages
from retrace.bus import keys
from retrace.bus.session import Bus
from retrace.core.statistics import percentile
from retrace.ros2 import names, types

NAMESPACE = "j100_0000"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def router(endpoint: str) -> zenoh.Session:
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("router"))
    config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config)


def summary(label: str, latencies_ms: list[float], sent: int) -> str:
    if not latencies_ms:
        return f"{label}: nothing arrived of {sent}"
    return (f"{label}: p50 {percentile(latencies_ms, 50):.3f} ms, p99 {percentile(latencies_ms, 99):.3f} ms, "
            f"max {max(latencies_ms):.3f} ms ({len(latencies_ms)}/{sent} arrived)")


def main() -> int:
    """Measure both paths interleaved and print them."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=1000, help="commands (and pings) to send (default 1000)")
    parser.add_argument("--profile", choices=names.PROFILES, default=names.RMW_ZENOH)
    args = parser.parse_args()
    os.environ["RETRACE_RENDEZVOUS"] = f"tcp/127.0.0.1:{free_port()}"
    robot = f"bench{os.getpid()}"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    side = router(endpoint)
    bus = Bus(robot)
    cmd_key = names.topic_key(args.profile, names.qualified_name(NAMESPACE, "cmd_vel"), types.TWIST_STAMPED)
    lock = threading.Lock()
    bridge_ms: list[float] = []
    pong_ms: list[float] = []
    sent_stamps: set[int] = set()
    sent_pings: dict[int, int] = {}

    def on_sample(sample: zenoh.Sample) -> None:
        now = time.time_ns()
        message = types.deserialize(sample.payload.to_bytes(), types.TWIST_STAMPED)
        stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        with lock:
            if stamp in sent_stamps:  # a forwarded command (zeros are stamped by the bridge)
                sent_stamps.discard(stamp)
                bridge_ms.append((now - stamp) / 1e6)

    def on_pong(pong: messages.Pong) -> None:
        now = time.time_ns()
        with lock:
            sent = sent_pings.pop(pong.ping_seq, None)
            if sent is not None:
                pong_ms.append((now - sent) / 1e6)

    subscriber = side.declare_subscriber(cmd_key, on_sample)
    bus.subscribe(keys.PONG, messages.Pong, on_pong)
    quiet = ["--robot", robot, "--log-level", "WARNING"]
    children = [
        subprocess.Popen([sys.executable, "-m", "retrace", "ros2-bridge", "--ros2-connect", endpoint, "--namespace",
                          NAMESPACE, "--profile", args.profile, *quiet]),
        subprocess.Popen([sys.executable, "-m", "retrace", "pong", *quiet]),
    ]
    try:
        cmd = bus.publisher(keys.CMD_VEL, messages.VelocityCommand, command=True)
        ping = bus.publisher(keys.PING, messages.Ping, command=True)
        if not (cmd.wait_matched(60) and ping.wait_matched(60)):
            raise RuntimeError("the bridge or pong did not start")
        time.sleep(2.0)  # both routes up
        with lock:
            bridge_ms.clear()
            pong_ms.clear()
        for _ in range(args.count):
            stamp = time.time_ns()
            with lock:
                sent_stamps.add(stamp)
            cmd.put(messages.VelocityCommand(cmd.next_seq(), stamp, "base_link", 0.3, 0.1, "bench"))
            time.sleep(0.01)
            seq = ping.next_seq()
            with lock:
                sent_pings[seq] = time.time_ns()
            ping.put(messages.Ping(seq, sent_pings[seq], ""))
            time.sleep(0.01)
        time.sleep(1.0)
    finally:
        for child in children:
            child.terminate()
            child.wait(20)
        subscriber.undeclare()
        bus.close()
        side.close()
    print(f"{args.count} commands at 50 Hz, {args.profile}, interleaved with as many pings:")
    print(summary("retrace cmd_vel → ros2-bridge → ROS 2 TwistStamped at the robot's router", bridge_ms, args.count))
    print(summary("retrace Ping → pong → Pong (same two hops, retrace keys)       ", pong_ms, args.count))
    if bridge_ms and pong_ms:
        print(f"ratio of p50s (bridge / retrace): {percentile(bridge_ms, 50) / percentile(pong_ms, 50):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
