"""Same inputs, same answers: a repeat in lockstep simulation gives the same references, bit for
bit, as fast as the pipeline goes, at 4× real time with two CPU hogs competing for the machine,
and with a hostile peer flooding a key at 10 kHz and sending a clock stamped 2^62. Its recording
then replays into the planner with no difference."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from retrace import messages
from retrace.demo.evaluation import evaluate_demo
from retrace.demo.pipeline import DemoOptions, PhaseResult, repeat, teach
from retrace.recording.reader import RecordingReader
from retrace.route.format import load_route
from tests.conftest import ROOT, free_port
from tests.support.load import cpu_hogs

pytestmark = pytest.mark.slow
FLOOD = ROOT / "tests" / "support" / "flood.py"


def references(result: PhaseResult) -> dict[int, tuple]:
    out = {}
    for m in RecordingReader(result.recording).messages():
        if m.topic.endswith("planner/reference"):
            ref = messages.decode(messages.Reference, m.data)
            out[ref.stamp_ns] = tuple(v for k, v in ref.to_dict().items() if k != "seq")
    return out


@pytest.mark.timeout(900)  # a teach and three repeats of the short route: about 2.5 minutes on 2 idle cores
def test_a_repeat_does_not_depend_on_the_rate_the_load_or_a_flood(tmp_path: Path) -> None:
    route = tmp_path / "route"
    teach(DemoOptions(route="short", seed=3, run_dir=tmp_path / "teach"), route, lambda _: None)
    stamps = [k.stamp_ns for k in load_route(route).keyframes]
    floods: list[subprocess.Popen[bytes]] = []

    def flood(env: dict[str, str]) -> None:
        floods.append(subprocess.Popen([sys.executable, str(FLOOD), "--seconds", "15", "--absurd-clock"],
                                       env=env, cwd=ROOT, stdout=subprocess.PIPE))

    runs: dict[str, PhaseResult] = {}
    runs["free"] = repeat(DemoOptions(route="short", seed=3, rate=0.0, run_dir=tmp_path / "free"), route,
                          lambda _: None)
    with cpu_hogs(2):
        runs["loaded"] = repeat(DemoOptions(route="short", seed=3, rate=4.0, run_dir=tmp_path / "loaded"), route,
                                lambda _: None)
    try:
        runs["flooded"] = repeat(DemoOptions(route="short", seed=3, rate=0.0, run_dir=tmp_path / "flooded"), route,
                                 lambda _: None, on_start=flood)
    finally:
        for proc in floods:
            proc.kill()
            proc.wait()

    refs = {name: references(run) for name, run in runs.items()}
    cross_track = {}
    for name, run in runs.items():
        assert run.finished, name
        result = evaluate_demo(tmp_path / "teach" / "teach.mcap", run.recording, tmp_path / f"{name}.png",
                               name, 3, stamps)
        assert result.report.succeeded, name
        cross_track[name] = result.report.scalars()["cross_track_mean_m"]
    print(f"cross-track mean (i): {cross_track}; real-time factors: "
          f"{ {n: r.health.real_time_factor for n, r in runs.items()} }")
    for name in ("loaded", "flooded"):
        common = sorted(set(refs["free"]) & set(refs[name]))
        assert len(common) > 0.95 * len(refs["free"]), name
        assert [s for s in common if refs["free"][s] != refs[name][s]] == [], name  # bit for bit
        assert cross_track[name] == pytest.approx(cross_track["free"], abs=1e-6), name
    for name, run in runs.items():
        health = run.health
        assert health.lockstep and health.lockstep_timeouts == 0, (name, health)
        assert health.watchdog_trips == 0 and health.stale_commands_refused == 0, (name, health)  # flood: fresh stamps
        assert health.frames_skipped == 0 and health.frames_dropped == 0 and health.frames_late == 0, (name, health)
        assert health.frames_taken >= health.frames_published - 2, (name, health)
    flooded = runs["flooded"].health
    flood = sum(1 for m in RecordingReader(runs["flooded"].recording).messages() if m.topic.endswith("cmd_vel/flood"))
    print(f"flood: {flood} messages recorded on cmd_vel/flood; clock jumps held {flooded.clock_jumps_held}, "
          f"inputs dropped {flooded.inputs_dropped}")
    assert flood > 10_000  # the flood was there (the recorder took it) and changed nothing above
    assert flooded.clock_jumps_held >= flooded.processes  # the processes on sim time ignored the absurd clocks

    # the loaded run's recording replays into the planner with no difference
    check = subprocess.run([sys.executable, "-m", "retrace", "replay", str(runs["loaded"].recording), "--check"],
                           capture_output=True, text=True, timeout=300, cwd=ROOT,
                           env={**os.environ, "RETRACE_ROBOT": f"chk{os.getpid()}",
                                "RETRACE_RENDEZVOUS": f"tcp/127.0.0.1:{free_port()}"})
    assert check.returncode == 0 and "check: identical" in check.stderr, check.stderr[-3000:]
    assert " 0 differ" in check.stderr and "missing (0 lost" in check.stderr
