"""Reads MCAP recordings record by record, so a torn, corrupt or foreign file yields everything
that is readable and a list of what was not, each with its file offset.

The stock seeking reader gives up on a file without a summary and the streaming one stops at
the first bad record (docs/zenoh-mcap.md §4.3). This scanner walks the top-level records itself:
a chunk whose CRC or compression is bad is reported and skipped, a length that runs past the
end of the file is reported as truncation, and after garbage it resynchronises on the next
plausible chunk. Messages come in file order (retrace's recorder writes them in log-time order).
"""

from __future__ import annotations

import dataclasses
import mmap
import struct
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path

import zstandard
from mcap.opcode import Opcode

MAGIC = b"\x89MCAP0\r\n"
_HEADER = struct.Struct("<BQ")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_COMPRESSIONS = ("", "zstd", "lz4")


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower()
    except ValueError:
        return f"opcode 0x{opcode:02x}"


class NotMcapError(ValueError):
    """The file is not an MCAP file at all (bad magic)."""


@dataclasses.dataclass(frozen=True)
class ChannelInfo:
    """A channel of the recording: its key, encodings and schema."""

    id: int
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    metadata: dict[str, str]


@dataclasses.dataclass(frozen=True)
class RecordedMessage:
    """One recorded message: key, times, payload, and where it is in the file."""

    channel: ChannelInfo
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes
    chunk_offset: int

    @property
    def topic(self) -> str:
        return self.channel.topic


@dataclasses.dataclass(frozen=True)
class Problem:
    """Something unreadable: file offset and a one-line reason."""

    offset: int
    what: str

    def __str__(self) -> str:
        return f"offset {self.offset}: {self.what}"


class _MalformedError(Exception):
    """A malformed record inside the scanner."""


