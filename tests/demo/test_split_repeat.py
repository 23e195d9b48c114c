"""The robot/laptop split for real: two network namespaces joined by veth. Simulator, driver,
camera, control selector and a recorder run on the "robot"; planner and SMC on the "laptop",
over Zenoh TCP. The link is cut mid-repeat: the robot stops within 0.25 s. When it comes back
nothing moves the robot — no stale command, and no controller the selector lost is re-selected
by itself — until the operator says `retrace control use smc` (on the laptop); the repeat then
completes. Two CPU-bound processes compete for the machine throughout: a stale command cannot
reach the driver by construction (commands carry the robot's clock; selector and driver refuse
any older than 0.2 s), not by luck."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from retrace import messages
from retrace.bus import keys
from retrace.demo.pipeline import DemoOptions, teach
from retrace.recording.reader import RecordingReader
from tests.conftest import ROOT, stop_processes
from tests.support.load import cpu_hogs
from tests.support.netns import netns_available, two_hosts

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not netns_available(), reason="needs root and ip netns")]

ROBOT = "split"
LAUNCH = """
robot = "{robot}"

[hosts.robot]
listen = ["tcp/{robot_ip}:7447"]

[hosts.laptop]
connect = ["tcp/{robot_ip}:7447"]

[[process]]
name = "recorder"
host = "robot"
command = "record -o {recording} --sim-time"

[[process]]
name = "sim"
host = "robot"
command = "sim --rate 1 --pty-link {pty} --start-pose 2.0,1.5,0.0 --seed 7 --sim-time"

[[process]]
name = "driver"
host = "robot"
command = "jackal-driver --port {pty} --sim-time"

[[process]]
name = "camera"
host = "robot"
command = "camera --source sim --appearance-seed 7 --sim-time"

[[process]]
name = "selector"
host = "robot"
command = "control-selector --initial smc --sim-time"

[[process]]
name = "planner"
host = "laptop"
command = "repeat {route} --set global_localisation=false --sim-time"

