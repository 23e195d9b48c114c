"""``retrace up FILE [--host NAME]``: start this host's processes of a launch file.

Before it starts anything it checks the whole file's graph (every host's processes, from their
node specs): a process that reads a key no process writes, or writes one no process reads, is
refused with the key named (``retrace graph --launch FILE`` shows the graph). Restarts (or
reports) a process that dies, by its ``restart`` policy; Ctrl-C or SIGTERM stops them all. The
robot/laptop split is two ``up`` calls, one on each machine, with one file.
"""

from __future__ import annotations

import argparse
import socket
import sys
import tempfile
import time
from pathlib import Path

import zenoh

from retrace.bus.config import build_zenoh_config
from retrace.launch.graph import GraphError, launch_graph, refusal
from retrace.launch.launch_file import LaunchFileError, load_launch_file
from retrace.launch.security import credentials_of, exposure, write_child_config
from retrace.launch.supervisor import Supervisor, free_loopback_port
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain
from retrace.runtime.process import ProcessRuntime, add_process_arguments, bus_config_from_args


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace up``."""
    parser = ArgumentParser(prog="retrace up", description=plain(__doc__))
    parser.add_argument("file", help="launch file (TOML)")
    parser.add_argument("--host", default=None,
                        help="which host's processes to start (default: this machine's hostname, "
                             "or the only host of the file)")
    parser.add_argument("--dry-run", action="store_true", help="print what would start, start nothing")
    parser.add_argument("--insecure", action="store_true",
                        help="listen beyond loopback although no peer has to log in (no user/password, no "
                             "mutual TLS): anyone on the network may then drive the robot. Without it, "
                             "`up` refuses such a listener (docs/real-jackal.md, \"Who may drive the robot\")")
    add_process_arguments(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Supervise until interrupted; exit 1 if the file or host is unusable."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        launch = load_launch_file(args.file)
        host = args.host
        if host is None:
            host = socket.gethostname() if socket.gethostname() in launch.hosts else None
            if host is None and len(launch.hosts) == 1:
                host = next(iter(launch.hosts))
            if host is None:
                raise LaunchFileError(f"{args.file}: say which host with --host ({', '.join(sorted(launch.hosts))})")
        specs = launch.for_host(host)
        graph = launch_graph(launch)  # every host's processes: a key one writes, another reads
    except (LaunchFileError, GraphError) as exc:
        print(f"retrace up: {exc}", file=sys.stderr)
        return 1
    for warning in graph.warnings:
        print(f"retrace up: {warning}", file=sys.stderr)
    refused = refusal(launch, graph)
    if refused:
        print(f"retrace up: {refused}", file=sys.stderr)
        return 1
    if args.dry_run:
        for spec in specs:
            print(f"{spec.name}: retrace {' '.join(spec.command)} (restart={spec.restart})")
        return 0
    spec = launch.hosts[host]
    port = free_loopback_port()
    args.robot = launch.robot
    args.name = args.name or host.replace(" ", "_").lower()
    args.zenoh_mode = "router"
    args.listen = [*args.listen, *spec.listen, f"tcp/127.0.0.1:{port}"]
    args.connect = [*args.connect, *spec.connect]
    args.zenoh_config = args.zenoh_config or spec.zenoh_config
    try:
        problem = exposure(build_zenoh_config(bus_config_from_args(args)))
        credentials = credentials_of(args.zenoh_config) if args.zenoh_config else None
    except (OSError, zenoh.ZError) as exc:
        print(f"retrace up: {exc}", file=sys.stderr)
        return 1
    if problem and not args.insecure:
        print(f"retrace up: refusing to start: {problem}; use `retrace secure init` (docs/real-jackal.md), "
              "or pass --insecure on a network you trust", file=sys.stderr)
        return 1
    child_env: dict[str, str] = {}
    private_dir = tempfile.TemporaryDirectory(prefix="retrace-up-")
    if credentials:
        # An authenticated launcher refuses unauthenticated links, its own children's included:
        # they get the credentials in a private file, never on the command line.
        child_env["RETRACE_ZENOH_CONFIG"] = str(write_child_config(Path(private_dir.name), credentials))
    runtime = ProcessRuntime("launcher", args)
    if problem:
        runtime.log.warning("--insecure: %s", problem)
    supervisor = Supervisor(launch, host, f"tcp/127.0.0.1:{port}", child_env)
    runtime.info["host"] = host
    supervisor.start()
    runtime.state = "supervising"
    try:
        while not runtime.wait(0.2):
            for event in supervisor.poll(time.monotonic()):
                runtime.log.warning(event)
                runtime.counters.add("child_exits" if "exited" in event else "child_restarts")
            runtime.info.update(supervisor.summary())
    finally:
        runtime.log.info("stopping %d processes", len(supervisor.children))
        supervisor.stop(hurry=runtime.hurry)
        runtime.close()
        private_dir.cleanup()
    return 0
