"""The demo's process pipeline: teach a route in simulation, then repeat it, every part its own
OS process on a private Zenoh rendezvous and namespace, everything recorded to MCAP.

Teach: simulator, Jackal driver (on the simulator's pty), camera, recorder, planner (teach)
and the scripted teach driver. Repeat: a fresh simulator (new seed: other slip, other
appearance), driver, camera, recorder, planner (repeat), control selector and the controllers;
the selector starts with the chosen one. All run on the simulator's clock, in lockstep
(``retrace sim --lockstep``): sim time starts once every process of the loop is up, and
advances only while they keep up, so a run gives the same result at any ``--rate`` and load.
At the end of each phase every process's counters are read into a :class:`RunHealth`.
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
from retrace.demo.health import RunHealth
from retrace.launch.supervisor import die_with_parent, kill, wait_exit
from retrace.runtime import interrupts
from retrace.sim.route_plan import plan_from_name


@dataclasses.dataclass(frozen=True)
class DemoOptions:
    """Everything one teach-and-repeat run depends on."""

    terrain: str = "indoor"
    speed_mps: float = 0.35
    controller: str = "smc"
    rate: float = 0.0  # at most this × real time; 0: as fast as the pipeline keeps up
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
    #: "rosserial": the Jackal driver on the simulator's MCU pty; "ros2": the simulator as a ROS 2
    #: Jackal (rmw_zenoh), driven through `retrace ros2-bridge`.
    link: str = "rosserial"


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

    def stop(self, first: tuple[str, ...] = (), grace_s: float = 5.0, last: tuple[str, ...] = ("record",),
             last_grace_s: float = 20.0) -> None:
        """SIGTERM the ``first`` children and give them ``grace_s`` together, then the others, then
        the ``last`` (the recorder, so that the recording has everything and is finished: it gets
        ``last_grace_s``); SIGKILL what is left of each group; a second Ctrl-C or SIGTERM
        (``interrupts.hurry``) kills what is left at once."""
        groups = [[c for c in self.children if c[0] in first],
                  [c for c in self.children if c[0] not in first and c[0] not in last],
                  [c for c in self.children if c[0] in last]]
        hurry = interrupts.hurry
        for group, grace in zip(groups, (grace_s, grace_s, last_grace_s), strict=True):
            for _, proc, _ in group:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
            end = time.monotonic() + grace
            for _, proc, log in group:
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

    def sim_now_ns(self) -> int:
        """Sim time as the newest ground truth says (0 before any)."""
        truth = self.truth
        return truth.stamp_ns if truth is not None else 0

    def _on_reference(self, reference: messages.Reference) -> None:
        self.reference = reference


#: The running phase's rendezvous and namespace, for tools that watch the demo (`env $(cat …) retrace view`).
BUS_ENV_FILE = "bus.env"


def _environment(run_dir: Path, robot: str) -> dict[str, str]:
    bus = {"RETRACE_RENDEZVOUS": f"tcp/127.0.0.1:{_free_port()}", "RETRACE_ROBOT": robot}
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / BUS_ENV_FILE).write_text("".join(f"{k}={v}\n" for k, v in bus.items()))
    return {**os.environ, **bus, "PYTHONUNBUFFERED": "1",
            "RETRACE_LOG_LEVEL": os.environ.get("RETRACE_LOG_LEVEL", "INFO")}


def _wait(predicate: Callable[[], bool], timeout_s: float, phase: Phase, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not predicate():
        dead = phase.dead()
        if dead:
            raise phase.exited_early(what, dead[0])
        if time.monotonic() > end:
            raise DemoError(f"{what}: not within {timeout_s:.0f} s")
        time.sleep(0.05)


#: The processes of the loop a demo's simulator waits for (their names), besides the command sources.
LOOP_PARTICIPANTS = ("record", "camera", "planner")


#: A phase's processes: (label, ``retrace`` command line); each runs with ``--sim-time``.
Commands = list[tuple[str, tuple[str, ...]]]


def _loop_commands(name: str, run_dir: Path, opts: DemoOptions, seed: int, start: tuple[float, float, float],
                   recording: Path, command_sources: tuple[str, ...]) -> Commands:
    """The recorder, the simulator, the driver (or the ROS 2 bridge) and the camera of a phase."""
    link = run_dir / f"{name}-jackal.pty"
    ros2 = f"tcp/127.0.0.1:{_free_port()}"
    robot = ("--ros2", ros2, "--ros2-namespace", ROS2_NAMESPACE) if opts.link == "ros2" else ("--pty-link", str(link))
    # the driver answers the MCU's odometry; over ROS 2 the simulator itself sees the commands (cmd_vel)
    link_participants = ("ros2_bridge", "cmd_vel") if opts.link == "ros2" else ("jackal_driver",)
    return [
        ("record", ("record", "-o", str(recording))),
        ("sim", ("sim", "--terrain", opts.terrain, "--seed", str(seed), "--rate", str(opts.rate), *robot,
                 "--start-pose", ",".join(f"{v:.6f}" for v in start),
                 "--lockstep", ",".join((*LOOP_PARTICIPANTS, *link_participants, *command_sources)))),
        ("bridge", ("ros2-bridge", "--ros2-connect", ros2, "--namespace", ROS2_NAMESPACE)) if opts.link == "ros2"
        else ("driver", ("jackal-driver", "--port", str(link))),
        ("camera", ("camera", "--source", "sim", "--appearance-seed", str(seed), "--rate-hz", str(opts.camera_rate_hz),
                    "--latency-ms", str(opts.camera_latency_ms))),
    ]


def teach_commands(opts: DemoOptions, route_dir: Path) -> Commands:
    """The teach phase's processes, in the order they start."""
    plan = plan_from_name(opts.route)
    return [*_loop_commands("teach", opts.run_dir, opts, opts.seed, (plan.start_x_m, plan.start_y_m,
                                                                     plan.start_yaw_rad),
                            opts.run_dir / "teach.mcap", ("teach_drive",)),
            ("planner", ("teach", str(route_dir), *opts.teach_args)),
            ("teach_drive", ("teach-drive", "--route", opts.route, "--speed-mps", str(opts.teach_speed_mps)))]


