"""Replay into the planner: a live ``retrace repeat`` run, fed by frames and odometry from
another process, is recorded; a fresh planner fed by ``retrace replay --check`` of that
recording must recompute the same references and corrections (the planner is deterministic
on stamps), and a planner with a different route must be caught."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest

from retrace import messages
from retrace.core.planner_config import PlannerConfig
from retrace.recording.reader import RecordingReader
from retrace.route.format import RouteWriter
from tests.conftest import wait_for
from tests.recording.recording_helpers import process_state
from tests.recording.repeat_feed import load_frames
from tests.support.load import cpu_hogs

pytestmark = pytest.mark.slow
FEED = os.path.join(os.path.dirname(__file__), "repeat_feed.py")


def teach_route(path, spacing_m=0.1, skip=0):
    """A taught route of the corridor's first traversal, a keyframe every ``spacing_m``."""
    with RouteWriter(path, PlannerConfig(), name="corridor") as writer:
        for i, grey in enumerate(load_frames("ref")[skip:]):
            writer.append(1_000_000_000 + i * 285_714_286, (i * spacing_m, 0.0, 0.0), grey)
    return path


def live_planner(processes, bus, tmp_path):
    """A taught route, a live planner on it and a recorder of its inputs and outputs, both up."""
    route = teach_route(tmp_path / "route")
    out = tmp_path / "repeat.mcap"
    recorder = processes.start("record", "odom", "camera/image", "planner/**", "-o", str(out))
    planner = processes.start("repeat", str(route), "--name", "live")
    assert wait_for(lambda: process_state(bus, "record") == "recording", 20), processes.log_of(recorder)
    assert wait_for(lambda: process_state(bus, "planner") not in (None, "starting"), 30), processes.log_of(planner)
    return route, out, recorder, planner


def check_counts(log: str) -> dict[str, int]:
    """Totals of the ``check KEY: N compared, N differ, …`` lines of ``replay --check``."""
    totals = dict.fromkeys(("compared", "differ", "missing", "extra", "undecodable", "lost", "unrecorded"), 0)
    for line in log.splitlines():
        if line.startswith("check planner/"):
            for value, name in re.findall(r"(\d+) (compared|differ|missing|extra|undecodable|lost)", line):
                totals[name] += int(value)
            totals["unrecorded"] += sum(int(v) for v in re.findall(r"(\d+) the recording lost", line))
    return totals


def test_replay_into_planner_recomputes_the_recorded_outputs(processes, bus, bus_env, tmp_path):
    """A live repeat, fed while two CPU hogs compete for the machine; `retrace replay --check`
    starts the planner the recording names and recomputes every output exactly."""
    _route, out, recorder, planner = live_planner(processes, bus, tmp_path)
    with cpu_hogs(2):  # every 4th frame is late (stamped 0.3 s before it is sent): taken late, recorded so
        subprocess.run([sys.executable, FEED, "--seconds", "3", "--late-every", "4"], env={**os.environ, **bus_env},
                       check=True, timeout=60)
    planner.send_signal(signal.SIGTERM)
    assert planner.wait(20) == 0, processes.log_of(planner)
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(20) == 0, processes.log_of(recorder)
    recorded = list(RecordingReader(out).messages())
    refs = [m for m in recorded if m.topic.endswith("planner/reference")]
    corrections = [m for m in recorded if m.topic.endswith("planner/correction")]
    odometry = [m for m in recorded if m.topic.endswith("/odom")]
    # a loaded machine slows the feed down, and the live planner's references go out DROP on the
    # wall clock (a command stream): most, not all, reach the recorder
    assert len(odometry) >= 20 and len(refs) >= 0.5 * len(odometry) and corrections, processes.log_of(planner)
    assert any(m.topic.endswith("planner/setup") for m in recorded)
    late = [c for c in (messages.decode(messages.Correction, m.data) for m in corrections) if c.late_after_odom_ns]
    assert late, "the late frames were not taken late"

    replay = processes.start("replay", str(out), "--check")
    rc = replay.wait(120)
    log = processes.log_of(replay)
    assert "checking a planner started on" in log, log
    counts = check_counts(log)
    # outputs the live planner published but the recorder never got (DROP on the wall clock) come back
    # as "extra": no more of them than gaps in the recorded sequence numbers
    assert counts["differ"] == 0 and counts["undecodable"] == 0 and counts["extra"] <= counts["unrecorded"], log
    # the live planner's references go out DROP on the wall clock: a few may not have reached the
    # recorder; the replayed planner (sim time) loses nothing, so every recorded one is compared
    assert counts["missing"] == 0, log
    assert counts["compared"] == len(refs) + len(corrections), log
    assert "check: identical" in log and rc == 0, log
    assert f"took {len(late)} frames late" in log, log

    # The regression tool catches a changed planner: a route shifted by one keyframe.
    shifted = teach_route(tmp_path / "shifted", skip=1)
    other = processes.start("repeat", str(shifted), "--name", "changed")
    assert wait_for(lambda: process_state(bus, "planner") not in (None, "starting"), 30), processes.log_of(other)
    replay = processes.start("replay", str(out), "--check", "--planner", "running", "--check-timeout", "1")
    assert replay.wait(120) == 1, processes.log_of(replay)
    log = processes.log_of(replay)
    assert "differ" in log and "first difference: planner/" in log and "NOT the recorded route" in log, log
    other.send_signal(signal.SIGTERM)


def test_a_recording_whose_route_moved_or_changed_is_refused_with_a_reason(processes, bus, tmp_path):
    route, out, recorder, planner = live_planner(processes, bus, tmp_path)
    time.sleep(2.5)  # a planner/setup message is recorded
    for proc, sig in ((planner, signal.SIGTERM), (recorder, signal.SIGINT)):
        proc.send_signal(sig)
        assert proc.wait(20) == 0
    moved = tmp_path / "moved"
    route.rename(moved)
    replay = processes.start("replay", str(out), "--check")
    assert replay.wait(60) == 2
    log = processes.log_of(replay)
    assert "give the folder with --route DIR" in log and "Traceback" not in log, log
    teach_route(route, skip=2)  # another route where the recorded one was
    replay = processes.start("replay", str(out), "--check")
    assert replay.wait(60) == 2 and "is not the route the recording was made with" in processes.log_of(replay)
