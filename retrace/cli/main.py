"""Entry point of ``retrace``: dispatches ``retrace <command> …`` to the command's module.

Every command module has ``build_parser()`` and ``main(argv) -> int``; modules are imported only
when their command runs, so ``retrace status`` starts fast whatever else is installed.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys

#: command → (module, one-line help). Add a line here to add a command.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("retrace.cli.demo", "teach and repeat a route in simulation and print the result"),
    "eval": ("retrace.cli.eval", "the paper's experiments as a sweep: controllers x speeds x terrains x seeds"),
    "status": ("retrace.cli.status", "list the live processes of a namespace and their counters"),
    "up": ("retrace.cli.up", "start the processes a launch file assigns to this host"),
    "graph": ("retrace.cli.graph", "the processes and the keys between them, from their node specs (--launch FILE)"),
    "topic": ("retrace.cli.topic", "list the keys with traffic, or print their rates (topic list, topic hz KEY)"),
    "echo": ("retrace.cli.echo", "print decoded messages of a key live"),
    "ping": ("retrace.cli.ping", "measure bus latency to a pong process"),
    "pong": ("retrace.processes.pong.node", "diagnostic process answering pings"),
    "teach": ("retrace.processes.planner.teach", "record a route: keyframe every 0.1 m / 5 deg while driven"),
    "repeat": ("retrace.processes.planner.repeat", "repeat a taught route: localise, publish the reference"),
    "route": ("retrace.cli.route", "summarise a taught route and draw it (route info ROUTE --png OUT)"),
    "teleop": ("retrace.cli.teleop", "drive the robot from the keyboard (publishes cmd_vel, --stream to change)"),
    "controller": ("retrace.processes.controller.node", "run a control law (--law smc|baseline)"),
    "control-selector": ("retrace.processes.control_selector.node", "controller mux: one active, failover"),
    "control": ("retrace.cli.control", "choose the active controller, set gains, list controllers"),
    "jackal-driver": ("retrace.processes.jackal_driver.node", "Jackal base driver over rosserial (--port)"),
    "ros2-bridge": ("retrace.processes.ros2_bridge.node",
                    "drive a ROS 2 robot (Jazzy over rmw_zenoh, Humble over zenoh-bridge-ros2dds)"),
    "mcu-emulator": ("retrace.processes.mcu_emulator.node", "emulated Jackal MCU on a pty"),
    "teach-drive": ("retrace.processes.teach_drive.node", "scripted teach driver for simulation"),
    "secure": ("retrace.cli.secure", "create TLS and user/password credentials for the robot-laptop link"),
    "record": ("retrace.processes.record.node", "record the namespace (or given keys) to an MCAP file"),
    "replay": ("retrace.processes.replay.node", "publish a recording back onto Zenoh with its timing"),
    "replay-control": ("retrace.cli.replay_control", "pause, resume or step a running replay"),
    "recordings": ("retrace.cli.recordings", "list, summarise or recover MCAP recordings"),
    "export": ("retrace.cli.export", "export a recording for Foxglove (--foxglove) or as a rosbag2 (--ros2)"),
    "view": ("retrace.processes.view.node", "watch the robot live in Foxglove (a WebSocket server of the namespace)"),
    "plot": ("retrace.cli.plot", "plot trajectories and errors of a recording"),
    "sim": ("retrace.processes.sim.node", "simulated Jackal: slip, emulated MCU pty, sim clock, ground truth"),
    "camera": ("retrace.processes.camera.node", "camera frames from the simulator, a device, a video or a folder"),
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
        code = int(module.main(argv[1:]) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # the reader of stdout went away (`retrace control list | head`): stop quietly, as a
        # process killed by SIGPIPE would, and keep the interpreter from flushing into it again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    finally:
        session = sys.modules.get("retrace.bus.session")
        if session is not None:
            session.close_all()  # a session left open by a command that failed would hang the exit
