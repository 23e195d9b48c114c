"""The one place that builds Zenoh configs.

Default: peer mode, multicast scouting off, listening on a random loopback port, so a process
runs anywhere with no router and never talks to the LAN by accident. ``connect``/``listen``
endpoints or a Zenoh JSON5 file give the robot/laptop split. Values passed to ``insert_json5``
are JSON5 *text* (docs/zenoh-mcap.md §0 rule 1), hence ``json.dumps`` everywhere.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import zenoh

#: Reconnect quickly after a link drop (default back-off makes it ~2 s; docs/zenoh-mcap.md §3).
FAST_RETRY = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 1.5}
#: A hung peer is declared dead after this lease (the side that hangs decides; §1.6).
DEFAULT_LEASE_MS = 2000


@dataclasses.dataclass(frozen=True)
class BusConfig:
    """How a process joins the Zenoh network; built from command-line options or a launch file."""

    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: str | None = None
    lease_ms: int = DEFAULT_LEASE_MS
    extra: tuple[tuple[str, Any], ...] = ()
    #: Local rendezvous endpoint; None: RETRACE_RENDEZVOUS or the default (see bus.session).
    rendezvous: str | None = None
    #: Whether this session may become the host's rendezvous (processes) or only joins it (tools:
    #: a short-lived tool holding it would leave a launcher that starts meanwhile off it for good).
    hold_rendezvous: bool = True
    #: Publish in batches instead of at once (express): more throughput, more latency. For a
    #: process fed as fast as it can go (the planner ``replay --check`` starts), never a robot's.
    batched: bool = False

    @classmethod
    def from_env(cls) -> BusConfig:
        """Endpoints from RETRACE_CONNECT / RETRACE_LISTEN (comma-separated), RETRACE_ZENOH_CONFIG."""
        def split(name: str) -> tuple[str, ...]:
            return tuple(e for e in os.environ.get(name, "").split(",") if e)

        return cls(
            mode=os.environ.get("RETRACE_ZENOH_MODE", "peer"),
            connect=split("RETRACE_CONNECT"),
            listen=split("RETRACE_LISTEN"),
            config_file=os.environ.get("RETRACE_ZENOH_CONFIG") or None,
        )

    def with_overrides(self, **changes: Any) -> BusConfig:
        """A copy with the given fields replaced where the new value is set."""
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v not in (None, (), [])})

    def to_args(self) -> list[str]:
        """The command-line options that recreate this config in a child process."""
        args: list[str] = []
        for endpoint in self.connect:
            args += ["--connect", endpoint]
        for endpoint in self.listen:
            args += ["--listen", endpoint]
        if self.config_file:
            args += ["--zenoh-config", self.config_file]
        if self.mode != "peer":
            args += ["--zenoh-mode", self.mode]
        return args


def build_zenoh_config(bus: BusConfig) -> zenoh.Config:
    """A ``zenoh.Config`` for ``bus``.

    A config file (TLS, authentication, routers) is the base; endpoints from options are added
    to the file's. Multicast scouting is always off (explicit endpoints only), and a session
    with no listen endpoint listens on a random *loopback* port, never on every interface.
    """
    defaults = zenoh.Config()
    if bus.config_file:
        path = Path(bus.config_file)
        if not path.is_file():
            raise FileNotFoundError(f"Zenoh config file {path} does not exist")
        cfg = zenoh.Config.from_file(str(path))
    else:
        cfg = zenoh.Config()
    # retrace's defaults, unless a config file set the key: a short lease (a hung peer is
    # declared dead in 2 s) and fast reconnection.
    for key, value in (("transport/link/tx/lease", bus.lease_ms), ("connect/retry", FAST_RETRY)):
        if cfg.get_json(key) == defaults.get_json(key):
            _put(cfg, key, value)
    _put(cfg, "scouting/multicast/enabled", False)
    mode = bus.mode
    if bus.config_file and bus.mode == "peer":
        mode = json.loads(cfg.get_json("mode"))  # the file decides unless an option says otherwise
    _put(cfg, "mode", mode)
    listen = [*_file_endpoints(cfg, defaults, "listen/endpoints", mode), *bus.listen]
    connect = [*_file_endpoints(cfg, defaults, "connect/endpoints", mode), *bus.connect]
    _put(cfg, "listen/endpoints", listen or ["tcp/127.0.0.1:0"])
    _put(cfg, "connect/endpoints", connect)
    for key, value in bus.extra:
        _put(cfg, key, value)
    return cfg


def _file_endpoints(cfg: zenoh.Config, defaults: zenoh.Config, key: str, mode: str) -> list[str]:
    """Endpoints a config file set under ``key`` (a list or a per-mode map); [] if left default."""
    value = cfg.get_json(key)
    if value == defaults.get_json(key):
        return []
    parsed = json.loads(value)
    if isinstance(parsed, dict):
        parsed = parsed.get(mode, [])
    return [str(e) for e in parsed or []]


def _put(cfg: zenoh.Config, key: str, value: Any) -> None:
    cfg.insert_json5(key, json.dumps(value))
