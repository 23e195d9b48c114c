"""Bus benchmark: one-way latency of a small message between two processes, and the rate at
which 115×44 mono8 and 640×480 bgr8 Image messages pass from one process to another.

Run:  python benchmarks/bench_bus.py        (about 20 s; prints a table)
Numbers are for this machine under its current load; compare ratios within one run.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import threading
import time

from retrace import messages
from retrace.bus import keys
from retrace.bus.session import Bus
from retrace.cli.ping import measure

FRAME_SIZES = {"115x44 mono8": (115, 44, "mono8"), "640x480 bgr8": (640, 480, "bgr8")}


def sink(robot: str, seconds: float) -> None:
    """Child process: decode every Image it receives, print the count and bytes at the end."""
    bus = Bus(robot)
    count = [0, 0]

    def on_image(image: messages.Image) -> None:
        count[0] += 1
        count[1] += len(image.data)

    bus.subscribe(keys.CAMERA_IMAGE, messages.Image, on_image)
    time.sleep(seconds)
    print(f"{count[0]} {count[1]} {bus.counters['rejected']}", flush=True)
    bus.close()


def frames(bus: Bus, robot: str, width: int, height: int, encoding: str, seconds: float) -> dict[str, float]:
    """Publish frames as fast as possible for ``seconds`` to a sink process; rates both ends."""
    child = subprocess.Popen([sys.executable, __file__, "--sink", robot, str(seconds + 3)],
                             stdout=subprocess.PIPE, text=True, env=os.environ)
    try:
        pub = bus.publisher(keys.CAMERA_IMAGE, messages.Image)
        if not pub.wait_matched(20):
            raise RuntimeError("sink did not subscribe")
        time.sleep(0.5)
        data = bytes(width * height * messages.IMAGE_ENCODINGS[encoding])
        sent = 0
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pub.put(messages.Image(pub.next_seq(), time.time_ns(), "camera", width, height, encoding, data))
            sent += 1
        out, _ = child.communicate(timeout=seconds + 30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    received, nbytes, rejected = (int(x) for x in out.split())
    return {"sent_hz": sent / seconds, "received_hz": received / seconds,
            "received_MBps": nbytes / seconds / 1e6, "rejected": rejected}


def main() -> int:
    """Run both measurements and print them."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sink", nargs=2, metavar=("ROBOT", "SECONDS"), help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, default=3.0, help="seconds per frame-size run")
    parser.add_argument("--pings", type=int, default=2000)
    args = parser.parse_args()
    if args.sink:
        sink(args.sink[0], float(args.sink[1]))
        return 0
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        os.environ["RETRACE_RENDEZVOUS"] = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    robot = f"bench{os.getpid()}"
    bus = Bus(robot)
    pong = subprocess.Popen([sys.executable, "-m", "retrace", "pong", "--robot", robot, "--log-level", "WARNING"])
    try:
        lat = measure(bus, args.pings, 0.001, 0)
        print(f"small message ({args.pings} pings, 1 kHz): one-way p50 {lat['one_way_p50_ms']:.3f} ms, "
              f"p99 {lat['one_way_p99_ms']:.3f} ms; round trip p50 {lat['rtt_p50_ms']:.3f} ms, "
              f"p99 {lat['rtt_p99_ms']:.3f} ms; {lat['received']}/{lat['sent']} answered")
    finally:
        pong.terminate()
        pong.wait(10)
    for label, (w, h, enc) in FRAME_SIZES.items():
        r = frames(bus, robot, w, h, enc, args.seconds)
        print(f"{label}: sent {r['sent_hz']:.0f} frames/s, received and decoded {r['received_hz']:.0f} "
              f"frames/s ({r['received_MBps']:.1f} MB/s), rejected {r['rejected']}")
    bus.close()
    return 0


if __name__ == "__main__":
    threading.current_thread().name = "bench"
    raise SystemExit(main())
