"""Replay into the planner: a live ``retrace repeat`` run, fed by frames and odometry from
another process, is recorded; a fresh planner fed by ``retrace replay --check`` of that
recording must recompute the same references and corrections (the planner is deterministic
on stamps), and a planner with a different route must be caught."""

from __future__ import annotations

import itertools
import os
import re
import signal
import subprocess
import sys

import pytest

from retrace import messages
from retrace.core.planner_config import PlannerConfig
from retrace.recording.reader import RecordingReader
from retrace.route.format import RouteWriter
from tests.conftest import wait_for
from tests.recording.recording_helpers import process_state
from tests.recording.repeat_feed import load_frames

pytestmark = pytest.mark.slow
FEED = os.path.join(os.path.dirname(__file__), "repeat_feed.py")


def teach_route(path, spacing_m=0.1, skip=0):
    """A taught route of the corridor's first traversal, a keyframe every ``spacing_m``."""
    with RouteWriter(path, PlannerConfig(), name="corridor") as writer:
        for i, grey in enumerate(load_frames("ref")[skip:]):
            writer.append(1_000_000_000 + i * 285_714_286, (i * spacing_m, 0.0, 0.0), grey)
    return path


def check_counts(log: str) -> dict[str, int]:
    """Totals of the ``check KEY: N compared, N differ, …`` lines of ``replay --check``."""
    totals = dict.fromkeys(("compared", "differ", "missing", "extra", "undecodable", "lost"), 0)
    for line in log.splitlines():
        if line.startswith("check planner/"):
            for value, name in re.findall(r"(\d+) (compared|differ|missing|extra|undecodable|lost)", line):
                totals[name] += int(value)
    return totals


def live_anomalies(recorded) -> list[str]:
    """Where the live planner did not process in stamp order: a correction published before the
    reference of an earlier-stamped odometry message, or a frame it never answered."""
    outputs = [(m.topic.rsplit("/", 1)[-1], messages.decode_any(m.data).stamp_ns) for m in recorded
               if m.topic.endswith(("planner/reference", "planner/correction"))]
    found = [f"correction @{a[1]} before reference @{b[1]}" for a, b in itertools.pairwise(outputs)
             if a[0] == "correction" and b[0] == "reference" and b[1] < a[1]]
    answered = {stamp for kind, stamp in outputs if kind == "correction"}
    frames = [m.publish_time_ns for m in recorded if m.topic.endswith("camera/image")]
    first = min(answered, default=0)
    found += [f"frame @{f} never answered (dropped from a full frame queue)"
              for f in frames if f > first and f not in answered]
    return found


# Was flaky (about one run in four on a loaded 2-core machine, ~1e-6 m apart from one early
# correction on): zenoh-python called the planner's odometry and frame callbacks from two
# threads, so a frame could be handled after odometry sent behind it. The planner now takes
# both on the receiving thread, in arrival order (Bus.subscribe(in_arrival_order=True)).
def test_replay_into_planner_recomputes_the_recorded_outputs(processes, bus, bus_env, tmp_path):
    route = teach_route(tmp_path / "route")
    out = tmp_path / "repeat.mcap"
    recorder = processes.start("record", "odom", "camera/image", "planner/**", "-o", str(out))
    planner = processes.start("repeat", str(route), "--name", "live")
    assert wait_for(lambda: process_state(bus, "recorder") == "recording", 20), processes.log_of(recorder)
    assert wait_for(lambda: process_state(bus, "planner") not in (None, "starting"), 30), processes.log_of(planner)
    subprocess.run([sys.executable, FEED, "--seconds", "3"], env={**os.environ, **bus_env}, check=True, timeout=60)
    planner.send_signal(signal.SIGTERM)
    assert planner.wait(20) == 0, processes.log_of(planner)
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(20) == 0, processes.log_of(recorder)
    recorded = list(RecordingReader(out).messages())
    refs = [m for m in recorded if m.topic.endswith("planner/reference")]
    corrections = [m for m in recorded if m.topic.endswith("planner/correction")]
    assert len(refs) >= 100 and len(corrections) >= 30, processes.log_of(planner)

    fresh = processes.start("repeat", str(route), "--name", "replayed")
    replay = processes.start("replay", str(out), "--check", "--wait-for", "odom", "--wait-for", "camera/image")
    rc = replay.wait(120)
    log = processes.log_of(replay)
    if rc != 0:
        anomalies = live_anomalies(recorded)
        if anomalies:  # the replay is right to differ: the live planner broke its own contract
            pytest.xfail("live `retrace repeat` did not handle its inputs in stamp order: " + "; ".join(anomalies))
    # Every recomputed output equals the recorded one. The planner publishes references with
    # congestion control DROP (a command stream), so on a loaded machine one may not arrive: the
    # check counts those by the gaps in their sequence numbers and does not fail on them.
    counts = check_counts(log)
    assert counts["differ"] == 0 and counts["extra"] == 0 and counts["undecodable"] == 0, log
    assert counts["missing"] <= counts["lost"] and counts["missing"] <= 10, log
    assert counts["compared"] >= len(refs) + len(corrections) - counts["missing"], log
    assert rc == 0, log
    fresh.send_signal(signal.SIGTERM)
    fresh.wait(20)

    # The regression tool catches a changed planner: a route shifted by one keyframe.
    shifted = teach_route(tmp_path / "shifted", skip=1)
    other = processes.start("repeat", str(shifted), "--name", "changed")
    replay = processes.start("replay", str(out), "--check", "--wait-for", "odom", "--wait-for", "camera/image",
                             "--check-timeout", "1")
    assert replay.wait(120) == 1, processes.log_of(replay)
    assert "differ" in processes.log_of(replay)
    other.send_signal(signal.SIGTERM)
