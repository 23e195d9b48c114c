"""``retrace mcu-emulator``: an emulated Jackal MCU (rosserial client) on a fresh pty.

Prints the pty's path and, with ``--link``, symlinks it there, so that ``retrace jackal-driver
--port LINK`` finds it. The wheels follow the commands with a first-order lag (``--tau-s``). Its
counters (frames, handshakes, drive frames) show in ``retrace status``.
"""

from __future__ import annotations

import argparse
import time

from retrace.jackal.emulator import EmulatorConfig, McuEmulator
from retrace.jackal.wheel_model import FirstOrderWheels
from retrace.runtime.arguments import ArgumentParser, finite_float, non_negative_float, positive_float
from retrace.runtime.help_text import plain
from retrace.runtime.node import Node, NodeSpec
from retrace.runtime.process import add_process_arguments


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the emulator."""
    parser = ArgumentParser(prog="retrace mcu-emulator", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = EmulatorConfig()
    parser.add_argument("--link", default=None, help="create a symlink to the pty here (e.g. /tmp/jackal)")
    parser.add_argument("--feedback-id", type=int, default=defaults.feedback_id)
    parser.add_argument("--status-id", type=int, default=defaults.status_id)
    parser.add_argument("--cmd-drive-id", type=int, default=defaults.cmd_drive_id)
    parser.add_argument("--wifi-id", type=int, default=defaults.wifi_id)
    parser.add_argument("--feedback-rate-hz", type=positive_float, default=defaults.feedback_rate_hz)
    parser.add_argument("--status-rate-hz", type=positive_float, default=defaults.status_rate_hz)
    parser.add_argument("--command-timeout-s", type=positive_float, default=defaults.command_timeout_s,
                        help="the emulated MCU's own command timeout (s)")
    parser.add_argument("--tau-s", type=positive_float, default=0.05, help="wheel speed time constant (s)")
    parser.add_argument("--imu-rate-hz", type=non_negative_float, default=defaults.imu_rate_hz,
                        help="publish imu/data_raw at this rate (the real MCU: 50; default 0: not at all)")
    parser.add_argument("--gyro-bias-radps", type=finite_float, default=0.0, help="bias added to the IMU's yaw rate")
    parser.add_argument("--md5-mismatch", action="append", default=[], metavar="TOPIC",
                        help="announce TOPIC with a wrong md5 (repeatable; the driver must refuse)")
    parser.add_argument("--estop", action="store_true", help="start with the external stop asserted")
    add_process_arguments(parser, default_name="mcu_emulator")
    return parser


#: It talks to the driver over its pty, not the bus: no keys.
SPEC = NodeSpec(name="mcu_emulator", parser=build_parser, about="an emulated Jackal MCU (rosserial) on a pty")


def main(argv: list[str] | None = None) -> int:
    """Run the emulator until SIGINT/SIGTERM."""
    args = build_parser().parse_args(argv)
    runtime = Node(SPEC, args)
    config = EmulatorConfig(
        feedback_id=args.feedback_id, status_id=args.status_id, cmd_drive_id=args.cmd_drive_id,
        wifi_id=args.wifi_id, feedback_rate_hz=args.feedback_rate_hz, status_rate_hz=args.status_rate_hz,
        command_timeout_s=args.command_timeout_s, imu_rate_hz=args.imu_rate_hz,
    )
    emulator = McuEmulator(FirstOrderWheels(tau_s=args.tau_s), config)
    emulator.faults.gyro_bias_radps = args.gyro_bias_radps
    emulator.faults.md5_mismatch = set(args.md5_mismatch)
    emulator.faults.estop = args.estop
    path = emulator.open(args.link)
    print(f"pty: {path}" + (f" (link {args.link})" if args.link else ""), flush=True)
    runtime.info.update(pty=path, link=args.link or "")
    emulator.run_in_thread(time.monotonic)
    runtime.state = "running"
    reported: dict[str, int] = {}
    try:
        while not runtime.wait(0.5):
            for name, value in emulator.counts_snapshot().items():
                if value != reported.get(name, 0):
                    runtime.counters.add(name, value - reported.get(name, 0))
                    reported[name] = value
            runtime.info["configured"] = str(emulator.configured)
    finally:
        emulator.stop()
        runtime.close()
    return 0
