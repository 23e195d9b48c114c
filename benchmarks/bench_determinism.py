"""Same inputs, same answers, measured: `retrace demo --route short --seed 3` at --rate 1, at
--rate 4, and at --rate 4 with two CPU-bound processes competing, each a whole teach and repeat;
then `retrace replay REC --check` of each repeat. Prints each run's cross-track mean (reading (i)),
its wall time and real-time factor, its health, and the replay check's counts, and the largest
difference between the runs' means (the target is ≤ 0.3 cm; lockstep makes it 0).

    python benchmarks/bench_determinism.py [--route short] [--seed 3]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HOG = "import time\nend = time.monotonic() + 3600\nwhile time.monotonic() < end:\n    pass\n"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def demo(run_dir: Path, route: str, seed: int, rate: float, hogs: int) -> dict:
    """One whole demo; its JSON, wall time and output."""
    competing = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(hogs)]
    try:
        t0 = time.monotonic()
        result = subprocess.run([sys.executable, "-m", "retrace", "demo", "--route", route, "--seed", str(seed),
                                 "--rate", str(rate), "--run-dir", str(run_dir), "--json", str(run_dir / "run.json")],
                                capture_output=True, text=True, env={**os.environ, "RETRACE_LOG_LEVEL": "WARNING"})
        wall_s = time.monotonic() - t0
    finally:
        for hog in competing:
            hog.kill()
            hog.wait()
    if result.returncode not in (0, 1) or not (run_dir / "run.json").exists():
        raise SystemExit(f"demo failed:\n{result.stderr[-3000:]}")
    return {"json": json.loads((run_dir / "run.json").read_text()), "wall_s": wall_s}


def check(recording: Path) -> str:
    """`retrace replay REC --check`: its summary lines."""
    env = {**os.environ, "RETRACE_ROBOT": f"bench{os.getpid()}", "RETRACE_RENDEZVOUS": f"tcp/127.0.0.1:{free_port()}",
           "RETRACE_LOG_LEVEL": "WARNING"}
    t0 = time.monotonic()
    result = subprocess.run([sys.executable, "-m", "retrace", "replay", str(recording), "--check"],
                            capture_output=True, text=True, env=env)
    lines = [line for line in result.stderr.splitlines() if line.startswith(("check", "retrace replay: "))]
    speed = re.search(r"\(([\d.]+)x real time\)", result.stderr)
    return (f"exit {result.returncode}, {time.monotonic() - t0:.1f} s wall"
            f"{', ' + speed.group(1) + 'x real time' if speed else ''}\n      " + "\n      ".join(lines))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--route", default="short")
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    runs = (("rate 1", 1.0, 0), ("rate 4", 4.0, 0), ("rate 4 + 2 hogs", 4.0, 2))
    means = {}
    with tempfile.TemporaryDirectory(prefix="retrace-determinism-") as tmp:
        for label, rate, hogs in runs:
            run_dir = Path(tmp) / label.replace(" ", "_").replace("+", "")
            out = demo(run_dir, args.route, args.seed, rate, hogs)
            body = out["json"]
            run, health = body["run"], body["health"]["repeat"]
            means[label] = run["cross_track_mean_m"]
            print(f"{label:>16}: cross-track (i) {100 * run['cross_track_mean_m']:.4f} cm, max "
                  f"{100 * run['cross_track_max_m']:.2f} cm, success {body['summary']['successes']}/1; demo "
                  f"{out['wall_s']:.0f} s wall, repeat real-time factor {health['real_time_factor']}, lockstep "
                  f"holds {health['lockstep_holds']}, timeouts {health['lockstep_timeouts']}, watchdog trips "
                  f"{health['watchdog_trips']}, stale commands {health['stale_commands_refused']}, frames "
                  f"{health['frames_published']} published / {health['frames_taken']} taken")
            print(f"{'':>16}  replay --check of repeat.mcap: {check(run_dir / 'repeat.mcap')}")
    spread_cm = 100 * (max(means.values()) - min(means.values()))
    print(f"largest difference between the runs' cross-track means: {spread_cm:.6f} cm (target ≤ 0.3 cm)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
