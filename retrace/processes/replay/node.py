"""``retrace replay FILE``: publish a recording back onto Zenoh with its original timing.

Payloads go out unchanged on their keys, remapped into this process's namespace (``--robot
sim`` replays a robot's run into ``sim``). The recorded time is published on ``sim/clock`` so
processes started with ``--sim-time`` follow it. Before starting (and after each ``--loop``) the
replayer waits for subscribers. ``retrace replay-control pause|resume|step|rate`` drives it
through the ``@srv/replay/control`` service. ``--rate 0`` plays as fast as the subscribers keep
up: publishers use congestion control BLOCK, so a slow link pushes back instead of dropping.

``--check`` is the planner's regression tool. It starts the planner the recording names
(``planner/setup``: the route, checked by its digest, and every setting; ``--route`` if the folder
moved), unless one is already running in the namespace, and replays the inputs into it as fast as
it takes them, in stamp order, which is the order the planner handles them in (it takes each
frame after the odometry a reorder window past it). Frames the live planner took late are sent
where it took them (after the odometry it names), frames it skipped are not sent, so the replay
meets the same inputs in the same order. Lockstep on frames is flow control only: before a
frame, wait until the outputs of all but the last few frames are back. The recorded outputs
(``planner/reference``, ``planner/correction``) are compared with the recomputed ones; the first
difference is printed with the input it answers; exit 1 if any.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import math
import sys
import threading
import time
from collections import defaultdict
from typing import Any

import zenoh

from retrace import messages
from retrace.bus import keys as keymod
from retrace.recording import schemas
from retrace.recording.check import FrameSchedule, compare_outputs
from retrace.recording.check_planner import CheckedPlanner, CheckError
from retrace.recording.reader import ChannelInfo, NotMcapError, RecordingReader
from retrace.recording.replay import (
    PlaybackClock,
    ReplayOptions,
    progress_line,
    relative_key,
    remap_key,
    reorder_by_stamp,
    selected,
    speed_line,
    time_window,
)
from retrace.runtime.arguments import ArgumentParser, key_expression, non_negative_float, positive_float
from retrace.runtime.help_text import plain
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec, ServiceSpec, When, option
from retrace.runtime.process import add_process_arguments

DEFAULT_OUTPUTS = (keymod.PLANNER_REFERENCE, keymod.PLANNER_CORRECTION)
#: What --check replays unless -k says otherwise: the planner's inputs.
CHECK_INPUTS = (keymod.ODOM, keymod.CAMERA_IMAGE)
#: --check: frames whose outputs may still be outstanding when the next frame goes out (the
#: planner queues 16 frames; a few in flight keep it busy without waiting on each round trip).
LOCKSTEP_WINDOW = 12
#: --check: a frame's outputs are given up on (reported missing) once none came for this long.
LOCKSTEP_QUIET_S = 0.1


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the replayer."""
    parser = ArgumentParser(prog="retrace replay", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", help="MCAP recording (a torn .part file works too)")
    parser.add_argument("--rate", type=non_negative_float, default=None,
                        help="playback rate (1 = real time, 0 = as fast as subscribers keep up; "
                             "default 1, or 0 with --check)")
    parser.add_argument("--loop", action="store_true", help="start over at the end")
    parser.add_argument("--start", type=non_negative_float, default=0.0, metavar="SECONDS",
                        help="start this far into the recording")
    parser.add_argument("--end", type=positive_float, default=None, metavar="SECONDS",
                        help="stop this far into the recording")
    parser.add_argument("-k", "--keys", action="append", default=[], metavar="KEY", type=key_expression,
                        help="replay only keys matching (relative, e.g. odom, camera/*); repeatable")
    parser.add_argument("-x", "--exclude", action="append", default=[], metavar="KEY", type=key_expression,
                        help="do not replay keys matching; repeatable")
    parser.add_argument("--keep-namespace", action="store_true",
                        help="publish on the recorded keys instead of remapping into --robot")
    parser.add_argument("--wait-for", action="append", default=[], metavar="KEY",
                        help="wait until these (relative) keys have subscribers; default: any key")
    parser.add_argument("--wait-timeout", type=non_negative_float, default=10.0, metavar="SECONDS",
                        help="start anyway after this long without subscribers (default 10)")
    parser.add_argument("--no-clock", action="store_true", help="do not publish sim/clock")
    parser.add_argument("--clock-hz", type=positive_float, default=50.0, help="sim/clock rate in recorded time")
    parser.add_argument("--start-paused", action="store_true", help="wait for `replay-control resume`")
    progress = parser.add_mutually_exclusive_group()
    progress.add_argument("--progress", action="store_true", help="progress bar even if stderr is no tty")
    progress.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--check", action="store_true",
                        help="compare the planner's recomputed outputs with the recorded ones")
    parser.add_argument("--outputs", action="append", default=[], metavar="KEY",
                        help="output keys for --check (default planner/reference, planner/correction)")
    parser.add_argument("--lockstep", action="append", default=[], metavar="KEY",
                        help="before each message on KEY wait until the outputs recorded for all "
                             f"but the last {LOCKSTEP_WINDOW} such messages are back (default with "
                             "--check: camera/image, the planner's queued input)")
    parser.add_argument("--order", choices=["log", "stamp"], default=None,
                        help="send in receive (log) order or stamp order (default: log; stamp with --check)")
    parser.add_argument("--check-timeout", type=positive_float, default=2.0, metavar="SECONDS",
                        help="--check: longest wait for the outputs of one input")
    parser.add_argument("--tolerance", type=non_negative_float, default=0.0,
                        help="--check: absolute tolerance on floats (default 0: identical)")
    parser.add_argument("--planner", choices=["auto", "start", "running"], default="auto",
                        help="--check: start the planner the recording names (start), use one already "
                             "running in the namespace (running), or start one unless one runs (auto)")
    parser.add_argument("--route", default=None, metavar="DIR",
                        help="--check: the route folder, if it is no longer where the recording says")
    add_process_arguments(parser, default_name="replay")
    return parser


