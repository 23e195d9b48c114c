"""``retrace replay --check``: compare outputs recomputed from a replay with those recorded live.

Outputs are matched per key by their stamp (the planner stamps each output with the stamp of the
input it answers) and the order among equal stamps; each pair is compared field by field,
except ``seq`` (a restarted process numbers its messages afresh). The recomputed outputs' ``seq``
does tell transport loss from a different result: a gap in it is an output the planner published
that never arrived (references go out with congestion control DROP), so that many "missing" are
lost on the way, not missing from the planner; likewise a gap in the *recorded* outputs' seq is
one the live planner published that the recorder never got, so that many "extra" are outputs the
recording lost. Pure: payloads in, report out.
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from collections.abc import Iterable

from retrace import messages

#: Fields that may differ between a live run and a replay without the outputs being different.
IGNORED_FIELDS = frozenset({"seq"})


@dataclasses.dataclass(frozen=True)
class FrameSchedule:
    """Where the live planner took the frames it did not take in stamp order: ``late`` (frame
    stamp → the odometry stamp it was taken after) and ``skipped`` (frame stamps it skipped), from
    its recorded corrections. A replay sends late frames at the same place and skipped ones not
    at all, so the replayed planner meets its inputs as the live one did."""

    late: dict[int, int]
    skipped: frozenset[int]

    @classmethod
    def from_corrections(cls, payloads: Iterable[bytes]) -> FrameSchedule:
        late: dict[int, int] = {}
        skipped: set[int] = set()
        for payload in payloads:
            try:
                c = messages.decode(messages.Correction, payload)
            except messages.MessageError:
                continue
            if c.handling.startswith("skipped"):
                skipped.add(c.stamp_ns)
            elif c.late_after_odom_ns:
                late[c.stamp_ns] = c.late_after_odom_ns
        return cls(late, frozenset(skipped))


@dataclasses.dataclass(frozen=True)
class Difference:
    """One output that is missing, extra, undecodable or different in some fields."""

    key: str
    stamp_ns: int
    kind: str  # "missing", "extra", "differs", "undecodable"
    detail: str = ""

    def __str__(self) -> str:
        return f"{self.key} @ {self.stamp_ns}: {self.kind}{': ' + self.detail if self.detail else ''}"


@dataclasses.dataclass(frozen=True)
class CheckReport:
    """Per-key counts of compared outputs and every difference found."""

    compared: dict[str, int]
    differences: tuple[Difference, ...]
    lost: dict[str, int] = dataclasses.field(default_factory=dict)  # gaps in the recomputed seq
    unrecorded: dict[str, int] = dataclasses.field(default_factory=dict)  # gaps in the recorded seq
    after_end: dict[str, int] = dataclasses.field(default_factory=dict)  # recomputed past the recording's last

    def _count(self, key: str, kind: str) -> int:
        return sum(1 for d in self.differences if d.key == key and d.kind == kind)

    @property
    def ok(self) -> bool:
        """Nothing differs, nothing extra or undecodable, and every missing output was lost on
        the way (no more missing than gaps in the recomputed outputs' sequence numbers)."""
        if any(d.kind not in ("missing", "extra") for d in self.differences):
            return False
        return all(self._count(key, "missing") <= self.lost.get(key, 0)
                   and self._count(key, "extra") <= self.unrecorded.get(key, 0)
                   for key in {d.key for d in self.differences})

    @property
    def first_difference(self) -> Difference | None:
        """The earliest (by stamp) output that is not as recorded, other than one lost on the way."""
        wrong = [d for d in self.differences if d.kind not in ("missing", "extra")
                 or (d.kind == "missing" and self._count(d.key, "missing") > self.lost.get(d.key, 0))
                 or (d.kind == "extra" and self._count(d.key, "extra") > self.unrecorded.get(d.key, 0))]
        return min(wrong, key=lambda d: d.stamp_ns) if wrong else None

    @property
    def lost_total(self) -> int:
        """Outputs the planner published that did not arrive (its sequence numbers skip them)."""
        return sum(self.lost.values())

    def summary_lines(self, limit: int = 20) -> list[str]:
        """Human-readable lines: one per key, then the first ``limit`` differences."""
        by_key: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
        for d in self.differences:
            by_key[d.key][d.kind] += 1
        lines = []
        for key in sorted(set(self.compared) | set(by_key)):
            counts = by_key.get(key, {})
            lines.append(f"check {key}: {self.compared.get(key, 0)} compared, {counts.get('differs', 0)} differ, "
                         f"{counts.get('missing', 0)} missing ({self.lost.get(key, 0)} lost on the way), "
                         f"{counts.get('extra', 0)} extra ({self.unrecorded.get(key, 0)} the recording lost), "
                         f"{counts.get('undecodable', 0)} undecodable"
                         + (f"; {self.after_end[key]} answer inputs the live planner had no time to answer "
                            "(after its last recorded output)" if self.after_end.get(key) else ""))
        first = self.first_difference
        if first is not None:
            lines.append(f"first difference: {first}; it answers the {_input_of(first.key)} stamped "
                         f"{first.stamp_ns / 1e9:.3f} s")
        lines += [f"  {d}" for d in self.differences[:limit]]
        if len(self.differences) > limit:
            lines.append(f"  … and {len(self.differences) - limit} more")
        return lines


def _input_of(key: str) -> str:
    """Which input an output key answers (outputs carry their input's stamp)."""
    if key.endswith("reference"):
        return "odometry message"
    if key.endswith("correction"):
        return "camera frame"
    return "input"


def _equal(a: object, b: object, tolerance: float) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (tolerance > 0 and math.isclose(a, b, rel_tol=0.0, abs_tol=tolerance))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_equal(x, y, tolerance) for x, y in zip(a, b, strict=True))
    return a == b


