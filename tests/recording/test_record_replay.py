"""End to end: a live multi-process run (traffic source, pong, recorder) recorded to MCAP,
then replayed into another namespace and compared message by message: content, order, timing."""

from __future__ import annotations

import signal
import statistics
from pathlib import Path

import pytest

from retrace import messages
from retrace.bus.session import Bus
from retrace.recording.reader import RecordingReader
from tests.conftest import wait_for
from tests.recording.recording_helpers import Collector, process_state, run_traffic

pytestmark = pytest.mark.slow


def record_run(processes, bus: Bus, bus_env: dict[str, str], tmp_path: Path, seconds: float) -> tuple[Path, list]:
    """Recorder + pong + traffic source; returns the recording and what was published."""
    out = tmp_path / "run.mcap"
    recorder = processes.start("record", "-o", str(out))
    pong = processes.start("pong")
    assert wait_for(lambda: process_state(bus, "record") == "recording", 20), processes.log_of(recorder)
    assert wait_for(lambda: process_state(bus, "pong") == "serving", 20), processes.log_of(pong)
    published = run_traffic(bus_env, tmp_path / "traffic.jsonl", "--seconds", str(seconds), "--ping-hz", "10")
    pongs = len(published) and wait_for(lambda: False, 0.3)  # let the last pongs reach the recorder
    del pongs
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(20) == 0, processes.log_of(recorder)
    return out, published


def test_record_then_replay_matches_message_by_message(processes, bus, bus_env, tmp_path):
    out, published = record_run(processes, bus, bus_env, tmp_path, seconds=3.0)
    log = processes.log_of(processes.procs[0][0])
    assert "dropped 0" in log
    reader = RecordingReader(out)
    everything = list(reader.messages())
    recorded = [m for m in everything if "/@log/" not in m.topic]  # the data streams (log lines: @log/**)
    assert reader.problems == [] and reader.complete
    # Everything the traffic source published is in the file, with its seq and stamp.
    on_file = {(m.topic, m.sequence, m.publish_time_ns) for m in recorded}
    missing = [p for p in published if (p["key"], p["seq"], p["stamp_ns"]) not in on_file]
    assert missing == []
    # ... and the pong process's answers too (a second publisher process).
    pongs = [m for m in recorded if m.topic.endswith("diagnostics/pong")]
    pings = [p for p in published if p["key"].endswith("diagnostics/ping")]
    assert len(pongs) >= len(pings) - 1 and len(pings) >= 20
    # log time = receive time, non-decreasing in file order; publish time = the stamp.
    log_times = [m.log_time_ns for m in recorded]
    assert log_times == sorted(log_times)
    assert all(messages.decode_any(m.data).stamp_ns == m.publish_time_ns for m in recorded)

    # Replay into another namespace and compare.
    target = bus_env["RETRACE_ROBOT"] + "sim"
    with Bus(target) as sim_bus:
        collector = Collector(sim_bus, sim_bus.keys.all_data)
        replay = processes.start("replay", str(out), "--robot", target)
        assert replay.wait(60) == 0, processes.log_of(replay)
        assert wait_for(lambda: collector.count() >= len(recorded), 5)
        got = collector.snapshot()
        clock = [messages.decode(messages.Clock, p) for k, p, _ in collector.items if k.endswith("sim/clock")]
    prefix_live, prefix_sim = f"retrace/{bus_env['RETRACE_ROBOT']}/", f"retrace/{target}/"
    assert [k for k, _, _ in got] == [m.topic.replace(prefix_live, prefix_sim) for m in recorded]  # order
    assert [p for _, p, _ in got] == [m.data for m in recorded]  # content, byte for byte
    # Timing: arrival times follow the recorded log times up to a constant latency.
    delays = [(t - m.log_time_ns) / 1e9 for (_, _, t), m in zip(got, recorded, strict=True)]
    latency = statistics.median(delays)
    jitter = sorted(abs(d - latency) for d in delays)
    print(f"replay timing: median |error| {statistics.median(jitter) * 1e3:.1f} ms, "
          f"p95 {jitter[int(0.95 * len(jitter))] * 1e3:.1f} ms, max {jitter[-1] * 1e3:.1f} ms")
    assert statistics.median(jitter) < 0.03
    assert jitter[int(0.95 * len(jitter))] < 0.15
    # The recorded clock went out, never backwards, inside the recorded span.
    stamps = [c.stamp_ns for c in clock]
    assert len(stamps) > 50 and stamps == sorted(stamps)
    assert everything[0].log_time_ns <= stamps[0] and stamps[-1] <= everything[-1].log_time_ns


def test_sigkill_then_recover_loses_at_most_one_second(processes, bus, bus_env, tmp_path):
    import time

    from retrace.recording.recover import recover
    from tests.recording.recording_helpers import start_traffic

    out = tmp_path / "killed.mcap"
    recorder = processes.start("record", "-o", str(out), "--flush-interval", "0.5")
    assert wait_for(lambda: process_state(bus, "record") == "recording", 20), processes.log_of(recorder)
    log = tmp_path / "traffic.jsonl"
    traffic = start_traffic(bus_env, log, "--seconds", "4")
    try:
        assert wait_for(lambda: log.exists() and len(log.read_text().splitlines()) > 200, 20)
        recorder.send_signal(signal.SIGKILL)
        killed_ns = time.time_ns()
        recorder.wait(10)
    finally:
        traffic.wait(30)
    part = out.with_name(out.name + ".part")
    assert part.exists() and not out.exists()
    report = recover(part)
    assert report.output == out and report.messages > 0
    published = [line for line in log.read_text().splitlines()]
    import json

    before_kill = [json.loads(p) for p in published]
    before_kill = [p for p in before_kill if p["stamp_ns"] < killed_ns]
    kept = {(m.topic, m.sequence) for m in RecordingReader(out).messages()}
    lost = [p for p in before_kill if (p["key"], p["seq"]) not in kept]
    lost_span_s = (killed_ns - min(p["stamp_ns"] for p in lost)) / 1e9 if lost else 0.0
    print(f"SIGKILL: {len(lost)} of {len(before_kill)} messages lost, spanning the last {lost_span_s:.3f} s")
    assert lost_span_s <= 1.0
    assert len(kept) >= len(before_kill) - len(lost)


def test_disk_full_stops_with_a_clear_error_and_keeps_the_file(bus, bus_env, tmp_path):
    """A file-size limit (RLIMIT_FSIZE) makes writes fail as a full disk does (EFBIG/ENOSPC)."""
    import os
    import resource
    import subprocess
    import sys

    from retrace.recording.recover import recover
    from tests.conftest import ROOT

    limit = 3 * 2**20

    def limited() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # get EFBIG instead of being killed
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    out = tmp_path / "full.mcap"
    log = tmp_path / "recorder.log"
    with open(log, "wb") as handle:
        recorder = subprocess.Popen([sys.executable, "-m", "retrace", "record", "-o", str(out)],
                                    env={**os.environ, **bus_env}, stdout=handle, stderr=subprocess.STDOUT,
                                    cwd=ROOT, preexec_fn=limited)
    try:
        assert wait_for(lambda: process_state(bus, "record") == "recording", 20), log.read_text()
        run_traffic(bus_env, tmp_path / "traffic.jsonl", "--seconds", "2")
        rc = recorder.wait(20)
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait()
    text = log.read_text()
    assert rc == 1, text
    assert "no space left" in text and "full.mcap.part" in text
    part = out.with_name(out.name + ".part")
    assert part.exists() and part.stat().st_size <= limit
    report = recover(part, tmp_path / "recovered.mcap")
    assert report.messages > 0
