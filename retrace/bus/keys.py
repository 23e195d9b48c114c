"""The key scheme: ``retrace/<robot>/<stream>`` for data, ``@live`` and ``@srv`` for the control plane.

Chunks starting with ``@`` match only literally in Zenoh, so a recorder on ``retrace/<robot>/**``
sees every data stream and none of the liveliness tokens or services (docs/zenoh-mcap.md §1.10).
"""

from __future__ import annotations

import re

ROOT = "retrace"
_CHUNK = re.compile(r"^[a-z0-9_][a-z0-9_.-]*$")

# Data streams, relative to the robot's namespace (the key table in README.md).
CAMERA_IMAGE = "camera/image"
ODOM = "odom"
STATUS = "status"
PLANNER_REFERENCE = "planner/reference"
PLANNER_CORRECTION = "planner/correction"
PLANNER_STATE = "planner/state"
PLANNER_SETUP = "planner/setup"
CMD_VEL = "cmd_vel"
CONTROL_ACTIVE = "control/active"
SIM_GROUND_TRUTH = "sim/ground_truth"
SIM_CLOCK = "sim/clock"
SIM_PACE = "sim/pace"
#: Process log lines: ``@log/<kind>/<name>`` (an ``@`` chunk, so ``**`` does not match them:
#: a tool that wants them asks for ``Keys.all_logs``).
LOG = "@log"
PING = "diagnostics/ping"
PONG = "diagnostics/pong"


def sim_pace(participant: str) -> str:
    """A lockstep participant's reports to the simulator, e.g. ``sim/pace/camera``."""
    return f"{SIM_PACE}/{check_chunk(participant)}"


def controller_cmd_vel(controller: str) -> str:
    """A candidate controller's own output stream, e.g. ``cmd_vel/smc``."""
    return f"{CMD_VEL}/{check_chunk(controller)}"


def check_chunk(name: str) -> str:
    """Return ``name`` if it is a valid single key chunk (lowercase, digits, ``_.-``)."""
    if not _CHUNK.match(name):
        raise ValueError(f"{name!r} is not a valid key chunk (use lowercase letters, digits, _ . -)")
    return name


class Keys:
    """Absolute keys of one robot's namespace."""

    def __init__(self, robot: str) -> None:
        self.robot = check_chunk(robot)
        self.prefix = f"{ROOT}/{robot}"

    def data(self, stream: str) -> str:
        """Absolute key of a data stream (``camera/image`` → ``retrace/<robot>/camera/image``)."""
        return f"{self.prefix}/{stream}"

    def relative(self, key: str) -> str:
        """Inverse of :meth:`data`; keys outside the namespace come back unchanged."""
        head = self.prefix + "/"
        return key[len(head):] if key.startswith(head) else key

    @property
    def all_data(self) -> str:
        """Key expression that matches every data stream of the robot (not @live, not @srv)."""
        return f"{self.prefix}/**"

    @property
    def all_logs(self) -> str:
        """Key expression of every process's log lines (``retrace/<robot>/@log/**``)."""
        return f"{self.prefix}/{LOG}/**"

    def log(self, kind: str, name: str) -> str:
        """Stream of one process's log lines, relative: ``@log/<kind>/<name>``."""
        return f"{LOG}/{check_chunk(kind)}/{check_chunk(name)}"

    def liveliness(self, kind: str, name: str, instance: str) -> str:
        """Token of one process instance: ``retrace/<robot>/@live/<kind>/<name>/<instance>``."""
        return f"{self.prefix}/@live/{check_chunk(kind)}/{check_chunk(name)}/{instance}"

    def liveliness_pattern(self, kind: str = "*", name: str = "*") -> str:
        """Key expression for the tokens of a kind/name (``*`` for any)."""
        return f"{self.prefix}/@live/{kind}/{name}/*"

    def service(self, kind: str, name: str, instance: str, service: str) -> str:
        """A per-instance queryable, e.g. ``retrace/<robot>/@srv/<kind>/<name>/<inst>/status``."""
        return f"{self.prefix}/@srv/{kind}/{name}/{instance}/{check_chunk(service)}"

    def service_pattern(self, service: str, kind: str = "*", name: str = "*") -> str:
        """Key expression that reaches ``service`` on every matching instance."""
        return f"{self.prefix}/@srv/{kind}/{name}/*/{service}"

    def singleton_service(self, owner: str, service: str) -> str:
        """A namespace-wide service owned by one process, e.g. ``@srv/control/select``."""
        return f"{self.prefix}/@srv/{check_chunk(owner)}/{check_chunk(service)}"


def parse_liveliness(key: str) -> tuple[str, str, str, str] | None:
    """``retrace/<robot>/@live/<kind>/<name>/<inst>`` → (robot, kind, name, instance), else None."""
    parts = key.split("/")
    if len(parts) != 6 or parts[0] != ROOT or parts[2] != "@live":
        return None
    return parts[1], parts[3], parts[4], parts[5]