def field_differences(expected: messages.Message, actual: messages.Message, tolerance: float = 0.0) -> list[str]:
    """``name: expected → actual`` for every field that differs (``seq`` ignored)."""
    if type(expected) is not type(actual):
        return [f"type {expected.SCHEMA} → {actual.SCHEMA}"]
    a, b = expected.to_dict(), actual.to_dict()
    return [f"{name}: {a[name]!r} → {b[name]!r}" for name in a
            if name not in IGNORED_FIELDS and not _equal(a[name], b[name], tolerance)]


def _enveloped(items: Iterable[bytes], key: str, diffs: list[Difference]) -> list[tuple[int, int, bytes]]:
    """(seq, stamp, payload) of each output; one without an envelope is undecodable."""
    out = []
    for payload in items:
        envelope = messages.peek_envelope(payload)
        if envelope is None:
            diffs.append(Difference(key, 0, "undecodable", "no seq and stamp_ns"))
        else:
            out.append((*envelope, payload))
    return out


def _changes(key: str, stamp_ns: int, recorded: bytes, recomputed: bytes, tolerance: float) -> Difference | None:
    """The difference between two outputs answering one input (None: the same)."""
    if recorded == recomputed:  # the same bytes: the same message, seq included (most of a run)
        return None
    try:
        changed = field_differences(messages.decode_any(recorded), messages.decode_any(recomputed), tolerance)
    except messages.MessageError as exc:
        return Difference(key, stamp_ns, "undecodable", str(exc))
    return Difference(key, stamp_ns, "differs", "; ".join(changed)[:500]) if changed else None


def compare_outputs(
    expected: dict[str, list[bytes]], actual: dict[str, list[bytes]], tolerance: float = 0.0
) -> CheckReport:
    """Compare recorded (``expected``) and recomputed (``actual``) payloads, per key: matched by
    the stamp of the input they answer, then equal bytes or equal fields (``seq`` aside)."""
    diffs: list[Difference] = []
    compared: dict[str, int] = {}
    lost: dict[str, int] = {}
    unrecorded: dict[str, int] = {}
    after_end: dict[str, int] = {}
    for key in sorted(set(expected) | set(actual)):
        want = _enveloped(expected.get(key, []), key, diffs)
        got = _enveloped(actual.get(key, []), key, diffs)
        if want:  # the live planner stopped after its last recorded output: later ones are not compared
            last = max(stamp for _, stamp, _ in want)
            after_end[key] = sum(1 for _, stamp, _ in got if stamp > last)
            got = [g for g in got if g[1] <= last]
        lost[key], unrecorded[key] = _gaps([seq for seq, _, _ in got]), _gaps([seq for seq, _, _ in want])
        got_by_stamp: dict[int, list[bytes]] = defaultdict(list)
        for _, stamp, payload in got:
            got_by_stamp[stamp].append(payload)
        n = 0
        for _, stamp, payload in want:
            candidates = got_by_stamp.get(stamp)
            if not candidates:
                diffs.append(Difference(key, stamp, "missing"))
                continue
            other = candidates.pop(0)
            n += 1
            difference = _changes(key, stamp, payload, other, tolerance)
            if difference is not None:
                diffs.append(difference)
        for stamp, rest in sorted(got_by_stamp.items()):
            diffs.extend(Difference(key, stamp, "extra") for _ in rest)
        compared[key] = n
    return CheckReport(compared, tuple(diffs), lost, unrecorded, after_end)


def _gaps(seqs_received: list[int]) -> int:
    """Outputs missing from a run of sequence numbers (published, never received)."""
    seqs = set(seqs_received)
    return max(seqs) - min(seqs) + 1 - len(seqs) if seqs else 0