def repeat_commands(opts: DemoOptions, route_dir: Path, name: str = "repeat") -> Commands:
    """The repeat phase's processes, in the order they start."""
    plan = plan_from_name(opts.route)
    yaw = plan.start_yaw_rad + math.radians(opts.start_offset_deg)
    start = (plan.start_x_m - math.sin(plan.start_yaw_rad) * opts.start_offset_m,
             plan.start_y_m + math.cos(plan.start_yaw_rad) * opts.start_offset_m, yaw)
    commands = [*_loop_commands(name, opts.run_dir, opts, opts.seed + 1000, start, opts.run_dir / f"{name}.mcap",
                                ("control_selector", "smc", "baseline")),
                ("selector", ("control-selector", "--initial", opts.controller))]
    # Dall'Osto's goal publisher places the baseline's goal L = 0.39 m ahead of the robot's
    # localised position (Jackal launch); retrace's reference already leads by up to the
    # planner's 0.15 m look-ahead, so the baseline adds the rest.
    for law in ("smc", "baseline"):
        gains = ("--gain", f"lookahead_m={BASELINE_EXTRA_LOOKAHEAD_M}") if law == "baseline" else ()
        commands.append((f"controller-{law}", ("controller", "--law", law, "--name", law,
                                               "--max-speed-mps", str(opts.speed_mps), *gains)))
    # The demo starts the repeat where the teach run started, and the built-in route passes
    # the start again at its end: start at keyframe 0 rather than globally (ambiguous there).
    commands.append(("planner", ("repeat", str(route_dir), "--speed", str(opts.speed_mps),
                                 "--set", "global_localisation=false", *opts.planner_args)))
    return commands


def phase_commands(phase: str, opts: DemoOptions, run_dir: Path) -> list[tuple[str, tuple[str, ...]]]:
    """A phase's command lines as they run (with ``--sim-time``), for ``retrace graph --demo``."""
    opts = dataclasses.replace(opts, run_dir=run_dir)
    commands = teach_commands(opts, run_dir / "route") if phase == "teach" else repeat_commands(opts, run_dir / "route")
    return [(label, (*argv, "--sim-time")) for label, argv in commands]


def check_graph(commands: Commands) -> None:
    """Refuse a phase whose graph does not hold (a key read that nothing writes), as `retrace up` would."""
    from retrace.launch.graph import Graph
    from retrace.processes import node_specs

    graph = Graph.of_commands(((label, "localhost", (*argv, "--sim-time")) for label, argv in commands), node_specs(),
                              named_by_label=False)
    problems = graph.problems()
    if problems:
        raise DemoError(f"the demo's processes do not fit together: {problems[0]}")


def collect_health(bus: Bus, active_controller: str = "") -> RunHealth:
    """Every process's counters, read now (before the phase stops them)."""
    statuses = bus.request(bus.keys.service_pattern("status"), messages.ProcessStatus, timeout_s=3.0)
    return RunHealth.from_statuses(statuses, active_controller)


@dataclasses.dataclass(frozen=True)
class PhaseResult:
    """A phase's recording, whether the planner reached the end (repeat), and its health."""

    recording: Path
    finished: bool
    health: RunHealth


ProgressFn = Callable[[str], None]
#: The simulated ROS 2 Jackal's namespace (a Clearpath robot's is j100_<serial>).
ROS2_NAMESPACE = "j100_0000"
#: A repeat whose planner stays lost this long (sim time; the robot is stopped) is over.
GIVE_UP_LOST_S = 15.0
#: 0.39 m (Dall'Osto et al.'s Jackal goal look-ahead) minus the planner's 0.15 m look-ahead.
BASELINE_EXTRA_LOOKAHEAD_M = 0.24


