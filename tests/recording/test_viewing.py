"""Viewing: the matplotlib plot of trajectories and errors (the Foxglove export: tests/viewing)."""

from __future__ import annotations

import math

from retrace import messages
from retrace.recording.plot import collect_series, draw
from retrace.recording.writer import RecordingWriter
from tests.recording.test_files import T0


def write_repeat_like_run(path):
    """Odometry on a quarter circle, references slightly off it, corrections, commands, frames."""
    w = RecordingWriter(path, fsync=False)
    for i in range(100):
        t = T0 + i * 20_000_000
        a = i / 100 * math.pi / 2
        w.add("retrace/r1/odom", messages.encode(messages.WheelOdometry(
            i + 1, t, "odom", math.sin(a), 1 - math.cos(a), a, 0.5, 0.3, 0, 0, 0.5, 0.5)), t)
        w.add("retrace/r1/planner/reference", messages.encode(messages.Reference(
            i + 1, t, "odom", math.sin(a) + 0.01, 1 - math.cos(a), a + 0.02, 0.5, 0.3, 0, 0, i, i / 100)), t + 1)
        w.add("retrace/r1/cmd_vel", messages.encode(messages.VelocityCommand(i + 1, t, "", 0.5, 0.3, "smc")), t + 2)
        if i % 4 == 0:
            w.add("retrace/r1/camera/image", messages.encode(messages.Image(
                i + 1, t, "camera", 8, 4, "mono8", bytes(range(32)))), t + 3)
            w.add("retrace/r1/planner/correction", messages.encode(messages.Correction(
                i + 1, t, "", 0.01, -0.02, 3, (2, 3, 4), (1, 0, -1), (0.5, 0.9, 0.4))), t + 4)
    w.close()


def test_plot_draws_trajectories_and_tracking_errors(tmp_path):
    src = tmp_path / "run.mcap"
    write_repeat_like_run(src)
    series = collect_series(src)
    assert set(series.poses) == {"odom", "planner/reference"}
    assert series.frame == "odom" and any("no ground truth" in n for n in series.notes)
    assert series.tracking_t[0] == 0.0 and series.duration_s < 3.0  # time since the start, not epoch
    assert len(series.tracking_t) == 100
    assert max(series.position_error_m) == __import__("pytest").approx(0.01, abs=1e-9)
    assert all(abs(e + 0.02) < 1e-9 for e in series.heading_error_rad)
    assert len(series.correction_t) == 25 and series.command_vx_mps["cmd_vel"][0] == 0.5
    out = draw(series, tmp_path / "run.png")
    assert out.stat().st_size > 10_000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
