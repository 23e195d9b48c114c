"""Credentials for a secured robot–laptop link: a private CA, the robot's TLS certificate,
Zenoh user/password dictionaries, and the two Zenoh configs that use them.

The robot's launcher listens on TLS and checks user/password (docs/zenoh-mcap.md §8.2); the
laptop's launcher connects with the CA and its own user. A peer without both can neither join
the network nor publish a command the driver would see. Keys and passwords are written 0600.
:func:`exposure` tells a launcher that would listen beyond loopback without such checks.
"""

from __future__ import annotations

import dataclasses
import ipaddress
import json
import os
import secrets
import shutil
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


class SecureLinkError(Exception):
    """Credentials that cannot be made (a folder that holds some already, no openssl…); one line."""


#: Every file ``make_secure_link`` writes (ca.srl: the CA's serial number counter).
CA_FILES = ("ca.key", "ca.pem", "ca.srl")
LEAF_FILES = ("robot.key", "robot.pem", "users.txt", "robot.json5", "laptop.json5")


def _openssl(*args: str) -> None:
    try:
        result = subprocess.run(["openssl", *args], capture_output=True, text=True)
    except FileNotFoundError:
        raise SecureLinkError("openssl is not installed (it makes the certificates)") from None
    if result.returncode != 0:
        raise SecureLinkError(f"openssl {args[0]} failed: {result.stderr.strip()}")


def _write_private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as handle:
        handle.write(text)


