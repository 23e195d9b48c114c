"""``retrace secure init DIR --robot-address ADDR``: credentials for a TLS + user/password
robot–laptop link (a private CA, the robot's certificate, users, and two Zenoh configs).

Then point the launch file's hosts at them:  ``[hosts.robot] zenoh_config = "DIR/robot.json5"``
and ``[hosts.laptop] zenoh_config = "DIR/laptop.json5"``. Copy DIR to both machines.
"""

from __future__ import annotations

import argparse

from retrace.launch.security import make_secure_link
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace secure``."""
    parser = argparse.ArgumentParser(prog="retrace secure", description=plain(__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="action", required=True)
    init = sub.add_parser("init", help="create the CA, certificate, users and Zenoh configs")
    init.add_argument("directory")
    init.add_argument("--robot-address", required=True, help="IP address or host name of the robot")
    init.add_argument("--port", type=int, default=7447, help="TLS port on the robot (default 7447)")
    init.add_argument("--days", type=int, default=825, help="certificate lifetime")
    init.add_argument("--listen-address", default="0.0.0.0", help="address the robot listens on")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Write the files and say where they went."""
    args = build_parser().parse_args(argv)
    link = make_secure_link(args.directory, args.robot_address, args.port, args.days,
                            listen_address=args.listen_address)
    print(f"robot config:  {link.robot_config}\nlaptop config: {link.laptop_config}\n"
          f"CA:            {link.ca_certificate}\nusers:         {link.users_file} (keep private)")
    return 0
