"""Figures like the paper's Figure 4: trajectories of the teach run (odometry and ground truth)
and of the repeat runs (left), and the distance error along the route (right)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from retrace.core.metrics.report import RunReport
from retrace.core.metrics.trajectory import Trajectory


def odometry_in_world(odom: Trajectory, start: tuple[float, float, float]) -> Trajectory:
    """Odometry (frame zeroed at the start) placed at the true start pose, for plotting drift."""
    x0, y0, yaw0 = start
    c, s = math.cos(yaw0), math.sin(yaw0)
    dx, dy = odom.x_m - odom.x_m[0], odom.y_m - odom.y_m[0]
    return Trajectory(odom.t_s, x0 + c * dx - s * dy, y0 + s * dx + c * dy, odom.yaw_rad - odom.yaw_rad[0] + yaw0)


def figure_4(path: str | Path, teach_gt: Trajectory, teach_odom_world: Trajectory | None,
             repeats: Sequence[tuple[str, Trajectory, RunReport]], title: str = "") -> Path:
    """Write the two-panel figure to ``path`` (PNG) and return it."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 5.2), gridspec_kw={"width_ratios": [1.1, 1]})
    if teach_odom_world is not None:
        left.plot(teach_odom_world.x_m, teach_odom_world.y_m, ":", color="0.45", lw=1.2, label="Teach-Odom")
    left.plot(teach_gt.x_m, teach_gt.y_m, "-", color="k", lw=2.0, label="Teach (ground truth)")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (label, run, report) in enumerate(repeats):
        colour = colours[i % len(colours)]
        left.plot(run.x_m, run.y_m, "--", color=colour, lw=1.3, label=f"Repeat: {label}")
        series = report.series
        right.plot(series.travelled_m, np.abs(series.cross_track_signed_m) * 100, color=colour, lw=1.1,
                   label=f"{label}: mean {report.cross_track.time.mean_abs * 100:.1f} cm")
    left.plot(teach_gt.x_m[0], teach_gt.y_m[0], "o", color="g", label="start")
    left.set_xlabel("X (m)")
    left.set_ylabel("Y (m)")
    left.set_aspect("equal", adjustable="datalim")
    left.grid(alpha=0.3)
    left.legend(fontsize=8, loc="best")
    right.set_xlabel("distance travelled (m)")
    right.set_ylabel("distance to the taught path (cm)")
    right.grid(alpha=0.3)
    right.legend(fontsize=8, loc="upper right")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
