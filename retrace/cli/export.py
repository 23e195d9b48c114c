"""``retrace export --foxglove FILE [-o OUT.mcap]``: a copy of a recording that Foxglove opens
(images, poses, paths and numeric series in Foxglove's own schemas)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from retrace.recording.reader import NotMcapError
from retrace.runtime.arguments import ArgumentParser


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace export``."""
    parser = ArgumentParser(prog="retrace export", description=__doc__)
    parser.add_argument("file", help="recording (MCAP, msgpack messages)")
    parser.add_argument("--foxglove", action="store_true", required=True,
                        help="export in Foxglove schemas (the only format for now)")
    parser.add_argument("-o", "--output", default=None, help="output (default: NAME.foxglove.mcap)")
    parser.add_argument("--force", action="store_true", help="overwrite the output")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Export; exit 1 if the file cannot be read."""
    args = build_parser().parse_args(argv)
    from retrace.recording.foxglove_export import export_foxglove

    source = Path(args.file)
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
    for topic, n in sorted(report.skipped.items()):
        print(f"  skipped {n} messages on {topic} (not a decodable retrace message)")
    for problem in report.problems:
        print(f"  {problem}")
    return 0
