"""``retrace ping``: send Pings to a pong process and print latency percentiles.

Same host: one-way latency (pong receive stamp − ping stamp, one clock). Across hosts: the
round trip, which needs no clock sync.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

from retrace import messages
from retrace.bus import keys
from retrace.cli.client import add_client_arguments, open_client_bus
from retrace.core.statistics import percentile
from retrace.runtime.arguments import ArgumentParser, non_negative_float, non_negative_int, positive_int
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace ping``."""
    parser = ArgumentParser(prog="retrace ping", description=plain(__doc__))
    add_client_arguments(parser)
    parser.add_argument("-n", "--count", type=positive_int, default=1000, help="pings to send (default 1000)")
    parser.add_argument("--interval", type=non_negative_float, default=0.002, help="seconds between pings")
    parser.add_argument("--size", type=non_negative_int, default=0, help="padding bytes per ping")
    return parser


def measure(bus, count: int, interval_s: float, size: int, timeout_s: float = 5.0) -> dict[str, float]:
    """Ping ``count`` times; return one-way and round-trip p50/p99/max in ms and the loss."""
    one_way_ms: list[float] = []
    rtt_ms: list[float] = []
    sent_at: dict[int, int] = {}
    lock = threading.Lock()

    def on_pong(pong: messages.Pong) -> None:
        now = time.time_ns()
        with lock:
            sent = sent_at.pop(pong.ping_seq, None)
            if sent is None:
                return
            one_way_ms.append((pong.stamp_ns - pong.ping_stamp_ns) / 1e6)
            rtt_ms.append((now - sent) / 1e6)

    bus.subscribe(keys.PONG, messages.Pong, on_pong)
    pub = bus.publisher(keys.PING, messages.Ping, command=True)
    if not pub.wait_matched(timeout_s):
        raise RuntimeError("no pong process answers in this namespace (start `retrace pong`)")
    # warm up until a pong comes back, so that both directions are routed before measuring
    warmed = threading.Event()
    bus.subscribe(keys.PONG, messages.Pong, lambda _pong: warmed.set())
    end = time.monotonic() + timeout_s
    while not warmed.is_set():
        if time.monotonic() > end:
            raise RuntimeError("the pong process does not answer")
        pub.put(messages.Ping(pub.next_seq(), time.time_ns(), ""))
        warmed.wait(0.05)
    padding = bytes(size)
    for _ in range(count):
        seq = pub.next_seq()
        stamp = time.time_ns()
        with lock:
            sent_at[seq] = stamp
        pub.put(messages.Ping(seq, stamp, "", padding))
        time.sleep(interval_s)
    end = time.monotonic() + timeout_s  # wait for the stragglers (a loaded machine delays some)
    while time.monotonic() < end:
        with lock:
            if not sent_at:
                break
        time.sleep(0.01)
    with lock:
        received = len(rtt_ms)
    return {
        "sent": count, "received": received,
        "one_way_p50_ms": percentile(one_way_ms, 50), "one_way_p99_ms": percentile(one_way_ms, 99),
        "rtt_p50_ms": percentile(rtt_ms, 50), "rtt_p99_ms": percentile(rtt_ms, 99),
        "rtt_max_ms": max(rtt_ms, default=float("nan")),
    }


def main(argv: list[str] | None = None) -> int:
    """Print the latency summary of one ping run."""
    args = build_parser().parse_args(argv)
    with open_client_bus(args) as bus:
        time.sleep(0.3)
        try:
            result = measure(bus, args.count, args.interval, args.size)
        except RuntimeError as exc:  # nobody answers
            print(f"retrace ping: {exc}", file=sys.stderr)
            return 1
    print(f"{result['received']}/{result['sent']} pongs; one-way p50 {result['one_way_p50_ms']:.3f} ms "
          f"p99 {result['one_way_p99_ms']:.3f} ms; round trip p50 {result['rtt_p50_ms']:.3f} ms "
          f"p99 {result['rtt_p99_ms']:.3f} ms max {result['rtt_max_ms']:.3f} ms")
    return 0 if result["received"] == result["sent"] else 1
