"""``retrace recordings list|info|recover``: MCAP recordings (default folder recordings/) and their contents.

``list [DIR]``   one line per recording: size, duration, messages, complete or torn
``info FILE``    duration, channels, message counts and rates (like ``mcap info``)
``recover FILE`` rewrite a torn or damaged recording (``NAME.mcap.part``) as a complete file
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from retrace.recording.reader import NotMcapError
from retrace.recording.recover import recover
from retrace.recording.summary import summarize, wall_time
from retrace.recording.writer import PART_SUFFIX
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain

DEFAULT_DIRECTORY = Path("recordings")


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace recordings``."""
    parser = ArgumentParser(prog="retrace recordings", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="action", required=True)
    p_list = sub.add_parser("list", help="list recordings in a directory (default recordings/)")
    p_list.add_argument("directory", nargs="?", default=str(DEFAULT_DIRECTORY))
    p_info = sub.add_parser("info", help="summarise one recording")
    p_info.add_argument("file")
    p_info.add_argument("--json", action="store_true", help="machine-readable output")
    p_rec = sub.add_parser("recover", help="make a torn recording readable")
    p_rec.add_argument("file")
    p_rec.add_argument("-o", "--output", default=None, help="output (default: NAME.mcap for NAME.mcap.part)")
    p_rec.add_argument("--force", action="store_true", help="overwrite the output if it exists")
    return parser


def _list(directory: Path) -> int:
    if not directory.is_dir():
        print(f"retrace recordings: {directory} is not a directory", file=sys.stderr)
        return 1
    files = sorted(p for p in directory.iterdir() if p.name.endswith((".mcap", ".mcap" + PART_SUFFIX)))
    if not files:
        print(f"no recordings in {directory}")
        return 0
    print(f"{'FILE':<40} {'SIZE':>10} {'DURATION':>9} {'MESSAGES':>9}  {'START':<19}  STATE")
    for path in files:
        try:
            s = summarize(path)
            state = "complete" if s.complete else f"incomplete ({len(s.problems)} problems; recover it)"
            print(f"{path.name:<40} {s.size_bytes / 1e6:>8.1f}MB {s.duration_s:>8.1f}s {s.messages:>9}  "
                  f"{wall_time(s.start_ns)[:19]:<19}  {state}")
        except (NotMcapError, OSError) as exc:
            print(f"{path.name:<40} {'-':>10} {'-':>9} {'-':>9}  unreadable: {exc}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run one action; exit 1 when the file cannot be read."""
    args = build_parser().parse_args(argv)
    if args.action == "list":
        return _list(Path(args.directory))
    try:
        if args.action == "info":
            s = summarize(args.file)
            if args.json:
                print(json.dumps({
                    "file": str(s.path), "size_bytes": s.size_bytes, "complete": s.complete,
                    "duration_s": s.duration_s, "messages": s.messages, "start_ns": s.start_ns,
                    "end_ns": s.end_ns, "chunks": s.chunks, "metadata": s.metadata,
                    "channels": [vars(c) if not hasattr(c, "__dataclass_fields__") else
                                 {f: getattr(c, f) for f in c.__dataclass_fields__} for c in s.channels],
                    "problems": [str(p) for p in s.problems],
                }, indent=1))
            else:
                print("\n".join(s.lines()))
            return 0
        report = recover(args.file, args.output, overwrite=args.force)
    except (NotMcapError, OSError) as exc:
        print(f"retrace recordings: {exc}", file=sys.stderr)
        return 1
    span = (report.last_log_time_ns - report.first_log_time_ns) / 1e9 if report.messages else 0.0
    print(f"recovered {report.messages} messages ({span:.2f} s) from {report.source} into {report.output}")
    for problem in report.problems:
        print(f"  {problem}")
    return 0
