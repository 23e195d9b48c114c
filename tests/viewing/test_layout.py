"""The shipped Foxglove layout is the one the code builds, and names only channels retrace sends."""

from __future__ import annotations

import json
from pathlib import Path

from retrace.foxglove.layout import layout_json
from tests.viewing.test_export import EXPECTED

SHIPPED = Path(__file__).resolve().parents[2] / "examples" / "foxglove-layout.json"


def topics_named(node: object) -> set[str]:
    """Every topic a layout refers to: 3D topic settings, image/log/raw topics, plotted message paths."""
    found: set[str] = set()
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "topics" and isinstance(value, dict):
                found |= set(value)
            elif key in ("imageTopic", "topicToRender", "topicPath", "value") and isinstance(value, str):
                found.add(value.split(".")[0])
            found |= topics_named(value)
    elif isinstance(node, list):
        for item in node:
            found |= topics_named(item)
    return found


def test_shipped_layout_is_current():
    assert SHIPPED.read_text() == layout_json(), "run: retrace view --write-layout examples/foxglove-layout.json"


def test_layout_names_only_channels_that_exist():
    named = topics_named(json.loads(SHIPPED.read_text()))
    assert {"/camera/image", "/route/scene", "/log", "/planner/belief/pose", "/cmd_vel/smc"} <= named
    assert named <= set(EXPECTED), sorted(named - set(EXPECTED))
