"""Inputs of a repeat run, published live from its own process: odometry at 50 Hz driving
along +x at 0.35 m/s and camera frames at 12.5 Hz from the corridor data set's second traversal
(tests/data/corridor/query), the frame shown being the one nearest the odometry position.

Frames are stamped half an odometry period away from any odometry message (as an unsynchronised
camera would be): ``retrace repeat`` can take a frame before an odometry message stamped a
fraction of a millisecond earlier has reached it (see the recording tests' report), and this
feed keeps that race out of the determinism test.

    python tests/recording/repeat_feed.py --seconds 3 --spacing-m 0.1
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import cv2

from retrace import messages
from retrace.bus import Bus, keys

CORRIDOR = Path(__file__).resolve().parents[1] / "data" / "corridor"


def load_frames(folder: str) -> list:
    """The corridor images of ``folder`` (ref or query), grey, in order."""
    files = sorted((CORRIDOR / folder).glob("*.jpg"))
    return [cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2GRAY) for f in files]


def main() -> int:
    """Publish until --seconds; wait for the planner to subscribe first."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--speed-mps", type=float, default=0.35)
    parser.add_argument("--spacing-m", type=float, default=0.1)
    parser.add_argument("--frame-hz", type=float, default=12.5)
    parser.add_argument("--frame-offset-s", type=float, default=0.01, help="frame phase after odometry")
    parser.add_argument("--late-every", type=int, default=0,
                        help="every Nth frame is stamped 0.3 s before it is sent (later than the planner's "
                             "reorder window: it is taken late); 0: none")
    args = parser.parse_args()
    frames = load_frames("query")
    with Bus(os.environ["RETRACE_ROBOT"]) as bus:
        image = bus.publisher(keys.CAMERA_IMAGE, messages.Image)
        odom = bus.publisher(keys.ODOM, messages.WheelOdometry)
        image.wait_matched(20.0)
        odom.wait_matched(20.0)
        time.sleep(0.5)
        t0 = time.monotonic()
        next_odom, next_frame = 0.0, args.frame_offset_s
        image_count = 0
        while (now := time.monotonic() - t0) < args.seconds:
            x = args.speed_mps * now
            if now >= next_odom:
                next_odom += 0.02
                odom.put(messages.WheelOdometry(odom.next_seq(), time.time_ns(), "odom", x, 0.0, 0.0,
                                                args.speed_mps, 0.0, x, x, args.speed_mps, args.speed_mps))
            if now >= next_frame:
                next_frame += 1 / args.frame_hz
                grey = frames[min(round(x / args.spacing_m), len(frames) - 1)]
                h, w = grey.shape
                stamp = time.time_ns()
                if args.late_every and image_count % args.late_every == args.late_every - 1:
                    stamp -= 300_000_000
                image_count += 1
                image.put(messages.Image(image.next_seq(), stamp, "camera", w, h, "mono8", grey.tobytes()))
            time.sleep(0.002)
        time.sleep(0.3)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
