"""``retrace export --foxglove FILE [-o OUT.mcap]``: a copy of a recording that Foxglove opens.

The copy has the channels `retrace view` shows live: the camera, the frames world → odom →
base_link and odom → route, the robot, reference, ground truth and belief poses with their
trails, the taught route with thumbnails of its keyframe images, every message as typed JSON
(numbers plot in the Plot panel) and the processes' log lines for the Log panel. Its times are
the messages' own stamps (sim time for a simulated run). Open it with the layout in
examples/foxglove-layout.json.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from retrace.recording.reader import NotMcapError
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace export``."""
    parser = argparse.ArgumentParser(prog="retrace export", description=plain(__doc__))
    parser.add_argument("file", help="recording (MCAP, msgpack messages)")
    parser.add_argument("--foxglove", action="store_true", required=True,
                        help="export in Foxglove schemas (the only format for now)")
    parser.add_argument("-o", "--output", default=None, help="output (default: NAME.foxglove.mcap)")
    parser.add_argument("--route", default=None, metavar="DIR",
                        help="taught route to draw (default: the one the planner named, if it is found as "
                             "named or next to the recording)")
    parser.add_argument("--no-thumbnails", action="store_true",
                        help="draw the route without keyframe thumbnails (smaller file)")
    parser.add_argument("--force", action="store_true", help="overwrite the output")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Export; exit 1 if the file or the route cannot be read."""
    args = build_parser().parse_args(argv)
    from retrace.recording.foxglove_export import export_foxglove
    from retrace.route.format import RouteError, load_route

    source = Path(args.file)
    output = Path(args.output) if args.output else source.with_name(source.stem.removesuffix(".mcap")
                                                                     + ".foxglove.mcap")
    if output.exists() and not args.force:
        print(f"retrace export: {output} exists (--force to overwrite)", file=sys.stderr)
        return 1
    try:
        route = load_route(args.route) if args.route else None
    except RouteError as exc:
        print(f"retrace export: {exc}", file=sys.stderr)
        return 1
    try:
        report = export_foxglove(source, output, overwrite=True, route=route, thumbnails=not args.no_thumbnails)
    except (NotMcapError, OSError) as exc:
        print(f"retrace export: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {report.output}" + (f" (route {report.route})" if report.route else " (no route found to draw)"))
    for topic, n in sorted(report.channels.items()):
        print(f"  {topic}: {n}")
    for topic, n in sorted(report.skipped.items()):
        print(f"  skipped {n} messages on {topic} (not a decodable retrace message)")
    for problem in report.problems:
        print(f"  {problem}")
    return 0
