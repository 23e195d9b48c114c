"""``retrace echo KEY``: print the decoded messages on a key expression live.

KEY is relative to the namespace (``odom``, ``cmd_vel/*``, ``**``) unless it starts with
``retrace/``. Payloads that do not decode are shown with the reason, not skipped silently.
"""

from __future__ import annotations

import argparse
import json
import threading
import time

from retrace import messages
from retrace.cli.client import add_client_arguments, open_client_bus
from retrace.runtime.arguments import ArgumentParser, key_expression, non_negative_float, non_negative_int
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace echo``."""
    parser = ArgumentParser(prog="retrace echo", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("key", type=key_expression,
                        help="key expression, relative to retrace/<robot>/ (e.g. odom, cmd_vel/*)")
    add_client_arguments(parser)
    parser.add_argument("-n", "--count", type=non_negative_int, default=0, help="exit after N messages")
    parser.add_argument("--timeout", type=non_negative_float, default=0.0, help="exit after SECONDS (0: never)")
    parser.add_argument("--json", action="store_true", help="one JSON object per line")
    return parser


def describe(message: messages.Message) -> dict[str, object]:
    """A printable view of a message: bytes fields shown by length, not content."""
    out: dict[str, object] = {"type": message.SCHEMA}
    for name, value in message.to_dict().items():
        out[name] = f"<{len(value)} bytes>" if isinstance(value, bytes) else value
    return out


def main(argv: list[str] | None = None) -> int:
    """Subscribe and print until the count, the timeout or Ctrl-C."""
    args = build_parser().parse_args(argv)
    done = threading.Event()
    seen = 0
    lock = threading.Lock()

    def on_sample(key: str, payload: bytes, _encoding: str) -> None:
        nonlocal seen
        try:
            view: dict[str, object] = describe(messages.decode_any(payload))
        except messages.MessageError as exc:
            view = {"error": str(exc), "bytes": len(payload)}
        with lock:
            if done.is_set():
                return
            if args.json:
                print(json.dumps({"key": key, **view}, default=list), flush=True)
            else:
                print(f"{key}: {view}", flush=True)
            seen += 1
            if args.count and seen >= args.count:
                done.set()

    with open_client_bus(args) as bus:
        key = args.key if args.key.startswith("retrace/") else bus.keys.data(args.key)
        bus.subscribe_raw(key, on_sample)
        end = time.monotonic() + args.timeout if args.timeout > 0 else None
        try:
            while not done.wait(0.1):
                if end is not None and time.monotonic() > end:
                    break
        except KeyboardInterrupt:
            pass
    return 0
