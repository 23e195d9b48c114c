"""The demo's process pipeline: teach a route in simulation, then repeat it, every part its own
OS process on a private Zenoh rendezvous and namespace, everything recorded to MCAP.

Teach: simulator, Jackal driver (on the simulator's pty), camera, recorder, planner (teach)
and the scripted teach driver. Repeat: a fresh simulator (new seed: other slip, other
appearance), driver, camera, recorder, planner (repeat), control selector and the controllers;
the chosen one is made active with ``control use``. All run on the simulator's clock.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

from retrace import messages
from retrace.bus import keys
from retrace.bus.config import BusConfig
from retrace.bus.session import Bus
from retrace.launch.supervisor import die_with_parent, kill, wait_exit
from retrace.runtime import interrupts


@dataclasses.dataclass(frozen=True)
class DemoOptions:
    """Everything one teach-and-repeat run depends on."""

    terrain: str = "indoor"
    speed_mps: float = 0.35
    controller: str = "smc"
    rate: float = 2.0
    seed: int = 1
    route: str = "builtin"
    run_dir: Path = Path("runs/demo")
    start_offset_m: float = 0.0
    start_offset_deg: float = 0.0
    teach_speed_mps: float = 0.3
    planner_args: tuple[str, ...] = ()
    teach_args: tuple[str, ...] = ()
    camera_rate_hz: float = 10.0
    camera_latency_ms: float = 0.0
    timeout_factor: float = 2.5
    record_images: bool = True


class DemoError(RuntimeError):
    """A phase that cannot go on: a one-line reason, and the log of the child to blame (if one is)."""

    def __init__(self, reason: str, log: Path | None = None) -> None:
        super().__init__(reason)
        self.log = log


#: A retrace log line's prefix: time, process, level, logger.
_LOG_PREFIX = re.compile(r"^\d{4}-\d\d-\d\d [\d:,]+ \S+ (?P<level>[A-Z]+) \S+: ")


def _reason(log: str) -> str:
    """Why a child stopped, from the end of its log: its last error line, else its last line."""
    lines = [line.strip() for line in log.splitlines() if line.strip()]
    for line in reversed(lines):
        match = _LOG_PREFIX.match(line)
        if (match and match["level"] in ("ERROR", "CRITICAL")) or (not match and "rror" in line):
            return _LOG_PREFIX.sub("", line)
    return _LOG_PREFIX.sub("", lines[-1]) if lines else "no output"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Phase:
    """A set of child processes sharing one namespace; all stopped on exit, whatever happens."""

    def __init__(self, name: str, run_dir: Path, env: dict[str, str]) -> None:
        self.name, self.run_dir, self.env = name, run_dir, env
        self.children: list[tuple[str, subprocess.Popen[bytes], IO[bytes]]] = []
        (run_dir / "logs").mkdir(parents=True, exist_ok=True)

    def start(self, label: str, *args: str) -> subprocess.Popen[bytes]:
        """Start ``retrace ARGS`` with its output in ``logs/<phase>-<label>.log``."""
        log = self.log_path(label).open("wb")
        with interrupts.deferred():  # a signal here must not leave a child nobody stops
            proc = subprocess.Popen([sys.executable, "-m", "retrace", *args, "--sim-time"], env=self.env,
                                    stdout=log, stderr=subprocess.STDOUT, preexec_fn=die_with_parent)
            self.children.append((label, proc, log))
        return proc

    def log_path(self, label: str) -> Path:
        """Where the child ``label`` writes its output."""
        return self.run_dir / "logs" / f"{self.name}-{label}.log"

    def exited_early(self, what: str, label: str) -> DemoError:
        """The failure of a child that exited when it should not have: its last log line says why."""
        return DemoError(f"{what}: {label} exited early: {_reason(self.log_tail(label, 40))}", self.log_path(label))

    def dead(self) -> list[str]:
        """Labels of children that exited."""
        return [label for label, proc, _ in self.children if proc.poll() is not None]

    def log_tail(self, label: str, lines: int = 15) -> str:
        """The end of a child's log, for error messages."""
        path = self.log_path(label)
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:]) if path.exists() else ""

    def stop(self, first: tuple[str, ...] = (), grace_s: float = 5.0) -> None:
        """SIGTERM the ``first`` children and give them ``grace_s`` together, then the others (e.g.
        the recorder, last), then SIGKILL what is left; a second Ctrl-C or SIGTERM
        (``interrupts.hurry``) kills what is left at once."""
        order = [c for c in self.children if c[0] in first] + [c for c in self.children if c[0] not in first]
        hurry = interrupts.hurry
        first_end = time.monotonic() + grace_s
        for label, proc, _ in order:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                if label in first:
                    wait_exit(proc, max(0.0, first_end - time.monotonic()), hurry)
        end = time.monotonic() + grace_s
        for _, proc, log in order:
            if not wait_exit(proc, max(0.1, end - time.monotonic()), hurry):
                kill(proc)
            log.close()


