"""The node runtime: a process opens only the keys its spec declares, and the runtime's loop feeds
it (queued inputs to their handlers, stamp-ordered ones through their order, then the tick)."""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import threading
import time
from collections.abc import Iterator

import pytest

from retrace import messages
from retrace.bus import keys
from retrace.bus.session import Bus, Counters
from retrace.core.localisation.input_order import Frame, Odometry
from retrace.processes.camera.node import SPEC as CAMERA
from retrace.processes.pong.node import SPEC as PONG
from retrace.runtime.inputs import fifo
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec
from retrace.runtime.process import add_process_arguments
from retrace.runtime.stamp_order import StampOrder

MS = 1_000_000


@contextlib.contextmanager
def in_process(spec: NodeSpec, argv: list[str]) -> Iterator[Node]:
    """A node run in the test's own process (its signal handlers put back afterwards)."""
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    node = Node(spec, spec.parser().parse_args(argv))
    try:
        yield node
    finally:
        node.close()
        for s, handler in handlers.items():
            signal.signal(s, handler)


def test_a_node_opens_only_the_keys_its_spec_declares(bus_env) -> None:
    with in_process(PONG, []) as node:
        assert node.output(keys.PONG).key == node.keys.data(keys.PONG)
        with pytest.raises(KeyError, match="declares no output 'diagnostics/ping'"):
            node.output(keys.PING)
        with pytest.raises(KeyError, match="declares no input 'odom'"):
            node.subscribe(keys.ODOM, lambda _m: None)
    with in_process(CAMERA, ["--source", "device:0"]) as node, pytest.raises(ValueError, match="--source sim"):
        node.latest(keys.SIM_GROUND_TRUTH)  # a port of the simulated camera only


def _probe_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="retrace probe")
    add_process_arguments(parser, default_name="probe")
    return parser


PROBE = NodeSpec(name="probe", parser=_probe_parser, about="a test node",
                 inputs=(InputSpec(keys.PING, messages.Ping, "pings", policy=fifo(100)),),
                 outputs=(OutputSpec(keys.PONG, messages.Pong, "one per ping", "answers"),))


@pytest.mark.parametrize("argv", [[], ["--batched"]])
def test_the_runtime_loop_hands_each_message_to_its_handler_then_ticks(bus_env, argv: list[str]) -> None:
    """Answers go out express, or batched (--batched, as replay --check runs its planner): all arrive."""
    bus = Bus(bus_env["RETRACE_ROBOT"], lossless=True)  # a burst of puts that waits rather than drops
    with contextlib.closing(bus), in_process(PROBE, argv) as node:
        assert node.bus.config.batched is bool(argv)
        pong = node.output(keys.PONG)
        got: list[int] = []
        ticks = [0]

        def on_ping(ping: messages.Ping) -> None:
            got.append(ping.seq)
            pong.put(messages.Pong(pong.next_seq(), time.time_ns(), "", ping.seq, ping.stamp_ns))

        def tick() -> None:
            ticks[0] += 1
            if len(got) == 20 or ticks[0] > 400:
                node.stop()

        node.on(keys.PING, on_ping)
        answers: list[int] = []
        bus.subscribe(keys.PONG, messages.Pong, lambda p: answers.append(p.ping_seq))
        ping = bus.publisher(keys.PING, messages.Ping)
        assert ping.wait_matched(5.0)

        def send() -> None:
            for seq in range(1, 21):
                ping.put(messages.Ping(seq, time.time_ns(), ""))

        threading.Thread(target=send, daemon=True).start()
        node.run(tick=tick, wait_s=0.02)
    assert got == list(range(1, 21)) and ticks[0] >= 1
    deadline = time.monotonic() + 5
    while len(answers) < 20 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert sorted(answers) == list(range(1, 21))


class _Queue:
    """An input queue the test fills: what the loop finds there at each look."""

    def __init__(self, cls: type) -> None:
        self.cls, self.items = cls, []

    def take_all(self) -> list:
        out, self.items = self.items, []
        return out


def _odom(stamp_ms: int) -> messages.WheelOdometry:
    return messages.WheelOdometry(1, stamp_ms * MS, "odom", *([0.0] * 9))


def _frame(stamp_ms: int) -> messages.Image:
    return messages.Image(1, stamp_ms * MS, "camera", 1, 1, "mono8", b"\0")


def test_stamp_order_takes_frames_after_their_odometry_whatever_came_first() -> None:
    odometry, frames = _Queue(messages.WheelOdometry), _Queue(messages.Image)
    counters = Counters()
    order = StampOrder(odometry, frames, 100 * MS, 16, counters, logging.getLogger("test"),
                       max_stamp_jump_ns=5000 * MS)
    frames.items = [_frame(30)]  # the frame comes first, with the odometry before it
    odometry.items = [_odom(0), _odom(20), _odom(40)]
    first = order.take()
    odometry.items = [_odom(t) for t in range(60, 200, 20)] + [_odom(10**9)]  # a lone absurd stamp
    second = order.take()
    shown = [("o", e.stamp_ns // MS) if isinstance(e, Odometry) else ("f", e.stamp_ns // MS)
             for e in (*first, *second)]
    assert shown == [("o", 0), ("o", 20), ("o", 40), ("o", 60), ("o", 80), ("o", 100), ("o", 120), ("o", 140),
                     ("f", 30), ("o", 160), ("o", 180)]
    assert all(isinstance(e, Frame) and not e.skipped for e in (*first, *second) if not isinstance(e, Odometry))
    assert counters["stamp_jumps_held"] == 1 and counters["frames_received"] == 1
