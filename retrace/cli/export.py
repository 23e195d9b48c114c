"""``retrace export``: a recording in a form other tools open natively.

``retrace export --foxglove REC [-o OUT.mcap]``: images, poses, paths and numeric series in
Foxglove's own schemas. ``retrace export --ros2 OUT REC``: the rosbag2 folder OUT (metadata.yaml
and an MCAP of ROS 2 messages) that ``ros2 bag info``, ``ros2 bag play`` and Foxglove open.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from retrace.recording.reader import NotMcapError


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace export``."""
    parser = argparse.ArgumentParser(prog="retrace export", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", metavar="REC", help="recording (MCAP, msgpack messages)")
    kind = parser.add_mutually_exclusive_group(required=True)
    kind.add_argument("--foxglove", action="store_true", help="export in Foxglove schemas (one MCAP file)")
    kind.add_argument("--ros2", default=None, metavar="OUT", help="write the rosbag2 folder OUT")
    parser.add_argument("-o", "--output", default=None, help="--foxglove output (default: NAME.foxglove.mcap)")
    parser.add_argument("--namespace", default="", help="--ros2: ROS namespace of every topic (default: none)")
    parser.add_argument("--force", action="store_true", help="overwrite the output (--ros2: a rosbag2 folder only)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Export; exit 1 if the file cannot be read or the output not written."""
    parser = build_parser()
    args = parser.parse_args(argv)
    source = Path(args.file)
    if args.ros2 is not None:
        if args.output:
            parser.error("-o goes with --foxglove; --ros2 names its folder itself")
        return _ros2(source, Path(args.ros2), args.namespace, args.force)
    from retrace.recording.foxglove_export import export_foxglove

    output = Path(args.output) if args.output else source.with_name(source.stem.removesuffix(".mcap")
                                                                     + ".foxglove.mcap")
    if output.exists() and not args.force:
        print(f"retrace export: {output} exists (--force to overwrite)", file=sys.stderr)
        return 1
    try:
        report = export_foxglove(source, output, overwrite=True)
    except (NotMcapError, OSError) as exc:
        print(f"retrace export: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {report.output}")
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


def _print_rest(skipped: dict[str, int], problems: tuple[str, ...]) -> None:
    for topic, n in sorted(skipped.items()):
        print(f"  skipped {n} messages on {topic} (no counterpart in this format)")
    for problem in problems:
        print(f"  {problem}")