class Watcher:
    """The demo's own view of the run: planner state, ground truth, clock (for progress)."""

    def __init__(self, bus: Bus) -> None:
        self.state: messages.PlannerState | None = None
        self.truth: messages.GroundTruth | None = None
        self.reference: messages.Reference | None = None
        self.changed = threading.Event()
        bus.subscribe(keys.PLANNER_STATE, messages.PlannerState, self._on_state)
        bus.subscribe(keys.SIM_GROUND_TRUTH, messages.GroundTruth, self._on_truth)
        bus.subscribe(keys.PLANNER_REFERENCE, messages.Reference, self._on_reference)

    def _on_state(self, state: messages.PlannerState) -> None:
        self.state = state
        self.changed.set()

    def _on_truth(self, truth: messages.GroundTruth) -> None:
        self.truth = truth

    def _on_reference(self, reference: messages.Reference) -> None:
        self.reference = reference


def _environment(run_dir: Path, robot: str) -> dict[str, str]:
    return {**os.environ, "RETRACE_RENDEZVOUS": f"tcp/127.0.0.1:{_free_port()}", "RETRACE_ROBOT": robot,
            "PYTHONUNBUFFERED": "1", "RETRACE_LOG_LEVEL": os.environ.get("RETRACE_LOG_LEVEL", "INFO")}