def _string(buf: memoryview | bytes, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > len(buf):
        raise _MalformedError("string runs past its record")
    return bytes(buf[pos:pos + n]).decode("utf-8", "replace"), pos + n


def _bytes(buf: memoryview | bytes, pos: int) -> tuple[bytes, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > len(buf):
        raise _MalformedError("bytes run past their record")
    return bytes(buf[pos:pos + n]), pos + n


def _string_map(buf: memoryview | bytes, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise _MalformedError("map runs past its record")
    pos += 4
    out: dict[str, str] = {}
    while pos < end:
        key, pos = _string(buf, pos)
        value, pos = _string(buf, pos)
        out[key] = value
    return out, end


class RecordingReader:
    """A recording opened for robust reading. ``problems`` fills up as the file is read."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.problems: list[Problem] = []
        self.metadata: dict[str, dict[str, str]] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.complete = False  # a footer was reached: the file was closed properly
        self._schemas: dict[int, tuple[str, str, bytes]] = {}
        self._pending_channels: dict[int, tuple[str, str, int, dict[str, str]]] = {}
        with open(self.path, "rb") as f:
            head = f.read(len(MAGIC))
        if head != MAGIC:
            raise NotMcapError(f"{self.path}: not an MCAP file (offset 0: bad magic {head[:8]!r})")

    # ------------------------------------------------------------------ records
    def _schema(self, buf: memoryview | bytes) -> None:
        (schema_id,) = _U16.unpack_from(buf, 0)
        name, pos = _string(buf, 2)
        encoding, pos = _string(buf, pos)
        data, _ = _bytes(buf, pos)
        self._schemas[schema_id] = (name, encoding, data)
        for cid, (topic, msg_enc, sid, meta) in list(self._pending_channels.items()):
            if sid == schema_id:
                self._add_channel(cid, topic, msg_enc, sid, meta)

    def _channel(self, buf: memoryview | bytes) -> None:
        (channel_id,) = _U16.unpack_from(buf, 0)
        (schema_id,) = _U16.unpack_from(buf, 2)
        topic, pos = _string(buf, 4)
        msg_enc, pos = _string(buf, pos)
        meta, _ = _string_map(buf, pos)
        if channel_id in self.channels:
            return
        if schema_id != 0 and schema_id not in self._schemas:
            self._pending_channels[channel_id] = (topic, msg_enc, schema_id, meta)
        self._add_channel(channel_id, topic, msg_enc, schema_id, meta)

    def _add_channel(self, cid: int, topic: str, msg_enc: str, sid: int, meta: dict[str, str]) -> None:
        name, encoding, data = self._schemas.get(sid, ("", "", b""))
        self.channels[cid] = ChannelInfo(cid, topic, msg_enc, name, encoding, data, meta)
        if sid == 0 or sid in self._schemas:
            self._pending_channels.pop(cid, None)

    def _message(self, buf: memoryview | bytes, chunk_offset: int, where: int) -> RecordedMessage | None:
        if len(buf) < 22:
            raise _MalformedError("message record too short")
        (channel_id,) = _U16.unpack_from(buf, 0)
        (sequence,) = _U32.unpack_from(buf, 2)
        (log_time,) = _U64.unpack_from(buf, 6)
        (publish_time,) = _U64.unpack_from(buf, 14)
        channel = self.channels.get(channel_id)
        if channel is None:
            self.problems.append(Problem(where, f"message on unknown channel id {channel_id} skipped"))
            return None
        return RecordedMessage(channel, log_time, publish_time, sequence, bytes(buf[22:]), chunk_offset)

    def _chunk_records(self, content: memoryview, offset: int, window: tuple[int, int] | None,
                       want: Callable[[ChannelInfo], bool] | None) -> Iterator[RecordedMessage]:
        start_t, end_t = _U64.unpack_from(content, 0)[0], _U64.unpack_from(content, 8)[0]
        (size,) = _U64.unpack_from(content, 16)
        (crc,) = _U32.unpack_from(content, 24)
        compression, pos = _string(content, 28)
        (data_len,) = _U64.unpack_from(content, pos)
        pos += 8
        if pos + data_len > len(content):
            raise _MalformedError("chunk data runs past its record")
        if window is not None and (end_t < window[0] or start_t >= window[1]):
            return  # nothing in the requested time window: not even decompressed
        raw = content[pos:pos + data_len]
        try:
            if compression == "zstd":
                data = zstandard.ZstdDecompressor().decompress(raw, max_output_size=size)
            elif compression == "lz4":
                import lz4.frame  # optional dependency of mcap

                data = lz4.frame.decompress(bytes(raw))
            elif compression == "":
                data = bytes(raw)
            else:
                raise _MalformedError(f"unknown chunk compression {compression!r}")
        except _MalformedError:
            raise
        except Exception as exc:
            raise _MalformedError(f"chunk does not decompress ({type(exc).__name__}: {exc})") from None
        if len(data) != size:
            raise _MalformedError(f"chunk decompressed to {len(data)} B, header says {size} B")
        if crc and zlib.crc32(data) != crc:
            raise _MalformedError("chunk CRC mismatch (corrupt data)")
        view = memoryview(data)
        inner = 0
        while inner < len(view):
            if inner + 9 > len(view):
                raise _MalformedError(f"torn record at chunk byte {inner}")
            opcode, length = _HEADER.unpack_from(view, inner)
            body = view[inner + 9:inner + 9 + length]
            if len(body) != length:
                raise _MalformedError(f"record at chunk byte {inner} runs past the chunk")
            if opcode == Opcode.MESSAGE:
                if want is None or (len(body) >= 2 and self._wanted(body, want)):
                    msg = self._message(body, offset, offset)
                    if msg is not None and (window is None or window[0] <= msg.log_time_ns < window[1]):
                        yield msg
            elif opcode == Opcode.SCHEMA:
                self._schema(body)
            elif opcode == Opcode.CHANNEL:
                self._channel(body)
            inner += 9 + length

    def _wanted(self, body: memoryview, want: Callable[[ChannelInfo], bool]) -> bool:
        channel = self.channels.get(_U16.unpack_from(body, 0)[0])
        return channel is None or want(channel)

    def _resync(self, buf: mmap.mmap, pos: int, size: int) -> int | None:
        """Offset of the next plausible chunk record after ``pos`` (None if there is none)."""
        candidate = pos
        while True:
            candidate = buf.find(bytes([Opcode.CHUNK]), candidate + 1)
            if candidate < 0 or candidate + 9 + 40 > size:
                return None
            (length,) = _U64.unpack_from(buf, candidate + 1)
            if candidate + 9 + length > size or length < 40:
                continue
            try:
                compression, cpos = _string(buf[candidate + 9:candidate + 9 + min(length, 64)], 28)
            except (_MalformedError, struct.error):
                continue
            if compression not in _COMPRESSIONS:
                continue
            (data_len,) = _U64.unpack_from(buf, candidate + 9 + cpos)
            if cpos + 8 + data_len == length:
                return candidate

    # ------------------------------------------------------------------ public
    def summary_channels(self) -> list[ChannelInfo]:
        """Channels from the summary section of a complete file (fast), else from a full scan."""
        try:
            from mcap.reader import make_reader

            with open(self.path, "rb") as f:
                summary = make_reader(f).get_summary()
            if summary is not None and summary.channels:
                out = []
                for ch in summary.channels.values():
                    schema = summary.schemas.get(ch.schema_id)
                    out.append(ChannelInfo(ch.id, ch.topic, ch.message_encoding,
                                           schema.name if schema else "", schema.encoding if schema else "",
                                           bytes(schema.data) if schema else b"", dict(ch.metadata)))
                return out
        except Exception:  # no or damaged summary: fall back to reading every record
            pass
        for _ in self.messages(lambda _ch: False):
            pass
        return list(self.channels.values())

    def time_range(self) -> tuple[int, int] | None:
        """(first, last) log time from chunk headers and unchunked messages, without
        decompressing anything; None if no readable record holds a message."""
        first, last = None, None
        with open(self.path, "rb") as f:
            size = f.seek(0, 2)
            pos = len(MAGIC)
            while pos + 9 <= size:
                f.seek(pos)
                opcode, length = _HEADER.unpack(f.read(9))
                if pos + 9 + length > size or opcode in (Opcode.DATA_END, Opcode.FOOTER):
                    break
                if opcode in (Opcode.CHUNK, Opcode.MESSAGE):
                    head = f.read(22)
                    if opcode == Opcode.CHUNK and len(head) >= 16:
                        lo, hi = _U64.unpack_from(head, 0)[0], _U64.unpack_from(head, 8)[0]
                    elif len(head) >= 22:
                        lo = hi = _U64.unpack_from(head, 6)[0]
                    else:
                        break
                    first = lo if first is None else min(first, lo)
                    last = hi if last is None else max(last, hi)
                pos += 9 + length
        return None if first is None or last is None else (first, last)

    def messages(
        self,
        want: Callable[[ChannelInfo], bool] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[RecordedMessage]:
        """Every readable message in file order, optionally only channels ``want`` accepts and
        log times in ``[start_ns, end_ns)``. Unreadable parts are appended to ``problems``."""
        window = None
        if start_ns is not None or end_ns is not None:
            window = (start_ns or 0, end_ns if end_ns is not None else 2**64)
        if want is not None:  # asked once per channel, not once per message
            asked, verdicts = want, {}

            def want(channel: ChannelInfo) -> bool:
                verdict = verdicts.get(channel.id)
                if verdict is None:
                    verdict = verdicts[channel.id] = asked(channel)
                return verdict

        self.problems.clear()
        with open(self.path, "rb") as f:
            size = f.seek(0, 2)
            if size <= len(MAGIC):
                self.problems.append(Problem(size, "file holds no records"))
                return
            buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
            try:
                yield from self._scan(buf, size, window, want)
            finally:
                buf.close()

    def _scan(self, buf: mmap.mmap, size: int, window: tuple[int, int] | None,
              want: Callable[[ChannelInfo], bool] | None) -> Iterator[RecordedMessage]:
        pos = len(MAGIC)
        while pos < size:
            if pos + 9 > size:
                self.problems.append(Problem(pos, f"file ends inside a record header ({size - pos} B left)"))
                return
            opcode, length = _HEADER.unpack_from(buf, pos)
            if pos + 9 + length > size:
                what = (f"truncated (or a corrupt length): {_opcode_name(opcode)} record of {length} B, "
                        f"only {size - pos - 9} B left")
                nxt = self._resync(buf, pos, size)
                if nxt is None:
                    self.problems.append(Problem(pos, what + "; the rest of the file is unreadable"))
                    return
                self.problems.append(Problem(pos, what + f"; skipped {nxt - pos} B to the next chunk"))
                pos = nxt
                continue
            content = memoryview(buf[pos + 9:pos + 9 + length])  # a copy: the map can close
            try:
                if opcode == Opcode.CHUNK:
                    yield from self._chunk_records(content, pos, window, want)
                elif opcode == Opcode.MESSAGE:
                    if want is None or self._wanted(content, want):
                        msg = self._message(content, pos, pos)
                        if msg is not None and (window is None or window[0] <= msg.log_time_ns < window[1]):
                            yield msg
                elif opcode == Opcode.SCHEMA:
                    self._schema(content)
                elif opcode == Opcode.CHANNEL:
                    self._channel(content)
                elif opcode == Opcode.METADATA:
                    name, mpos = _string(content, 0)
                    self.metadata[name], _ = _string_map(content, mpos)
                elif opcode == Opcode.DATA_END:
                    self.complete = True  # the summary section follows; its data is repeated
                    return
                elif opcode == Opcode.FOOTER:
                    self.complete = True
                    return
            except (_MalformedError, struct.error) as exc:
                self.problems.append(Problem(pos, f"{_opcode_name(opcode)} record skipped: {exc}"))
            pos += 9 + length
        self.problems.append(Problem(size, "file ends without a data-end record (not closed properly)"))
