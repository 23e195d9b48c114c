"""The robot/laptop split over a real network link: two network namespaces joined by veth,
one `retrace up` in each, a ping across; the link cut and restored."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT, stop_processes
from tests.support.netns import netns_available, two_hosts

pytestmark = pytest.mark.skipif(not netns_available(), reason="needs root and ip netns")

LAUNCH = """
robot = "split"

[hosts.robot]
listen = ["tcp/{robot_ip}:7447"]

[hosts.laptop]
connect = ["tcp/{robot_ip}:7447"]

[[process]]
name = "robot-pong"
host = "robot"
command = "pong"
"""


def _ping(hosts, env, count: int = 20, timeout_s: float = 30) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*hosts.prefix("laptop"), sys.executable, "-m", "retrace", "ping", "--robot", "split",
                           "-n", str(count), "--interval", "0.01"],
                          env=env, capture_output=True, text=True, timeout=timeout_s, cwd=ROOT)


def test_split_over_veth(tmp_path: Path) -> None:
    env = {**os.environ, "RETRACE_RENDEZVOUS": "tcp/127.0.0.1:7450", "PYTHONUNBUFFERED": "1"}
    with two_hosts() as hosts:
        launch = tmp_path / "split.toml"
        launch.write_text(LAUNCH.format(robot_ip=hosts.robot_ip))
        ups = []
        for host in ("robot", "laptop"):
            log = (tmp_path / f"{host}.log").open("wb")
            # --insecure: a plain-TCP listener on the test's private veth link
            ups.append(subprocess.Popen([*hosts.prefix(host), sys.executable, "-m", "retrace", "up", str(launch),
                                         "--host", host, "--insecure"], env=env, cwd=ROOT, stdout=log,
                                        stderr=subprocess.STDOUT))
        try:
            first = _ping(hosts, env)
            assert first.returncode == 0, first.stdout + first.stderr + (tmp_path / "robot.log").read_text()
            assert "20/20 pongs" in first.stdout
            hosts.cut()
            cut = _ping(hosts, env, count=5, timeout_s=60)
            assert cut.returncode != 0  # nothing crosses a cut link
            hosts.restore()
            again = _ping(hosts, env)
            assert again.returncode == 0, again.stdout + again.stderr
        finally:
            stop_processes(ups)
