"""`retrace route info`: turns on the spot counted as turns, not as their keyframes."""

from __future__ import annotations

import math

import numpy as np

from retrace.core.planner_config import PlannerConfig
from retrace.route.format import RouteWriter, load_route
from retrace.route.info import summarise, turns_on_the_spot


def test_a_run_of_turning_segments_is_one_turn():
    assert turns_on_the_spot(np.array([False, True, True, True, False, False, True, True])) == 2
    assert turns_on_the_spot(np.array([True, False])) == 1 and turns_on_the_spot(np.array([], bool)) == 0


def test_route_info_counts_two_turns(tmp_path):
    poses = [(0.1 * i, 0.0, 0.0) for i in range(5)]
    poses += [(0.4, 0.0, math.radians(10 * k)) for k in range(1, 10)]  # a 90° turn on the spot: 9 keyframes
    poses += [(0.4, 0.1 * i, math.pi / 2) for i in range(1, 5)]
    poses += [(0.4, 0.4, math.pi / 2 + math.radians(10 * k)) for k in range(1, 10)]  # and another
    with RouteWriter(tmp_path / "route", PlannerConfig()) as writer:
        for i, pose in enumerate(poses):
            writer.append(i * 10**8, pose, np.zeros((44, 115), np.uint8))
    summary = summarise(load_route(tmp_path / "route"))
    assert summary["turns_on_the_spot"] == 2 and summary["keyframes"] == 27