def _wait(predicate: Callable[[], bool], timeout_s: float, phase: Phase, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not predicate():
        dead = phase.dead()
        if dead:
            raise phase.exited_early(what, dead[0])
        if time.monotonic() > end:
            raise DemoError(f"{what}: not within {timeout_s:.0f} s")
        time.sleep(0.05)


def _common_sim(phase: Phase, opts: DemoOptions, seed: int, start: tuple[float, float, float],
                recording: Path, extra_record: tuple[str, ...] = ()) -> None:
    link = phase.run_dir / f"{phase.name}-jackal.pty"
    phase.start("recorder", "record", "-o", str(recording), *extra_record)
    phase.start("sim", "sim", "--terrain", opts.terrain, "--seed", str(seed), "--rate", str(opts.rate),
                "--pty-link", str(link), "--start-pose", ",".join(f"{v:.6f}" for v in start))
    phase.start("driver", "jackal-driver", "--port", str(link))
    phase.start("camera", "camera", "--source", "sim", "--appearance-seed", str(seed),
                "--rate-hz", str(opts.camera_rate_hz), "--latency-ms", str(opts.camera_latency_ms))


ProgressFn = Callable[[str], None]
#: A repeat whose planner stays lost this long (wall time; the robot is stopped) is over.
GIVE_UP_LOST_S = 15.0
#: 0.39 m (Dall'Osto et al.'s Jackal goal look-ahead) minus the planner's 0.15 m look-ahead.
BASELINE_EXTRA_LOOKAHEAD_M = 0.24


def teach(opts: DemoOptions, route_dir: Path, progress: ProgressFn) -> Path:
    """Run the teach phase into ``route_dir``; returns the recording of it (teach.mcap)."""
    from retrace.processes.scripted_teacher.process import plan_from_name

    plan = plan_from_name(opts.route)
    robot = f"demo{os.getpid()}t"
    env = _environment(opts.run_dir, robot)
    recording = opts.run_dir / "teach.mcap"
    phase = Phase("teach", opts.run_dir, env)
    bus = Bus(robot, BusConfig(rendezvous=env["RETRACE_RENDEZVOUS"]))
    try:
        watcher = Watcher(bus)
        _common_sim(phase, opts, opts.seed, (plan.start_x_m, plan.start_y_m, plan.start_yaw_rad), recording)
        phase.start("planner", "teach", str(route_dir), *opts.teach_args)
        _wait(lambda: watcher.state is not None and watcher.state.state == "teaching", 60, phase, "teach start")
        drive = phase.start("teach-drive", "teach-drive", "--route", opts.route,
                            "--speed-mps", str(opts.teach_speed_mps))
        budget_s = opts.timeout_factor * plan.length_m / opts.teach_speed_mps / max(opts.rate, 0.5) + 120
        if not _supervise(phase, "teach", lambda: drive.poll() is not None, budget_s, progress,
                          lambda: watcher.state and f"teach: {watcher.state.keyframe_count} keyframes",
                          may_exit=("teach-drive",)):
            raise DemoError(f"teach drive did not finish within {budget_s:.0f} s")
        if drive.returncode != 0:
            raise phase.exited_early("teach", "teach-drive")
        count = watcher.state.keyframe_count if watcher.state else 0
        progress(f"teach: done, {count} keyframes")
    finally:
        with interrupts.deferred():
            phase.stop(first=("planner",))
            bus.close()
    return recording


def repeat(opts: DemoOptions, route_dir: Path, progress: ProgressFn, name: str = "repeat") -> tuple[Path, bool]:
    """Run the repeat phase; returns its recording (<name>.mcap) and whether the planner finished."""
    from retrace.processes.scripted_teacher.process import plan_from_name

    plan = plan_from_name(opts.route)
    robot = f"demo{os.getpid()}r"
    env = _environment(opts.run_dir, robot)
    recording = opts.run_dir / f"{name}.mcap"
    phase = Phase(name, opts.run_dir, env)
    yaw = plan.start_yaw_rad + math.radians(opts.start_offset_deg)
    start = (plan.start_x_m - math.sin(plan.start_yaw_rad) * opts.start_offset_m,
             plan.start_y_m + math.cos(plan.start_yaw_rad) * opts.start_offset_m, yaw)
    bus = Bus(robot, BusConfig(rendezvous=env["RETRACE_RENDEZVOUS"]))
    finished = False
    try:
        watcher = Watcher(bus)
        _common_sim(phase, opts, opts.seed + 1000, start, recording)
        phase.start("selector", "control-selector")
        for law in ("smc", "baseline"):
            phase.start(f"controller-{law}", "controller", "--law", law, "--name", law,
                        "--max-speed-mps", str(opts.speed_mps))
        # The demo starts the repeat where the teach run started, and the built-in route passes
        # the start again at its end: start at keyframe 0 rather than globally (ambiguous there).
        phase.start("planner", "repeat", str(route_dir), "--speed", str(opts.speed_mps),
                    "--set", "global_localisation=false", *opts.planner_args)
        # Dall'Osto's goal publisher places the baseline's goal L = 0.39 m ahead of the robot's
        # localised position (Jackal launch); retrace's reference already leads by up to the
        # planner's 0.15 m look-ahead, so the baseline adds the rest.
        _wait(lambda: _control(env, "set", "baseline", f"lookahead_m={BASELINE_EXTRA_LOOKAHEAD_M}"), 60, phase,
              "setting the baseline's look-ahead")
        _wait(lambda: _control(env, "use", opts.controller), 60, phase, f"selecting controller {opts.controller}")
        budget_s = opts.timeout_factor * plan.length_m / opts.speed_mps / max(opts.rate, 0.5) + 120

        def repeat_progress() -> str | None:
            if watcher.state is not None and watcher.state.state == "lost":
                return f"repeat: planner lost ({watcher.state.reason})"
            return watcher.reference and f"repeat: {100 * watcher.reference.progress:.0f} % of the route"

        lost_since: list[float] = []

        def ended() -> bool:
            state = watcher.state.state if watcher.state is not None else ""
            if state != "lost":
                lost_since.clear()
            elif not lost_since:
                lost_since.append(time.monotonic())
            return state == "finished" or bool(lost_since and time.monotonic() - lost_since[0] > GIVE_UP_LOST_S)

        ended_in_time = _supervise(phase, "repeat", ended, budget_s, progress, repeat_progress)
        finished = watcher.state is not None and watcher.state.state == "finished"
        if not ended_in_time:
            progress(f"repeat: not finished within {budget_s:.0f} s")
        elif not finished:
            progress(f"repeat: planner lost for {GIVE_UP_LOST_S:.0f} s (the robot stands still): giving up")
        time.sleep(0.5)
    finally:
        with interrupts.deferred():
            phase.stop(first=("planner", "controller-smc", "controller-baseline"))
            bus.close()
    return recording, finished


def _supervise(phase: Phase, what: str, done: Callable[[], bool], budget_s: float, progress: ProgressFn,
               status: Callable[[], str | None], may_exit: tuple[str, ...] = ()) -> bool:
    """Wait until ``done()`` (True) or ``budget_s`` passes (False), printing ``status()`` every 2 s;
    a child that exits early (other than ``may_exit``) ends the phase with its log."""
    end = time.monotonic() + budget_s
    last = 0.0
    while not done():
        if time.monotonic() > end:
            return False
        dead = [d for d in phase.dead() if d not in may_exit]
        if dead:
            raise phase.exited_early(what, dead[0])
        line = status() if time.monotonic() - last > 2.0 else None
        if line:
            last = time.monotonic()
            progress(line)
        time.sleep(0.05)
    return True


def _control(env: dict[str, str], *args: str) -> bool:
    """``retrace control ARGS`` in the phase's namespace; True if accepted."""
    result = subprocess.run([sys.executable, "-m", "retrace", "control", *args], env=env,
                            capture_output=True, text=True, timeout=30)
    return result.returncode == 0
