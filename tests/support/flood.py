"""A hostile peer on a namespace: floods one key at a high rate and sends lone absurd clock messages.

    python tests/support/flood.py --seconds 20 --hz 10000 --key cmd_vel/flood --absurd-clock

Reads RETRACE_ROBOT and RETRACE_RENDEZVOUS like every process. Prints how many it sent.
"""

from __future__ import annotations

import argparse
import os
import time

from retrace import messages
from retrace.bus import Bus, keys
from retrace.runtime.robot_clock import RobotClock


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--hz", type=float, default=10_000.0)
    parser.add_argument("--key", default="cmd_vel/flood")
    parser.add_argument("--absurd-clock", action="store_true",
                        help="a sim/clock message stamped 2^62 every second for 5 s")
    args = parser.parse_args()
    sent = 0
    with Bus(os.environ["RETRACE_ROBOT"]) as bus:
        pub = bus.publisher(args.key, messages.VelocityCommand)
        robot_clock = RobotClock(bus)  # stamped on the robot's clock: fresh, so only its key tells it apart
        clock = bus.publisher(keys.SIM_CLOCK, messages.Clock)
        clock.wait_matched(10.0)
        time.sleep(1.0)  # meet the others (on a loaded machine a peer can take a while)
        period = 1.0 / args.hz
        start = next_t = time.monotonic()
        next_absurd_s = start
        while time.monotonic() - start < args.seconds:
            if args.absurd_clock and time.monotonic() >= next_absurd_s and next_absurd_s - start < 5.0:
                # one at a time, a second apart: the simulator's clock between them keeps each a lone jump
                clock.put(messages.Clock(clock.next_seq(), 2**62, "", 0.0))
                next_absurd_s += 1.0
            for _ in range(10):  # a burst of ten, then catch up with the rate
                pub.put(messages.VelocityCommand(pub.next_seq(), robot_clock.now_ns(), "", 2.0, 3.0, "flood"))
                sent += 1
            next_t += 10 * period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
    print(f"flood: {sent} messages in {args.seconds:.1f} s on {args.key}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