SPEC = NodeSpec(
    name="replay", parser=build_parser,
    about="publishes a recording back onto the bus with its timing (--check: and compares the planner's outputs)",
    inputs=(InputSpec("{outputs}", None, "the recomputed outputs of the planner it checks", optional=True,
                      when=option("check"), default=DEFAULT_OUTPUTS),),
    outputs=(
        OutputSpec("{keys}", None, "as recorded", "the recording's messages on their keys", default=("**",)),
        OutputSpec(keymod.SIM_CLOCK, messages.Clock, "--clock-hz of recorded time", "the recording's time",
                   when=When("without --no-clock", lambda args: not args.no_clock)),
    ),
    services=(ServiceSpec("@srv/replay/control", "pause, resume, step, change the rate", "retrace replay-control"),),
)


def parse_control(payload: bytes | None) -> dict[str, str]:
    """``b"cmd=step;n=3"`` → ``{"cmd": "step", "n": "3"}`` (the control request's payload form)."""
    if not payload:
        return {}
    pairs = (item.partition("=") for item in payload.decode("utf-8", "replace").split(";") if item)
    return {k.strip(): v.strip() for k, _, v in pairs}


class Replayer:
    """Publishing state of one replay: publishers per key, playback clock, control, counters."""

    def __init__(self, runtime: Node, args: argparse.Namespace) -> None:
        self.runtime, self.args = runtime, args
        self.bus = runtime.bus
        rate = args.rate if args.rate is not None else (0.0 if args.check else 1.0)
        self.outputs = tuple(args.outputs) or DEFAULT_OUTPUTS
        self.options = ReplayOptions(
            rate=rate, start_s=args.start, end_s=args.end,
            # --check replays the planner's inputs only (and sim/clock comes from the replayer)
            include=tuple(args.keys) or (CHECK_INPUTS if args.check else ()),
            exclude=tuple(args.exclude) + ((*self.outputs, "planner/**") if args.check else ()),
            target_robot=None if args.keep_namespace else runtime.keys.robot,
        )
        self.cond = threading.Condition()
        self.clock = PlaybackClock(rate, 0, time.monotonic())
        if args.start_paused:
            self.clock.pause(time.monotonic())
        self.publishers: dict[str, zenoh.Publisher] = {}
        self.sent = 0
        self.undecodable: dict[str, int] = defaultdict(int)
        self.skipped_channels: dict[str, str] = {}
        self.recorded_clock = False
        self.clock_pub = None
        self.clock_seq = 0
        self.last_clock_ns = 0
        self.progress = (args.progress or sys.stderr.isatty()) and not args.no_progress
        self.last_progress = 0.0
        self.span = (0, 1)
        # --check state
        self.expected_by_stamp: dict[tuple[str, int], int] = defaultdict(int)
        self.received_by_stamp: dict[tuple[str, int], int] = defaultdict(int)
        self.received: dict[str, list[bytes]] = defaultdict(list)
        self.expected: dict[str, list[bytes]] = defaultdict(list)
        self.lockstep_timeouts = 0
        self.pending: list[tuple[str, int]] = []  # outputs expected for inputs since the last frame
        self.in_flight: collections.deque[list[tuple[str, int]]] = collections.deque()  # per frame
        self.lockstep_keys = tuple(args.lockstep) or ((keymod.CAMERA_IMAGE,) if args.check else ())
        self.order = args.order or ("stamp" if args.check else "log")
        self.last_output_s = 0.0
        self.last_sent_s = 0.0  # when the last input went out (monotonic)
        self.schedule = FrameSchedule({}, frozenset())
        self.setup: messages.PlannerSetup | None = None
        self.late_frames: dict[int, list] = defaultdict(list)  # odometry stamp → frames taken after it
        self.skipped_frames = 0
        self.late_sent = 0
        self.stamps_ns: tuple[int, int] | None = None  # first and last stamp of the inputs sent

    # ------------------------------------------------------------------ control service
    def on_control(self, params: dict[str, str], payload: bytes | None) -> messages.ServiceReply:
        """``cmd=pause|resume|step|rate|status`` (``n=`` steps, ``rate=`` new rate), given as
        selector parameters or as the query payload (``cmd=step;n=3``)."""
        params = {**parse_control(payload), **params}
        cmd = params.get("cmd", "status")
        now = time.monotonic()
        with self.cond:
            if cmd == "pause":
                self.clock.pause(now)
            elif cmd == "resume":
                self.clock.resume(now)
            elif cmd == "step":
                if not self.clock.paused:
                    self.clock.pause(now)
                self.clock.step(int(params.get("n", "1")))
            elif cmd == "rate":
                try:
                    rate = float(params.get("rate", "1"))
                except ValueError:
                    rate = math.nan
                if not (math.isfinite(rate) and rate >= 0):
                    return messages.ServiceReply(0, time.time_ns(), "", False,
                                                 f"rate {params.get('rate')!r} is not a number ≥ 0")
                self.clock.set_rate(rate, now)
            elif cmd != "status":
                return messages.ServiceReply(0, time.time_ns(), "", False, f"unknown command {cmd!r}")
            self.cond.notify_all()
            values = {"state": "paused" if self.clock.paused else "playing", "rate": f"{self.clock.rate:g}",
                      "position_s": f"{(self.clock.position_ns(now) - self.span[0]) / 1e9:.3f}",
                      "sent": str(self.sent)}
        return messages.ServiceReply(0, time.time_ns(), "", True, cmd, values)

    # ------------------------------------------------------------------ publishing
    def publisher(self, key: str, channel: ChannelInfo) -> zenoh.Publisher:
        pub = self.publishers.get(key)
        if pub is None:
            encoding = channel.metadata.get("zenoh_encoding") or f"application/msgpack;{channel.schema_name}"
            pub = self.bus.session.declare_publisher(
                key, encoding=zenoh.Encoding(encoding),
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
            self.publishers[key] = pub
        return pub

    def want(self, channel: ChannelInfo) -> bool:
        """Channels to replay: selected, msgpack; foreign encodings are reported once."""
        if not selected(channel.topic, self.options):
            return False
        if channel.message_encoding != schemas.MESSAGE_ENCODING:
            if channel.topic not in self.skipped_channels:
                self.skipped_channels[channel.topic] = f"message encoding {channel.message_encoding!r}"
                self.runtime.log.warning("not replaying %s: message encoding %r is not msgpack",
                                         channel.topic, channel.message_encoding)
            return False
        return True

    def valid(self, channel: ChannelInfo, data: bytes, chunk_offset: int) -> bool:
        """Whether a payload decodes as its schema says; failures are counted and logged."""
        cls = schemas.message_class(channel.schema_name)
        if cls is None:
            if channel.topic not in self.skipped_channels:
                self.skipped_channels[channel.topic] = f"unknown schema {channel.schema_name!r} (replayed raw)"
                self.runtime.log.warning("%s: unknown schema %r, payloads replayed unchecked",
                                         channel.topic, channel.schema_name)
            return True
        try:
            messages.decode(cls, data)
            return True
        except messages.MessageError as exc:
            self.undecodable[channel.topic] += 1
            self.runtime.counters.add("undecodable")
            if self.undecodable[channel.topic] <= 3:
                self.runtime.log.warning("%s: message in chunk at offset %d does not decode (%s); skipped",
                                         channel.topic, chunk_offset, exc)
            return False

    def publish_clock(self, stamp_ns: int) -> None:
        if self.args.no_clock or self.recorded_clock or stamp_ns <= self.last_clock_ns:
            return
        if self.clock_pub is None:
            self.clock_pub = self.runtime.output(keymod.SIM_CLOCK)
        self.clock_seq += 1
        rate = self.clock.rate if self.clock.rate > 0 else 0.0
        self.clock_pub.put(messages.Clock(self.clock_seq, stamp_ns, "", rate))
        self.last_clock_ns = stamp_ns

    def maybe_clock(self, position_ns: int) -> None:
        if position_ns - self.last_clock_ns >= 1e9 / self.args.clock_hz:
            self.publish_clock(position_ns)

    def show_progress(self, force: bool = False) -> None:
        if not self.progress:
            return
        now = time.monotonic()
        if force or now - self.last_progress > 0.2:
            self.last_progress = now
            line = progress_line(self.clock.position_ns(now), self.span[0], self.span[1], self.clock.rate,
                                 self.sent, self.clock.paused)
            print("\r" + line, end="\n" if force else "", file=sys.stderr, flush=True)

    # ------------------------------------------------------------------ subscribers
    def wait_for_subscribers(self) -> None:
        """Until the --wait-for keys (with --check: the planner's inputs; else any replayed key) have
        a subscriber, or the timeout."""
        target = self.runtime.keys
        wanted = self.args.wait_for or ([keymod.ODOM, keymod.CAMERA_IMAGE] if self.args.check else [])
        if wanted:
            pubs = [self.bus.session.declare_publisher(target.data(k)) for k in wanted]
        else:
            pubs = list(self.publishers.values())
        end = time.monotonic() + self.args.wait_timeout
        while not self.runtime.stop_event.is_set():
            matched = [p.matching_status.matching for p in pubs]
            if matched and (all(matched) if wanted else any(matched)):
                return
            if time.monotonic() > end:
                self.runtime.log.warning("no subscribers after %.1f s: starting anyway", self.args.wait_timeout)
                return
            time.sleep(0.01)

    # ------------------------------------------------------------------ --check
    def prepare_check(self, reader: RecordingReader, start_ns: int, end_ns: int | None) -> None:
        """Index the recorded outputs by (key, stamp) and subscribe to the recomputed ones."""
        out_opts = ReplayOptions(include=(*self.outputs, keymod.PLANNER_SETUP))
        recorded: dict[str, list] = defaultdict(list)
        for m in reader.messages(lambda ch: selected(ch.topic, out_opts), start_ns, end_ns):
            rel = relative_key(m.topic)
            if rel == keymod.PLANNER_SETUP:
                with contextlib.suppress(messages.MessageError):
                    self.setup = messages.decode(messages.PlannerSetup, m.data)
                continue
            recorded[rel].append(m)
        self.schedule = FrameSchedule.from_corrections(
            m.data for m in recorded.get(keymod.PLANNER_CORRECTION, []))
        for rel, items in recorded.items():
            for m in items:
                if rel == keymod.PLANNER_CORRECTION and m.publish_time_ns in self.schedule.skipped:
                    continue  # a frame the live planner skipped is not replayed, nor compared
                self.expected[rel].append(m.data)
                self.expected_by_stamp[(rel, m.publish_time_ns)] += 1

        def on_output(key: str, payload: bytes, _encoding: str) -> None:
            envelope = messages.peek_envelope(payload)  # decoded once, when compared; this thread must be quick
            envelope_stamp = 0 if envelope is None else envelope[1]
            with self.cond:
                rel = relative_key(key)
                self.received[rel].append(payload)
                self.received_by_stamp[(rel, envelope_stamp)] += 1
                self.last_output_s = time.monotonic()
                self.cond.notify_all()

        self.runtime.subscribe_raw("{outputs}", on_output)

    def expect(self, stamp_ns: int) -> None:
        """Note the outputs the live run produced for an input just published."""
        for key in (relative_key(o) for o in self.outputs):
            if (key, stamp_ns) in self.expected_by_stamp:
                self.pending.append((key, stamp_ns))

    def barrier(self, window: int) -> None:
        """Close the group of outputs expected since the last frame; then wait (at most
        --check-timeout per group) until no more than ``window`` groups are still to come back.

        The planner handles its inputs in arrival order, which is the order they are sent in, so
        this is flow control only: its frame queue never overflows and drops a frame.
        """
        if self.pending:
            self.in_flight.append(self.pending)
            self.pending = []
        while len(self.in_flight) > window:
            group = self.in_flight.popleft()
            end = time.monotonic() + self.args.check_timeout
            with self.cond:
                while not all(self.received_by_stamp[w] >= self.expected_by_stamp[w] for w in group):
                    now = time.monotonic()
                    # an output dropped on the way never comes: stop waiting once the planner is quiet
                    quiet_s = now - max(self.last_output_s, self.last_sent_s)
                    if now >= end or quiet_s > LOCKSTEP_QUIET_S or self.runtime.stop_event.is_set():
                        self.lockstep_timeouts += 1
                        break
                    self.cond.wait(0.02)

    def wait_output(self, key: str, stamp_ns: int) -> None:
        """Until the replayed planner's output of ``key`` stamped ``stamp_ns`` is back (it loses
        nothing under sim time, even where the recording lost the live one), or it is clearly not
        coming: --check-timeout, or the planner quiet for a while."""
        want = (key, stamp_ns)
        end = time.monotonic() + self.args.check_timeout
        with self.cond:
            while self.received_by_stamp[want] < max(1, self.expected_by_stamp.get(want, 0)):
                now = time.monotonic()
                quiet_s = now - max(self.last_output_s, self.last_sent_s)
                if now >= end or quiet_s > 4 * LOCKSTEP_QUIET_S or self.runtime.stop_event.is_set():
                    self.lockstep_timeouts += 1
                    return
                self.cond.wait(0.02)

    def settle(self) -> None:
        """Wait for the last outputs: until every recorded one has its recomputed counterpart, or
        none came for 0.5 s (one the recording has may never come), at most --check-timeout."""
        end = time.monotonic() + self.args.check_timeout
        with self.cond:
            while time.monotonic() < end and not self.runtime.stop_event.is_set():
                if all(self.received_by_stamp[w] >= n for w, n in self.expected_by_stamp.items()):
                    return
                if time.monotonic() - max(self.last_output_s, self.last_sent_s) > 0.5:
                    return
                self.cond.wait(0.02)

    # ------------------------------------------------------------------ main loop
    def play_once(self, reader: RecordingReader, start_ns: int, end_ns: int | None) -> bool:
        """One pass over the window; False if asked to stop."""
        stop = self.runtime.stop_event
        with self.cond:
            self.clock.restart(start_ns, time.monotonic())
        source = reader.messages(self.want, start_ns, end_ns)
        if self.order == "stamp":
            source = reorder_by_stamp(source, lambda m: m.publish_time_ns, lambda m: m.log_time_ns)
        for m in source:
            rel = relative_key(m.topic)
            if self.args.check and rel == keymod.CAMERA_IMAGE:
                if m.publish_time_ns in self.schedule.skipped:
                    self.skipped_frames += 1
                    continue
                after = self.schedule.late.get(m.publish_time_ns)
                if after is not None:  # the live planner took it after that odometry: send it there
                    self.late_frames[after].append(m)
                    continue
            if not self.send(m, stop):
                return False
            if self.args.check and rel == keymod.ODOM and m.publish_time_ns in self.late_frames:
                self.wait_output(keymod.PLANNER_REFERENCE, m.publish_time_ns)  # the odometry is taken
                for frame in self.late_frames.pop(m.publish_time_ns):
                    if not self.send(frame, stop):
                        return False
                    self.late_sent += 1
                    self.wait_output(keymod.PLANNER_CORRECTION, frame.publish_time_ns)  # before more odometry
        return True

    def send(self, m: Any, stop: threading.Event) -> bool:
        """Publish one recorded message at its time; False if asked to stop."""
        channel = m.channel
        key = m.topic if self.options.target_robot is None else remap_key(m.topic, self.options.target_robot)
        pub = self.publisher(key, channel)
        if not self.valid(channel, m.data, m.chunk_offset):
            return True
        with self.cond:
            while True:
                if stop.is_set():
                    return False
                now = time.monotonic()
                wait = self.clock.wait_s(m.log_time_ns, now)
                if wait == 0.0:
                    break
                self.maybe_clock(self.clock.position_ns(now))
                self.cond.wait(min(wait if wait is not None else 0.2, 1.0 / self.args.clock_hz, 0.2))
                self.show_progress()
        lockstep = bool(self.lockstep_keys) and relative_key(m.topic) in self.lockstep_keys
        if lockstep:
            self.barrier(LOCKSTEP_WINDOW)  # at most LOCKSTEP_WINDOW frames' outputs outstanding
        if relative_key(m.topic) == keymod.SIM_CLOCK:
            self.recorded_clock = True
        self.maybe_clock(m.log_time_ns)
        pub.put(m.data)
        self.sent += 1
        stamp = m.publish_time_ns
        self.stamps_ns = (stamp, stamp) if self.stamps_ns is None else (
            min(self.stamps_ns[0], stamp), max(self.stamps_ns[1], stamp))
        self.runtime.counters.add("replayed")
        with self.cond:
            self.last_sent_s = time.monotonic()
            self.clock.sent(m.log_time_ns, self.last_sent_s)
        if self.lockstep_keys:
            self.expect(m.publish_time_ns)
        self.show_progress()
        return True


def main(argv: list[str] | None = None) -> int:
    """Replay; exit 0, 1 if --check found differences, 2 if the file cannot be read."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.end is not None and args.end <= args.start:
        parser.error(f"argument --end: {args.end:g} is not after --start {args.start:g}")
    try:
        reader = RecordingReader(args.file)
        span = reader.time_range()
    except (OSError, NotMcapError) as exc:
        print(f"retrace replay: {exc}", file=sys.stderr)
        return 2
    if span is None:
        print(f"retrace replay: {args.file} holds no readable messages", file=sys.stderr)
        return 2
    length_s = (span[1] - span[0]) / 1e9
    if args.start > length_s:
        print(f"retrace replay: --start {args.start:g} s is past the end of {args.file} ({length_s:.1f} s long)",
              file=sys.stderr)
        return 2
    args.batched = args.batched or args.check  # a check goes as fast as the planner takes it: throughput counts
    runtime = Node(SPEC, args)
    replayer = Replayer(runtime, args)
    start_ns, end_ns = time_window(span[0], replayer.options)
    replayer.span = (start_ns, min(end_ns, span[1]) if end_ns is not None else span[1])
    runtime.bus.serve(runtime.keys.singleton_service("replay", "control"), replayer.on_control)
    runtime.info.update({"file": str(args.file), "rate": f"{replayer.options.rate:g}"})
    checked: CheckedPlanner | None = None
    if args.check:
        replayer.prepare_check(reader, start_ns, end_ns)
        checked = CheckedPlanner(runtime, args, replayer.setup)
        try:
            checked.start()
        except CheckError as exc:
            print(f"retrace replay: --check: {exc}", file=sys.stderr)
            checked.close()
            runtime.close()
            return 2
        print(f"retrace replay: checking {checked.description}", file=sys.stderr)
    # Declare the publishers first, so that subscribers can be waited for before the first put.
    for channel in reader.summary_channels():
        if replayer.want(channel):
            key = channel.topic if args.keep_namespace else remap_key(channel.topic, runtime.keys.robot)
            replayer.publisher(key, channel)
    runtime.state = "waiting"
    started = time.monotonic()
    try:
        while True:
            replayer.wait_for_subscribers()
            runtime.state = "playing"
            started = time.monotonic()
            if not replayer.play_once(reader, start_ns, end_ns) or not args.loop:
                break
        if args.check:
            replayer.barrier(0)
            replayer.settle()
    finally:
        elapsed = time.monotonic() - started
        replayer.show_progress(force=True)
        if checked is not None:
            checked.close()
        runtime.close()
    stamps = None if not args.check or replayer.stamps_ns is None else replayer.stamps_ns[1] - replayer.stamps_ns[0]
    print(f"retrace replay: {replayer.sent} messages in {elapsed:.2f} s "
          f"({speed_line(elapsed, replayer.span[1] - replayer.span[0], stamps)})", file=sys.stderr)
    for problem in reader.problems:
        print(f"retrace replay: {args.file}: {problem}", file=sys.stderr)
    for topic, n in sorted(replayer.undecodable.items()):
        print(f"retrace replay: {topic}: {n} messages did not decode and were skipped", file=sys.stderr)
    for topic, why in sorted(replayer.skipped_channels.items()):
        print(f"retrace replay: {topic}: {why}", file=sys.stderr)
    if args.check:
        report = compare_outputs(replayer.expected, replayer.received, args.tolerance)
        for line in report.summary_lines():
            print(line, file=sys.stderr)
        if replayer.skipped_frames or replayer.late_sent:
            print(f"check: the live planner took {replayer.late_sent} frames late (sent where it took them) and "
                  f"skipped {replayer.skipped_frames} (not sent)", file=sys.stderr)
        if replayer.lockstep_timeouts:
            print(f"check: {replayer.lockstep_timeouts} frames' outputs did not all come back "
                  f"(dropped on the way, or later than --check-timeout)",
                  file=sys.stderr)
        if not report.ok:
            print(f"check: {len(report.differences)} differences", file=sys.stderr)
        elif report.differences:
            print(f"check: identical where compared; {len(report.differences)} outputs were lost on the way or "
                  "never recorded (gaps in their sequence numbers)", file=sys.stderr)
        else:
            print("check: identical", file=sys.stderr)
        return 0 if report.ok else 1
    return 0
