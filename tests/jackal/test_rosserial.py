"""rosserial v2 framing against the reference's hex test vectors (docs/jackal-rosserial.md §3.3), and
the streaming parser's resync on garbage, bad checksums, fake headers and split input."""

from __future__ import annotations

import random

import pytest

from retrace.jackal import jackal_messages as jm
from retrace.jackal import rosserial
from retrace.jackal.rosserial import Frame, FrameParser, encode_frame

# Test vectors, copied from docs/jackal-rosserial.md §3.3.
VECTORS = {
    "request topics": (0, b"", "FF FE 00 00 FF 00 00 FF"),
    "tx stop": (11, b"", "FF FE 00 00 FF 0B 00 F4"),
    "time request": (10, jm.Time(0, 0).encode(), "FF FE 08 00 F7 0A 00 00 00 00 00 00 00 00 00 F5"),
    "time reply": (10, jm.Time(1700000000, 500000000).encode(),
                   "FF FE 08 00 F7 0A 00 00 F1 53 65 00 65 CD 1D FD"),
    "drive ±10": (100, jm.Drive(0, 10.0, -10.0).encode(), "FF FE 09 00 F6 64 00 00 00 00 20 41 00 00 20 C1 59"),
    "drive zero": (100, jm.Drive(0, 0.0, 0.0).encode(), "FF FE 09 00 F6 64 00 00 00 00 00 00 00 00 00 00 9B"),
    "bool": (101, jm.Bool(True).encode(), "FF FE 01 00 FE 65 00 01 99"),
    "topic info": (1, jm.TopicInfo(100, "cmd_drive", "jackal_msgs/Drive", jm.MD5_DRIVE, 512).encode(),
                   "FF FE 4C 00 B3 01 00 64 00 09 00 00 00 63 6D 64 5F 64 72 69 76 65 11 00 00 00"
                   " 6A 61 63 6B 61 6C 5F 6D 73 67 73 2F 44 72 69 76 65 20 00 00 00 36 30 31 63 66"
                   " 30 39 37 63 64 34 37 63 31 37 34 35 39 30 63 33 36 36 63 36 64 64 64 35 66 62"
                   " 33 00 02 00 00 43"),
}


@pytest.mark.parametrize("name", sorted(VECTORS))
def test_encoder_matches_reference_vectors(name: str) -> None:
    topic, payload, hex_text = VECTORS[name]
    assert encode_frame(topic, payload) == bytes.fromhex(hex_text)


@pytest.mark.parametrize("name", sorted(VECTORS))
def test_parser_accepts_reference_vectors(name: str) -> None:
    topic, payload, hex_text = VECTORS[name]
    parser = FrameParser()
    assert parser.feed(bytes.fromhex(hex_text)) == [Frame(topic, payload)]
    assert parser.pending_bytes == 0 and parser.counts["resyncs"] == 0


def test_checksums_follow_the_acceptance_rule() -> None:
    for n in (0, 1, 9, 76, 255, 256, 1023):
        assert ((n & 0xFF) + (n >> 8) + rosserial.length_checksum(n)) % 256 == 255
    payload = bytes(range(200))
    assert (0x64 + 0 + sum(payload) + rosserial.body_checksum(100, payload)) % 256 == 255


def test_byte_by_byte_feeding_gives_the_same_frames() -> None:
    stream = b"".join(bytes.fromhex(h) for _, _, h in VECTORS.values())
    parser = FrameParser()
    frames = [f for byte in stream for f in parser.feed(bytes([byte]))]
    assert [(f.topic_id, f.payload) for f in frames] == [(t, p) for t, p, _ in VECTORS.values()]


def test_bad_body_checksum_drops_only_that_frame() -> None:
    good = encode_frame(125, b"hello")
    bad = bytearray(encode_frame(126, b"world"))
    bad[-1] ^= 0x01
    parser = FrameParser()
    assert parser.feed(good + bytes(bad) + good) == [Frame(125, b"hello")] * 2
    assert parser.counts["body_checksum_errors"] == 1 and parser.counts["resyncs"] == 1


def test_bad_length_checksum_resyncs() -> None:
    bad = bytearray(encode_frame(126, b"world"))
    bad[4] ^= 0x10
    parser = FrameParser()
    assert parser.feed(bytes(bad) + encode_frame(7, b"x")) == [Frame(7, b"x")]
    assert parser.counts["length_checksum_errors"] == 1


def test_fake_header_in_garbage_does_not_swallow_the_next_frame() -> None:
    """A fake header that claims 300 bytes: the parser re-hunts after it, not past it."""
    fake = bytes((0xFF, 0xFE, 0x2C, 0x01, rosserial.length_checksum(300))) + b"\x01\x02"
    real = [encode_frame(125, bytes([i]) * 20) for i in range(20)]
    parser = FrameParser()
    frames = parser.feed(fake + b"".join(real))
    assert frames == [Frame(125, bytes([i]) * 20) for i in range(20)]
    assert parser.counts["resyncs"] == 1


def test_ff_ff_fe_and_garbage_between_frames() -> None:
    parser = FrameParser()
    data = b"\x00\x13\x11\xff" + encode_frame(10, b"\0" * 8) + b"\xff\xff\x7f\x03\x0a" + encode_frame(0)
    assert [f.topic_id for f in parser.feed(data)] == [10, 0]
    assert parser.counts["bad_version"] >= 1 and parser.counts["garbage_bytes"] >= 8


def test_oversize_frames_resync() -> None:
    n = rosserial.MAX_PAYLOAD_BYTES + 1
    header = bytes((0xFF, 0xFE, n & 0xFF, n >> 8, rosserial.length_checksum(n)))
    parser = FrameParser()
    assert parser.feed(header + encode_frame(125, b"ok")) == [Frame(125, b"ok")]
    assert parser.counts["oversize"] == 1
    # and 1023 bytes, the server's buffer, are accepted
    big = bytes(random.Random(1).randrange(256) for _ in range(1023))
    assert parser.feed(encode_frame(300, big)) == [Frame(300, big)]


def test_fuzzed_streams_never_raise_and_recover() -> None:
    """Random bytes (with sync bytes salted in) around valid frames: every valid frame that is not
    overlapped by a random fake frame comes out, and the parser never raises or grows unbounded."""
    rng = random.Random(42)
    parser = FrameParser()
    sent, got = 0, 0
    for _ in range(300):
        junk = bytearray(rng.randrange(256) for _ in range(rng.randrange(0, 60)))
        for _ in range(rng.randrange(3)):
            junk.insert(rng.randrange(len(junk) + 1), 0xFF)
        payload = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 100)))
        data = bytes(junk) + encode_frame(rng.randrange(100, 200), payload)
        sent += 1
        cut = rng.randrange(len(data) + 1)
        got += len(parser.feed(data[:cut])) + len(parser.feed(data[cut:]))
        assert parser.pending_bytes <= rosserial.MAX_PAYLOAD_BYTES + rosserial.OVERHEAD_BYTES
    got += len(parser.feed(b"\0" * 2000))
    assert got >= sent * 0.9
    assert parser.counts["resyncs"] > 0


def test_encode_rejects_impossible_frames() -> None:
    with pytest.raises(ValueError):
        encode_frame(70000, b"")
    with pytest.raises(ValueError):
        encode_frame(1, b"\0" * 70000)
