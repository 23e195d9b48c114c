"""``retrace control``: choose the active controller, change gains at run time, list controllers.

    retrace control use NAME          switch the selector to NAME ("none" stops the robot);
                                      --wait SECONDS asks again until NAME is up and publishing
    retrace control set NAME k=v ...  change gains of controller NAME (validated; refused as a whole)
    retrace control list              live controllers, the active one, and their gains
"""

from __future__ import annotations

import argparse
import sys
import time

from retrace import messages
from retrace.bus.keys import parse_liveliness
from retrace.bus.service_params import pack_params
from retrace.bus.session import Bus
from retrace.cli.client import add_client_arguments, open_client_bus
from retrace.runtime.arguments import ArgumentParser, positive_float
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace control``."""
    parser = ArgumentParser(prog="retrace control", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    add_client_arguments(parser)
    parser.add_argument("--timeout-s", type=positive_float, default=2.0, help="reply timeout (default 2 s)")
    sub = parser.add_subparsers(dest="action", required=True)
    use = sub.add_parser("use", help="make NAME the active controller (none: stop)")
    use.add_argument("controller", metavar="NAME")
    use.add_argument("--wait", type=float, default=0.0, metavar="SECONDS",
                     help="ask again until the selector accepts (the controller is up and publishing) or "
                          "SECONDS have passed, e.g. right after start-up (default 0: ask once)")
    set_ = sub.add_parser("set", help="change gains of controller NAME: key=value ...")
    set_.add_argument("controller", metavar="NAME")
    set_.add_argument("assignments", nargs="+", metavar="KEY=VALUE")
    sub.add_parser("list", help="live controllers, the active one, and their gains")
    return parser


def _select(bus: Bus, params: dict[str, str], timeout_s: float) -> messages.ServiceReply | None:
    replies = bus.request(bus.keys.singleton_service("control", "select"), messages.ServiceReply,
                          payload=pack_params(params), timeout_s=timeout_s, until_answered=True)
    return replies[0] if replies else None


def _use(bus: Bus, name: str, timeout_s: float, wait_s: float) -> messages.ServiceReply | None:
    """Ask the selector to use ``name``; with ``wait_s``, again every 0.2 s until it accepts or time is
    up (the last ask at the end of the wait, not before it)."""
    end = time.monotonic() + wait_s
    while True:
        reply = _select(bus, {"name": name}, timeout_s if not wait_s else min(timeout_s, max(0.2, wait_s)))
        remaining_s = end - time.monotonic()
        if (reply is not None and reply.ok) or remaining_s <= 0.0:
            return reply
        time.sleep(min(0.2, remaining_s))


def _gains(bus: Bus, name: str, params: dict[str, str], timeout_s: float) -> list[messages.ServiceReply]:
    return bus.request(bus.keys.service_pattern("gains", kind="controller", name=name), messages.ServiceReply,
                       payload=pack_params(params), timeout_s=timeout_s, until_answered=True)


def parse_assignments(items: list[str]) -> dict[str, str]:
    """``["k1=3", "tau2=1"]`` → ``{"k1": "3", "tau2": "1"}``; ValueError for an item without ``=``."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key or not value:
            raise ValueError(f"{item!r} is not KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


def main(argv: list[str] | None = None) -> int:
    """Run one action; 0 if accepted, 1 if refused or unanswered, 2 for bad usage."""
    args = build_parser().parse_args(argv)
    with open_client_bus(args) as bus:
        if args.action == "use":
            if args.wait < 0:
                print("retrace control use: --wait must be ≥ 0", file=sys.stderr)
                return 2
            reply = _use(bus, args.controller, args.timeout_s, args.wait)
            if reply is None:
                print("no control selector answered" + (f" within {args.wait:g} s" if args.wait else ""),
                      file=sys.stderr)
                return 1
            print(("ok: " if reply.ok else "refused: ") + reply.message)
            return 0 if reply.ok else 1
        if args.action == "set":
            try:
                params = parse_assignments(args.assignments)
            except ValueError as exc:
                print(f"retrace control set: {exc}", file=sys.stderr)
                return 2
            replies = _gains(bus, args.controller, params, args.timeout_s)
            if not replies:
                print(f"no controller named {args.controller!r} answered", file=sys.stderr)
                return 1
            for reply in replies:
                print(("ok: " if reply.ok else "refused: ") + reply.message)
            return 0 if all(r.ok for r in replies) else 1
        # list
        reply = _select(bus, {}, args.timeout_s)
        active = reply.values.get("active", "") if reply else ""
        print(f"active: {active or 'none'}" + ("" if reply else "  (no control selector answered)"))
        names = sorted({p[2] for k in bus.alive(bus.keys.liveliness_pattern("controller", "*"))
                        if (p := parse_liveliness(k)) is not None})
        for name in names:
            gains = _gains(bus, name, {}, args.timeout_s)
            values = " ".join(f"{k}={v}" for k, v in sorted(gains[0].values.items())) if gains else "(no reply)"
            print(f"{'*' if name == active else ' '} {name:<12} {values}")
        return 0
