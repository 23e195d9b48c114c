"""examples/jackal-ros2.toml: a launch file `retrace up` takes, whose every command line its
command's own parser accepts (a typo in an option would otherwise show on the robot)."""

from __future__ import annotations

import importlib

from retrace.cli.main import COMMANDS
from retrace.launch.launch_file import load_launch_file
from tests.conftest import ROOT


def test_ros2_example_launch_file_parses() -> None:
    launch = load_launch_file(ROOT / "examples" / "jackal-ros2.toml")
    specs = launch.for_host("robot")
    assert {s.command[0] for s in specs} >= {"ros2-bridge", "control-selector", "controller", "repeat"}
    for spec in specs:
        module = importlib.import_module(COMMANDS[spec.command[0]][0])
        args = module.build_parser().parse_args(list(spec.command[1:]))
        if spec.command[0] == "ros2-bridge":
            assert args.namespace == "j100_0000" and args.ros2_connect == ["tcp/127.0.0.1:7447"]
            assert args.profile == "rmw_zenoh" and args.compressed and not args.unstamped
    assert "tcp/0.0.0.0:7447" not in launch.hosts["robot"].listen  # rmw_zenohd's port on a ROS 2 Jackal
