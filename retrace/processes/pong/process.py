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
from retrace.runtime.process import ProcessRuntime, add_process_arguments


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the pong process."""
    parser = ArgumentParser(prog="retrace pong", description=plain(__doc__))
    add_process_arguments(parser, default_name="pong")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run until SIGINT/SIGTERM."""
    args = build_parser().parse_args(argv)
    runtime = ProcessRuntime("pong", args)
    pong = runtime.bus.publisher(keys.PONG, messages.Pong, command=True)

    def on_ping(ping: messages.Ping) -> None:
        pong.put(messages.Pong(pong.next_seq(), time.time_ns(), "", ping.seq, ping.stamp_ns))

    runtime.bus.subscribe(keys.PING, messages.Ping, on_ping)
    runtime.state = "serving"
    try:
        runtime.wait()
    finally:
        runtime.close()
    return 0
