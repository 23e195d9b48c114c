"""Jackal driver benchmark: command-in → Drive-out latency, odometry rate, watchdog stop time.

Runs ``retrace jackal-driver`` as its own process against the MCU emulator (in this process, on a
real pty) and a command publisher on the bus. Latency is from publishing a VelocityCommand to the
emulator applying the matching wheel targets (Zenoh + driver loop + pty + emulator tick); the
driver sends on a fixed 50 Hz schedule, so about half a period (10 ms) of it is that schedule.

    /work/venv/bin/python benchmarks/bench_driver.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from retrace.core.statistics import percentile

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=10.0, help="length of the latency run")
    args = parser.parse_args()
    os.environ["RETRACE_RENDEZVOUS"] = f"tcp/127.0.0.1:{free_port()}"
    os.environ["RETRACE_ROBOT"] = f"bench{os.getpid()}"
    os.environ.setdefault("RETRACE_LOG_LEVEL", "WARNING")

    from retrace import messages
    from retrace.bus import keys
    from retrace.bus.session import Bus
    from retrace.jackal.drive import wheel_targets
    from retrace.jackal.emulator import EmulatorConfig, McuEmulator
    from retrace.jackal.wheel_model import FirstOrderWheels

    applied: list[tuple[float, float]] = []  # (time, left target)
    lock = threading.Lock()

    def on_drive(now_s: float, left: float, _right: float) -> None:
        with lock:
            applied.append((now_s, left))

    tmp = tempfile.TemporaryDirectory()
    link = str(Path(tmp.name) / "jackal")
    emu = McuEmulator(FirstOrderWheels(), EmulatorConfig(feedback_id=140, cmd_drive_id=110),
                      on_drive=on_drive)
    emu.open(link)
    emu.run_in_thread(time.monotonic, 0.001)
    bus = Bus(os.environ["RETRACE_ROBOT"])
    odom_times: list[float] = []
    bus.subscribe(keys.ODOM, messages.WheelOdometry, lambda _m: odom_times.append(time.monotonic()))
    pub = bus.publisher(keys.CMD_VEL, messages.VelocityCommand, command=True)
    driver = subprocess.Popen([sys.executable, "-m", "retrace", "jackal-driver", "--port", link],
                              cwd=ROOT, env=os.environ)
    try:
        deadline = time.monotonic() + 20
        while not emu.configured and time.monotonic() < deadline:
            time.sleep(0.05)
        if not emu.configured:
            print("driver never handshook", file=sys.stderr)
            return 1

        def send(vx: float) -> float:
            pub.put(messages.VelocityCommand(pub.next_seq(), time.time_ns(), "", vx, 0.0, "bench"))
            return time.monotonic()

        for _ in range(50):  # warm up and reach a steady speed
            send(0.5)
            time.sleep(0.02)
        # latency: every command a new speed, 0.5 ↔ 0.6 m/s (within one acceleration step)
        latencies: list[float] = []
        n = int(args.seconds * 50)
        odom_start = len(odom_times)
        feedback_start = emu.counts_snapshot().get("feedback_sent", 0)
        t_odom0 = time.monotonic()
        for i in range(n):
            vx = 0.5 + 0.1 * (i % 2) + 0.0001 * (i % 97)
            target = wheel_targets(vx, 0.0)[0]
            t_pub = send(vx)
            time.sleep(0.02)
            with lock:
                hit = next((t for t, left in reversed(applied) if t >= t_pub and abs(left - target) < 1e-4),
                           None)
            if hit is None:  # not yet applied: wait up to one more period
                time.sleep(0.02)
                with lock:
                    hit = next((t for t, left in applied if t >= t_pub and abs(left - target) < 1e-4), None)
            if hit is not None:
                latencies.append(hit - t_pub)
        elapsed = time.monotonic() - t_odom0
        odom_rate = (len(odom_times) - odom_start) / elapsed
        feedback_rate = (emu.counts_snapshot().get("feedback_sent", 0) - feedback_start) / elapsed
        # watchdog: last command → zero applied
        stops: list[float] = []
        for _ in range(5):
            for _ in range(25):
                t_last = send(0.5)
                time.sleep(0.02)
            t0 = time.monotonic()
            while time.monotonic() - t0 < 1.0:
                with lock:
                    zero = next((t for t, left in applied if t > t_last and left == 0.0), None)
                if zero is not None:
                    stops.append(zero - t_last)
                    break
                time.sleep(0.005)
        print(f"commands: {n}, matched at the emulator: {len(latencies)}")
        if latencies:
            ms = [x * 1e3 for x in latencies]
            print(f"command-in → Drive-applied latency: median {statistics.median(ms):.1f} ms, "
                  f"p90 {percentile(ms, 90):.1f} ms, max {max(ms):.1f} ms")
        print(f"odometry rate: {odom_rate:.1f} Hz (emulator sent Feedback at {feedback_rate:.1f} Hz)")
        if stops:
            print(f"watchdog last command → zero applied: median {statistics.median(stops) * 1e3:.0f} ms, "
                  f"max {max(stops) * 1e3:.0f} ms (limit 250 ms)")
        return 0
    finally:
        driver.send_signal(signal.SIGTERM)
        try:
            driver.wait(5)
        except subprocess.TimeoutExpired:
            driver.kill()
            driver.wait()
        emu.stop()
        bus.close()
        tmp.cleanup()


if __name__ == "__main__":
    raise SystemExit(main())
