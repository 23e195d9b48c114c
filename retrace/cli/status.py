"""``retrace status``: the live processes of a namespace (liveliness) and their counters."""

from __future__ import annotations

import argparse
import json
import time

from retrace import messages
from retrace.bus.keys import parse_liveliness
from retrace.bus.session import Bus
from retrace.cli.client import add_client_arguments, open_client_bus
from retrace.runtime.arguments import ArgumentParser, non_negative_float


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace status``."""
    parser = ArgumentParser(prog="retrace status", description=__doc__)
    add_client_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON document instead of a table")
    parser.add_argument("--watch", type=non_negative_float, default=0.0, metavar="SECONDS",
                        help="refresh every SECONDS until Ctrl-C")
    parser.add_argument("--wait", type=non_negative_float, default=0.3, metavar="SECONDS",
                        help="time to join the network before asking (default 0.3 s)")
    return parser


def collect(bus: Bus, timeout_s: float = 1.0) -> list[dict[str, object]]:
    """One row per live instance: identity from its token, state and counters from its status."""
    statuses = {
        s.instance: s
        for s in bus.request(bus.keys.service_pattern("status"), messages.ProcessStatus, timeout_s=timeout_s)
    }
    rows: list[dict[str, object]] = []
    for key in bus.alive(f"{bus.keys.prefix}/@live/**", timeout_s=timeout_s):
        parsed = parse_liveliness(key)
        if parsed is None:
            continue
        _, kind, name, instance = parsed
        status = statuses.get(instance)
        rows.append({
            "kind": kind, "name": name, "instance": instance,
            "pid": status.pid if status else None,
            "host": status.host if status else "",
            "state": status.state if status else "(no status reply)",
            "uptime_s": round((time.time_ns() - status.started_ns) / 1e9, 1) if status else None,
            "counters": status.counters if status else {},
            "info": status.info if status else {},
        })
    return rows


def format_table(rows: list[dict[str, object]]) -> str:
    """A fixed-width table of ``collect``'s rows."""
    if not rows:
        return "no live processes"
    header = f"{'KIND':<14} {'NAME':<14} {'INSTANCE':<9} {'PID':>7} {'STATE':<12} {'UPTIME':>8}  COUNTERS"
    lines = [header]
    for r in rows:
        counters = " ".join(f"{k}={v}" for k, v in sorted(r["counters"].items()))  # type: ignore[union-attr]
        uptime = f"{r['uptime_s']}s" if r["uptime_s"] is not None else "-"
        pid = r["pid"] if r["pid"] is not None else "-"
        lines.append(f"{r['kind']:<14} {r['name']:<14} {r['instance']:<9} {pid!s:>7} "
                     f"{r['state']!s:<12} {uptime:>8}  {counters}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print the live processes once, or repeatedly with --watch."""
    args = build_parser().parse_args(argv)
    with open_client_bus(args) as bus:
        time.sleep(args.wait)
        while True:
            rows = collect(bus)
            print(json.dumps(rows, indent=2) if args.json else format_table(rows), flush=True)
            if args.watch <= 0:
                return 0
            try:
                time.sleep(args.watch)
            except KeyboardInterrupt:
                return 0
            print()
