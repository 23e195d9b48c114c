"""``retrace view``: watch a running robot (or a replay) live in Foxglove.

Serves the robot's namespace as a Foxglove WebSocket server: connect Foxglove to
ws://HOST:PORT (default ws://127.0.0.1:8765) and import the layout examples/foxglove-layout.json
(or write it with --write-layout FILE). It shows the camera, the taught route in 3D with
thumbnails of its keyframes, the robot (odometry), the planner's reference and belief and the
true pose (simulation) in the frames world → odom → base_link, the planner's corrections and
state, the command of every controller and the selected one, and the processes' log lines.
Timestamps are the messages' stamps, and the server's time is the newest stamp, so a simulation
runs on sim time in Foxglove too.
"""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path

from foxglove.websocket import ChannelView, Client, ServerListener

from retrace import messages
from retrace.foxglove import topics
from retrace.recording.replay import relative_key
from retrace.route.format import Route, RouteError, load_route
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain
from retrace.runtime.node import InputSpec, Node, NodeSpec
from retrace.runtime.process import add_process_arguments

DEFAULT_PORT = 8765
#: How often the server's time is sent and late subscribers get the route again (wall seconds).
TICK_S = 0.1


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace view``."""
    parser = ArgumentParser(prog="retrace view", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"WebSocket port (default {DEFAULT_PORT}; "
                        "0 picks a free one)")
    parser.add_argument("--address", default="127.0.0.1",
                        help="address to serve on (default 127.0.0.1; 0.0.0.0 for other machines)")
    parser.add_argument("--route", default=None, metavar="DIR",
                        help="taught route to draw (default: the one the planner names, if it is on this machine)")
    parser.add_argument("--no-thumbnails", action="store_true", help="draw the route without keyframe thumbnails")
    parser.add_argument("--write-layout", default=None, metavar="FILE",
                        help="write the Foxglove layout for these channels to FILE and exit")
    add_process_arguments(parser, default_name="view")
    return parser


SPEC = NodeSpec(
    name="view", parser=build_parser, about="serves the namespace to Foxglove over a WebSocket",
    inputs=(InputSpec("**", None, "every data stream", optional=True),
            InputSpec("@log/**", None, "every process's log lines", optional=True)),
)


def _find_route(where: str) -> Route | None:
    try:
        return load_route(where)
    except RouteError:
        return None


class _Subscriptions(ServerListener):
    """Notes when a viewer subscribes to a topic that is sent rarely (the SDK's other callbacks: no-ops)."""

    def __init__(self) -> None:
        self.latched_wanted = threading.Event()

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        if channel.topic in topics.LATCHED:
            self.latched_wanted.set()


def main(argv: list[str] | None = None) -> int:
    """Serve until SIGINT/SIGTERM; exit 1 if the route or the port cannot be used."""
    args = build_parser().parse_args(argv)
    if args.write_layout:
        from retrace.foxglove.layout import write_layout

        print(f"wrote {write_layout(Path(args.write_layout))}")
        return 0
    if not 0 <= args.port <= 65535:
        raise SystemExit("retrace view: --port must be within 0 … 65535")
    try:
        route = load_route(args.route) if args.route else None
    except RouteError as exc:
        print(f"retrace view: {exc}", file=sys.stderr)
        return 1
    import foxglove

    from retrace.foxglove.bridge import FoxgloveBridge

    runtime = Node(SPEC, args)
    context = foxglove.Context()
    listener = _Subscriptions()
    try:
        server = foxglove.start_server(name=f"retrace {runtime.keys.robot}", host=args.address, port=args.port,
                                       capabilities=[foxglove.Capability.Time], server_listener=listener,
                                       context=context)
    except Exception as exc:  # the SDK raises its own error type for a port in use
        runtime.log.error("cannot serve on %s:%d: %s", args.address, args.port, exc)
        runtime.close()
        return 1
    bridge = FoxgloveBridge(context, route, thumbnails=not args.no_thumbnails, find_route=_find_route)

    def on_sample(key: str, payload: bytes, _encoding: str) -> None:
        try:
            message = messages.decode_any(payload)
        except messages.MessageError:
            runtime.counters.add("rejected")
            return
        bridge.add(relative_key(key), message)

    runtime.subscribe_raw("**", on_sample)
    runtime.subscribe_raw("@log/**", on_sample)
    runtime.info.update({"url": f"ws://{args.address}:{server.port}"})
    runtime.state = "serving"
    runtime.log.info("Foxglove: open a connection to ws://%s:%d (layout: examples/foxglove-layout.json)",
                     args.address, server.port)
    try:
        while not runtime.wait(TICK_S):
            if bridge.latest_stamp_ns > 0:
                server.broadcast_time(bridge.latest_stamp_ns)
            if listener.latched_wanted.is_set():
                listener.latched_wanted.clear()
                bridge.resend_latched()
            if bridge.route is not None:
                runtime.info["route"] = str(bridge.route.path)
    finally:
        server.stop()
        runtime.close()
    return 0
