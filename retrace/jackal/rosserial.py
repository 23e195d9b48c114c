"""rosserial protocol v2 framing: encode frames, and a streaming parser that resyncs on garbage.

Frame layout (docs/jackal-rosserial.md §3.1, from rosserial_server ``session.h``)::

    FF FE | len LE16 | 255-(lenL+lenH) | topic LE16 | payload | 255-(topicL+topicH+Σpayload)

The parser is pure (bytes in, frames out, no I/O, no clock). On any bad header or checksum it
re-hunts from the byte after the failed ``FF`` instead of skipping the declared length, so a fake
header inside garbage can never swallow a real frame that follows it.
"""

from __future__ import annotations

import collections
import dataclasses

SYNC = 0xFF
PROTOCOL_V2 = 0xFE
HEADER_BYTES = 7  # sync, version, length (2), length checksum, topic id (2)
OVERHEAD_BYTES = HEADER_BYTES + 1  # + body checksum

# Reserved topic ids (rosserial_msgs/TopicInfo.msg, §3.2).
ID_PUBLISHER = 0
ID_SUBSCRIBER = 1
ID_SERVICE_SERVER = 2
ID_SERVICE_CLIENT = 4
ID_PARAMETER_REQUEST = 6
ID_LOG = 7
ID_TIME = 10
ID_TX_STOP = 11
FIRST_USER_TOPIC_ID = 100

#: Largest payload accepted; rosserial_server's buffer_max is 1023 bytes (§3.1).
MAX_PAYLOAD_BYTES = 1023


def length_checksum(length: int) -> int:
    """The byte after the length: 255 − ((lenL + lenH) mod 256)."""
    return 255 - (((length & 0xFF) + (length >> 8)) % 256)


def body_checksum(topic_id: int, payload: bytes | bytearray | memoryview) -> int:
    """The last byte: 255 − ((topicL + topicH + Σ payload) mod 256)."""
    return 255 - (((topic_id & 0xFF) + (topic_id >> 8) + sum(payload)) % 256)


def encode_frame(topic_id: int, payload: bytes = b"") -> bytes:
    """One complete frame, to be written with a single ``write()`` (ros_lib's 20 ms window)."""
    if not 0 <= topic_id <= 0xFFFF:
        raise ValueError(f"topic id {topic_id} does not fit in uint16")
    n = len(payload)
    if n > 0xFFFF:
        raise ValueError(f"payload of {n} B does not fit a rosserial frame")
    return (
        bytes((SYNC, PROTOCOL_V2, n & 0xFF, n >> 8, length_checksum(n), topic_id & 0xFF, topic_id >> 8))
        + bytes(payload)
        + bytes((body_checksum(topic_id, payload),))
    )


@dataclasses.dataclass(frozen=True)
class Frame:
    """One validated frame: its topic id and raw (still serialised) payload."""

    topic_id: int
    payload: bytes


class FrameParser:
    """Streaming frame parser: :meth:`feed` bytes as they arrive, get whole valid frames back.

    ``counts`` says what was thrown away and why: ``garbage_bytes`` (bytes skipped while hunting
    for a header), ``bad_version``, ``length_checksum_errors``, ``body_checksum_errors``,
    ``oversize``; ``resyncs`` is the number of times a started frame had to be abandoned.
    """

    def __init__(self, max_payload_bytes: int = MAX_PAYLOAD_BYTES) -> None:
        self.max_payload_bytes = max_payload_bytes
        self._buf = bytearray()
        self.counts: collections.Counter[str] = collections.Counter()

    @property
    def pending_bytes(self) -> int:
        """Bytes buffered that do not form a whole frame yet."""
        return len(self._buf)

    def reset(self) -> None:
        """Drop any partial frame (new session, or a client-side frame timeout)."""
        if self._buf:
            self.counts["garbage_bytes"] += len(self._buf)
        self._buf.clear()

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        """Append ``data`` and return every frame that is now complete and valid, in order."""
        self._buf += data
        frames: list[Frame] = []
        buf = self._buf
        start = 0
        while True:
            sync_at = buf.find(SYNC, start)
            if sync_at < 0:
                self.counts["garbage_bytes"] += len(buf) - start
                start = len(buf)
                break
            self.counts["garbage_bytes"] += sync_at - start
            start = sync_at
            if len(buf) - start < 2:
                break
            if buf[start + 1] != PROTOCOL_V2:
                # FF FF may be garbage followed by a real FF FE: re-hunt from the next byte.
                self._drop(start, "bad_version")
                start += 1
                continue
            if len(buf) - start < 5:
                break
            n = buf[start + 2] | (buf[start + 3] << 8)
            if (buf[start + 2] + buf[start + 3] + buf[start + 4]) % 256 != 255:
                self._drop(start, "length_checksum_errors")
                start += 1
                continue
            if n > self.max_payload_bytes:
                self._drop(start, "oversize")
                start += 1
                continue
            end = start + OVERHEAD_BYTES + n
            if len(buf) < end:
                break
            topic_id = buf[start + 5] | (buf[start + 6] << 8)
            payload = bytes(buf[start + HEADER_BYTES:end - 1])
            if (buf[start + 5] + buf[start + 6] + sum(payload) + buf[end - 1]) % 256 != 255:
                self._drop(start, "body_checksum_errors")
                start += 1
                continue
            frames.append(Frame(topic_id, payload))
            self.counts["frames"] += 1
            start = end
        del buf[:start]
        return frames

    def _drop(self, at: int, reason: str) -> None:
        self.counts[reason] += 1
        self.counts["resyncs"] += 1
        self.counts["garbage_bytes"] += 1  # the FF that started the abandoned frame
