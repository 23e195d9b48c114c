"""``retrace plot``: trajectories and errors of a recording, drawn with matplotlib (Agg).

Panels: the XY trajectories of every pose stream (odometry, ground truth, planner reference);
tracking error of odometry against the reference with the same stamp (the planner stamps each
reference with its odometry stamp): position distance and heading error; the planner's image
corrections (heading, along-path) per frame; commanded speeds. Missing streams leave gaps.
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from pathlib import Path

from retrace import messages
from retrace.core.ssmr import wrap_angle
from retrace.recording import schemas
from retrace.recording.reader import RecordingReader
from retrace.recording.replay import relative_key


@dataclasses.dataclass
class RunSeries:
    """Time series of one run, times in seconds from the first message."""

    poses: dict[str, tuple[list[float], list[float]]]  # key → (x list, y list)
    tracking_t: list[float]
    position_error_m: list[float]
    heading_error_rad: list[float]
    correction_t: list[float]
    heading_correction_rad: list[float]
    along_path_correction_m: list[float]
    command_t: dict[str, list[float]]
    command_vx_mps: dict[str, list[float]]
    duration_s: float


def collect_series(path: str | Path) -> RunSeries:
    """Read a recording into the series the plot draws (undecodable messages are skipped)."""
    reader = RecordingReader(path)
    poses: dict[str, tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
    odom_by_stamp: dict[int, messages.WheelOdometry] = {}
    references: list[messages.Reference] = []
    series = RunSeries({}, [], [], [], [], [], [], defaultdict(list), defaultdict(list), 0.0)
    t0: int | None = None
    last = 0
    for m in reader.messages():
        cls = schemas.message_class(m.channel.schema_name)
        if cls is None:
            continue
        try:
            msg = messages.decode(cls, m.data)
        except messages.MessageError:
            continue
        t0 = m.log_time_ns if t0 is None else t0
        last = m.log_time_ns
        rel = relative_key(m.topic)
        if isinstance(msg, messages.WheelOdometry | messages.GroundTruth | messages.Reference):
            xs, ys = poses[rel]
            xs.append(msg.x_m)
            ys.append(msg.y_m)
        if isinstance(msg, messages.WheelOdometry):
            odom_by_stamp[msg.stamp_ns] = msg
        elif isinstance(msg, messages.Reference):
            references.append(msg)
        elif isinstance(msg, messages.Correction):
            series.correction_t.append((msg.stamp_ns - t0) / 1e9)
            series.heading_correction_rad.append(msg.heading_correction_rad)
            series.along_path_correction_m.append(msg.along_path_correction_m)
        elif isinstance(msg, messages.VelocityCommand):
            series.command_t[rel].append((m.log_time_ns - t0) / 1e9)
            series.command_vx_mps[rel].append(msg.vx_mps)
    for ref in references:
        odo = odom_by_stamp.get(ref.stamp_ns)
        if odo is None or t0 is None:
            continue
        series.tracking_t.append((ref.stamp_ns - t0) / 1e9)
        series.position_error_m.append(math.hypot(odo.x_m - ref.x_m, odo.y_m - ref.y_m))
        series.heading_error_rad.append(wrap_angle(odo.yaw_rad - ref.yaw_rad))
    series.poses = dict(poses)
    series.duration_s = (last - t0) / 1e9 if t0 is not None else 0.0
    return series


def draw(series: RunSeries, output: str | Path, title: str = "") -> Path:
    """Write the figure to ``output`` (PNG, PDF or SVG by suffix)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 9))
    ax = axes[0][0]
    for key, (xs, ys) in sorted(series.poses.items()):
        ax.plot(xs, ys, label=key, linewidth=1.2)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("trajectories")
    if series.poses:
        ax.legend(fontsize=8)
    ax = axes[0][1]
    ax.plot(series.tracking_t, series.position_error_m, label="position error [m]")
    ax.plot(series.tracking_t, series.heading_error_rad, label="heading error [rad]")
    ax.set_xlabel("t [s]")
    ax.set_title("odometry − reference (same stamp)")
    ax.legend(fontsize=8)
    ax = axes[1][0]
    ax.plot(series.correction_t, series.heading_correction_rad, ".", label="heading correction [rad]")
    ax.plot(series.correction_t, series.along_path_correction_m, ".", label="along-path correction [m]")
    ax.set_xlabel("t [s]")
    ax.set_title("planner corrections per frame")
    ax.legend(fontsize=8)
    ax = axes[1][1]
    for key in sorted(series.command_t):
        ax.plot(series.command_t[key], series.command_vx_mps[key], label=key, linewidth=1.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("vx [m/s]")
    ax.set_title("velocity commands")
    if series.command_t:
        ax.legend(fontsize=8)
    fig.suptitle(title or f"{series.duration_s:.1f} s run")
    fig.tight_layout()
    output = Path(output)
    fig.savefig(output, dpi=110)
    plt.close(fig)
    return output
