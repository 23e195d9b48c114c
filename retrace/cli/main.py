"""Entry point of ``retrace``: dispatches ``retrace <command> …`` to the command's module.

Every command module has ``build_parser()`` and ``main(argv) -> int``; modules are imported only
when their command runs, so ``retrace status`` starts fast whatever else is installed.
"""

from __future__ import annotations

import importlib
import sys

#: command → (module, one-line help). Add a line here to add a command.
COMMANDS: dict[str, tuple[str, str]] = {
    "status": ("retrace.cli.status", "list the live processes of a namespace and their counters"),
    "up": ("retrace.cli.up", "start the processes a launch file assigns to this host"),
    "echo": ("retrace.cli.echo", "print decoded messages of a key live"),
    "ping": ("retrace.cli.ping", "measure bus latency to a pong process"),
    "pong": ("retrace.processes.pong.process", "diagnostic process answering pings"),
    "record": ("retrace.cli.record", "record the namespace (or given keys) to an MCAP file"),
    "replay": ("retrace.cli.replay", "publish a recording back onto Zenoh with its timing"),
    "replay-control": ("retrace.cli.replay_control", "pause, resume or step a running replay"),
    "recordings": ("retrace.cli.recordings", "list, summarise or recover MCAP recordings"),
    "export": ("retrace.cli.export", "export a recording to Foxglove-readable MCAP"),
    "plot": ("retrace.cli.plot", "plot trajectories and errors of a recording"),
}


def _usage() -> str:
    width = max(len(name) for name in COMMANDS)
    lines = ["usage: retrace <command> [options]   (retrace <command> --help for each)", "",
             "teach-and-repeat navigation for skid-steer robots", "", "commands:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, help_) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; exit status as the command returns it."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    if argv[0] == "--version":
        from retrace import __version__

        print(f"retrace {__version__}")
        return 0
    command = argv[0]
    if command not in COMMANDS:
        print(f"retrace: unknown command {command!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[command][0])
    try:
        return int(module.main(argv[1:]) or 0)
    except KeyboardInterrupt:
        return 130
