"""``retrace route info ROUTE [--png OUT]``: summarise a taught route and draw it."""

from __future__ import annotations

import argparse
import json
import sys

from retrace.route.format import RouteError, load_route
from retrace.route.info import draw, format_summary, summarise
from retrace.runtime.arguments import ArgumentParser, output_path
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace route``."""
    parser = ArgumentParser(prog="retrace route", description=plain(__doc__))
    sub = parser.add_subparsers(dest="action", required=True)
    info = sub.add_parser("info", help="summarise a route (and draw it as a PNG)")
    info.add_argument("route", help="route folder")
    info.add_argument("--png", default=None, metavar="OUT", type=output_path, help="write a drawing of the route here")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Exit 0, or 1 with a one-line reason for a route that cannot be read."""
    args = build_parser().parse_args(argv)
    try:
        route = load_route(args.route)
        for keyframe in route.keyframes:
            route.read_image(keyframe)
    except RouteError as exc:
        print(f"retrace route: {exc}", file=sys.stderr)
        return 1
    summary = summarise(route)
    if args.png:
        try:
            summary["drawing"] = str(draw(route, args.png))
        except OSError as exc:
            print(f"retrace route: cannot write {args.png}: {exc.strerror or exc}", file=sys.stderr)
            return 1
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0
