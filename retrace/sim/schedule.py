"""The simulator's timetable in sim time: when it steps and what it publishes when.

Everything is on whole nanoseconds from SIM_EPOCH_NS, so the processes that follow the simulator
(the camera's frames above all) can land on exactly the stamps it publishes. Sim time starts at
1 s, never 0, because 0 means "no clock yet" to processes running with ``--sim-time``.
"""

from __future__ import annotations

import math

from retrace.sim.robot import STEP_S

SIM_EPOCH_NS = 1_000_000_000
STEP_NS = round(STEP_S * 1e9)  # 5 ms, 200 Hz
CLOCK_EVERY_STEPS = 2  # sim/clock every 10 ms
GROUND_TRUTH_EVERY_STEPS = 4  # sim/ground_truth every 20 ms (50 Hz)
ODOM_EVERY_STEPS = 4  # --direct odometry, 50 Hz
GROUND_TRUTH_PERIOD_NS = GROUND_TRUTH_EVERY_STEPS * STEP_NS


def frame_time_ns(index: int, period_ns: int) -> int:
    """Sim time of camera frame ``index`` at ``period_ns``: the first ground-truth stamp at or
    after index·period, so the frame shows a pose the simulator published."""
    return math.ceil(index * period_ns / GROUND_TRUTH_PERIOD_NS) * GROUND_TRUTH_PERIOD_NS


def first_frame_index(after_ns: int, period_ns: int) -> int:
    """Index of the first frame at or after ``after_ns``."""
    index = max(0, math.ceil(after_ns / period_ns) - 1)
    while frame_time_ns(index, period_ns) < after_ns:
        index += 1
    return index
