"""``retrace status``: the live processes of a namespace (liveliness) and their message counters.

With ``--watch SECONDS`` it refreshes until Ctrl-C and shows each counter's rate since the last
refresh (``published=5120 (50.0/s)``). ``retrace topic hz`` gives the rates per key.
"""

from __future__ import annotations

import argparse
import json
import time

from retrace import messages
from retrace.bus.keys import parse_liveliness
from retrace.bus.session import Bus
from retrace.cli.client import add_client_arguments, open_client_bus
from retrace.runtime.arguments import ArgumentParser, non_negative_float
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace status``."""
    parser = ArgumentParser(prog="retrace status", description=plain(__doc__))
    add_client_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON document instead of a table")
    parser.add_argument("--watch", type=non_negative_float, default=0.0, metavar="SECONDS",
               help="refresh every SECONDS until Ctrl-C, with each counter's rate")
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


def add_rates(rows: list[dict[str, object]], previous: dict[str, tuple[float, dict[str, int]]], now_s: float) -> None:
    """Give each row ``rates_per_s`` (counter → per second since ``previous``) and remember the counters."""
    for r in rows:
        instance, counters = str(r["instance"]), r["counters"]
        assert isinstance(counters, dict)
        before = previous.get(instance)
        if before is not None and now_s > before[0]:
            dt = now_s - before[0]
            r["rates_per_s"] = {k: round((v - before[1].get(k, 0)) / dt, 1) for k, v in counters.items()}
        previous[instance] = (now_s, dict(counters))


def format_table(rows: list[dict[str, object]]) -> str:
    """A fixed-width table of ``collect``'s rows (with their rates, where ``add_rates`` gave them)."""
    if not rows:
        return "no live processes"
    header = f"{'KIND':<14} {'NAME':<14} {'INSTANCE':<9} {'PID':>7} {'STATE':<12} {'UPTIME':>8}  COUNTERS"
    lines = [header]
    for r in rows:
        rates = r.get("rates_per_s") or {}
        counters = " ".join(f"{k}={v}" + (f" ({rates[k]}/s)" if rates.get(k) else "")  # type: ignore[union-attr]
                            for k, v in sorted(r["counters"].items()))  # type: ignore[union-attr]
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
        previous: dict[str, tuple[float, dict[str, int]]] = {}
        while True:
            rows = collect(bus)
            add_rates(rows, previous, time.monotonic())
            print(json.dumps(rows, indent=2) if args.json else format_table(rows), flush=True)
            if args.watch <= 0:
                return 0
            try:
                time.sleep(args.watch)
            except KeyboardInterrupt:
                return 0
            print()
