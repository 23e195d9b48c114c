"""One package per process, all of one shape: ``__main__.py`` and ``node.py``, the node's spec
(what it reads and writes, its options and rates) with the wiring of its core. The folder is the
``retrace`` command (``_`` for ``-``) and the kind ``retrace status`` shows; the planner is one
kind with two commands, ``teach`` and ``repeat``, a node module each.

They live one level down, in ``retrace/processes/``, so that they are importable and installed
with the package (``python -m retrace.processes.camera`` runs where ``retrace`` is installed).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from retrace.runtime.node import NodeSpec

#: Every node module, by the command that runs it.
NODE_MODULES = {
    "sim": "retrace.processes.sim.node",
    "jackal-driver": "retrace.processes.jackal_driver.node",
    "ros2-bridge": "retrace.processes.ros2_bridge.node",
    "mcu-emulator": "retrace.processes.mcu_emulator.node",
    "camera": "retrace.processes.camera.node",
    "teach": "retrace.processes.planner.teach",
    "repeat": "retrace.processes.planner.repeat",
    "teach-drive": "retrace.processes.teach_drive.node",
    "controller": "retrace.processes.controller.node",
    "control-selector": "retrace.processes.control_selector.node",
    "record": "retrace.processes.record.node",
    "replay": "retrace.processes.replay.node",
    "view": "retrace.processes.view.node",
    "pong": "retrace.processes.pong.node",
}


def node_specs() -> dict[str, NodeSpec]:
    """command → the spec of the node it runs (imports the node modules; starts nothing)."""
    return {command: importlib.import_module(module).SPEC for command, module in NODE_MODULES.items()}
