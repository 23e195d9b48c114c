"""The attachment rmw_zenoh puts on every sample, and its receivers' view of sequence numbers.

33 bytes, little-endian: sequence number (int64, from 1 per publisher), source timestamp (int64,
ns since the UNIX epoch, the publisher's system clock), one length byte (16) and the 16-byte
publisher GID. This is what zenoh-ext's serializer makes of (int64, int64, 16-byte array). An
rmw_zenoh subscriber drops a sample that has no attachment, so every sample carries these bytes.
"""

from __future__ import annotations

import dataclasses
import struct

GID_BYTES = 16
ATTACHMENT_BYTES = 8 + 8 + 1 + GID_BYTES
_LAYOUT = struct.Struct("<qqB16s")


class AttachmentError(ValueError):
    """Bytes that are not an rmw_zenoh attachment; the text says why."""


@dataclasses.dataclass(frozen=True)
class Attachment:
    """Sequence number, source timestamp and publisher GID of one sample."""

    sequence_number: int
    source_timestamp_ns: int
    gid: bytes

    def encode(self) -> bytes:
        """The 33 bytes on the wire."""
        if len(self.gid) != GID_BYTES:
            raise AttachmentError(f"a GID has {GID_BYTES} bytes, not {len(self.gid)}")
        return _LAYOUT.pack(self.sequence_number, self.source_timestamp_ns, GID_BYTES, self.gid)


def decode_attachment(data: bytes | bytearray | memoryview) -> Attachment:
    """The attachment in ``data``; bytes after the 33 are ignored, as rmw_zenoh does."""
    raw = bytes(data)
    if len(raw) < ATTACHMENT_BYTES:
        raise AttachmentError(f"attachment of {len(raw)} B, rmw_zenoh's has {ATTACHMENT_BYTES}")
    sequence, stamp, gid_length, gid = _LAYOUT.unpack_from(raw)
    if gid_length != GID_BYTES:
        raise AttachmentError(f"GID length byte is {gid_length}, not {GID_BYTES}")
    return Attachment(sequence, stamp, gid)


class SequenceTracker:
    """Lost and repeated samples per publisher GID, from the attachments' sequence numbers."""

    def __init__(self) -> None:
        self._last: dict[bytes, int] = {}
        self.lost = 0
        self.repeated = 0

    def see(self, attachment: Attachment) -> int:
        """Account for one sample; the number of samples missing before it (0 if none)."""
        last = self._last.get(attachment.gid)
        self._last[attachment.gid] = max(attachment.sequence_number, last or 0)
        if last is None:
            return 0
        if attachment.sequence_number <= last:
            self.repeated += 1
            return 0
        missing = attachment.sequence_number - last - 1
        self.lost += missing
        return missing
