"""``retrace replay-control pause|resume|step [N]|rate R|status``: drive a running replay.

Talks to the replayer's ``@srv/replay/control`` service in the namespace (``--robot``).
"""

from __future__ import annotations

import argparse
import sys

from retrace import messages
from retrace.cli.client import add_client_arguments, open_client_bus
from retrace.runtime.arguments import ArgumentParser, non_negative_float, positive_float, positive_int
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace replay-control``."""
    parser = ArgumentParser(prog="retrace replay-control", description=plain(__doc__))
    parser.add_argument("command", choices=["pause", "resume", "step", "rate", "status"])
    parser.add_argument("value", nargs="?", default=None, help="steps for step (default 1), rate for rate")
    parser.add_argument("--timeout", type=positive_float, default=2.0, help="seconds to wait for the replayer")
    add_client_arguments(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Send one command; print the replayer's state. Exit 1 if no replayer answered."""
    parser = build_parser()
    args = parser.parse_args(argv)
    params = {"cmd": args.command}
    try:
        if args.command == "step":
            params["n"] = str(positive_int(args.value or "1"))
        elif args.command == "rate":
            if args.value is None:
                parser.error("rate needs a value (0 = as fast as possible)")
            params["rate"] = repr(non_negative_float(args.value))
    except argparse.ArgumentTypeError as exc:
        parser.error(f"argument value: {exc}")
    request = ";".join(f"{k}={v}" for k, v in params.items()).encode()
    with open_client_bus(args) as bus:
        key = bus.keys.singleton_service("replay", "control")
        # Sent as the payload: Bus.serve reads selector parameters with an API zenoh lacks.
        replies = bus.request(key, messages.ServiceReply, payload=request, timeout_s=args.timeout,
                              until_answered=True)
    if not replies:
        print(f"retrace replay-control: no replayer answered on {key}", file=sys.stderr)
        return 1
    reply = replies[0]
    values = " ".join(f"{k}={v}" for k, v in sorted(reply.values.items()))
    print(f"{'ok' if reply.ok else 'refused'}: {reply.message} {values}")
    return 0 if reply.ok else 1
