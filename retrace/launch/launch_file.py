"""Launch files: which processes run on which host, and how each host joins the network.

```toml
robot = "jackal"                       # namespace of every process
from_outside = ["planner/reference"]   # keys written by processes started by hand (optional)

[hosts.robot]                          # the Jackal: listens for the laptop
listen = ["tcp/0.0.0.0:7447"]

[hosts.laptop]                         # connects to the robot
connect = ["tcp/192.168.131.1:7447"]

[[process]]
name = "driver"
host = "robot"
command = "jackal-driver --port /dev/jackal"
restart = "on-failure"                 # always | on-failure | never
```
"""

from __future__ import annotations

import dataclasses
import shlex
import tomllib
from pathlib import Path
from typing import Any

from retrace.bus.keys import check_chunk

RESTART_POLICIES = ("always", "on-failure", "never")


class LaunchFileError(ValueError):
    """A launch file that cannot be used; the message names the file and the problem."""


@dataclasses.dataclass(frozen=True)
class HostSpec:
    """How one host's launcher joins the Zenoh network."""

    name: str
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    zenoh_config: str | None = None


@dataclasses.dataclass(frozen=True)
class ProcessSpec:
    """One process of the launch: a ``retrace`` command line run on one host."""

    name: str
    host: str
    command: tuple[str, ...]
    restart: str = "on-failure"
    max_restarts: int = 5
    env: tuple[tuple[str, str], ...] = ()


@dataclasses.dataclass(frozen=True)
class LaunchFile:
    """A parsed, validated launch file."""

    path: Path
    robot: str
    hosts: dict[str, HostSpec]
    processes: tuple[ProcessSpec, ...]
    #: Keys (expressions) that processes this file does not start write: started by hand (`retrace
    #: repeat`), or elsewhere. The launch check of `retrace up` does not look for their writers here.
    from_outside: tuple[str, ...] = ()

    def for_host(self, host: str) -> list[ProcessSpec]:
        """The processes assigned to ``host`` (an unknown host is an error)."""
        if host not in self.hosts:
            raise LaunchFileError(f"{self.path}: no host {host!r} (hosts: {', '.join(sorted(self.hosts))})")
        return [p for p in self.processes if p.host == host]


def load_launch_file(path: str | Path) -> LaunchFile:
    """Read and validate a launch file; relative config paths resolve next to the file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise LaunchFileError(f"{path}: no such launch file") from None
    except IsADirectoryError:
        raise LaunchFileError(f"{path} is a folder, not a launch file") from None
    except OSError as exc:
        raise LaunchFileError(f"{path}: cannot read the launch file ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise LaunchFileError(f"{path}: not valid TOML: {exc}") from None
    return parse_launch(data, path)


def parse_launch(data: dict[str, Any], path: Path) -> LaunchFile:
    """Validate the TOML document ``data`` read from ``path``."""
    def fail(msg: str) -> LaunchFileError:
        return LaunchFileError(f"{path}: {msg}")

    robot = data.get("robot", "jackal")
    try:
        check_chunk(robot)
    except (ValueError, TypeError):
        raise fail(f"robot {robot!r} is not a valid namespace") from None
    unknown = set(data) - {"robot", "hosts", "process", "from_outside"}
    if unknown:
        raise fail(f"unknown top-level keys {sorted(unknown)} (robot, from_outside, [hosts.NAME], [[process]])")
    from_outside = data.get("from_outside", [])
    if not isinstance(from_outside, list) or not all(isinstance(k, str) and _is_key_expression(k)
                                                     for k in from_outside):
        raise fail("from_outside must be a list of key expressions, e.g. [\"planner/reference\"]")
    hosts: dict[str, HostSpec] = {}
    if not isinstance(data.get("hosts") or {}, dict):
        raise fail("hosts must be a table ([hosts.NAME] sections)")
    if not isinstance(data.get("process") or [], list):
        raise fail("process must be an array of tables ([[process]] sections)")
    for name, spec in (data.get("hosts") or {}).items():
        if not isinstance(spec, dict):
            raise fail(f"[hosts.{name}] must be a table")
        unknown = set(spec) - {"listen", "connect", "zenoh_config"}
        if unknown:
            raise fail(f"[hosts.{name}]: unknown keys {sorted(unknown)}")
        for key in ("listen", "connect"):
            endpoints = spec.get(key, [])
            if not isinstance(endpoints, list) or not all(isinstance(e, str) for e in endpoints):
                raise fail(f"[hosts.{name}]: {key} must be a list of endpoint strings")
        config = spec.get("zenoh_config")
        if config is not None and not isinstance(config, str):
            raise fail(f"[hosts.{name}]: zenoh_config must be a path")
        if config is not None:
            config = str((path.parent / config).resolve())
        hosts[name] = HostSpec(name, tuple(spec.get("listen", ())), tuple(spec.get("connect", ())), config)
    processes: list[ProcessSpec] = []
    names: set[str] = set()
    for i, spec in enumerate(data.get("process") or []):
        where = f"[[process]] #{i + 1}"
        if not isinstance(spec, dict) or "name" not in spec or "command" not in spec:
            raise fail(f"{where} needs a name and a command")
        name = spec["name"]
        try:
            check_chunk(name)
        except (ValueError, TypeError):
            raise fail(f"{where}: name {name!r} is not a valid chunk") from None
        if name in names:
            raise fail(f"{where}: duplicate process name {name!r}")
        names.add(name)
        host = spec.get("host", "localhost")
        if host not in hosts:
            if host == "localhost":
                hosts.setdefault("localhost", HostSpec("localhost"))
            else:
                raise fail(f"{where} ({name}): host {host!r} is not declared under [hosts]")
        command = spec["command"]
        try:
            command = tuple(shlex.split(command) if isinstance(command, str) else command)
        except (ValueError, TypeError) as exc:
            raise fail(f"{where} ({name}): command cannot be split into words ({exc})") from None
        if not command or not all(isinstance(c, str) for c in command):
            raise fail(f"{where} ({name}): command must be a string or a list of strings")
        restart = spec.get("restart", "on-failure")
        if restart not in RESTART_POLICIES:
            raise fail(f"{where} ({name}): restart {restart!r} not one of {RESTART_POLICIES}")
        env = spec.get("env", {})
        if not isinstance(env, dict):
            raise fail(f"{where} ({name}): env must be a table")
        max_restarts = spec.get("max_restarts", 5)
        if not isinstance(max_restarts, int) or isinstance(max_restarts, bool) or max_restarts < 0:
            raise fail(f"{where} ({name}): max_restarts must be a whole number ≥ 0")
        processes.append(ProcessSpec(
            name, host, command, restart, max_restarts,
            tuple((str(k), str(v)) for k, v in env.items()),
        ))
    return LaunchFile(path, robot, hosts, tuple(processes), tuple(from_outside))


def _is_key_expression(text: str) -> bool:
    import zenoh  # here: reading a launch file for --dry-run needs no bus

    try:
        zenoh.KeyExpr(text)
    except zenoh.ZError:
        return False
    return True
