"""Controller benchmark: the cost of one control step (µs) for the SMC and the baseline, and the
odometry-in → command-out latency across processes (p50/p99), directly at ``cmd_vel/<name>`` and
through the selector at ``cmd_vel``, for the fixed-rate (clock) and odometry-triggered loops.

Run:  python benchmarks/bench_controller.py        (about 40 s; prints a table)
Numbers are for this machine under its current load; compare them within one run.
"""

from __future__ import annotations

import bisect
import os
import socket
import statistics
import subprocess
import sys
import threading
import time

from retrace import messages
from retrace.bus import keys
from retrace.bus.service_params import pack_params
from retrace.bus.session import Bus
from retrace.core.control.errors import TrackingReference, TrackingState
from retrace.core.control.law import make_law
from retrace.core.control.limits import CommandLimits
from retrace.core.control.smc import SmcMemory, SmcParams, smc_step
from retrace.core.statistics import percentile
from retrace.launch.supervisor import stop_processes


def step_cost_us(kind: str, n: int = 4000) -> float:
    """µs of ``ControlLaw.step`` (validation, law, limits) on varying inputs: best of 5 batches."""
    return min(_step_batch(kind, n) for _ in range(5))


def _step_batch(kind: str, n: int) -> float:
    law = make_law(kind, CommandLimits.for_robot(0.6))
    refs = [TrackingReference(0.3 + 0.001 * i, 0.1, 0.05, 0.35, 0.2, 0.0, 0.0) for i in range(100)]
    state = TrackingState(0.0, 0.0, 0.0, 0.3, 0.1)
    start = time.perf_counter()
    for i in range(n):
        law.step(state, refs[i % 100], 0.02)
    return (time.perf_counter() - start) / n * 1e6


def smc_core_cost_us(n: int = 4000) -> float:
    """µs of the bare ``smc_step`` (eqs. 4-14): best of 5 batches."""
    return min(_core_batch(n) for _ in range(5))


def _core_batch(n: int) -> float:
    params, memory = SmcParams(), SmcMemory()
    state, ref = TrackingState(0.0, 0.0, 0.0, 0.3, 0.1), TrackingReference(0.3, 0.1, 0.05, 0.35, 0.2)
    start = time.perf_counter()
    for _ in range(n):
        smc_step(state, ref, params, memory, 0.02)
    return (time.perf_counter() - start) / n * 1e6


def latency(trigger: str, seconds: float = 8.0) -> dict[str, list[float]]:
    """Publish odom + reference at 50 Hz; time from each odom to the next command at each key."""
    env = dict(os.environ)
    procs = [
        subprocess.Popen([sys.executable, "-m", "retrace", "controller", "--law", "smc", "--trigger", trigger],
                         env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
        subprocess.Popen([sys.executable, "-m", "retrace", "control-selector"], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
    ]
    bus = Bus(env["RETRACE_ROBOT"])
    arrivals: dict[str, list[float]] = {"cmd_vel/smc": [], "cmd_vel": []}
    lock = threading.Lock()

    def on(key: str):
        def record(_message: messages.VelocityCommand) -> None:
            with lock:
                arrivals[key].append(time.perf_counter())
        return record

    try:
        bus.subscribe(keys.controller_cmd_vel("smc"), messages.VelocityCommand, on("cmd_vel/smc"))
        bus.subscribe(keys.CMD_VEL, messages.VelocityCommand, on("cmd_vel"))
        odom = bus.publisher(keys.ODOM, messages.WheelOdometry, command=True)
        ref = bus.publisher(keys.PLANNER_REFERENCE, messages.Reference, command=True)
        sent: list[float] = []
        selected = False
        end_warmup = time.monotonic() + 60
        t0 = time.monotonic()
        while True:
            now = time.time_ns()
            ref.put(messages.Reference(ref.next_seq(), now, "odom", 0.3, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0, 0.0))
            sent_at = time.perf_counter()
            odom.put(messages.WheelOdometry(odom.next_seq(), now, "odom", 0.0, 0.02, 0.0, 0.25, 0.0,
                                            0.0, 0.0, 0.0, 0.0))
            if not selected:
                if arrivals["cmd_vel/smc"]:
                    replies = bus.request(bus.keys.singleton_service("control", "select"), messages.ServiceReply,
                                          payload=pack_params({"name": "smc"}), timeout_s=1.0)
                    if replies and replies[0].ok:
                        selected, t0 = True, time.monotonic() + 1.0
                if time.monotonic() > end_warmup:
                    raise RuntimeError("controller/selector did not come up")
            elif time.monotonic() > t0:
                sent.append(sent_at)
                if time.monotonic() > t0 + seconds:
                    break
            time.sleep(0.02)
        time.sleep(0.1)
        out = {}
        with lock:
            for key, times in arrivals.items():
                lat = []
                for t in sent:
                    i = bisect.bisect_right(times, t)
                    if i < len(times):
                        lat.append(times[i] - t)
                out[key] = lat
        return out
    finally:
        bus.close()
        stop_processes(procs, 5.0)


def main() -> int:
    """Print the step costs and the latency table."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        os.environ["RETRACE_RENDEZVOUS"] = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    os.environ["RETRACE_LOG_LEVEL"] = "WARNING"
    print("control step (µs, best of 5 batches of 4000):")
    print(f"  smc_step (eqs. 4-14)          {smc_core_cost_us():8.1f}")
    for kind in ("smc", "baseline"):
        print(f"  ControlLaw.step {kind:<12}  {step_cost_us(kind):8.1f}   (validation + law + limits)")
    print("\nodometry in → command out, across processes (ms):")
    print(f"  {'loop':<8} {'at key':<13} {'n':>5} {'p50':>7} {'p99':>7} {'mean':>7}")
    for trigger in ("odom", "clock"):
        os.environ["RETRACE_ROBOT"] = f"bench{os.getpid()}{trigger}"
        for key, lat in latency(trigger).items():
            ms = [x * 1e3 for x in lat]
            print(f"  {trigger:<8} {key:<13} {len(ms):>5} {percentile(ms, 50):7.2f} {percentile(ms, 99):7.2f} "
                  f"{statistics.fmean(ms):7.2f}")
    print("\n(clock: a command every 20 ms whatever the odometry, so its latency includes up to one period)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
