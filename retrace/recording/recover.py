"""Turn a torn or damaged recording (SIGKILL, power loss, disk full, corruption) into a
complete MCAP file holding every readable message, with summary and index.

The readable rest comes from :class:`RecordingReader`; it is rewritten chunk by chunk with the
same channels, schemas, metadata, log and publish times, so the result replays like the original.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from mcap.writer import CompressionType, Writer

from retrace.recording.reader import Problem, RecordingReader
from retrace.recording.writer import PART_SUFFIX


@dataclasses.dataclass(frozen=True)
class RecoveryReport:
    """What a recovery kept and what it could not read."""

    source: Path
    output: Path
    messages: int
    first_log_time_ns: int
    last_log_time_ns: int
    problems: tuple[Problem, ...]


def default_output(source: Path) -> Path:
    """``run.mcap.part`` → ``run.mcap``; anything else → ``NAME.recovered.mcap``."""
    if source.name.endswith(PART_SUFFIX):
        return source.with_name(source.name[: -len(PART_SUFFIX)])
    return source.with_name(source.stem + ".recovered.mcap")


def recover(source: str | Path, output: str | Path | None = None, *, overwrite: bool = False) -> RecoveryReport:
    """Copy every readable message of ``source`` into a complete MCAP file ``output``."""
    source = Path(source)
    out = Path(output) if output is not None else default_output(source)
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} exists (pass overwrite=True / --force to replace it)")
    reader = RecordingReader(source)
    tmp = out.with_name(out.name + ".recovering")
    schema_ids: dict[tuple[str, str, bytes], int] = {}
    channel_ids: dict[int, int] = {}
    count, first, last = 0, 0, 0
    with open(tmp, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile="", library="retrace-recover/1")
        for message in reader.messages():
            ch = message.channel
            if ch.id not in channel_ids:
                key = (ch.schema_name, ch.schema_encoding, ch.schema_data)
                if key not in schema_ids:
                    schema_ids[key] = writer.register_schema(*key) if ch.schema_name else 0
                channel_ids[ch.id] = writer.register_channel(
                    ch.topic, ch.message_encoding, schema_ids[key], dict(ch.metadata))
            writer.add_message(channel_ids[ch.id], message.log_time_ns, message.data,
                               message.publish_time_ns, message.sequence)
            first = message.log_time_ns if count == 0 else min(first, message.log_time_ns)
            last = max(last, message.log_time_ns)
            count += 1
        for name, values in reader.metadata.items():
            writer.add_metadata(name, values)
        writer.add_metadata("recovery", {
            "source": source.name, "messages": str(count),
            "problems": "; ".join(str(p) for p in reader.problems)[:4000],
        })
        writer.finish()
    tmp.replace(out)
    return RecoveryReport(source, out, count, first, last, tuple(reader.problems))
