"""``retrace topic list`` and ``retrace topic hz KEY…``: what flows on the bus, like ``ros2 topic``.

    retrace topic list            every key with traffic: message type, rate, size, publishers
    retrace topic hz KEY…         rates of the given keys (``camera/image``, ``cmd_vel/*``, ``@log/**``)

Rates are judged two ways: from the messages' own stamps (the robot's clock; sim time in a
simulation) and from when they arrive here (the wall clock). Both are printed; they differ when
sim time runs faster or slower than real time, or when the network bunches messages. Publishers
are the processes that declare the key (``kind/name``), from their status replies.

To watch a running `retrace demo`, use the rendezvous and namespace it prints (or that its run
folder's ``bus.env`` holds): ``env $(cat runs/demo-…/bus.env) retrace topic hz camera/image``.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time

import msgpack

from retrace import messages
from retrace.bus.session import Bus
from retrace.bus.traffic import Rate, TrafficSummary, TrafficWindow
from retrace.cli.client import add_client_arguments, open_client_bus
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace topic``."""
    parser = ArgumentParser(prog="retrace topic", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    add_client_arguments(parser)
    sub = parser.add_subparsers(dest="action", required=True)
    listing = sub.add_parser("list", help="every key with traffic: type, rate, size, publishers")
    listing.add_argument("--duration", type=float, default=2.0, metavar="SECONDS",
                         help="how long to listen before listing (default 2 s)")
    listing.add_argument("--json", action="store_true", help="one JSON document")
    hz = sub.add_parser("hz", help="message rates of KEY… every second, until Ctrl-C")
    hz.add_argument("keys", nargs="+", metavar="KEY", help="key expressions relative to retrace/<robot>/")
    hz.add_argument("--window", type=int, default=100, metavar="N", help="rates over the last N messages (100)")
    hz.add_argument("--interval", type=float, default=1.0, metavar="SECONDS", help="print every SECONDS (1)")
    hz.add_argument("--duration", type=float, default=0.0, metavar="SECONDS",
                    help="stop after SECONDS (0: until Ctrl-C)")
    hz.add_argument("--json", action="store_true", help="one JSON object per key and print")
    return parser


def _stamp_and_type(payload: bytes) -> tuple[int | None, str]:
    """The envelope's stamp and type of a retrace payload, without validating the rest."""
    try:
        body = msgpack.unpackb(payload, raw=False)
    except Exception:  # foreign or damaged payloads still count, without a stamp
        return None, ""
    if not isinstance(body, dict):
        return None, ""
    stamp = body.get("stamp_ns")
    kind = body.get("type")
    return (stamp if isinstance(stamp, int) and not isinstance(stamp, bool) else None,
            kind if isinstance(kind, str) else "")


class Traffic:
    """A window per key of everything that arrives on a key expression (thread-safe)."""

    def __init__(self, bus: Bus, key_exprs: list[str], window: int) -> None:
        self._lock = threading.Lock()
        self._window = window
        self.windows: dict[str, TrafficWindow] = {}
        for key_expr in key_exprs:
            bus.subscribe_raw(key_expr, self._on)

    def _on(self, key: str, payload: bytes, _encoding: str) -> None:
        now = time.monotonic()
        stamp, kind = _stamp_and_type(payload)
        with self._lock:
            window = self.windows.get(key)
            if window is None:
                window = self.windows[key] = TrafficWindow(self._window)
            window.add(now, stamp, len(payload), kind)

    def summaries(self) -> dict[str, TrafficSummary]:
        """Each key's summary now."""
        with self._lock:
            return {key: w.summary() for key, w in sorted(self.windows.items())}


def publishers(bus: Bus, timeout_s: float = 1.0) -> dict[str, list[str]]:
    """Absolute key → ``kind/name`` of the live processes that declared a publisher on it."""
    out: dict[str, list[str]] = {}
    for status in bus.request(bus.keys.service_pattern("status"), messages.ProcessStatus, timeout_s=timeout_s):
        for key in status.info.get("publishes", "").split():
            out.setdefault(key, []).append(f"{status.kind}/{status.name}")
    return {k: sorted(v) for k, v in out.items()}


def _hz(rate: Rate | None) -> str:
    return f"{rate.hz:.1f} Hz" if rate else "-"


def rate_line(summary: TrafficSummary) -> str:
    """``ros2 topic hz``-like text of one key: rate by stamp (and by arrival, if it differs), gaps, size."""
    stamp, arrival = summary.by_stamp, summary.by_arrival
    parts = []
    if stamp:
        parts.append(f"rate {stamp.hz:.2f} Hz by stamp (gaps min {stamp.min_period_s * 1e3:.1f} "
                     f"max {stamp.max_period_s * 1e3:.1f} std {stamp.std_period_s * 1e3:.1f} ms)")
    if arrival and (stamp is None or abs(arrival.hz - stamp.hz) > 0.05 * stamp.hz):
        parts.append(f"{arrival.hz:.2f} Hz by arrival (gaps max {arrival.max_period_s * 1e3:.1f} ms)")
        if stamp:
            parts.append(f"stamps run {arrival.hz / stamp.hz:.2f}× the wall clock")
    elif arrival and stamp:
        parts.append("the same by arrival")
    if not parts:
        parts.append("fewer than two messages")
    if summary.stamps_out_of_order:
        parts.append(f"{summary.stamps_out_of_order} stamps out of order")
    parts.append(f"{summary.mean_bytes:.0f} B mean, {summary.messages} messages")
    return ", ".join(parts)


def summary_json(key: str, s: TrafficSummary) -> dict[str, object]:
    """One key's numbers as JSON."""
    def rate(r: Rate | None) -> dict[str, float] | None:
        return None if r is None else {"hz": r.hz, "min_period_s": r.min_period_s, "max_period_s": r.max_period_s,
                                       "std_period_s": r.std_period_s}

    return {"key": key, "type": s.type_name, "messages": s.messages, "by_stamp": rate(s.by_stamp),
            "by_arrival": rate(s.by_arrival), "mean_bytes": s.mean_bytes, "max_bytes": s.max_bytes,
            "stamps_out_of_order": s.stamps_out_of_order}


def _list(bus: Bus, args: argparse.Namespace) -> int:
    traffic = Traffic(bus, [bus.keys.all_data, bus.keys.all_logs], 1000)
    time.sleep(max(0.1, args.duration))
    summaries = traffic.summaries()
    declared = publishers(bus)
    keys = sorted(set(summaries) | {k for k in declared if k.startswith(bus.keys.prefix + "/")})
    rows = []
    for key in keys:
        s = summaries.get(key)
        row = summary_json(key, s) if s else {"key": key, "type": "", "messages": 0}
        row["publishers"] = declared.get(key, [])
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    if not rows:
        print(f"no traffic in {bus.keys.prefix}/ for {args.duration:.1f} s (is anything running in this namespace?)")
        return 0
    width = max(len(bus.keys.relative(r["key"])) for r in rows)  # type: ignore[arg-type]
    print(f"{'KEY':<{width}}  {'TYPE':<24} {'STAMP':>9} {'ARRIVAL':>9} {'SIZE':>8}  PUBLISHERS")
    for key, row in zip(keys, rows, strict=True):
        s = summaries.get(key)
        size = f"{s.mean_bytes:.0f} B" if s else "-"
        print(f"{bus.keys.relative(key):<{width}}  {(s.type_name if s else '(no messages)'):<24} "
              f"{_hz(s.by_stamp) if s else '-':>9} {_hz(s.by_arrival) if s else '-':>9} {size:>8}  "
              f"{', '.join(row['publishers']) or '-'}")  # type: ignore[arg-type]
    return 0


def _rates(bus: Bus, args: argparse.Namespace) -> int:
    if args.window < 2 or args.interval <= 0:
        print("retrace topic hz: --window must be ≥ 2 and --interval > 0", file=sys.stderr)
        return 2
    exprs = [k if k.startswith("retrace/") else bus.keys.data(k) for k in args.keys]
    traffic = Traffic(bus, exprs, args.window)
    end = time.monotonic() + args.duration if args.duration > 0 else None
    try:
        while end is None or time.monotonic() < end:
            time.sleep(args.interval if end is None else max(0.0, min(args.interval, end - time.monotonic())))
            summaries = traffic.summaries()
            if not summaries:
                print(f"no messages on {' '.join(args.keys)} yet", flush=True)
                continue
            for key, s in summaries.items():
                if args.json:
                    print(json.dumps(summary_json(key, s)), flush=True)
                else:
                    print(f"{bus.keys.relative(key)}: {rate_line(s)}", flush=True)
    except KeyboardInterrupt:
        pass
    return 0


def main(argv: list[str] | None = None) -> int:
    """List keys or print rates; 0 unless the options are bad."""
    args = build_parser().parse_args(argv)
    with open_client_bus(args) as bus:
        time.sleep(0.3)  # join the network before listening
        return _list(bus, args) if args.action == "list" else _rates(bus, args)
