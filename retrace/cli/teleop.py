"""``retrace teleop``: drive the robot by hand, from the keyboard or a gamepad.

Keyboard (default): w/s or the up/down arrows make it faster or slower (or reverse), a/d or the
left/right arrows turn it, space or x stops, q quits. The current command goes out 20 times a
second; on exit a zero.

Gamepad (``--gamepad``, or ``--gamepad /dev/input/eventN``): the Jackal's PS4 pad as Clearpath
maps it. Hold L1 (the dead man) and steer with the left stick; hold R1 as well for turbo.
Letting go of L1 sends one zero and then nothing. Needs the evdev package
(``pip install 'retrace[gamepad]'``).

Commands go on ``cmd_vel`` (``--stream`` to change). With no controller active the driver takes
them directly; quit teleop before `retrace control use` hands the robot to a controller. A robot
whose commands stop is stopped by the driver's watchdog. ``--sim-time`` stamps the commands on
the simulator's clock, like the processes around them.
"""

from __future__ import annotations

import argparse
import os
import select
import sys
import termios
import threading
import time
import tty
from collections.abc import Callable

from retrace import messages
from retrace.bus.session import Bus, Publisher
from retrace.cli.client import add_client_arguments, open_client_bus
from retrace.jackal.kinematics import MAX_SPEED_MPS, MAX_YAW_RATE_RADPS
from retrace.runtime.arguments import ArgumentParser, float_up_to, positive_float
from retrace.runtime.help_text import plain
from retrace.runtime.robot_clock import RobotClock
from retrace.teleop.keyboard import HELP, TeleopCommand, apply_key, split_keys

RATE_HZ = 20.0
NowNs = Callable[[], int]

__all__ = ["TeleopCommand", "apply_key", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace teleop``."""
    parser = ArgumentParser(prog="retrace teleop", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stream", default="cmd_vel", help="stream to publish on (default cmd_vel)")
    parser.add_argument("--speed-step", type=positive_float, default=0.05, help="m/s per w/s press (default 0.05)")
    parser.add_argument("--turn-step", type=positive_float, default=0.1, help="rad/s per a/d press (default 0.1)")
    parser.add_argument("--max-speed", type=float_up_to(MAX_SPEED_MPS, "m/s"), default=0.6,
                        help="largest speed, m/s (default 0.6)")
    parser.add_argument("--max-turn", type=float_up_to(MAX_YAW_RATE_RADPS, "rad/s"), default=1.5,
                        help="largest turn rate, rad/s (default 1.5)")
    parser.add_argument("--gamepad", nargs="?", const="auto", default=None, metavar="DEVICE",
                        help="drive with a gamepad (the first one found, or this /dev/input/event device)")
    parser.add_argument("--sim-time", action="store_true", default=os.environ.get("RETRACE_SIM_TIME") == "1",
                        help="before the robot's odometry is heard, stamp commands on sim/clock (simulation), "
                             "not on the wall clock")
    add_client_arguments(parser)
    return parser


def _stamper(bus: Bus, sim_time: bool) -> NowNs:
    """Commands carry the robot's clock, which judges their freshness: its odometry's stamps run on
    by the time since (RobotClock); before any odometry, sim/clock or this machine's clock."""
    fallback: NowNs = time.time_ns
    if sim_time:
        from retrace.runtime.clock import BusClock

        fallback = BusClock(bus).now_ns
    return RobotClock(bus, fallback).now_ns


def _send(pub: Publisher[messages.VelocityCommand], now_ns: NowNs, vx: float, omega: float) -> None:
    pub.put(messages.VelocityCommand(pub.next_seq(), now_ns(), "base_link", vx, omega, "teleop"))


def _keyboard(args: argparse.Namespace, pub: Publisher[messages.VelocityCommand], now_ns: NowNs) -> None:
    cmd: TeleopCommand | None = TeleopCommand()
    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    print(HELP, file=sys.stderr)
    pending = ""
    try:
        tty.setcbreak(fd)
        next_tick = time.monotonic()
        while cmd is not None:
            ready, _, _ = select.select([fd], [], [], max(0.0, next_tick - time.monotonic()))
            if ready:
                chunk = os.read(fd, 64).decode(errors="replace")
                if not chunk:
                    break  # the terminal went away
                keys, pending = split_keys(pending + chunk)
                for key in keys:
                    cmd = apply_key(cmd, key, args.speed_step, args.turn_step, args.max_speed, args.max_turn)
                    if cmd is None:
                        break
                if cmd is not None:
                    print(f"\rvx {cmd.vx_mps:+.2f} m/s  omega {cmd.omega_radps:+.2f} rad/s   ",
                          end="", file=sys.stderr)
            if cmd is not None and time.monotonic() >= next_tick:
                _send(pub, now_ns, cmd.vx_mps, cmd.omega_radps)
                next_tick += 1.0 / RATE_HZ
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


def _gamepad(args: argparse.Namespace, pub: Publisher[messages.VelocityCommand], now_ns: NowNs) -> int:
    from retrace.teleop.gamepad import PadMapping, PadState, open_pad, pad_command, read_events

    try:
        device = open_pad(None if args.gamepad == "auto" else args.gamepad)
    except OSError as exc:
        print(f"retrace teleop: {exc}", file=sys.stderr)
        return 1
    mapping = PadMapping(speed_mps=min(PadMapping.speed_mps, args.max_speed),
                         turbo_speed_mps=min(PadMapping.turbo_speed_mps, args.max_speed),
                         turn_radps=min(PadMapping.turn_radps, args.max_turn),
                         turbo_turn_radps=min(PadMapping.turbo_turn_radps, args.max_turn))
    state, lock, stop = PadState(), threading.Lock(), threading.Event()
    reader = threading.Thread(target=read_events, args=(device, state, lock, stop), daemon=True)
    reader.start()
    print(f"{device.name}: hold L1 and steer with the left stick (R1 too: turbo); Ctrl-C quits", file=sys.stderr)
    driving = False
    try:
        while reader.is_alive():
            with lock:
                command = pad_command(state, mapping)
            if command is not None:
                _send(pub, now_ns, *command)
            elif driving:
                _send(pub, now_ns, 0.0, 0.0)  # dead man let go: one explicit zero, then silence
            driving = command is not None
            time.sleep(1.0 / RATE_HZ)
        print("retrace teleop: the gamepad went away", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    finally:
        stop.set()
        reader.join(1.0)
        device.close()


def main(argv: list[str] | None = None) -> int:
    """Drive until q (keyboard) or Ctrl-C (gamepad); exit 2 without a terminal, 1 without a gamepad."""
    args = build_parser().parse_args(argv)
    if args.gamepad is None and not sys.stdin.isatty():
        print("retrace teleop: needs a terminal on stdin (or --gamepad)", file=sys.stderr)
        return 2
    bus = open_client_bus(args)
    pub = bus.publisher(args.stream, messages.VelocityCommand, command=True)
    now_ns = _stamper(bus, args.sim_time)
    try:
        if args.gamepad is not None:
            return _gamepad(args, pub, now_ns)
        _keyboard(args, pub, now_ns)
        return 0
    finally:
        _send(pub, now_ns, 0.0, 0.0)
        bus.close()
        print(file=sys.stderr)
