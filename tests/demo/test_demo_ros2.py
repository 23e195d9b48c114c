"""End to end through the ROS 2 bridge: `retrace demo --link ros2` teaches and repeats the short route
with the simulator as a ROS 2 Jazzy Jackal (rmw_zenoh on its own Zenoh router) and `retrace
ros2-bridge` in place of the rosserial driver, within the bounds the rosserial path is held to."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT

pytestmark = pytest.mark.slow


def test_demo_short_route_through_the_ros2_bridge(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "-m", "retrace", "demo", "--route", "short", "--seed", "3", "--rate", "2", "--link", "ros2",
         "--run-dir", str(run_dir), "--json", str(tmp_path / "demo.json")],
        capture_output=True, text=True, timeout=600, cwd=ROOT, env={**os.environ, "RETRACE_LOG_LEVEL": "WARNING"},
    )
    assert result.returncode == 0, result.stdout + result.stderr[-3000:]
    body = json.loads((tmp_path / "demo.json").read_text())
    run = body["run"]
    assert body["options"]["link"] == "ros2"
    assert body["summary"]["successes"] == 1 and body["summary"]["stability"] == "stable"
    # the rosserial path's bounds (tests/demo/test_demo_e2e.py)
    assert run["cross_track_mean_m"] < 0.08
    assert run["cross_track_max_m"] < 0.2
    assert run["keyframe_distance_mean_m"] < 0.1
    assert run["ref_distance_mean_m"] < 0.2
    assert run["final_position_m"] < 0.15
    # the bridge, not the driver, carried the commands: its log exists, the driver's does not
    logs = {p.name for p in (run_dir / "logs").iterdir()}
    assert {"teach-bridge.log", "repeat-bridge.log"} <= logs and not any("driver" in name for name in logs)
