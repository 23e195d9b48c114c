"""The planner's input order: a function of stamps, not of which input arrived first."""

from __future__ import annotations

import itertools
import random

from retrace.core.localisation.input_order import Frame, InputOrder, Odometry

MS = 1_000_000


def run(arrivals: list[tuple[str, int]], window_ms: int = 100, max_waiting: int = 16) -> list[tuple]:
    order: InputOrder[str] = InputOrder(window_ms * MS, max_waiting)
    out = []
    for kind, stamp in arrivals:
        events = order.odometry(stamp * MS, f"o{stamp}") if kind == "o" else order.frame(stamp * MS, f"f{stamp}")
        for e in events:
            if isinstance(e, Odometry):
                out.append(("o", e.stamp_ns // MS))
            else:
                out.append(("f", e.stamp_ns // MS, e.late_after_odom_ns // MS, bool(e.skipped)))
    return out


def test_a_frame_is_taken_right_after_the_first_odometry_a_window_past_it() -> None:
    arrivals = [("o", t) for t in range(0, 200, 20)]
    arrivals.insert(2, ("f", 30))
    assert run(arrivals) == [("o", 0), ("o", 20), ("o", 40), ("o", 60), ("o", 80), ("o", 100), ("o", 120),
                             ("o", 140), ("f", 30, 0, False), ("o", 160), ("o", 180)]


def test_the_order_does_not_depend_on_when_a_frame_arrived_within_its_window() -> None:
    odometry = [("o", t) for t in range(0, 400, 20)]
    frames = [("f", t) for t in (10, 110, 210)]
    expected = None
    rng = random.Random(4)
    for _ in range(200):
        # each frame arrives anywhere before the odometry that releases it
        arrivals = list(odometry)
        for f in frames:
            latest = next(i for i, (_, t) in enumerate(arrivals) if t >= f[1] + 100 and _ == "o")
            arrivals.insert(rng.randint(0, latest), f)
        result = run(arrivals)
        expected = expected or result
        assert result == expected
    assert [e for e in expected if e[0] == "f"] == [("f", 10, 0, False), ("f", 110, 0, False), ("f", 210, 0, False)]


def test_a_late_frame_is_taken_at_once_and_says_after_which_odometry() -> None:
    arrivals = [("o", t) for t in range(0, 200, 20)] + [("f", 50)]
    assert run(arrivals)[-1] == ("f", 50, 180, False)


def test_frames_beyond_the_queue_are_skipped_oldest_first_and_say_so() -> None:
    arrivals = [("o", 0)] + [("f", t) for t in range(10, 60, 10)]
    out = run(arrivals, max_waiting=3)
    assert [e for e in out if e[0] == "f"] == [("f", 10, 0, True), ("f", 20, 0, True)]
    later = run([*arrivals, ("o", 200)], max_waiting=3)
    assert [e[1] for e in later if e[0] == "f" and not e[3]] == [30, 40, 50]


def test_frames_released_together_come_in_stamp_order_whatever_their_arrival() -> None:
    for perm in itertools.permutations([("f", 5), ("f", 15), ("f", 25)]):
        out = run([("o", 0), *perm, ("o", 200)])
        assert [e[1] for e in out if e[0] == "f"] == [5, 15, 25]


def test_odometry_out_of_order_goes_through_and_releases_nothing() -> None:
    out = run([("o", 0), ("f", 10), ("o", 200), ("o", 150)])
    assert out == [("o", 0), ("o", 200), ("f", 10, 0, False), ("o", 150)]


def test_window_zero_takes_a_frame_after_the_odometry_of_its_stamp() -> None:
    assert run([("o", 0), ("f", 20), ("o", 20), ("o", 40)], window_ms=0) == [
        ("o", 0), ("o", 20), ("f", 20, 0, False), ("o", 40)]


def test_frame_item_fields() -> None:
    assert Frame(1, "x").skipped == "" and Frame(1, "x").late_after_odom_ns == 0
