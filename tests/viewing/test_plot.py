"""`retrace plot` for reading at a glance: the world frame with odometry aligned at the start,
time since the start, the cross-track error against the teach run's path, lost and turn spans."""

from __future__ import annotations

import math

import pytest

from retrace import messages
from retrace.cli.plot import main as plot_command
from retrace.recording.plot import collect_series
from retrace.recording.writer import RecordingWriter
from tests.viewing.runs import SIM_T0_NS, START, WALL_T0_NS, make_route, write_run


def write_teach(path, offset_m: float = 0.05):
    """A teach run whose ground truth is the repeat's line, ``offset_m`` to its right."""
    writer = RecordingWriter(path, fsync=False)
    c, s = math.cos(START[2]), math.sin(START[2])
    for i in range(150):
        x = 0.01 * i
        t = SIM_T0_NS + i * 20_000_000
        writer.add("retrace/t/sim/ground_truth", messages.encode(messages.GroundTruth(
            i + 1, t, "world", START[0] + c * x + s * offset_m, START[1] + s * x - c * offset_m, START[2],
            0.5, 0.0, 0.0)), WALL_T0_NS + t)
    writer.close()
    return path


def test_plot_aligns_odometry_and_measures_cross_track_against_the_teach(tmp_path):
    route = make_route(tmp_path / "route")
    repeat = write_run(tmp_path / "repeat.mcap", route)
    series = collect_series(repeat, write_teach(tmp_path / "teach.mcap"))
    assert series.frame == "world" and not series.notes
    odom_x, odom_y = series.poses["odom"]
    assert (odom_x[0], odom_y[0]) == pytest.approx(START[:2])  # odometry placed at the true start
    truth_x, truth_y = series.poses["sim/ground_truth"]
    assert odom_x[-1] == pytest.approx(truth_x[-1]) and odom_y[-1] == pytest.approx(truth_y[-1])
    assert series.cross_track_t[0] == 0.0 and series.cross_track_t[-1] < 3.0  # seconds since the start
    assert series.cross_track_m == pytest.approx([0.05] * len(series.cross_track_m))  # left of the path
    assert series.taught is not None and len(series.taught[0]) == 150


def test_lost_and_turn_spans(tmp_path):
    writer = RecordingWriter(tmp_path / "run.mcap", fsync=False)
    for i in range(100):
        t = SIM_T0_NS + i * 100_000_000
        turning = 30 <= i < 40
        writer.add("retrace/r/planner/reference", messages.encode(messages.Reference(
            i + 1, t, "odom", 0, 0, 0, 0.0 if turning else 0.3, 0.5 if turning else 0.0, 0, 0, i, i / 100)), t)
        if i in (50, 70):
            writer.add("retrace/r/planner/state", messages.encode(messages.PlannerState(
                i, t, "", "lost" if i == 50 else "repeating", "", "x")), t)
    writer.close()
    series = collect_series(tmp_path / "run.mcap")
    assert series.turn_spans == [pytest.approx((3.0, 4.0))]
    assert series.lost_spans == [pytest.approx((5.0, 7.0))]


def test_plot_command_finds_the_teach_beside_a_demo_repeat(tmp_path, capsys):
    route = make_route(tmp_path / "route")
    repeat = write_run(tmp_path / "repeat.mcap", route)
    write_teach(tmp_path / "teach.mcap")
    assert plot_command([str(repeat)]) == 0
    assert "taught path from" in capsys.readouterr().out and (tmp_path / "repeat.png").stat().st_size > 20_000
