"""`retrace up`: a two-host launch file starts only this host's processes, restarts the dead,
and stops everything on SIGINT."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from retrace.cli import status as status_cli
from retrace.launch.launch_file import LaunchFileError, load_launch_file
from tests.conftest import ROOT, wait_for

LAUNCH = """
robot = "{robot}"

[hosts.robot]
[hosts.laptop]

[[process]]
name = "driver-stand-in"
host = "robot"
command = "pong"

[[process]]
name = "camera-stand-in"
host = "robot"
command = ["pong"]
restart = "always"

[[process]]
name = "planner-stand-in"
host = "laptop"
command = "pong"
"""


def _names(bus) -> set[str]:
    return {r["name"] for r in status_cli.collect(bus) if r["kind"] == "pong"}


def _pids_alive(pids: list[int]) -> list[int]:
    alive = []
    for pid in pids:
        try:
            os.kill(pid, 0)
            alive.append(pid)
        except ProcessLookupError:
            pass
    return alive


def test_up_starts_only_its_host_restarts_and_stops(tmp_path: Path, bus_env, bus) -> None:
    launch = tmp_path / "split.toml"
    launch.write_text(LAUNCH.format(robot=bus_env["RETRACE_ROBOT"]))
    env = {**os.environ, **bus_env}
    up = subprocess.Popen([sys.executable, "-m", "retrace", "up", str(launch), "--host", "robot"],
                          env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert wait_for(lambda: _names(bus) == {"driver-stand-in", "camera-stand-in"}, 30), _names(bus)
        assert wait_for(lambda: "robot" in {r["name"] for r in status_cli.collect(bus) if r["kind"] == "launcher"}, 10)
        rows = {r["name"]: r for r in status_cli.collect(bus)}
        victim = rows["camera-stand-in"]["pid"]
        os.kill(victim, signal.SIGKILL)
        assert wait_for(lambda: any(r["name"] == "camera-stand-in" and r["pid"] not in (None, victim)
                                    for r in status_cli.collect(bus)), 20)
        pids = [r["pid"] for r in status_cli.collect(bus) if r["kind"] == "pong"]
        up.send_signal(signal.SIGINT)
        up.wait(20)
        assert wait_for(lambda: not _pids_alive(pids), 10)
        assert wait_for(lambda: not _names(bus), 10)
    finally:
        if up.poll() is None:
            up.kill()
            up.wait()
    out = up.stdout.read().decode() if up.stdout else ""
    assert "restarting" in out, out
    assert "planner-stand-in" not in out


def test_dry_run_lists_host_processes(tmp_path: Path, bus_env) -> None:
    launch = tmp_path / "split.toml"
    launch.write_text(LAUNCH.format(robot=bus_env["RETRACE_ROBOT"]))
    out = subprocess.run([sys.executable, "-m", "retrace", "up", str(launch), "--host", "laptop", "--dry-run"],
                         capture_output=True, text=True, cwd=ROOT, timeout=30).stdout
    assert "planner-stand-in" in out and "driver-stand-in" not in out


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("[[process]]\nname='a'\ncommand='pong'\nhost='nowhere'\n", "not declared"),
        ("[[process]]\nname='a'\n", "needs a name and a command"),
        ("[[process]]\nname='a'\ncommand='pong'\n[[process]]\nname='a'\ncommand='pong'\n", "duplicate"),
        ("[[process]]\nname='a'\ncommand='pong'\nrestart='sometimes'\n", "restart"),
        ("robot = 'Bad Name'\n", "namespace"),
        ("this is = = not toml", "not valid TOML"),
    ],
)
def test_bad_launch_files_are_refused_clearly(tmp_path: Path, text: str, reason: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(LaunchFileError, match=reason):
        load_launch_file(path)


def test_unknown_host_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "l.toml"
    path.write_text(LAUNCH.format(robot="r"))
    with pytest.raises(LaunchFileError, match="no host 'kitchen'"):
        load_launch_file(path).for_host("kitchen")
