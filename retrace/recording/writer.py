"""The MCAP writer of ``retrace record``: one channel per key, a schema per message type, zstd
chunks closed by size *or* by time, so a crash loses at most about ``flush_interval_s`` of data.

An open MCAP chunk exists only in memory (docs/zenoh-mcap.md §4.3). This writer closes the chunk and
``fsync``s the file whenever ``flush_interval_s`` has passed since the last flush, or when the
chunk reaches ``chunk_bytes``. The file is written as ``NAME.part`` and renamed to ``NAME`` only
after the summary and index are written, so a finished file is never mistaken for a torn one;
``retrace recordings recover NAME.part`` turns a torn one into a complete file.

log time = receive time (given by the caller), publish time = the message's ``stamp_ns``,
sequence = its ``seq`` (both read from the envelope inside the payload).
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import os
import time
from pathlib import Path
from typing import BinaryIO

import msgpack
from mcap.writer import CompressionType, Writer

from retrace.recording import schemas

LIBRARY = "retrace-record/1"
PART_SUFFIX = ".part"
DEFAULT_CHUNK_BYTES = 4 * 1024 * 1024
DEFAULT_FLUSH_INTERVAL_S = 0.5


class RecordingError(OSError):
    """The recording cannot go on (unwritable path, disk full); the text says what was kept."""


@dataclasses.dataclass(frozen=True)
class Envelope:
    """What the writer reads from a payload: its type, sequence number and stamp."""

    type_name: str | None
    seq: int
    stamp_ns: int


def read_envelope(payload: bytes) -> Envelope:
    """The envelope fields of a msgpack payload; (None, 0, 0) parts where it has none."""
    try:
        body = msgpack.unpackb(payload, raw=False)
    except Exception:
        return Envelope(None, 0, 0)
    if not isinstance(body, dict):
        return Envelope(None, 0, 0)
    kind, seq, stamp = body.get("type"), body.get("seq"), body.get("stamp_ns")
    return Envelope(
        kind if isinstance(kind, str) else None,
        seq if isinstance(seq, int) and 0 <= seq < 2**32 else 0,
        stamp if isinstance(stamp, int) and 0 <= stamp < 2**64 else 0,
    )


def part_path(path: Path) -> Path:
    """Where a recording is written until it is complete."""
    return path.with_name(path.name + PART_SUFFIX)


def describe_os_error(exc: OSError, path: Path) -> str:
    """One line for a write failure, naming disk-full explicitly."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        return f"no space left for {path} ({exc.strerror})"
    return f"cannot write {path}: {exc.strerror or exc}"


class RecordingWriter:
    """Writes messages of many keys into one MCAP file with crash-bounded loss."""

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_bytes: int = DEFAULT_CHUNK_BYTES,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        metadata: dict[str, str] | None = None,
        fsync: bool = True,
    ) -> None:
        self.path = Path(path)
        self.part = part_path(self.path)
        self.flush_interval_s = flush_interval_s
        self._fsync = fsync
        try:
            if self.path.exists():
                raise FileExistsError(errno.EEXIST, "file exists", str(self.path))
            self._file: BinaryIO = open(self.part, "xb")  # noqa: SIM115 (lives as long as the writer)
        except OSError as exc:
            raise RecordingError(exc.errno, describe_os_error(exc, self.path)) from None
        self._mcap = Writer(self._file, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._last_flush = time.monotonic()
        self._unflushed = 0
        self.messages = 0
        self.bytes = 0
        self.flushes = 0
        self.failed: str | None = None
        self._guard(self._mcap.start, profile="", library=LIBRARY)
        if metadata:
            self._guard(self._mcap.add_metadata, "retrace", dict(metadata))
        self._guard(self._sync)

    def _guard(self, fn, *args, **kwargs):  # type: ignore[no-untyped-def]
        """Run a write; an OSError marks the writer failed and becomes a RecordingError."""
        if self.failed:
            raise RecordingError(errno.EIO, self.failed)
        try:
            return fn(*args, **kwargs)
        except OSError as exc:
            self.failed = (f"{describe_os_error(exc, self.path)}; what was written so far is kept "
                           f"in {self.part} (retrace recordings recover {self.part})")
            raise RecordingError(exc.errno, self.failed) from None

    def _channel(self, key: str, type_name: str | None) -> int:
        """Channel id of (key, type), registering the schema and channel the first time."""
        channel = self._channels.get((key, type_name or ""))
        if channel is not None:
            return channel
        name, encoding, data = schemas.schema_for_type(type_name)
        schema_id = self._schemas.get(name)
        if schema_id is None:
            schema_id = self._schemas[name] = self._guard(self._mcap.register_schema, name, encoding, data)
        channel = self._guard(
            self._mcap.register_channel, key, schemas.MESSAGE_ENCODING, schema_id,
            {"zenoh_encoding": f"application/msgpack;{name}"},
        )
        self._channels[(key, type_name or "")] = channel
        return channel

    def add(self, key: str, payload: bytes, log_time_ns: int) -> int:
        """Append one message received on ``key`` at ``log_time_ns``; return its ``seq``."""
        envelope = read_envelope(payload)
        channel = self._channel(key, envelope.type_name)
        self._guard(self._mcap.add_message, channel, log_time_ns, payload,
                    envelope.stamp_ns or log_time_ns, envelope.seq)
        self.messages += 1
        self.bytes += len(payload)
        self._unflushed += 1
        return envelope.seq

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record (e.g. the recorder's drop counters at the end)."""
        self._guard(self._mcap.add_metadata, name, values)

    def maybe_flush(self, now_s: float | None = None) -> bool:
        """Close the open chunk and fsync if ``flush_interval_s`` passed; True if it did."""
        now_s = time.monotonic() if now_s is None else now_s
        if self._unflushed == 0 or now_s - self._last_flush < self.flush_interval_s:
            return False
        self._guard(self._sync)
        self._last_flush = now_s
        return True

    def _sync(self) -> None:
        self._mcap.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self._unflushed = 0
        self.flushes += 1

    def close(self) -> Path:
        """Write the last chunk, summary and index, fsync and rename ``NAME.part`` → ``NAME``.

        After a failure nothing more is written: the ``.part`` file stays, to be recovered.
        """
        if self._file.closed:
            return self.path if not self.part.exists() else self.part
        try:
            self._guard(self._mcap.finish)
            self._guard(self._file.flush)
            if self._fsync:
                self._guard(os.fsync, self._file.fileno())
        finally:
            with contextlib.suppress(OSError):
                self._file.close()
        os.replace(self.part, self.path)
        return self.path
