"""``retrace replay FILE``: publish a recording back onto Zenoh (see the replayer process)."""

from retrace.processes.replayer.process import build_parser, main

__all__ = ["build_parser", "main"]
