"""Recording and replay benchmark: ``retrace record`` under 30 Hz 640×480 bgr8 frames plus 50 Hz
odometry (and at a multiple of that load), then ``retrace replay --rate 0`` of the recording
into a subscriber, and into the planner when ``retrace repeat`` is available.

Run:  python benchmarks/bench_recording.py [--seconds 10] [--loads 1,2,3] [--demo-recording RUN/repeat.mcap]
Prints MB/s, messages/s and drops per load, and replay speed as a multiple of real time. All
processes are real OS processes on a private rendezvous; numbers are for this machine now.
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
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
TRAFFIC = ROOT / "tests" / "recording" / "traffic.py"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def environment(robot: str) -> dict[str, str]:
    return {**os.environ, "RETRACE_ROBOT": robot, "RETRACE_RENDEZVOUS": f"tcp/127.0.0.1:{free_port()}",
            "RETRACE_LOG_LEVEL": "WARNING", "PYTHONUNBUFFERED": "1"}


def wait_recording(env: dict[str, str], timeout_s: float = 30.0) -> None:
    """Until the recorder answers its status with state "recording"."""
    from retrace import messages
    from retrace.bus.session import Bus

    os.environ.update({k: env[k] for k in ("RETRACE_RENDEZVOUS",)})
    with Bus(env["RETRACE_ROBOT"]) as bus:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            replies = bus.request(bus.keys.service_pattern("status", "record"), messages.ProcessStatus,
                                  timeout_s=0.5)
            if replies and replies[0].state == "recording":
                return
            time.sleep(0.1)
    raise RuntimeError("recorder did not start")


def record(load: float, seconds: float, workdir: Path) -> dict[str, float]:
    """Record ``seconds`` of traffic at ``load`` × (30 Hz frames + 50 Hz odometry)."""
    robot = f"bench{os.getpid()}x{int(load * 10)}"
    env = environment(robot)
    out = workdir / f"load{load:g}.mcap"
    recorder = subprocess.Popen([sys.executable, "-m", "retrace", "record", "-o", str(out)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=ROOT)
    try:
        wait_recording(env)
        log = workdir / f"traffic{load:g}.jsonl"
        t0 = time.monotonic()
        subprocess.run([sys.executable, str(TRAFFIC), "--log", str(log), "--seconds", str(seconds),
                        "--frame-hz", str(30 * load), "--odom-hz", str(50 * load)], env=env, check=True, cwd=ROOT)
        traffic_s = time.monotonic() - t0
        published = len(log.read_text().splitlines())
        time.sleep(0.5)
        recorder.send_signal(signal.SIGINT)
        text = recorder.communicate(timeout=60)[0].decode()
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait()
    from retrace.recording.summary import summarize

    info = summarize(out)
    stats = info.metadata.get("recorder_stats", {})
    dropped = int(stats.get("dropped", -1))
    recorded = int(stats.get("recorded", info.messages))
    payload_mb = int(stats.get("bytes", 0)) / 1e6
    span = max(info.duration_s, 1e-9)
    return {"load": load, "published": published, "recorded": recorded, "dropped": dropped,
            "missing": published - recorded if published >= recorded else 0,
            "seq_gaps": int(stats.get("seq_gaps", 0)), "mb_per_s": payload_mb / span,
            "msgs_per_s": recorded / span, "file_mb": info.size_bytes / 1e6, "span_s": span,
            "traffic_s": traffic_s, "path": str(out), "log": text.strip().splitlines()[-2:]}


def replay_into_subscriber(path: str, span_s: float) -> dict[str, float]:
    """``retrace replay --rate 0`` into a subscriber that decodes every message."""
    from retrace import messages
    from retrace.bus.session import Bus

    robot = f"benchreplay{os.getpid()}"
    env = environment(robot)
    os.environ["RETRACE_RENDEZVOUS"] = env["RETRACE_RENDEZVOUS"]
    count = [0]
    lock = threading.Lock()
    with Bus(robot) as bus:
        def on_any(_key: str, payload: bytes, _encoding: str) -> None:
            try:
                messages.decode_any(payload)
            except messages.MessageError:
                return
            with lock:
                count[0] += 1

        bus.subscribe_raw(bus.keys.data("**"), on_any)
        t0 = time.monotonic()
        proc = subprocess.run([sys.executable, "-m", "retrace", "replay", path, "--rate", "0", "--no-clock"],
                              env=env, capture_output=True, text=True, cwd=ROOT, timeout=600)
        wall = time.monotonic() - t0
        time.sleep(0.5)
    line = next((x for x in proc.stderr.splitlines() if "real time" in x), proc.stderr.strip()[-200:])
    return {"wall_s": wall, "received": count[0], "speed_x": span_s / wall, "replayer": line}


def replay_into_planner(workdir: Path, seconds: float, runs: int) -> dict[str, Any] | None:
    """Record a live ``retrace repeat`` run fed for ``seconds``, then time ``replay --check`` ``runs`` times."""
    try:
        from retrace.core.planner_config import PlannerConfig
        from retrace.route.format import RouteWriter
    except ImportError:
        return None
    sys.path.insert(0, str(ROOT))
    from tests.recording.repeat_feed import load_frames

    route = workdir / "route"
    with RouteWriter(route, PlannerConfig(), name="corridor") as writer:
        for i, grey in enumerate(load_frames("ref")):
            writer.append(1_000_000_000 + i * 285_714_286, (i * 0.1, 0.0, 0.0), grey)
    env = environment(f"benchplanner{os.getpid()}")
    out = workdir / "repeat.mcap"
    py = [sys.executable, "-m", "retrace"]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": ROOT, "env": env}
    live = subprocess.Popen([*py, "repeat", str(route), "--name", "live"], **quiet)
    recorder = subprocess.Popen([*py, "record", "odom", "camera/image", "planner/**", "-o", str(out)], **quiet)
    try:
        wait_recording(env)
        subprocess.run([sys.executable, str(ROOT / "tests" / "recording" / "repeat_feed.py"), "--seconds",
                        str(seconds)], env=env, check=True, cwd=ROOT)
        time.sleep(0.5)
    finally:
        for proc in (recorder, live):
            proc.send_signal(signal.SIGINT)
            proc.wait(30)
    from retrace.recording.summary import summarize

    return {"span_s": summarize(out).duration_s, "checks": [time_check(out, env) for _ in range(runs)]}


def time_check(recording: Path, env: dict[str, str]) -> dict[str, Any]:
    """One ``replay --check`` of ``recording`` (it starts the planner the recording names, and stops it)."""
    t0 = time.monotonic()
    check = subprocess.run([sys.executable, "-m", "retrace", "replay", str(recording), "--check", "--planner",
                            "start", "--no-progress"], env=env, capture_output=True, text=True, cwd=ROOT, timeout=600)
    total = time.monotonic() - t0
    line = next((x for x in check.stderr.splitlines() if "real time" in x), "")
    played = float(line.split(" in ")[1].split(" s")[0]) if " in " in line else total
    timeouts = next((int(x.split()[1]) for x in check.stderr.splitlines() if "did not all come back" in x), 0)
    return {"played_s": played, "total_s": total, "line": line.removeprefix("retrace replay: "),
            "timeouts": timeouts,
            "result": ([x for x in check.stderr.splitlines() if x.startswith("check: ")] or ["?"])[-1],
            "rc": check.returncode, "details": [x for x in check.stderr.splitlines() if x.startswith(("check", "  "))]}


def print_checks(what: str, checks: list[dict[str, Any]]) -> None:
    """Each check's speed line and result, then the median play time."""
    print(what)
    for c in checks:
        print(f"  {c['line']} ({c['total_s']:.1f} s with process start-up); {c['result']} (exit {c['rc']})")
        if c["timeouts"]:
            print(f"  {c['timeouts']} frames' outputs did not all come back (dropped on the way)")
        if c["rc"] != 0:
            print("\n".join(c["details"][:12]))
    print(f"  median of {len(checks)}: {statistics.median(c['played_s'] for c in checks):.2f} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--loads", default="1,2", help="multiples of 30 Hz frames + 50 Hz odometry")
    parser.add_argument("--checks", type=int, default=3, help="replay --check runs per recording (default 3)")
    parser.add_argument("--demo-recording", type=Path, default=None, metavar="MCAP",
                        help="also time replay --check of a demo's repeat.mcap (sim time: its stamps span more "
                             "than its wall-clock length when the demo ran faster than real time)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-recording-") as tmp:
        workdir = Path(tmp)
        print(f"recording: {args.seconds:g} s of 640x480 bgr8 frames + odometry, per load multiple")
        print(f"{'load':>5} {'frames Hz':>9} {'published':>9} {'recorded':>9} {'dropped':>7} {'missing':>7} "
              f"{'MB/s':>7} {'msg/s':>7} {'file MB':>8}")
        results = []
        for load in (float(x) for x in args.loads.split(",")):
            r = record(load, args.seconds, workdir)
            results.append(r)
            print(f"{r['load']:>5g} {30 * r['load']:>9g} {r['published']:>9} {r['recorded']:>9} {r['dropped']:>7} "
                  f"{r['missing']:>7} {r['mb_per_s']:>7.1f} {r['msgs_per_s']:>7.1f} {r['file_mb']:>8.1f}",
                  flush=True)
        base = results[0]
        rep = replay_into_subscriber(base["path"], base["span_s"])
        print(f"replay --rate 0 of the load-1 recording ({base['span_s']:.1f} s, {base['recorded']} msgs) into a "
              f"decoding subscriber: {rep['wall_s']:.2f} s wall, {rep['received']} received, "
              f"{rep['speed_x']:.1f}x real time")
        print(f"  replayer: {rep['replayer']}")
        planner = replay_into_planner(workdir, max(args.seconds, 40.0), args.checks)  # outweighs start-up
        if planner is None:
            print("replay into the planner: retrace repeat is not available")
        else:
            print_checks(f"replay --check into the `retrace repeat` it starts, of a live wall-clock recording "
                         f"({planner['span_s']:.1f} s; 160x120 mono8 corridor frames at 12.5 Hz, 50 Hz odometry):",
                         planner["checks"])
        if args.demo_recording is not None:
            env = environment(f"benchdemo{os.getpid()}")
            print_checks(f"replay --check of {args.demo_recording} (a lockstep simulation's repeat):",
                         [time_check(args.demo_recording, env) for _ in range(args.checks)])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
