"""``retrace record [KEYS…] -o FILE.mcap``: record the namespace to MCAP (see the recorder process)."""

from retrace.processes.recorder.process import build_parser, main

__all__ = ["build_parser", "main"]
