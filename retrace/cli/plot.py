"""``retrace plot FILE [-o OUT.png]``: trajectories, tracking errors, corrections and commands
of a recording, drawn with matplotlib."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from retrace.recording.reader import NotMcapError
from retrace.runtime.arguments import ArgumentParser


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace plot``."""
    parser = ArgumentParser(prog="retrace plot", description=__doc__)
    parser.add_argument("file", help="recording (MCAP)")
    parser.add_argument("-o", "--output", default=None, help="figure file (default: NAME.png; .pdf/.svg work)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Draw the figure; exit 1 if the recording cannot be read."""
    args = build_parser().parse_args(argv)
    from retrace.recording.plot import collect_series, draw

    source = Path(args.file)
    output = Path(args.output) if args.output else source.with_suffix(".png")
    try:
        series = collect_series(source)
    except (NotMcapError, OSError) as exc:
        print(f"retrace plot: {exc}", file=sys.stderr)
        return 1
    draw(series, output, title=source.name)
    print(f"wrote {output} ({series.duration_s:.1f} s, {len(series.tracking_t)} tracked references, "
          f"{len(series.correction_t)} corrections)")
    return 0
