"""``retrace view``: the live Foxglove viewer (see the viewer process)."""

from retrace.processes.viewer.process import build_parser, main

__all__ = ["build_parser", "main"]