def teach(opts: DemoOptions, route_dir: Path, progress: ProgressFn) -> PhaseResult:
    """Run the teach phase into ``route_dir``; returns its recording (teach.mcap) and health."""
    plan = plan_from_name(opts.route)
    commands = teach_commands(opts, route_dir)
    check_graph(commands)
    robot = f"demo{os.getpid()}t"
    env = _environment(opts.run_dir, robot)
    recording = opts.run_dir / "teach.mcap"
    phase = Phase("teach", opts.run_dir, env)
    bus = Bus(robot, BusConfig(rendezvous=env["RETRACE_RENDEZVOUS"]))
    try:
        watcher = Watcher(bus)
        started = {label: phase.start(label, *argv) for label, argv in commands}
        drive = started["teach_drive"]
        budget_s = opts.timeout_factor * plan.length_m / opts.teach_speed_mps / max(opts.rate, 0.5) + 120
        if not _supervise(phase, "teach", lambda: drive.poll() is not None, budget_s, progress,
                          lambda: watcher.state and f"teach: {watcher.state.keyframe_count} keyframes",
                          may_exit=("teach_drive",)):
            raise DemoError(f"teach drive did not finish within {budget_s:.0f} s")
        if drive.returncode != 0:
            raise phase.exited_early("teach", "teach_drive")
        health = collect_health(bus)
        count = watcher.state.keyframe_count if watcher.state else 0
        progress(f"teach: done, {count} keyframes")
    finally:
        with interrupts.deferred():
            phase.stop(first=("planner",))
            bus.close()
    return PhaseResult(recording, True, health)


def repeat(opts: DemoOptions, route_dir: Path, progress: ProgressFn, name: str = "repeat",
           on_start: Callable[[dict[str, str]], None] | None = None) -> PhaseResult:
    """Run the repeat phase; returns its recording (<name>.mcap), whether the planner finished
    and the run's health. ``on_start(env)`` is called once its processes are started, with the
    environment that reaches its namespace (to watch or disturb the run from outside)."""
    plan = plan_from_name(opts.route)
    commands = repeat_commands(opts, route_dir, name)
    check_graph(commands)
    robot = f"demo{os.getpid()}r"
    env = _environment(opts.run_dir, robot)
    recording = opts.run_dir / f"{name}.mcap"
    phase = Phase(name, opts.run_dir, env)
    bus = Bus(robot, BusConfig(rendezvous=env["RETRACE_RENDEZVOUS"]))
    finished = False
    try:
        watcher = Watcher(bus)
        for label, argv in commands:
            phase.start(label, *argv)
        if on_start is not None:
            on_start(env)
        budget_s = opts.timeout_factor * plan.length_m / opts.speed_mps / max(opts.rate, 0.5) + 120

        def repeat_progress() -> str | None:
            if watcher.state is not None and watcher.state.state == "lost":
                return f"repeat: planner lost ({watcher.state.reason})"
            return watcher.reference and f"repeat: {100 * watcher.reference.progress:.0f} % of the route"

        lost_since_ns: list[int] = []

        def ended() -> bool:  # lost for GIVE_UP_LOST_S of sim time
            state = watcher.state.state if watcher.state is not None else ""
            if state != "lost":
                lost_since_ns.clear()
            elif not lost_since_ns:
                lost_since_ns.append(watcher.sim_now_ns())
            return state == "finished" or bool(
                lost_since_ns and watcher.sim_now_ns() - lost_since_ns[0] > GIVE_UP_LOST_S * 1e9)

        ended_in_time = _supervise(phase, "repeat", ended, budget_s, progress, repeat_progress)
        finished = watcher.state is not None and watcher.state.state == "finished"
        if not ended_in_time:
            progress(f"repeat: not finished within {budget_s:.0f} s")
        elif not finished:
            progress(f"repeat: planner lost for {GIVE_UP_LOST_S:.0f} s (the robot stands still): giving up")
        _wait_sim_time(watcher, 0.5, 5.0)  # the robot comes to rest in the recording
        health = collect_health(bus, opts.controller)
    finally:
        with interrupts.deferred():
            phase.stop(first=("planner", "controller-smc", "controller-baseline"))
            bus.close()
    return PhaseResult(recording, finished, health)


def _wait_sim_time(watcher: Watcher, sim_s: float, wall_timeout_s: float) -> None:
    """Let ``sim_s`` of sim time pass (at most ``wall_timeout_s`` of wall time)."""
    start = watcher.sim_now_ns()
    end = time.monotonic() + wall_timeout_s
    while watcher.sim_now_ns() - start < sim_s * 1e9 and time.monotonic() < end:
        time.sleep(0.02)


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
