"""``retrace secure init DIR --robot-address ADDR``: credentials for a TLS + user/password
robot–laptop link (a private CA, the robot's certificate, users, and two Zenoh configs).

An existing folder of credentials is never overwritten without ``--force``; with it, the robot
certificate, passwords and configs are issued again from the folder's CA, which is kept (the
laptop's copy of ca.pem stays valid; copy the new configs and users.txt to both machines).

Then point the launch file's hosts at them:  ``[hosts.robot] zenoh_config = "DIR/robot.json5"``
and ``[hosts.laptop] zenoh_config = "DIR/laptop.json5"``. Copy DIR to both machines.
"""

from __future__ import annotations

import argparse
import sys

from retrace.launch.security import SecureLinkError, make_secure_link
from retrace.runtime.arguments import ArgumentParser, output_folder, port_number, positive_int
from retrace.runtime.help_text import plain


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace secure``."""
    parser = ArgumentParser(prog="retrace secure", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="action", required=True)
    init = sub.add_parser("init", help="create the CA, certificate, users and Zenoh configs")
    init.add_argument("directory", type=output_folder, help="folder for the files (made if missing)")
    init.add_argument("--robot-address", required=True, help="IP address or host name of the robot")
    init.add_argument("--port", type=port_number, default=7447, help="TLS port on the robot (default 7447)")
    init.add_argument("--days", type=positive_int, default=825, help="certificate lifetime")
    init.add_argument("--force", action="store_true",
                      help="the folder holds credentials already: issue a new robot certificate, passwords "
                           "and configs from its CA (the CA itself is never replaced)")
    init.add_argument("--listen-address", default="0.0.0.0", help="address the robot listens on")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Write the files and say where they went."""
    args = build_parser().parse_args(argv)
    try:
        link = make_secure_link(args.directory, args.robot_address, args.port, args.days,
                                listen_address=args.listen_address, force=args.force)
    except SecureLinkError as exc:
        print(f"retrace secure: {exc}", file=sys.stderr)
        return 1
    print(f"robot config:  {link.robot_config}\nlaptop config: {link.laptop_config}\n"
          f"CA:            {link.ca_certificate}\nusers:         {link.users_file} (keep private)")
    return 0
