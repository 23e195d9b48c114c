"""compare_outputs, the core of ``retrace replay --check``: outputs matched by the stamp of the
input they answer, equal bytes or equal fields (seq aside), and every other case named."""

from __future__ import annotations

from retrace import messages
from retrace.recording.check import compare_outputs

KEY = "planner/reference"


def ref(seq: int, stamp_ns: int, x_m: float = 0.0) -> bytes:
    return messages.encode(messages.Reference(seq, stamp_ns, "odom", x_m, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 1, 0.1))


def test_identical_outputs_and_a_renumbered_replay_are_the_same() -> None:
    recorded = [ref(i + 1, 1000 * i) for i in range(5)]
    assert compare_outputs({KEY: recorded}, {KEY: list(recorded)}).ok
    renumbered = [ref(i + 10, 1000 * i) for i in range(5)]  # a restarted planner numbers afresh
    report = compare_outputs({KEY: recorded}, {KEY: renumbered})
    assert report.ok and report.compared[KEY] == 5


def test_a_changed_field_a_missing_an_extra_and_a_garbled_output_are_each_named() -> None:
    recorded = [ref(1, 0), ref(2, 1000), ref(3, 2000)]
    recomputed = [ref(1, 0, x_m=0.5), ref(2, 1000), ref(3, 1500), ref(4, 2500), b"\x93garbage"]
    report = compare_outputs({KEY: recorded}, {KEY: recomputed})
    kinds = sorted((d.kind, d.stamp_ns) for d in report.differences)
    assert kinds == [("differs", 0), ("extra", 1500), ("missing", 2000), ("undecodable", 0)]
    assert report.after_end[KEY] == 1  # past the recording's last output: the live planner had stopped
    differs = next(d for d in report.differences if d.kind == "differs")
    assert "x_m: 0.0 → 0.5" in differs.detail and "seq" not in differs.detail
