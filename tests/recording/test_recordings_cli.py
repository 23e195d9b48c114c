"""`retrace recordings list|info`: start times as dates, not epoch seconds."""

from __future__ import annotations

import datetime
import subprocess
import sys

from retrace import messages
from retrace.recording.writer import RecordingWriter

RECEIVED_NS = 1_797_000_000_123_000_000


def test_list_and_info_show_when_a_recording_started(tmp_path):
    writer = RecordingWriter(tmp_path / "a.mcap", fsync=False)
    writer.add("retrace/r/sim/clock", messages.encode(messages.Clock(1, 5_000_000_000, "")), RECEIVED_NS)
    writer.close()
    expected = datetime.datetime.fromtimestamp(RECEIVED_NS / 1e9).astimezone().strftime("%Y-%m-%d %H:%M:%S")
    listing = subprocess.run([sys.executable, "-m", "retrace", "recordings", "list", str(tmp_path)],
                             capture_output=True, text=True, timeout=60)
    assert listing.returncode == 0 and "START" in listing.stdout and expected in listing.stdout, listing.stdout
    info = subprocess.run([sys.executable, "-m", "retrace", "recordings", "info", str(tmp_path / "a.mcap")],
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0 and f"start:     {expected}.123" in info.stdout, info.stdout
    assert "1797000000" not in info.stdout
