"""Credentials for a secured robot–laptop link: a private CA, the robot's TLS certificate,
Zenoh user/password dictionaries, and the two Zenoh configs that use them.

The robot's launcher listens on TLS and checks user/password (docs/zenoh-mcap.md §8.2); the
laptop's launcher connects with the CA and its own user. A peer without both can neither join
the network nor publish a command the driver would see. Keys and passwords are written 0600.
"""

from __future__ import annotations

import dataclasses
import ipaddress
import json
import os
import secrets
import subprocess
import tempfile
from pathlib import Path

import zenoh


@dataclasses.dataclass(frozen=True)
class SecureLink:
    """Paths of everything ``make_secure_link`` wrote."""

    directory: Path
    robot_config: Path
    laptop_config: Path
    ca_certificate: Path
    users_file: Path


def _openssl(*args: str) -> None:
    result = subprocess.run(["openssl", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"openssl {args[0]} failed: {result.stderr.strip()}")


def _write_private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as handle:
        handle.write(text)


def make_secure_link(directory: str | Path, robot_address: str, port: int = 7447, days: int = 825,
                     laptop_user: str = "laptop", listen_address: str = "0.0.0.0") -> SecureLink:
    """Create CA, robot certificate (SAN: the robot's address, localhost), users and configs."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    try:
        ipaddress.ip_address(robot_address)
        san = f"subjectAltName=IP:{robot_address},DNS:localhost,IP:127.0.0.1"
    except ValueError:
        san = f"subjectAltName=DNS:{robot_address},DNS:localhost,IP:127.0.0.1"
    ca_key, ca_pem = out / "ca.key", out / "ca.pem"
    robot_key, robot_pem = out / "robot.key", out / "robot.pem"
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(ca_key), "-out", str(ca_pem),
             "-days", str(days), "-subj", "/CN=retrace robot CA")
    with tempfile.TemporaryDirectory() as tmp:
        csr, ext = Path(tmp) / "robot.csr", Path(tmp) / "ext.cnf"
        ext.write_text(san + "\n")
        _openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", str(robot_key), "-out", str(csr),
                 "-subj", "/CN=retrace robot")
        _openssl("x509", "-req", "-in", str(csr), "-CA", str(ca_pem), "-CAkey", str(ca_key),
                 "-CAcreateserial", "-out", str(robot_pem), "-days", str(days), "-extfile", str(ext))
    for key in (ca_key, robot_key):
        key.chmod(0o600)
    robot_password, laptop_password = secrets.token_urlsafe(18), secrets.token_urlsafe(18)
    users = out / "users.txt"
    _write_private(users, f"robot:{robot_password}\n{laptop_user}:{laptop_password}\n")
    robot_cfg = {
        "mode": "router",
        "listen": {"endpoints": [f"tls/{listen_address}:{port}"]},
        "transport": {
            "link": {"tls": {"listen_certificate": str(robot_pem.resolve()),
                             "listen_private_key": str(robot_key.resolve())}},
            "auth": {"usrpwd": {"user": "robot", "password": robot_password,
                                "dictionary_file": str(users.resolve())}},
        },
    }
    laptop_cfg = {
        "mode": "router",
        "connect": {"endpoints": [f"tls/{robot_address}:{port}"]},
        "transport": {
            "link": {"tls": {"root_ca_certificate": str(ca_pem.resolve())}},
            "auth": {"usrpwd": {"user": laptop_user, "password": laptop_password,
                                "dictionary_file": str(users.resolve())}},
        },
    }
    robot_path, laptop_path = out / "robot.json5", out / "laptop.json5"
    _write_private(robot_path, json.dumps(robot_cfg, indent=2) + "\n")
    _write_private(laptop_path, json.dumps(laptop_cfg, indent=2) + "\n")
    return SecureLink(out, robot_path, laptop_path, ca_pem, users)


def credentials_of(config_file: str | Path) -> tuple[str, str] | None:
    """The (user, password) a Zenoh config file authenticates with, or None."""
    cfg = zenoh.Config.from_file(str(config_file))
    user = json.loads(cfg.get_json("transport/auth/usrpwd/user"))
    password = json.loads(cfg.get_json("transport/auth/usrpwd/password"))
    return (user, password) if user and password else None


def write_child_config(directory: Path, credentials: tuple[str, str]) -> Path:
    """A 0600 Zenoh config carrying only the credentials, for a launcher's local children."""
    user, password = credentials
    path = directory / "child.json5"
    _write_private(path, json.dumps({"transport": {"auth": {"usrpwd": {"user": user, "password": password}}}}))
    return path
