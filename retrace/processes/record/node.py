"""``retrace record [KEYS…] -o FILE.mcap``: record the namespace (or the given key expressions).

Zenoh callbacks only stamp the receive time and append to a bounded queue (never block, never
write); a writer thread drains it into :class:`RecordingWriter`, which closes a chunk and fsyncs
at least every ``--flush-interval`` seconds. A full queue drops the newest message and counts it.
SIGINT/SIGTERM drain the queue and close a complete file; a write failure (disk full) is
reported in one line, and the file so far is kept as ``FILE.mcap.part`` for recovery.
"""

from __future__ import annotations

import argparse
import collections
import sys
import threading
import time
from pathlib import Path

from retrace.recording.writer import (
    DEFAULT_CHUNK_BYTES,
    DEFAULT_FLUSH_INTERVAL_S,
    RecordingError,
    RecordingWriter,
)
from retrace.runtime.arguments import (
    ArgumentParser,
    key_expression,
    non_negative_float,
    output_path,
    positive_float,
)
from retrace.runtime.help_text import plain
from retrace.runtime.node import InputSpec, Node, NodeSpec
from retrace.runtime.pace import PaceReporter
from retrace.runtime.process import add_process_arguments

DEFAULT_DIRECTORY = Path("recordings")


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the recorder."""
    parser = ArgumentParser(prog="retrace record", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("keys", nargs="*", metavar="KEY", type=key_expression,
                        help="key expressions relative to retrace/<robot>/ (default: everything, the processes' "
                             "log lines on @log/** included)")
    parser.add_argument("-o", "--output", default=None, metavar="FILE.mcap", type=output_path,
                        help="output file (default: recordings/<robot>-<date>-<time>.mcap)")
    parser.add_argument("--chunk-mb", type=positive_float, default=DEFAULT_CHUNK_BYTES / 2**20,
                        help="largest MCAP chunk before compression, MiB (default %(default)s)")
    parser.add_argument("--flush-interval", type=positive_float, default=DEFAULT_FLUSH_INTERVAL_S, metavar="SECONDS",
                        help="close the chunk and fsync at least this often: the most a crash loses")
    parser.add_argument("--queue-mb", type=positive_float, default=512.0,
                        help="writer queue bound, MiB; beyond it messages are dropped and counted")
    parser.add_argument("--duration", type=non_negative_float, default=0.0, metavar="SECONDS",
                        help="stop after SECONDS (0: until SIGINT/SIGTERM)")
    add_process_arguments(parser, default_name="record")
    return parser


SPEC = NodeSpec(
    name="record", parser=build_parser, paced=True,
    about="records the namespace (or the given key expressions) to an MCAP file",
    inputs=(InputSpec("{keys}", None, "every data stream and every process's log lines, or the KEYs given",
                      optional=True, default=("**", "@log/**")),),
)


class BoundedQueue:
    """FIFO of (key, payload, receive time) bounded in bytes; a full queue refuses (drop newest).

    The receive time is taken under the queue's lock, so queue order is log-time order.
    """

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self._items: collections.deque[tuple[str, bytes, int]] = collections.deque()
        self._bytes = 0
        self._cond = threading.Condition()
        self.dropped = 0
        self.peak_bytes = 0

    def offer(self, key: str, payload: bytes) -> bool:
        """Append; False (and counted as dropped) if it would exceed the bound."""
        with self._cond:
            if self._bytes + len(payload) > self.max_bytes:
                self.dropped += 1
                return False
            self._items.append((key, payload, time.time_ns()))
            self._bytes += len(payload)
            self.peak_bytes = max(self.peak_bytes, self._bytes)
            self._cond.notify()
            return True

    def take(self, timeout_s: float) -> tuple[str, bytes, int] | None:
        """The oldest item, waiting up to ``timeout_s``; None if still empty."""
        with self._cond:
            if not self._items and not self._cond.wait(timeout_s):
                return None
            if not self._items:
                return None
            item = self._items.popleft()
            self._bytes -= len(item[1])
            return item

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)


def default_output(robot: str) -> Path:
    """``recordings/<robot>-YYYYmmdd-HHMMSS.mcap``."""
    return DEFAULT_DIRECTORY / f"{robot}-{time.strftime('%Y%m%d-%H%M%S')}.mcap"


def main(argv: list[str] | None = None) -> int:
    """Record until SIGINT/SIGTERM, --duration or a write failure; exit 1 on failure."""
    args = build_parser().parse_args(argv)
    output = args.output or default_output(args.robot)
    if not args.output:
        try:
            output.parent.mkdir(exist_ok=True)
        except OSError as exc:
            print(f"retrace record: cannot create {output.parent}: {exc.strerror or exc}", file=sys.stderr)
            return 1
    runtime = Node(SPEC, args)
    log = runtime.log
    try:
        writer = RecordingWriter(
            output, chunk_bytes=int(args.chunk_mb * 2**20), flush_interval_s=args.flush_interval,
            metadata={"robot": runtime.keys.robot, "keys": " ".join(args.keys) or "**",
                      "started_ns": str(time.time_ns()), "recorder": runtime.name},
        )
    except RecordingError as exc:
        print(f"retrace record: {exc.strerror}", file=sys.stderr)
        runtime.close()
        return 1
    queue = BoundedQueue(int(args.queue_mb * 2**20))
    recording = threading.Event()
    recording.set()
    last_seq: dict[str, int] = {}
    failure: list[str] = []

    def on_sample(key: str, payload: bytes, _encoding: str) -> None:
        if recording.is_set() and not queue.offer(key, payload):
            runtime.counters.add("dropped")

    def write_loop() -> None:
        while True:
            item = queue.take(0.05)
            try:
                if item is not None:
                    key, payload, log_time = item
                    seq = writer.add(key, payload, log_time)
                    previous = last_seq.get(key)
                    if previous is not None and seq > previous + 1:
                        runtime.counters.add("seq_gaps", seq - previous - 1)
                    last_seq[key] = seq
                    runtime.counters.add("recorded")
                    runtime.counters.add("recorded_bytes", len(payload))
                writer.maybe_flush()
            except RecordingError as exc:
                failure.append(exc.strerror or str(exc))
                log.error("%s", exc.strerror)
                recording.clear()
                runtime.stop()
                return
            if item is None and not recording.is_set() and len(queue) == 0:
                return

    thread = threading.Thread(target=write_loop, name="mcap-writer", daemon=True)
    thread.start()
    keys = runtime.subscribe_raw("{keys}", on_sample)  # by default the processes' log lines too
    runtime.info.update({"output": str(output), "keys": " ".join(keys)})
    PaceReporter(runtime)  # a lockstep simulator starts once it records, so nothing is missed
    runtime.state = "recording"
    started = time.monotonic()
    log.info("recording %s into %s", ", ".join(keys), writer.part)
    try:
        runtime.wait(args.duration if args.duration > 0 else None)
    finally:
        recording.clear()
        thread.join()
        elapsed = max(time.monotonic() - started, 1e-9)
        counters = runtime.counters.snapshot()
        stats = {
            "received": counters.get("received", 0), "recorded": writer.messages,
            "dropped": queue.dropped, "seq_gaps": counters.get("seq_gaps", 0),
            "bytes": writer.bytes, "duration_s": round(elapsed, 3),
        }
        path: Path | None = None
        if not failure:
            try:
                writer.add_metadata("recorder_stats", {k: str(v) for k, v in stats.items()})
                path = writer.close()
            except RecordingError as exc:
                failure.append(exc.strerror or str(exc))
        runtime.close()
    mb = writer.bytes / 1e6
    print(f"retrace record: {writer.messages} messages, {mb:.1f} MB in {elapsed:.1f} s "
          f"({mb / elapsed:.1f} MB/s, {writer.messages / elapsed:.0f} msg/s), dropped {queue.dropped}, "
          f"sequence gaps {stats['seq_gaps']}, peak queue {queue.peak_bytes / 1e6:.1f} MB", file=sys.stderr)
    if failure:
        print(f"retrace record: {failure[0]}", file=sys.stderr)
        return 1
    print(f"retrace record: wrote {path}", file=sys.stderr)
    return 0
