"""A camera's latency: simulated frames held for it, real frames stamped before they were read."""

from __future__ import annotations

import pytest

from retrace.camera.latency import FrameDelay

MS = 1_000_000


def test_frames_come_out_when_their_latency_has_passed_in_order() -> None:
    delay: FrameDelay[str] = FrameDelay(100 * MS)
    delay.push("a", 1000 * MS)
    delay.push("b", 1100 * MS)
    assert delay.ready(1099 * MS) == [] and len(delay) == 2
    assert delay.ready(1100 * MS) == [("a", 1000 * MS)]  # stamped with the pose it shows
    assert delay.ready(1300 * MS) == [("b", 1100 * MS)] and len(delay) == 0


def test_no_latency_releases_at_once_and_a_negative_one_is_refused() -> None:
    delay: FrameDelay[int] = FrameDelay(0)
    delay.push(1, 5)
    assert delay.ready(5) == [(1, 5)]
    with pytest.raises(ValueError, match="latency"):
        FrameDelay(-1)
