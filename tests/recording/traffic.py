"""A live traffic source for recording tests, run as its own OS process: 640×480 bgr8 frames,
odometry and pings at given rates for a given time, in the namespace of $RETRACE_ROBOT.

Writes one JSON line per published message (key, seq, stamp_ns) to --log, so a test knows
exactly what went on the wire and when.

    python tests/recording/traffic.py --seconds 3 --log out.jsonl [--frame-hz 30 --odom-hz 50]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

from retrace import messages
from retrace.bus import Bus, keys


def main() -> int:
    """Publish until --seconds have passed; wait for --wait-for subscribers first."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--frame-hz", type=float, default=30.0)
    parser.add_argument("--odom-hz", type=float, default=50.0)
    parser.add_argument("--ping-hz", type=float, default=0.0)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--log", required=True)
    parser.add_argument("--start-delay", type=float, default=0.5, help="let links form before publishing")
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    base = rng.integers(0, 255, size=(args.height, args.width, 3), dtype=np.uint8)
    with Bus(os.environ["RETRACE_ROBOT"]) as bus, open(args.log, "w") as log:
        image = bus.publisher(keys.CAMERA_IMAGE, messages.Image)
        odom = bus.publisher(keys.ODOM, messages.WheelOdometry)
        ping = bus.publisher(keys.PING, messages.Ping)
        time.sleep(args.start_delay)
        t0 = time.monotonic()
        due = {"image": 0.0, "odom": 0.0, "ping": 0.0}
        periods = {"image": 1 / args.frame_hz if args.frame_hz else math.inf,
                   "odom": 1 / args.odom_hz if args.odom_hz else math.inf,
                   "ping": 1 / args.ping_hz if args.ping_hz else math.inf}
        while True:
            now = time.monotonic() - t0
            if now >= args.seconds:
                break
            name = min(due, key=due.__getitem__)
            if due[name] > now:
                time.sleep(min(due[name] - now, 0.005))
                continue
            due[name] += periods[name]
            stamp = time.time_ns()
            if name == "image":
                seq = image.next_seq()
                frame = np.roll(base, seq, axis=1)  # a moving scene: every frame differs
                image.put(messages.Image(seq, stamp, "camera", args.width, args.height, "bgr8", frame.tobytes()))
                key = image.key
            elif name == "odom":
                seq = odom.next_seq()
                x = 0.5 * now
                odom.put(messages.WheelOdometry(seq, stamp, "odom", x, 0.01 * x, 0.02 * now, 0.5, 0.01,
                                                x, x, 0.5, 0.5))
                key = odom.key
            else:
                seq = ping.next_seq()
                ping.put(messages.Ping(seq, stamp, ""))
                key = ping.key
            log.write(json.dumps({"key": key, "seq": seq, "stamp_ns": stamp}) + "\n")
            log.flush()
        time.sleep(0.3)  # let the last messages leave before the session closes
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
