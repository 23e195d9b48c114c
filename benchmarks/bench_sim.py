"""Simulator benchmark: renderer frames/s, plant steps/s, odometry drift per terrain (and the
scripted teach drive's drift over 44 m, against which indoor and wet grass are calibrated), and
the achievable real-time factor of ``retrace sim`` + ``retrace jackal-driver`` + ``retrace camera``.

Run:  python benchmarks/bench_sim.py            (about 60 s; prints tables)
      python benchmarks/bench_sim.py --quick    (fewer seeds, shorter process run)
Numbers are for this machine under its current load; compare ratios within one run.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from retrace import messages
from retrace.bus import keys
from retrace.bus.config import BusConfig
from retrace.bus.session import Bus
from retrace.demo.teach_drift import drive_teach
from retrace.launch.supervisor import stop_processes
from retrace.sim.appearance import Appearance
from retrace.sim.renderer import CameraParams, render
from retrace.sim.robot import STEP_S, SimulatedRobot
from retrace.sim.world import load_world


def bench_renderer(seconds: float) -> None:
    world = load_world()
    ap = Appearance.random(1, len(world.textures), world.bounds_m)
    print(f"renderer ({world.segment_count} segments, default world, one core)")
    for label, cam in [("115x44 grey, 4x", CameraParams()),
                       ("115x44 grey, 4x, appearance", CameraParams()),
                       ("640x480 grey, 4x", CameraParams(width=640, height=480)),
                       ("640x480 bgr, 4x", CameraParams(width=640, height=480, color=True)),
                       ("640x480 grey, 2x", CameraParams(width=640, height=480, oversample=2))]:
        n, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds or n < 3:
            pose = (1.5 + 0.05 * (n % 200), 1.5, 0.01 * n)
            render(world, pose, cam, ap.frame(n, 0.1 * n) if "appearance" in label else None)
            n += 1
        dt = (time.perf_counter() - start) / n
        print(f"  {label:<30} {1 / dt:8.1f} frames/s  ({dt * 1e3:.1f} ms/frame)")


def bench_plant(seconds: float) -> None:
    robot = SimulatedRobot("wet-grass", 1)
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        robot.step(0.5, 0.3)
        n += 1
    dt = (time.perf_counter() - start) / n
    print(f"plant: {1 / dt:,.0f} steps/s ({dt * 1e6:.0f} µs/step) = {STEP_S / dt:,.0f}× real time at 200 Hz")


def _drift(terrain: str, seed: int, legs: list[tuple[float, float, float]], gyro: bool) -> tuple[float, float, float]:
    robot = SimulatedRobot(terrain, seed, gyro_heading=gyro)
    for vx, om, t in legs:
        for _ in range(round(t / STEP_S)):
            robot.step(vx, om)
    yaw_err = math.degrees(abs(robot.odometry_in_world().yaw_rad - robot.ground_truth().yaw_rad))
    return robot.drift_m(), robot.distance_m, yaw_err


ROUTE = [(0.5, 0.0, 24.0), (0.0, 0.8, 2.0), (0.5, 0.0, 16.0), (0.4, 0.4, 8.0), (0.5, 0.0, 20.0),
         (0.0, -0.8, 2.0), (0.5, 0.0, 12.0)]
TESTS = {"straight 20 m": [(0.5, 0.0, 40.0)], "spot turn 360°": [(0.0, 1.0, 2 * math.pi / 0.93)],
         "40 m route": ROUTE}


def bench_drift(seeds: int) -> None:
    print(f"odometry drift vs ground truth (mean over {seeds} seeds; end-point position error, heading error)")
    print("  paper (teach runs): 0.50 m indoors (carpet, >70 m), 0.90 m outdoors (wet grass, 44 m)")
    for gyro in (False, True):
        print(f"  heading from {'wheels + gyro' if gyro else 'wheels only (the driver)'}:")
        for terrain in ("none", "indoor", "dry-grass", "wet-grass"):
            cells = []
            for name, legs in TESTS.items():
                runs = [_drift(terrain, s, legs, gyro) for s in range(1, seeds + 1)]
                d = sum(r[0] for r in runs) / seeds
                dist = sum(r[1] for r in runs) / seeds
                yaw = sum(r[2] for r in runs) / seeds
                cells.append(f"{name}: {d:5.2f} m / {yaw:5.1f}° ({dist:4.1f} m)")
            print(f"    {terrain:<10} " + " | ".join(cells))


def bench_teach_drift(seeds: int) -> None:
    """The calibration figure: the scripted teach drive's drift over the built-in route at 44 m."""
    print(f"scripted teach drive, built-in route scaled to 44 m, wheel odometry (seeds 1–{seeds}):")
    print("  paper (RTK, Section V-B): 0.502 m indoors, 0.904 m on wet grass")
    for terrain in ("indoor", "wet-grass", "wet-grass-harsh"):
        runs = [drive_teach(terrain, s) for s in range(1, seeds + 1)]
        drift = [r.drift_m for r in runs]
        mean = sum(drift) / seeds
        std = math.sqrt(sum((d - mean) ** 2 for d in drift) / max(1, seeds - 1))
        print(f"  {terrain:<16} drift {mean:5.2f} ± {std:4.2f} m   peaks: slip {max(r.slip_peak for r in runs):.3f}, "
              f"skid {max(r.skid_peak_mps for r in runs):.3f} m/s")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def bench_loop(seconds: float, rate: str) -> None:
    """RTF of sim + driver + camera as real processes at ``--rate rate`` (0 = as fast as possible)."""
    robot = f"bench{os.getpid()}"
    env = {**os.environ, "RETRACE_RENDEZVOUS": f"tcp/127.0.0.1:{_free_port()}", "RETRACE_ROBOT": robot,
           "RETRACE_LOG_LEVEL": "WARNING"}
    os.environ.update({k: env[k] for k in ("RETRACE_RENDEZVOUS", "RETRACE_ROBOT")})
    tmp = Path(tempfile.mkdtemp(prefix="bench_sim_"))
    link = tmp / "jackal"
    procs: list[subprocess.Popen[bytes]] = []
    bus = Bus(robot, BusConfig())
    counts = {"clock": [], "image": 0, "odom": 0}
    lock = threading.Lock()

    def on_clock(msg: messages.Clock) -> None:
        with lock:
            counts["clock"].append((time.monotonic(), msg.stamp_ns))

    def counter(name: str):
        def on(_msg: messages.Message) -> None:
            with lock:
                counts[name] += 1
        return on

    bus.subscribe(keys.SIM_CLOCK, messages.Clock, on_clock)
    bus.subscribe(keys.CAMERA_IMAGE, messages.Image, counter("image"))
    bus.subscribe(keys.ODOM, messages.WheelOdometry, counter("odom"))
    try:
        def start(*args: str) -> None:
            procs.append(subprocess.Popen([sys.executable, "-m", "retrace", *args], env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        start("sim", "--rate", rate, "--pty-link", str(link))
        deadline = time.monotonic() + 30
        while not link.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        start("jackal-driver", "--port", str(link), "--sim-time")
        start("camera", "--source", "sim", "--sim-time", "--rate-hz", "10")
        time.sleep(6.0)  # start-up (world loading, handshake)
        with lock:
            c0 = counts["clock"][-1] if counts["clock"] else (time.monotonic(), 0)
            i0, o0 = counts["image"], counts["odom"]
        time.sleep(seconds)
        with lock:
            c1, i1, o1 = counts["clock"][-1], counts["image"], counts["odom"]
        wall = c1[0] - c0[0]
        sim = (c1[1] - c0[1]) / 1e9
        print(f"  --rate {rate:<4}: real-time factor {sim / wall:5.2f}  ({sim:.1f} sim s in {wall:.1f} wall s); "
              f"camera {(i1 - i0) / sim:4.1f} images per sim s (asked 10), "
              f"driver odom {(o1 - o0) / sim:4.1f} per sim s")
    finally:
        stop_processes(procs, 5.0)
        bus.close()
        if link.is_symlink():
            link.unlink()
        tmp.rmdir()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    bench_renderer(1.0 if args.quick else 3.0)
    bench_plant(1.0)
    bench_drift(2 if args.quick else 4)
    bench_teach_drift(2 if args.quick else 6)
    print(f"sim + jackal-driver + camera (115x44 at 10 Hz sim time) as processes on {os.cpu_count()} cores:")
    for rate in ("1", "4", "0"):
        bench_loop(5.0 if args.quick else 10.0, rate)


if __name__ == "__main__":
    main()
