"""``retrace teleop``: drive the robot from the keyboard (for teach runs on a real robot).

Keys: w/s faster/slower (or reverse), a/d turn left/right, space or x stop, q quit.
Publishes the current command at 20 Hz on ``cmd_vel`` (``--stream`` to change, e.g.
``cmd_vel/teleop`` behind the controller mux); sends zero on exit. A robot whose commands stop
is stopped by the driver's watchdog.
"""

from __future__ import annotations

import argparse
import dataclasses
import select
import sys
import termios
import time
import tty

from retrace import messages
from retrace.cli.client import add_client_arguments, open_client_bus
from retrace.jackal.kinematics import MAX_SPEED_MPS, MAX_YAW_RATE_RADPS
from retrace.runtime.arguments import ArgumentParser, float_up_to, positive_float

RATE_HZ = 20.0


@dataclasses.dataclass(frozen=True)
class TeleopCommand:
    """The command the keys have set: body speed and turn rate."""

    vx_mps: float = 0.0
    omega_radps: float = 0.0


def apply_key(cmd: TeleopCommand, key: str, speed_step_mps: float, turn_step_radps: float,
              max_speed_mps: float, max_turn_radps: float) -> TeleopCommand | None:
    """The command after one key press; None for quit. Unknown keys change nothing."""
    vx, omega = cmd.vx_mps, cmd.omega_radps
    if key in ("q", "\x03"):
        return None
    if key == "w":
        vx += speed_step_mps
    elif key == "s":
        vx -= speed_step_mps
    elif key == "a":
        omega += turn_step_radps
    elif key == "d":
        omega -= turn_step_radps
    elif key in (" ", "x"):
        vx = omega = 0.0
    clamp = lambda v, m: max(-m, min(m, round(v, 6)))  # noqa: E731
    return TeleopCommand(clamp(vx, max_speed_mps), clamp(omega, max_turn_radps))


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace teleop``."""
    parser = ArgumentParser(prog="retrace teleop", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stream", default="cmd_vel", help="stream to publish on (default cmd_vel)")
    parser.add_argument("--speed-step", type=positive_float, default=0.05, help="m/s per w/s press")
    parser.add_argument("--turn-step", type=positive_float, default=0.1, help="rad/s per a/d press")
    parser.add_argument("--max-speed", type=float_up_to(MAX_SPEED_MPS, "m/s"), default=0.6, help="m/s")
    parser.add_argument("--max-turn", type=float_up_to(MAX_YAW_RATE_RADPS, "rad/s"), default=1.5, help="rad/s")
    add_client_arguments(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Read keys from the terminal until q; exit 2 if stdin is not a terminal."""
    args = build_parser().parse_args(argv)
    if not sys.stdin.isatty():
        print("retrace teleop: needs a terminal on stdin", file=sys.stderr)
        return 2
    bus = open_client_bus(args)
    pub = bus.publisher(args.stream, messages.VelocityCommand, command=True)
    cmd: TeleopCommand | None = TeleopCommand()
    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    print("w/s speed, a/d turn, space stop, q quit", file=sys.stderr)
    try:
        tty.setcbreak(fd)
        next_tick = time.monotonic()
        while cmd is not None:
            ready, _, _ = select.select([sys.stdin], [], [], max(0.0, next_tick - time.monotonic()))
            if ready:
                cmd = apply_key(cmd, sys.stdin.read(1), args.speed_step, args.turn_step,
                                args.max_speed, args.max_turn)
                if cmd is not None:
                    print(f"\rvx {cmd.vx_mps:+.2f} m/s  omega {cmd.omega_radps:+.2f} rad/s   ",
                          end="", file=sys.stderr)
            if cmd is not None and time.monotonic() >= next_tick:
                pub.put(messages.VelocityCommand(pub.next_seq(), time.time_ns(), "base_link",
                                                 cmd.vx_mps, cmd.omega_radps, "teleop"))
                next_tick += 1.0 / RATE_HZ
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        pub.put(messages.VelocityCommand(pub.next_seq(), time.time_ns(), "base_link", 0.0, 0.0, "teleop"))
        bus.close()
        print(file=sys.stderr)
    return 0
