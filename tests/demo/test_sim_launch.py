"""examples/sim.toml, the simulated robot to drive by hand: every command parses, and brought up
with `retrace up` the robot drives from cmd_vel, a controller can be selected, and the viewer serves."""

from __future__ import annotations

import asyncio
import importlib
import math
import os
import subprocess
import sys
import time

import pytest

from retrace import messages
from retrace.bus import Bus, keys
from retrace.bus.config import BusConfig
from retrace.cli.main import COMMANDS
from retrace.launch.launch_file import load_launch_file
from retrace.runtime.robot_clock import RobotClock
from tests.conftest import ROOT, free_port, wait_for
from tests.viewing.test_view_websocket import watch

SIM_TOML = ROOT / "examples" / "sim.toml"


def test_every_process_of_sim_toml_parses():
    launch = load_launch_file(SIM_TOML)
    names = {p.name for p in launch.processes}
    assert {"simulator", "driver", "camera", "smc", "baseline", "selector", "view"} <= names
    for spec in launch.processes:
        module = importlib.import_module(COMMANDS[spec.command[0]][0])
        args = module.build_parser().parse_args(list(spec.command[1:]))
        if spec.name != "simulator":  # every process but the clock's source runs on sim time
            assert args.sim_time, spec.name


@pytest.mark.slow
def test_sim_toml_brings_up_a_robot_to_drive(processes, tmp_path):
    port = free_port()
    text = SIM_TOML.read_text().replace("/tmp/retrace-sim-jackal.pty", str(tmp_path / "jackal.pty"))
    launch_file = tmp_path / "sim.toml"
    launch_file.write_text(text.replace("--port 8765", f"--port {port}"))
    processes.start("up", str(launch_file))
    bus = Bus("jackal", BusConfig())
    try:
        odometry: list[messages.WheelOdometry] = []
        bus.subscribe(keys.ODOM, messages.WheelOdometry, odometry.append)
        assert wait_for(lambda: len(odometry) > 10, 90), "no odometry from the simulated robot"
        start = odometry[-1]
        pub = bus.publisher(keys.CMD_VEL, messages.VelocityCommand, command=True)
        robot_clock = RobotClock(bus)  # as teleop does: commands carry the robot's (sim) clock
        assert wait_for(lambda: robot_clock.now_ns() < 10**15, 10)  # odometry heard: not the wall clock
        for i in range(60):  # 3 s of teleop at 0.3 m/s
            pub.put(messages.VelocityCommand(i + 1, robot_clock.now_ns(), "base_link", 0.3, 0.0, "teleop"))
            time.sleep(0.05)
        moved = math.hypot(odometry[-1].x_m - start.x_m, odometry[-1].y_m - start.y_m)
        assert moved > 0.3, f"the robot moved {moved:.2f} m"
        use = subprocess.run([sys.executable, "-m", "retrace", "control", "use", "smc", "--wait", "60"],
                             env={**os.environ, "RETRACE_ROBOT": "jackal"}, cwd=ROOT, capture_output=True,
                             text=True, timeout=90)
        assert use.returncode == 0 and "ok: active: smc" in use.stdout, use.stdout + use.stderr
        wanted = {"/camera/image", "/tf", "/log"}
        received = asyncio.run(watch(port, lambda got: wanted <= set(got), 30))[2]
        assert wanted <= set(received), sorted(received)
    finally:
        bus.close()
