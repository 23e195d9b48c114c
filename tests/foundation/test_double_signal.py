"""Two SIGTERMs (coreutils ``timeout``) or two Ctrl-Cs in a row: ``demo``, ``up`` and ``replay``
exit promptly and leave no child process behind, whichever moment the second signal lands in.

Soon after the command has started its children, one child is hung (SIGSTOP: it cannot act on
SIGTERM) and the first signal sent; the second follows once another child has gone, so it surely
lands while the first is still stopping the children. There it used to cut the stopping short (``demo`` then
never exited, and its recorder, simulator, driver and camera ran on); now it makes the stopping
hurry: what is left is killed at once instead of after its grace time (10 s in ``demo``, 5 s in
``up``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from retrace.recording.writer import RecordingWriter
from tests.conftest import ROOT, free_port, wait_for
from tests.recording.test_files import T0, odom

pytestmark = pytest.mark.slow

#: The most a command may take to exit after the second signal.
EXIT_WITHIN_S = 15.0
#: ... and with a hung child, well under the grace time the child would get without it.
HURRIED_S = 4.0
SECOND_SIGNAL_AFTER_S = 0.02  # replay: no children to watch

LAUNCH = """
robot = "{robot}"

[[process]]
name = "pong-a"
command = "pong"

[[process]]
name = "pong-b"
command = "pong"

[[process]]
name = "recorder"
command = "record -o {recording}"
restart = "never"
"""


def write_recording(path: Path) -> Path:
    """4 s of odometry at 50 Hz."""
    writer = RecordingWriter(path, fsync=False)
    for i in range(200):
        writer.add("retrace/r1/odom", odom(i + 1, T0 + i * 20_000_000), T0 + i * 20_000_000)
    writer.close()
    return path


def children_of(pid: int) -> list[int]:
    """Pids whose parent is ``pid`` (from /proc/<pid>/stat)."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            found.append(int(entry))
    return found


def running(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie is not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def interrupt_twice(argv: list[str], env: dict[str, str], signum: int, children: int, log: Path,
                    startup_s: float = 60.0) -> tuple[int, float, list[int]]:
    """Start ``retrace ARGV``; once it has ``children`` children, send ``signum`` twice. Returns
    (exit status, seconds from the second signal to the exit, children still running then)."""
    with log.open("wb") as out:
        proc = subprocess.Popen([sys.executable, "-m", "retrace", *argv], env=env, cwd=ROOT,
                                stdout=out, stderr=subprocess.STDOUT)
    kids: list[int] = []
    try:
        assert wait_for(lambda: len(children_of(proc.pid)) >= children, startup_s, 0.01), log.read_text()
        kids = children_of(proc.pid)
        os.kill(kids[0], signal.SIGSTOP)
        proc.send_signal(signum)
        # the second signal once the stopping is under way: another child is gone, the hung one
        # is waited for (two signals close together may reach the process as one)
        assert wait_for(lambda: not all(running(k) for k in kids[1:]), 30, 0.005), log.read_text()
        proc.send_signal(signum)
        sent = time.monotonic()
        try:
            code = proc.wait(EXIT_WITHIN_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"retrace {argv[0]} still running {EXIT_WITHIN_S:.0f} s after the second signal; "
                        f"children running: {[k for k in kids if running(k)]}")
        return code, time.monotonic() - sent, [k for k in kids if running(k)]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for kid in kids:
            if running(kid):
                os.kill(kid, signal.SIGKILL)


SIGNALS = [pytest.param(signal.SIGTERM, id="SIGTERM"), pytest.param(signal.SIGINT, id="SIGINT")]


@pytest.mark.parametrize("signum", SIGNALS)
def test_demo_stops_every_child(signum: int, bus_env, tmp_path: Path) -> None:
    env = {**os.environ, **bus_env}
    code, exit_s, left = interrupt_twice(["demo", "--route", "short", "--run-dir", str(tmp_path / "run")], env,
                                         signum, 3, tmp_path / "demo.log")
    assert code != 0 and left == [], (code, left)
    assert exit_s < HURRIED_S


@pytest.mark.parametrize("signum", SIGNALS)
def test_up_stops_every_child(signum: int, bus_env, tmp_path: Path) -> None:
    launch = tmp_path / "launch.toml"
    launch.write_text(LAUNCH.format(robot=bus_env["RETRACE_ROBOT"], recording=tmp_path / "up.mcap"))
    env = {**os.environ, **bus_env, "RETRACE_RENDEZVOUS": f"tcp/127.0.0.1:{free_port()}"}
    _code, exit_s, left = interrupt_twice(["up", str(launch)], env, signum, 3, tmp_path / "up.log")
    assert left == [], left
    assert exit_s < HURRIED_S


@pytest.mark.parametrize("signum", SIGNALS)
def test_replay_exits(signum: int, bus_env, tmp_path: Path) -> None:
    recording = write_recording(tmp_path / "run.mcap")
    env = {**os.environ, **bus_env}
    log = tmp_path / "replay.log"
    with log.open("wb") as out:
        proc = subprocess.Popen([sys.executable, "-m", "retrace", "replay", str(recording), "--loop",
                                 "--wait-timeout", "0"], env=env, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
    try:
        # once it is up (its signal handlers installed) and playing
        assert wait_for(lambda: b"up as replay/" in log.read_bytes(), 30), log.read_text()
        time.sleep(0.3)
        proc.send_signal(signum)
        time.sleep(SECOND_SIGNAL_AFTER_S)
        proc.send_signal(signum)
        proc.wait(EXIT_WITHIN_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
            pytest.fail(f"replay still running {EXIT_WITHIN_S:.0f} s after the second signal")
