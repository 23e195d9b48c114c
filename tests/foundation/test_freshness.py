"""Freshness by stamp and guards against absurd stamp jumps."""

from __future__ import annotations

from retrace.core.freshness import StampJumps, stamp_problem

S = 1_000_000_000


def test_a_stamp_is_fresh_within_its_bounds_and_named_otherwise() -> None:
    assert stamp_problem(10 * S, 10 * S + S // 10, S // 5, S // 20) is None
    assert stamp_problem(10 * S, 10 * S + S // 3, S // 5, S // 20)[0] == "stale"
    assert stamp_problem(10 * S + S, 10 * S, S // 5, S // 20)[0] == "future"


def test_a_lone_absurd_stamp_is_held_and_rejected_without_moving_the_stream() -> None:
    guard = StampJumps(5 * S)
    assert guard.offer(1 * S) == "take"
    assert guard.offer(2**62) == "hold"
    assert guard.offer(1 * S + 10) == "take" and guard.rejected == 1
    assert guard.last_ns == 1 * S + 10


def test_a_jump_the_next_stamps_agree_with_is_taken() -> None:
    guard = StampJumps(5 * S, confirmations=3)
    guard.offer(1 * S)
    assert [guard.offer(t) for t in (100 * S, 100 * S + 10, 100 * S + 20)] == ["hold", "hold", "jump"]
    assert guard.last_ns == 100 * S + 20 and guard.taken_jumps == 1
    assert [guard.offer(t) for t in (2 * S, 2 * S + 1, 2 * S + 2)] == ["hold", "hold", "jump"]  # a restart, back