[[process]]
name = "smc"
host = "laptop"
command = "controller --law smc --sim-time"
"""


class Echo:
    """`retrace echo` of a key inside a namespace, its JSON lines collected with arrival times."""

    def __init__(self, prefix: list[str], key: str, env: dict[str, str]) -> None:
        self.lines: list[tuple[float, dict]] = []
        self.proc = subprocess.Popen([*prefix, sys.executable, "-m", "retrace", "echo", key, "--json",
                                      "--robot", ROBOT], env=env, stdout=subprocess.PIPE, text=True, cwd=ROOT)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with contextlib.suppress(json.JSONDecodeError):
                self.lines.append((time.time(), json.loads(line)))

    def last(self, field: str):
        return self.lines[-1][1].get(field) if self.lines else None

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def _status(hosts, env: dict[str, str]) -> list[dict]:
    """`retrace status --json` from the laptop: every process of the split, with counters and info."""
    status = subprocess.run([*hosts.prefix("laptop"), sys.executable, "-m", "retrace", "status", "--robot", ROBOT,
                             "--json"], env=env, capture_output=True, text=True, timeout=60, cwd=ROOT)
    return json.loads(status.stdout or "[]")


def _wait(predicate, timeout_s: float, what: str) -> None:
    end = time.time() + timeout_s
    while not predicate():
        if time.time() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def test_split_repeat_cut_and_restore(tmp_path: Path) -> None:
    route = tmp_path / "route"
    teach(DemoOptions(route="short", rate=2.0, run_dir=tmp_path / "teach", seed=7), route, lambda line: None)
    recording = tmp_path / "robot.mcap"
    env = {**os.environ, "RETRACE_RENDEZVOUS": "tcp/127.0.0.1:7450", "PYTHONUNBUFFERED": "1",
           "RETRACE_LOG_LEVEL": "INFO"}
    with two_hosts() as hosts, cpu_hogs(2):
        launch = tmp_path / "split.toml"
        launch.write_text(LAUNCH.format(robot=ROBOT, robot_ip=hosts.robot_ip, recording=recording,
                                        pty=tmp_path / "jackal.pty", route=route))
        ups, echo, driver_info = [], None, {}
        try:
            for host in ("robot", "laptop"):
                log = (tmp_path / f"up-{host}.log").open("wb")
                # --insecure: a plain-TCP listener on the test's private veth link
                ups.append(subprocess.Popen([*hosts.prefix(host), sys.executable, "-m", "retrace", "up",
                                             str(launch), "--host", host, "--insecure"], env=env, cwd=ROOT,
                                            stdout=log, stderr=subprocess.STDOUT))
            # tools join the host's rendezvous, which the launcher holds once it is up
            def launchers_up() -> bool:
                return {r["name"] for r in _status(hosts, env) if r["kind"] == "launcher"} == {"robot", "laptop"}

            _wait(launchers_up, 60, "both launchers")
            echo = Echo(hosts.prefix("laptop"), "planner/reference", env)
            _wait(lambda: (echo.last("progress") or 0) > 0.3, 90, "the repeat to get under way")
            t_cut = time.time()
            hosts.cut()
            time.sleep(2.0)
            t_restore = time.time()
            hosts.restore()
            time.sleep(3.0)  # the link is back; the robot must stay put until told otherwise
            t_resume = time.time()
            def use_smc() -> bool:
                use = subprocess.run([*hosts.prefix("laptop"), sys.executable, "-m", "retrace", "control",
                                      "--robot", ROBOT, "use", "smc"], env=env, capture_output=True, text=True,
                                     timeout=60, cwd=ROOT)
                answers.append(use.stdout + use.stderr)
                return use.returncode == 0

            answers: list[str] = []

            try:
                _wait(use_smc, 30, "the selector to accept smc again")
            except AssertionError as exc:
                raise AssertionError(f"{exc}: {answers[-1:]}") from None
            _wait(lambda: echo.last("progress") is not None and echo.last("progress") > 0.99
                  and echo.last("stop"), 120, "the repeat to finish after the link came back")
            time.sleep(1.0)
            driver_info = next((r["info"] for r in _status(hosts, env) if r["kind"] == "jackal_driver"), {})
        finally:
            if echo is not None:
                echo.stop()
            stop_processes(ups, 20.0)
        leftovers = subprocess.run(["ip", "netns", "pids", hosts.robot_ns], capture_output=True, text=True).stdout
        assert leftovers.strip() == ""

    # what the robot saw, from its own recording (log time = arrival, wall clock)
    commands: list[tuple[float, messages.VelocityCommand]] = []
    truth: list[tuple[float, messages.GroundTruth]] = []
    for record in RecordingReader(recording).messages():
        if record.topic.endswith("/" + keys.CMD_VEL):
            commands.append((record.log_time_ns / 1e9, messages.decode(messages.VelocityCommand, record.data)))
        elif record.topic.endswith(keys.SIM_GROUND_TRUTH):
            truth.append((record.log_time_ns / 1e9, messages.decode(messages.GroundTruth, record.data)))
    assert any(c.source == "smc" and c.vx_mps > 0.1 for t, c in commands if t < t_cut), "it was driving"
    # the selector on the robot stops it on its own: explicit zero within 0.25 s of the cut
    zero = next((t for t, c in commands if t > t_cut and c.source == "control_selector"), None)
    assert zero is not None and zero - t_cut < 0.25, f"zero after {zero and zero - t_cut} s"
    # nothing but stops reaches the driver while the link is down, and the robot comes to rest
    assert all(c.vx_mps == 0 and c.omega_radps == 0 for t, c in commands if zero <= t < t_restore)
    resting = [abs(g.vx_mps) for t, g in truth if t_cut + 1.0 < t < t_restore]
    assert resting and max(resting) < 0.02
    # with the link back but no new selection, only stops reach the driver and the robot rests
    assert all(c.vx_mps == 0 and c.omega_radps == 0 for t, c in commands if t_restore <= t < t_resume)
    assert max(abs(g.vx_mps) for t, g in truth if t_restore < t < t_resume) < 0.02
    # a stale command cannot reach the wheels: the driver acted on none older than 0.2 s by the robot's
    # clock (the selector refuses them too, but a starved selector may put one on the wire late)
    assert driver_info and float(driver_info.get("oldest_accepted_command_ms", "inf")) <= 200.0, driver_info
    # and the repeat went on to the end of the route
    assert any(c.source == "smc" and c.vx_mps > 0.1 for t, c in commands if t > t_resume)
