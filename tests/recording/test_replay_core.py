"""The pure replay core: key filters and remap, time windows, the playback clock (rate, pause,
step, resume, rate changes), progress line; and the --check comparison."""

from __future__ import annotations

import pytest

from retrace import messages
from retrace.recording.check import compare_outputs
from retrace.recording.replay import (
    PlaybackClock,
    ReplayOptions,
    key_matches,
    progress_line,
    remap_key,
    selected,
    speed_line,
    time_window,
)


@pytest.mark.parametrize(("expr", "key", "hit"), [
    ("odom", "odom", True), ("camera/*", "camera/image", True), ("*", "camera/image", False),
    ("**", "camera/image", True), ("cmd_vel/**", "cmd_vel", True), ("cmd_vel/*", "cmd_vel", False),
    ("planner/**", "planner/reference", True), ("a/**/c", "a/x/y/c", True), ("cam*", "camera", True),
])
def test_key_expressions(expr, key, hit):
    assert key_matches(expr, key) is hit


def test_selection_and_remap():
    opts = ReplayOptions(include=("odom", "camera/*"), exclude=("camera/raw",))
    assert selected("retrace/jackal/odom", opts)
    assert selected("retrace/jackal/camera/image", opts)
    assert not selected("retrace/jackal/camera/raw", opts)
    assert not selected("retrace/jackal/planner/reference", opts)
    assert selected("retrace/jackal/anything", ReplayOptions())
    assert selected("retrace/jackal/odom", ReplayOptions(include=("retrace/jackal/odom",)))
    assert remap_key("retrace/jackal/odom", "sim") == "retrace/sim/odom"
    assert remap_key("other/odom", "sim") == "other/odom"
    assert remap_key("retrace/jackal/odom", None) == "retrace/jackal/odom"


def test_time_window_offsets():
    assert time_window(1_000, ReplayOptions(start_s=1.5, end_s=2.0)) == (1_000 + 1_500_000_000, 1_000 + 2_000_000_000)
    assert time_window(7, ReplayOptions()) == (7, None)


def test_clock_real_time_and_rates():
    clock = PlaybackClock(1.0, start_log_ns=10**9, now_s=100.0)
    assert clock.wait_s(10**9, 100.0) == 0.0
    assert clock.wait_s(10**9 + 500_000_000, 100.0) == pytest.approx(0.5)
    assert clock.wait_s(10**9 + 500_000_000, 100.6) == 0.0  # late: send now, never negative
    fast = PlaybackClock(4.0, 0, 0.0)
    assert fast.wait_s(2 * 10**9, 0.0) == pytest.approx(0.5)
    assert fast.position_ns(0.25) == 10**9
    asap = PlaybackClock(0.0, 0, 0.0)
    assert asap.wait_s(10**12, 0.0) == 0.0
    with pytest.raises(ValueError):
        PlaybackClock(-1.0, 0, 0.0)


def test_pause_step_resume_and_rate_change():
    clock = PlaybackClock(1.0, 0, 0.0)
    clock.pause(1.0)  # recorded time frozen at 1 s
    assert clock.position_ns(5.0) == 10**9
    assert clock.wait_s(2 * 10**9, 5.0) is None
    clock.step(2)
    assert clock.wait_s(2 * 10**9, 5.0) == 0.0
    clock.sent(2 * 10**9, 5.0)
    clock.sent(3 * 10**9, 5.0)
    assert clock.wait_s(4 * 10**9, 5.0) is None  # both steps used
    clock.resume(10.0)  # continues from 3 s of recorded time
    assert clock.wait_s(4 * 10**9, 10.0) == pytest.approx(1.0)
    clock.set_rate(2.0, 10.0)
    assert clock.wait_s(4 * 10**9, 10.0) == pytest.approx(0.5)
    clock.restart(0, 20.0)
    assert clock.position_ns(20.0) == 0


def test_progress_line():
    line = progress_line(5 * 10**9, 0, 10 * 10**9, 1.0, 42, paused=False, width=10)
    assert line.startswith("[#####-----]") and "5.0/10.0 s" in line and "42 msgs" in line
    assert "PAUSED" in progress_line(0, 0, 1, 0.0, 0, paused=True) and "max" in progress_line(0, 0, 1, 0.0, 0, False)


def test_speed_line_measures_a_check_by_the_stamps():
    """A replay is measured by the recording's wall-clock span; a check by its inputs' stamps, with
    the wall-clock figure beside it where a simulation ran faster than real time."""
    assert speed_line(2.0, 100 * 10**9) == "50.0x real time"
    assert speed_line(2.0, 100 * 10**9, 101 * 10**9) == "50.5x real time: 101.0 s of stamps"
    sim = speed_line(2.0, 40 * 10**9, 120 * 10**9)
    assert sim == "60.0x real time: 120.0 s of stamps; 20.0x the 40.0 s of wall-clock time the recording took"


def ref(stamp: int, x: float, seq: int = 1) -> bytes:
    return messages.encode(messages.Reference(seq, stamp, "odom", x, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 3, 0.1))


def test_check_reports_missing_extra_and_changed_fields():
    recorded = {"planner/reference": [ref(1, 0.0), ref(2, 0.1), ref(3, 0.2)]}
    same = {"planner/reference": [ref(1, 0.0, seq=7), ref(2, 0.1, seq=8), ref(3, 0.2, seq=9)]}
    assert compare_outputs(recorded, same).ok  # seq may differ
    changed = {"planner/reference": [ref(0, 0.3), ref(1, 0.0), ref(2, 0.1000001)]}
    report = compare_outputs(recorded, changed)
    kinds = sorted(d.kind for d in report.differences)
    assert kinds == ["differs", "extra", "missing"]
    assert any("x_m" in d.detail for d in report.differences)
    assert compare_outputs(recorded, {"planner/reference": [ref(1, 0.0), ref(2, 0.1000001), ref(3, 0.2)]},
                           tolerance=1e-3).ok
    assert "1 differ" in "\n".join(report.summary_lines())
    # an output answering an input after the recording's last output (the live planner stopped first)
    later = compare_outputs(recorded, {"planner/reference": [ref(1, 0.0), ref(2, 0.1), ref(3, 0.2), ref(4, 0.3)]})
    assert later.ok and later.after_end == {"planner/reference": 1}


def test_check_tells_outputs_lost_on_the_way_from_missing_ones():
    """A gap in the recomputed outputs' seq is an output published but not received (DROP):
    that many missing outputs are transport loss; a missing one with no gap is a real difference."""
    recorded = {"planner/reference": [ref(1, 0.0), ref(2, 0.1), ref(3, 0.2)]}
    lost = compare_outputs(recorded, {"planner/reference": [ref(1, 0.0, seq=7), ref(3, 0.2, seq=9)]})
    assert lost.ok and lost.lost_total == 1 and [d.kind for d in lost.differences] == ["missing"]
    assert "1 missing (1 lost on the way)" in "\n".join(lost.summary_lines())
    not_published = compare_outputs(recorded, {"planner/reference": [ref(1, 0.0, seq=7), ref(3, 0.2, seq=8)]})
    assert not not_published.ok and not_published.lost_total == 0
