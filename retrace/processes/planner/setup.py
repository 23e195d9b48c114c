"""What a planner runs with, as it tells the bus (``planner/setup``): route, digest, settings.

``retrace replay REC --check`` starts the same planner from it: ``settings_toml`` is a complete
``[planner]`` table for ``retrace repeat --config``.
"""

from __future__ import annotations

from retrace import messages
from retrace.core.planner_config import PlannerConfig
from retrace.route.format import Route


def settings_toml(config: PlannerConfig) -> str:
    """Every planner parameter as a ``[planner]`` TOML table (exact floats)."""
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
                                 config.loop)