def make_secure_link(directory: str | Path, robot_address: str, port: int = 7447, days: int = 825,
                     laptop_user: str = "laptop", listen_address: str = "0.0.0.0",
                     force: bool = False) -> SecureLink:
    """Create CA, robot certificate (SAN: the robot's address, localhost), users and configs.

    A folder that already holds any of these files is refused, unless ``force``; even then its
    CA is kept (machines may trust it) and the robot certificate, passwords and configs are
    issued anew from it. Files are made in a scratch folder and moved in once all exist, so a
    failure leaves the folder as it was.
    """
    out = Path(directory)
    try:
        out.mkdir(exist_ok=True)
    except OSError as exc:
        raise SecureLinkError(f"cannot create {out}: {exc.strerror or exc}") from None
    existing = [name for name in (*CA_FILES, *LEAF_FILES) if (out / name).exists()]
    if existing and not force:
        raise SecureLinkError(f"{out} already holds credentials ({', '.join(existing)}); pass --force to "
                              "issue a new robot certificate, passwords and configs from its CA")
    ca_key, ca_pem = out / "ca.key", out / "ca.pem"
    keep_ca = ca_key.exists() or ca_pem.exists()
    if keep_ca and not (ca_key.exists() and ca_pem.exists()):
        missing = ca_key if not ca_key.exists() else ca_pem
        raise SecureLinkError(f"{out} holds half a CA ({missing.name} is missing): cannot issue from it, and "
                              "a CA that other machines may trust is never replaced; move it away first")
    try:
        ipaddress.ip_address(robot_address)
        san = f"subjectAltName=IP:{robot_address},DNS:localhost,IP:127.0.0.1"
    except ValueError:
        san = f"subjectAltName=DNS:{robot_address},DNS:localhost,IP:127.0.0.1"
    try:
        scratch = Path(tempfile.mkdtemp(prefix=".secure-init-", dir=out))
    except OSError as exc:
        raise SecureLinkError(f"cannot write in {out}: {exc.strerror or exc}") from None
    try:
        if not keep_ca:
            ca_key, ca_pem = scratch / "ca.key", scratch / "ca.pem"
            _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(ca_key), "-out", str(ca_pem),
                     "-days", str(days), "-subj", "/CN=retrace robot CA")
        robot_key, robot_pem = scratch / "robot.key", scratch / "robot.pem"
        csr, ext = scratch / "robot.csr", scratch / "ext.cnf"
        ext.write_text(san + "\n")
        _openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", str(robot_key), "-out", str(csr),
                 "-subj", "/CN=retrace robot")
        _openssl("x509", "-req", "-in", str(csr), "-CA", str(ca_pem), "-CAkey", str(ca_key),
                 "-CAcreateserial", "-out", str(robot_pem), "-days", str(days), "-extfile", str(ext))
        for key in (ca_key, robot_key):
            key.chmod(0o600)
        final = {name: (out / name).resolve() for name in (*CA_FILES, *LEAF_FILES)}
        robot_password, laptop_password = secrets.token_urlsafe(18), secrets.token_urlsafe(18)
        _write_private(scratch / "users.txt", f"robot:{robot_password}\n{laptop_user}:{laptop_password}\n")
        robot_cfg = {
            "mode": "router",
            "listen": {"endpoints": [f"tls/{listen_address}:{port}"]},
            "transport": {
                "link": {"tls": {"listen_certificate": str(final["robot.pem"]),
                                 "listen_private_key": str(final["robot.key"])}},
                "auth": {"usrpwd": {"user": "robot", "password": robot_password,
                                    "dictionary_file": str(final["users.txt"])}},
            },
        }
        laptop_cfg = {
            "mode": "router",
            "connect": {"endpoints": [f"tls/{robot_address}:{port}"]},
            "transport": {
                "link": {"tls": {"root_ca_certificate": str(final["ca.pem"])}},
                "auth": {"usrpwd": {"user": laptop_user, "password": laptop_password,
                                    "dictionary_file": str(final["users.txt"])}},
            },
        }
        _write_private(scratch / "robot.json5", json.dumps(robot_cfg, indent=2) + "\n")
        _write_private(scratch / "laptop.json5", json.dumps(laptop_cfg, indent=2) + "\n")
        for name in (*CA_FILES, *LEAF_FILES):
            if (scratch / name).exists():
                os.replace(scratch / name, out / name)
    except OSError as exc:
        raise SecureLinkError(f"cannot write the credentials in {out}: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return SecureLink(out, out / "robot.json5", out / "laptop.json5", out / "ca.pem", out / "users.txt")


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


#: Endpoint schemes that never leave the host.
LOCAL_SCHEMES = ("unixsock-stream", "unixpipe")
#: Schemes whose links are TLS (QUIC is TLS 1.3 inside).
TLS_SCHEMES = ("tls", "quic")


def is_loopback(endpoint: str) -> bool:
    """Whether a Zenoh endpoint (``tcp/127.0.0.1:7447``, ``tls/[::1]:7447#…``) only takes
    connections from this host. A host name other than ``localhost`` counts as reachable."""
    scheme, _, rest = endpoint.partition("/")
    if scheme in LOCAL_SCHEMES:
        return True
    address = rest.split("#", 1)[0].split("?", 1)[0]
    host = address.rsplit(":", 1)[0].strip("[]") if ":" in address else address
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def exposure(cfg: zenoh.Config) -> str | None:
    """Why a session built from ``cfg`` lets anyone who can reach one of its listen endpoints
    join the network (and so publish ``cmd_vel``); None if every such endpoint is loopback or
    checks who connects: user/password (a ``usrpwd`` dictionary) or mutual TLS."""
    listen = json.loads(cfg.get_json("listen/endpoints"))
    if isinstance(listen, dict):
        listen = listen.get(json.loads(cfg.get_json("mode")), [])
    exposed = [str(e) for e in listen or [] if not is_loopback(str(e))]
    if not exposed:
        return None
    if json.loads(cfg.get_json("transport/auth/usrpwd/dictionary_file")):
        return None  # every peer must log in
    mtls = bool(json.loads(cfg.get_json("transport/link/tls/enable_mtls")))
    if mtls and all(e.partition("/")[0] in TLS_SCHEMES for e in exposed):
        return None  # every peer must show a certificate of our CA
    tls = [e for e in exposed if e.partition("/")[0] in TLS_SCHEMES]
    what = "TLS without client authentication" if tls and len(tls) == len(exposed) else "no TLS and no authentication"
    return (f"listening on {', '.join(exposed)} with {what}: any machine that reaches the port may "
            "publish cmd_vel")
