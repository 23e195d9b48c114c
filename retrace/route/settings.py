"""The planner's settings outside the core: ``--config FILE``, ``--paper``, ``--set KEY=VALUE`` and
``--speed`` on the command line, ``[planner]`` TOML files, and the table a planner tells the bus
(``planner/setup``), which ``retrace replay REC --check`` reads back with ``retrace repeat --config``.
All of them use the flat keys of :mod:`retrace.core.planner_config`.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

from retrace import messages
from retrace.core.planner_config import ConfigError, PlannerConfig, from_mapping
from retrace.route.format import Route
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.process import add_process_arguments


def load_toml(path: str | Path, base: PlannerConfig | None = None) -> PlannerConfig:
    """Parameters from a TOML file: a ``[planner]`` table, or top-level keys."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read planner config {path}: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"planner config {path} is not TOML: {exc}") from None
    table = data.get("planner", data)
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [planner] must be a table")
    return from_mapping(table, base)


def planner_parser(command: str, description: str, route_help: str, flag: str, flag_help: str
                   ) -> argparse.ArgumentParser:
    """The options of ``retrace teach`` or ``retrace repeat``: the route folder, one flag of the
    command's own, the planner's settings and the process options."""
    parser = ArgumentParser(prog=f"retrace {command}", description=description,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("route", help=route_help)
    parser.add_argument(flag, action="store_true", help=flag_help)
    add_config_arguments(parser)
    add_process_arguments(parser, default_name="planner")
    return parser


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """``--config FILE`` and repeatable ``--set KEY=VALUE`` (plus ``--speed`` for the common one)."""
    group = parser.add_argument_group("planner parameters (Table 1 defaults but K_θ, see --paper)")
    group.add_argument("--config", default=None, metavar="FILE", help="TOML file of planner parameters")
    group.add_argument("--paper", action="store_true",
                       help="start from Table 1 exactly (K_θ = 0.01, raw image offsets, no gate)")
    group.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override one parameter, e.g. --set heading_gain=0.005 (repeatable)")
    group.add_argument("--speed", type=float, default=None, metavar="MPS",
                       help="commanded speed along the route (default 0.35 m/s)")


def config_from_args(args: argparse.Namespace, base: PlannerConfig | None = None) -> PlannerConfig:
    """Defaults (or Table 1 with ``--paper``) ← TOML file ← ``--set`` ← ``--speed``."""
    config = base or PlannerConfig()
    if getattr(args, "paper", False):
        config = PlannerConfig.paper()
    if getattr(args, "config", None):
        config = load_toml(args.config, config)
    pairs: dict[str, str] = {}
    for item in getattr(args, "set", []) or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--set needs KEY=VALUE, got {item!r}")
        pairs[key.strip()] = value.strip()
    config = from_mapping(pairs, config)
    if getattr(args, "speed", None) is not None:
        config = from_mapping({"speed_mps": args.speed}, config)
    return config


def settings_toml(config: PlannerConfig) -> str:
    """Every planner parameter as a ``[planner]`` TOML table (flat keys, exact floats)."""
    lines = ["[planner]"]
    for name, value in config.to_dict().items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, (int, float)):
            text = repr(value)
        else:
            raise TypeError(f"planner parameter {name} of type {type(value).__name__}")
        lines.append(f"{name} = {text}")
    return "\n".join(lines) + "\n"


def setup_message(seq: int, stamp_ns: int, route: Route, config: PlannerConfig) -> messages.PlannerSetup:
    """The planner/setup message for a repeat of ``route`` with ``config``."""
    return messages.PlannerSetup(seq, stamp_ns, "", str(route.path.resolve()), route.digest, settings_toml(config),
                                 config.states.loop)
