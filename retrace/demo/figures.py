"""Figures like the paper's Figure 4: trajectories of the teach run (odometry and ground truth)
and of the repeat runs (left), and the distance error along the route (right)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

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


#: The paper's mean distance errors (Tables 2–3, SMC) drawn as reference lines, by terrain.
PAPER_MEAN_DISTANCE_M = {"indoor": 0.027, "wet-grass": 0.046}


def sweep_figure(path: str | Path, rows: Sequence[tuple[str, Mapping[str, Any]]], title: str = "") -> Path:
    """One figure for a whole ``retrace eval``: each row's mean cross-track error (bar: mean over
    seeds, whisker: min–max), its success count, and the paper's figures as reference lines."""
    labels = [label for label, _ in rows]
    stats = [summary["metrics"]["cross_track_mean_m"] for _, summary in rows]
    means = np.array([np.nan if s["mean"] is None else s["mean"] * 100 for s in stats], dtype=float)
    low = np.array([np.nan if s["min"] is None else s["min"] * 100 for s in stats], dtype=float)
    high = np.array([np.nan if s["max"] is None else s["max"] * 100 for s in stats], dtype=float)
    colours = ["tab:blue" if ": smc " in label else "tab:orange" for label in labels]
    fig, ax = plt.subplots(figsize=(10, 0.45 * len(rows) + 1.6))
    y = np.arange(len(rows))
    ax.barh(y, np.nan_to_num(means), color=colours, alpha=0.8)
    ax.errorbar(means, y, xerr=[np.nan_to_num(means - low), np.nan_to_num(high - means)], fmt="none",
                ecolor="k", capsize=3, lw=1)
    for yi, (_, summary), mean, top in zip(y, rows, means, high, strict=True):
        unstable = "" if summary["stability"] == "stable" else ", unstable"
        text = f"{summary['successes']}/{summary['n_runs']} ok{unstable}"
        right = np.nanmax([0.0, mean, top])  # past the whisker
        ax.text(right + 0.15, yi, text, va="center", fontsize=8)
    for terrain, value in PAPER_MEAN_DISTANCE_M.items():
        ax.axvline(value * 100, color="tab:green" if terrain == "indoor" else "tab:olive", ls="--", lw=1,
                   label=f"paper, SMC, {terrain}: {value * 100:.1f} cm")
    ax.set_yticks(y, labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("mean cross-track error to the taught path, reading (i) [cm]")
    ax.set_title(title or "retrace eval: SMC (blue) and baseline (orange)")
    ax.set_xlim(0, np.nanmax([1.0, *np.nan_to_num(high), *[v * 100 for v in PAPER_MEAN_DISTANCE_M.values()]]) * 1.35)
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
