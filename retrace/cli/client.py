"""Options and session for command-line tools that talk to a namespace (not processes)."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os

from retrace.bus.session import Bus
from retrace.runtime.arguments import namespace
from retrace.runtime.process import DEFAULT_ROBOT, bus_config_from_args, open_bus


def add_client_arguments(parser: argparse.ArgumentParser) -> None:
    """Namespace and Zenoh endpoint options shared by every tool."""
    group = parser.add_argument_group("bus")
    group.add_argument("--robot", default=os.environ.get("RETRACE_ROBOT", DEFAULT_ROBOT), type=namespace,
                       help="robot namespace (env RETRACE_ROBOT)")
    group.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                       help="Zenoh endpoint to connect to (repeatable)")
    group.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                       help="Zenoh endpoint to listen on (repeatable)")
    group.add_argument("--zenoh-config", default=None, metavar="FILE", help="Zenoh JSON5 config file")
    group.add_argument("--zenoh-mode", default="peer", choices=["peer", "client", "router"],
                       help="Zenoh session mode")


def open_client_bus(args: argparse.Namespace) -> Bus:
    """A bus for a short-lived tool; Zenoh's own logs stay quiet unless asked for."""
    logging.basicConfig(level=os.environ.get("RETRACE_LOG_LEVEL", "WARNING").upper(),
                        format="%(levelname)s %(name)s: %(message)s")
    # A tool joins the host's rendezvous but never holds it: a launcher starting while a tool runs
    # would otherwise be left off it, and every later tool on that host an island.
    return open_bus(args.robot, dataclasses.replace(bus_config_from_args(args), hold_rendezvous=False), "retrace")
