"""A small simulated repeat run written as the recorder writes it (receive times on the wall
clock, stamps on sim time), with the route it repeats, for the export and viewer tests."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from retrace import messages
from retrace.core.planner_config import PlannerConfig
from retrace.recording.writer import RecordingWriter
from retrace.route.format import RouteWriter

#: Sim time of the first message, and the wall clock the recorder received it at.
SIM_T0_NS = 1_000_000_000
WALL_T0_NS = 1_797_000_000_000_000_000
#: The robot started here in the world (so world → odom is this pose).
START = (2.0, 1.0, math.pi / 2)
STEPS = 100


def make_route(path: Path, count: int = 30) -> Path:
    """A straight route of ``count`` keyframes 0.1 m apart, with gradient images."""
    with RouteWriter(path, PlannerConfig(), name="line") as writer:
        for i in range(count):
            image = np.tile(np.linspace(0, 255, 115, dtype=np.uint8), (44, 1))
            writer.append(SIM_T0_NS + i * 300_000_000, (0.1 * i, 0.0, 0.0), np.roll(image, i, axis=1))
    return path


def robot(prefix: str) -> list[tuple[str, messages.Message]]:
    """One run's messages in stamp order: odometry, truth, references, commands, frames, logs."""
    out: list[tuple[str, messages.Message]] = []
    out.append((f"{prefix}/planner/state", messages.PlannerState(1, SIM_T0_NS, "", "repeating", "ROUTE", "start",
                                                                 0, 30)))
    c, s = math.cos(START[2]), math.sin(START[2])
    for i in range(STEPS):
        t = SIM_T0_NS + i * 20_000_000
        x = 0.01 * i
        out.append((f"{prefix}/odom", messages.WheelOdometry(i + 1, t, "odom", x, 0.0, 0.0, 0.5, 0.0, x, x, 0.5, 0.5)))
        out.append((f"{prefix}/sim/ground_truth", messages.GroundTruth(
            i + 1, t, "world", START[0] + c * x, START[1] + s * x, START[2], 0.5, 0.0, 0.0, "indoor")))
        out.append((f"{prefix}/planner/reference", messages.Reference(
            i + 1, t, "odom", x + 0.01, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, i // 10, i / STEPS)))
        for law in ("smc", "baseline"):
            out.append((f"{prefix}/cmd_vel/{law}", messages.VelocityCommand(i + 1, t, "base_link", 0.5, 0.0, law)))
        out.append((f"{prefix}/cmd_vel", messages.VelocityCommand(i + 1, t, "base_link", 0.5, 0.0, "smc")))
        if i % 5 == 0:
            out.append((f"{prefix}/camera/image", messages.Image(i + 1, t, "camera", 8, 4, "mono8", bytes(range(32)))))
            out.append((f"{prefix}/planner/correction", messages.Correction(
                i + 1, t, "odom", 0.01, -0.002, i // 10, (0, 1, 2), (1, 0, -1), (0.5, 0.9, 0.4), 0.0,
                belief_lambda=x / 0.1)))
    out.append((f"{prefix}/control/active", messages.ActiveController(1, SIM_T0_NS + 5_000_000, "", "smc", "asked")))
    out.append((f"{prefix}/@log/planner/repeat", messages.LogRecord(
        1, SIM_T0_NS + 1_000_000, "", "INFO", "retrace.planner", "planner/repeat", "repeating route")))
    out.append((f"{prefix}/@log/controller/smc", messages.LogRecord(
        2, SIM_T0_NS + 900_000_000, "", "WARNING", "retrace.bus", "controller/smc", "rejected a message")))
    return sorted(out, key=lambda item: item[1].stamp_ns)


def write_run(path: Path, route: Path, robot_name: str = "r1") -> Path:
    """The run as the recorder writes it: receive (log) times on the wall clock."""
    writer = RecordingWriter(path, fsync=False)
    for n, (key, message) in enumerate(robot(f"retrace/{robot_name}")):
        if isinstance(message, messages.PlannerState):
            message = messages.PlannerState(message.seq, message.stamp_ns, "", message.state, str(route),
                                            message.reason, message.keyframe_index, message.keyframe_count)
        writer.add(key, messages.encode(message), WALL_T0_NS + message.stamp_ns - SIM_T0_NS + 1000 + n)
    writer.close()
    return path
