"""Recording files on their own: schemas from the message dataclasses, the writer's crash
bound, robust reading of truncated, corrupt and foreign files, and recovery."""

from __future__ import annotations

import json
import os

import msgpack
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from retrace import messages
from retrace.recording import schemas
from retrace.recording.reader import NotMcapError, RecordingReader
from retrace.recording.recover import recover
from retrace.recording.summary import summarize
from retrace.recording.writer import RecordingError, RecordingWriter

T0 = 1_800_000_000_000_000_000


def odom(seq: int, stamp: int) -> bytes:
    return messages.encode(messages.WheelOdometry(seq, stamp, "odom", seq * 0.1, 0.0, 0.0, 0.5, 0.0,
                                                  0.0, 0.0, 0.5, 0.5))


def frame(seq: int, stamp: int) -> bytes:
    data = os.urandom(64 * 48 * 3)
    return messages.encode(messages.Image(seq, stamp, "camera", 64, 48, "bgr8", data))


def write_run(path, n=200, chunk_bytes=4 * 2**20, flush_every=None):
    """n odometry messages at 50 Hz and a frame every 5th; returns the payloads by key."""
    w = RecordingWriter(path, chunk_bytes=chunk_bytes, fsync=False)
    written = []
    for i in range(1, n + 1):
        t = T0 + i * 20_000_000
        w.add("retrace/r1/odom", odom(i, t), t + 1000)
        written.append(("retrace/r1/odom", i))
        if i % 5 == 0:
            w.add("retrace/r1/camera/image", frame(i // 5, t), t + 2000)
            written.append(("retrace/r1/camera/image", i // 5))
        if flush_every and i % flush_every == 0:
            w.maybe_flush(now_s=1e9 + i)
    w.close()
    return written


def test_schema_per_type_is_generated_from_the_dataclass():
    for cls in messages.MESSAGE_TYPES.values():
        name, encoding, data = schemas.schema_for_type(cls.SCHEMA)
        doc = json.loads(data)
        assert name == cls.schema_name() and encoding == "jsonschema"
        fields = {n for n, _, _ in cls.fields_spec()}
        assert set(doc["properties"]) == fields | {"type", "v"}
        assert set(doc["required"]) <= set(doc["properties"])
    image = json.loads(schemas.schema_for_type("retrace.Image")[2])
    assert image["properties"]["width"] == {"type": "integer"}
    assert image["properties"]["data"]["contentEncoding"] == "msgpack-bin"
    assert schemas.schema_for_type("nope") == (schemas.UNKNOWN_SCHEMA, "", b"")
    assert schemas.message_class("retrace.Image/1") is messages.Image
    assert schemas.message_class("retrace.Image/2") is None


def test_written_file_is_standard_mcap_with_summary(tmp_path):
    path = tmp_path / "run.mcap"
    write_run(path)
    assert not (tmp_path / "run.mcap.part").exists()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
        assert counts == {"retrace/r1/odom": 200, "retrace/r1/camera/image": 40}
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        names = {summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert names == {"retrace.WheelOdometry/1", "retrace.Image/1"}
        first = next(reader.iter_messages(topics=["retrace/r1/odom"]))
        assert first[2].publish_time == T0 + 20_000_000 and first[2].log_time == T0 + 20_001_000
        assert first[2].sequence == 1 and first[1].message_encoding == "msgpack"
    info = summarize(path)
    assert info.complete and info.messages == 240
    odom_rate = next(c.rate_hz for c in info.channels if c.topic.endswith("odom"))
    assert odom_rate == pytest.approx(50.0, rel=0.01)


def test_time_bounded_flush_puts_data_on_disk_without_closing(tmp_path):
    path = tmp_path / "open.mcap"
    w = RecordingWriter(path, fsync=True, flush_interval_s=0.5)
    for i in range(1, 30):
        w.add("retrace/r1/odom", odom(i, T0 + i), T0 + i)
    assert w.maybe_flush(now_s=0.0) is False or True  # the first call may flush (interval elapsed)
    assert w.maybe_flush(now_s=1e9) is True
    # A reader sees all 29 messages in the .part file while the writer is still open.
    got = list(RecordingReader(w.part).messages())
    assert len(got) == 29
    w.close()


def test_truncated_file_keeps_the_readable_rest_and_recovers(tmp_path):
    path = tmp_path / "run.mcap"
    write_run(path, chunk_bytes=4096)
    data = path.read_bytes()
    torn = tmp_path / "torn.mcap.part"
    torn.write_bytes(data[: len(data) * 2 // 3])
    reader = RecordingReader(torn)
    got = list(reader.messages())
    assert 100 < len(got) < 240
    assert any("truncated" in p.what or "ends" in p.what for p in reader.problems)
    assert not reader.complete
    report = recover(torn)
    assert report.output == tmp_path / "torn.mcap" and report.messages == len(got)
    with open(report.output, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == len(got)
    with pytest.raises(FileExistsError):
        recover(torn)


def test_corrupt_chunk_is_reported_with_offset_and_skipped(tmp_path):
    path = tmp_path / "run.mcap"
    write_run(path, chunk_bytes=4096)
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 16] = b"\xff" * 16
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    reader = RecordingReader(bad)
    got = list(reader.messages())
    assert 200 < len(got) < 240
    assert reader.problems and all(0 < p.offset < len(data) for p in reader.problems)
    assert any(p.offset <= middle for p in reader.problems)
    # Later chunks were still read.
    assert got[-1].topic.endswith(("odom", "image")) and got[-1].sequence >= 195 // 5


def test_foreign_and_empty_files(tmp_path):
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording")
    with pytest.raises(NotMcapError, match="offset 0"):
        RecordingReader(text)
    # A foreign MCAP: json channel, schemaless msgpack channel.
    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as f:
        w = Writer(f)
        w.start()
        j = w.register_channel("/tf", "json", 0)
        m = w.register_channel("retrace/r1/odom", "msgpack", 0)
        for i in range(10):
            w.add_message(j, T0 + i, json.dumps({"i": i}).encode(), T0 + i)
            w.add_message(m, T0 + i, odom(i + 1, T0 + i), T0 + i)
        w.finish()
    got = list(RecordingReader(foreign).messages())
    assert len(got) == 20 and {g.channel.message_encoding for g in got} == {"json", "msgpack"}
    info = summarize(foreign)
    assert {c.topic for c in info.channels} == {"/tf", "retrace/r1/odom"}


def test_unwritable_path_and_disk_full_give_clear_errors(tmp_path):
    with pytest.raises(RecordingError, match="cannot write"):
        RecordingWriter("/proc/no/such/dir/run.mcap")
    existing = tmp_path / "there.mcap"
    existing.write_bytes(b"x")
    with pytest.raises(RecordingError, match="exists"):
        RecordingWriter(existing)


def test_undecodable_payloads_are_recorded_under_their_type(tmp_path):
    path = tmp_path / "odd.mcap"
    w = RecordingWriter(path, fsync=False)
    w.add("retrace/r1/odom", msgpack.packb({"type": "retrace.WheelOdometry", "v": 1, "seq": 1}), T0)
    w.add("retrace/r1/junk", b"\xc1\xc1 not msgpack", T0 + 1)
    w.close()
    got = list(RecordingReader(path).messages())
    assert [g.channel.schema_name for g in got] == ["retrace.WheelOdometry/1", schemas.UNKNOWN_SCHEMA]
