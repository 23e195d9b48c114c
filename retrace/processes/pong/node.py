"""Answers each Ping on ``diagnostics/ping`` with a Pong stamped at receipt.

The Pong's ``stamp_ns`` minus ``ping_stamp_ns`` is the one-way latency on one host (both ends
read the same clock); the Ping's round trip back is the latency across hosts.
"""

from __future__ import annotations

import argparse
import time

from retrace import messages
from retrace.bus import keys
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec
from retrace.runtime.process import add_process_arguments


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the pong process."""
    parser = ArgumentParser(prog="retrace pong", description=plain(__doc__))
    add_process_arguments(parser, default_name="pong")
    return parser


SPEC = NodeSpec(
    name="pong", parser=build_parser, about="answers pings, for `retrace ping`",
    inputs=(InputSpec(keys.PING, messages.Ping, "pings from `retrace ping`", optional=True),),
    outputs=(OutputSpec(keys.PONG, messages.Pong, "one per ping", "the answer, stamped at receipt", command=True,
                        tools=True),),
)


def main(argv: list[str] | None = None) -> int:
    """Run until SIGINT/SIGTERM."""
    node = Node(SPEC, build_parser().parse_args(argv))
    pong = node.output(keys.PONG)

    def on_ping(ping: messages.Ping) -> None:
        pong.put(messages.Pong(pong.next_seq(), time.time_ns(), "", ping.seq, ping.stamp_ns))

    node.subscribe(keys.PING, on_ping)
    node.state = "serving"
    try:
        node.wait()
    finally:
        node.close()
    return 0
