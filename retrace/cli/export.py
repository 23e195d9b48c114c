"""``retrace export``: a recording in a form other tools open natively.

``retrace export --foxglove REC [-o OUT.mcap]``: a copy Foxglove opens, with the channels
`retrace view` shows live: the camera, the frames world → odom → base_link and odom → route, the
robot, reference, ground truth and belief poses with their trails, the taught route with
thumbnails of its keyframe images, every message as typed JSON (numbers plot in the Plot panel)
and the processes' log lines for the Log panel. Its times are the messages' own stamps (sim time
for a simulated run). Open it with the layout in examples/foxglove-layout.json.

``retrace export --ros2 OUT REC``: the rosbag2 folder OUT (metadata.yaml and an MCAP of ROS 2
messages) that ``ros2 bag info``, ``ros2 bag play`` and Foxglove open.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from retrace.recording.reader import NotMcapError
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace export``."""
    parser = ArgumentParser(prog="retrace export", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", metavar="REC", help="recording (MCAP, msgpack messages)")
    kind = parser.add_mutually_exclusive_group(required=True)
    kind.add_argument("--foxglove", action="store_true", help="export in Foxglove schemas (one MCAP file)")
    kind.add_argument("--ros2", default=None, metavar="OUT", help="write the rosbag2 folder OUT")
    parser.add_argument("-o", "--output", default=None, help="--foxglove output (default: NAME.foxglove.mcap)")
    parser.add_argument("--route", default=None, metavar="DIR",
                        help="--foxglove: taught route to draw (default: the one the planner named, if it is "
                             "found as named or next to the recording)")
    parser.add_argument("--no-thumbnails", action="store_true",
                        help="--foxglove: draw the route without keyframe thumbnails (smaller file)")
    parser.add_argument("--namespace", default="", help="--ros2: ROS namespace of every topic (default: none)")
    parser.add_argument("--force", action="store_true", help="overwrite the output (--ros2: a rosbag2 folder only)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Export; exit 1 if the file or the route cannot be read or the output not written."""
    parser = build_parser()
    args = parser.parse_args(argv)
    source = Path(args.file)
    if args.ros2 is not None:
        if args.output or args.route or args.no_thumbnails:
            parser.error("-o, --route and --no-thumbnails go with --foxglove; --ros2 names its folder itself")
        return _ros2(source, Path(args.ros2), args.namespace, args.force)
    return _foxglove(source, args)


def _foxglove(source: Path, args: argparse.Namespace) -> int:
    from retrace.recording.foxglove_export import export_foxglove
    from retrace.route.format import RouteError, load_route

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
    _print_rest(report.skipped, report.problems)
    return 0


def _ros2(source: Path, output: Path, namespace: str, force: bool) -> int:
    from retrace.recording.ros2_export import export_ros2
    from retrace.ros2.names import namespace as check_namespace

    try:
        check_namespace(namespace)
        report = export_ros2(source, output, namespace=namespace, overwrite=force)
    except (NotMcapError, OSError, ValueError) as exc:
        print(f"retrace export: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {report.output} (rosbag2, MCAP storage)")
    for topic, (msgtype, n) in sorted(report.topics.items()):
        print(f"  {topic} [{msgtype}]: {n}")
    _print_rest(report.skipped, report.problems)
    return 0


def _print_rest(skipped: dict[str, int], problems: tuple[str, ...] | list[str]) -> None:
    for topic, n in sorted(skipped.items()):
        print(f"  skipped {n} messages on {topic} (no counterpart in this format)")
    for problem in problems:
        print(f"  {problem}")
