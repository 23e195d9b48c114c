"""What ``retrace recordings info`` shows: duration, channels, message counts and rates.

A complete file is summarised from its MCAP summary section (no decompression); a torn or
damaged one by reading every readable record, with the problems found.
"""

from __future__ import annotations

import dataclasses
import datetime
from collections import Counter
from pathlib import Path

from retrace.recording.reader import Problem, RecordingReader


@dataclasses.dataclass(frozen=True)
class ChannelSummary:
    """One channel: key, schema, message count and mean rate."""

    topic: str
    schema: str
    message_encoding: str
    messages: int
    rate_hz: float


@dataclasses.dataclass(frozen=True)
class RecordingSummary:
    """A recording at a glance."""

    path: Path
    size_bytes: int
    complete: bool
    start_ns: int
    end_ns: int
    messages: int
    chunks: int
    compression: str
    channels: tuple[ChannelSummary, ...]
    metadata: dict[str, dict[str, str]]
    problems: tuple[Problem, ...]

    @property
    def duration_s(self) -> float:
        return max(self.end_ns - self.start_ns, 0) / 1e9

    def lines(self) -> list[str]:
        """A text report in the spirit of ``mcap info``."""
        state = "complete" if self.complete else "INCOMPLETE (retrace recordings recover it)"
        out = [
            f"file:      {self.path}",
            f"size:      {self.size_bytes / 1e6:.1f} MB ({state})",
            f"messages:  {self.messages}",
            f"duration:  {self.duration_s:.3f} s",
            f"start:     {wall_time(self.start_ns)} (when it was received)",
            f"end:       {wall_time(self.end_ns)}",
            f"chunks:    {self.chunks} ({self.compression or 'none'})",
            "channels:",
        ]
        width = max((len(c.topic) for c in self.channels), default=10)
        for c in self.channels:
            out.append(f"  {c.topic:<{width}}  {c.messages:>8} msgs  {c.rate_hz:8.2f} Hz  "
                       f"{c.schema} [{c.message_encoding}]")
        for name, values in self.metadata.items():
            out.append(f"metadata {name}: " + " ".join(f"{k}={v}" for k, v in sorted(values.items())))
        out += [f"problem:   {p}" for p in self.problems]
        return out


def wall_time(ns: int) -> str:
    """A receive time (ns since the UNIX epoch) as a local date and time, to the millisecond."""
    if ns <= 0:
        return "-"
    return datetime.datetime.fromtimestamp(ns / 1e9).astimezone().isoformat(sep=" ", timespec="milliseconds")


def _rate(count: int, duration_s: float) -> float:
    return (count - 1) / duration_s if count > 1 and duration_s > 0 else 0.0


def _from_summary(path: Path, size: int) -> RecordingSummary | None:
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except Exception:  # no summary, or a damaged one: the caller scans instead
        return None
    if summary is None or summary.statistics is None:
        return None
    stats = summary.statistics
    duration = max(stats.message_end_time - stats.message_start_time, 0) / 1e9
    channels = []
    for cid, ch in sorted(summary.channels.items(), key=lambda item: item[1].topic):
        schema = summary.schemas.get(ch.schema_id)
        n = stats.channel_message_counts.get(cid, 0)
        channels.append(ChannelSummary(ch.topic, schema.name if schema else "", ch.message_encoding, n,
                                       _rate(n, duration)))
    compressions = sorted({c.compression for c in summary.chunk_indexes})
    return RecordingSummary(path, size, True, stats.message_start_time, stats.message_end_time,
                            stats.message_count, stats.chunk_count, ",".join(compressions),
                            tuple(channels), metadata, ())


def summarize(path: str | Path) -> RecordingSummary:
    """Summary of ``path``; raises NotMcapError for a foreign file, OSError if unreadable."""
    path = Path(path)
    size = path.stat().st_size
    quick = _from_summary(path, size)
    if quick is not None:
        return quick
    reader = RecordingReader(path)
    counts: Counter[int] = Counter()
    first, last, chunks = None, 0, set()
    for m in reader.messages():
        counts[m.channel.id] += 1
        first = m.log_time_ns if first is None else min(first, m.log_time_ns)
        last = max(last, m.log_time_ns)
        chunks.add(m.chunk_offset)
    first = first or 0
    duration = max(last - first, 0) / 1e9
    channels = tuple(
        ChannelSummary(ch.topic, ch.schema_name, ch.message_encoding, counts[ch.id], _rate(counts[ch.id], duration))
        for ch in sorted(reader.channels.values(), key=lambda c: c.topic)
    )
    return RecordingSummary(path, size, reader.complete, first, last, sum(counts.values()), len(chunks),
                            "scanned", channels, dict(reader.metadata), tuple(reader.problems))
