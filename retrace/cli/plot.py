"""``retrace plot FILE [-o OUT.png]``: one run drawn for reading at a glance.

Trajectories in the world frame (odometry and reference aligned with the ground truth at the
start) with the taught path's start and end; the cross-track error against the taught path with
the 0.5 m bound and the times the planner was lost or the route turned on the spot; tracking
error, corrections and commands. Every panel is on time since the start of the run, one unit per
axis. The taught path is the teach run's ground truth: give its recording with --teach (a demo
run's teach.mcap beside the repeat is found by itself).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from retrace.recording.reader import NotMcapError
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace plot``."""
    parser = ArgumentParser(prog="retrace plot", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", help="recording of a repeat (MCAP)")
    parser.add_argument("--teach", default=None, metavar="FILE",
                        help="the teach run's recording, for the taught path (default: teach.mcap beside FILE)")
    parser.add_argument("-o", "--output", default=None, help="figure file (default: NAME.png; .pdf/.svg work)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Draw the figure; exit 1 if a recording cannot be read."""
    args = build_parser().parse_args(argv)
    from retrace.recording.plot import collect_series, draw, teach_recording_beside

    source = Path(args.file)
    output = Path(args.output) if args.output else source.with_suffix(".png")
    teach = Path(args.teach) if args.teach else teach_recording_beside(source)
    try:
        series = collect_series(source, teach)
    except (NotMcapError, OSError) as exc:
        print(f"retrace plot: {exc}", file=sys.stderr)
        return 1
    draw(series, output, title=source.name)
    print(f"wrote {output} ({series.duration_s:.1f} s, {len(series.tracking_t)} tracked references, "
          f"{len(series.correction_t)} corrections" + (f", taught path from {teach}" if series.taught else "") + ")")
    for note in series.notes:
        print(f"  {note}")
    return 0
