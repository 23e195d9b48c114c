"""Summary and drawing of a taught route (``retrace route info``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from retrace.core.localisation.path import TaughtPath
from retrace.route.format import Route


def turns_on_the_spot(turning: np.ndarray) -> int:
    """How many turns on the spot: runs of consecutive turning segments (one turn spans several)."""
    flags = np.asarray(turning, dtype=bool)
    return int(np.sum(flags[1:] & ~flags[:-1]) + (1 if len(flags) and flags[0] else 0))


def summarise(route: Route) -> dict[str, object]:
    """Counts, length, duration, turns on the spot, extent, camera size and taught parameters."""
    poses = route.poses
    n = len(poses)
    out: dict[str, object] = {"route": str(route.path), "name": route.name, "keyframes": n}
    if n >= 2:
        path = TaughtPath(poses, route.config.turning_distance_m)
        out["length_m"] = round(float(path.cumulative_m[-1]), 3)
        out["turns_on_the_spot"] = turns_on_the_spot(path.turning)
        out["turned_deg"] = round(math.degrees(float(np.sum(np.abs(path.yaw_spans)))), 1)
        out["spacing_m"] = round(float(np.median(path.chords)), 3)
    if n:
        stamps = [k.stamp_ns for k in route.keyframes]
        out["duration_s"] = round((stamps[-1] - stamps[0]) * 1e-9, 2)
        out["extent_m"] = [round(float(v), 3) for v in (*poses[:, :2].min(0), *poses[:, :2].max(0))]
        out["end_pose"] = [round(float(v), 3) for v in poses[-1]]
        out["camera"] = "x".join(str(v) for v in route.camera_size or ())
    cfg = route.config
    out["taught_with"] = {
        "keyframe_distance_m": cfg.teach.keyframe_distance_m, "keyframe_angle_deg": cfg.teach.keyframe_angle_deg,
        "image": f"{cfg.image.width_px}x{cfg.image.height_px}", "patch_size_px": cfg.image.patch_size_px,
        "crop_top": cfg.image.crop_top, "crop_bottom": cfg.image.crop_bottom,
    }
    if route.warnings:
        out["warnings"] = list(route.warnings)
    return out


def format_summary(summary: dict[str, object]) -> str:
    """The summary as aligned ``key: value`` lines."""
    width = max(len(k) for k in summary)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in summary.items())


def draw(route: Route, out: str | Path) -> Path:
    """Draw the keyframes, their headings and the smoothed path as a PNG (matplotlib Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    poses = route.poses
    fig, ax = plt.subplots(figsize=(6, 6), dpi=100)
    if len(poses) >= 2:
        path = TaughtPath(poses, route.config.turning_distance_m)
        lam = np.linspace(0.0, len(poses) - 1.0, max(200, 10 * len(poses)))
        curve = np.array([(s.x_m, s.y_m) for s in map(path.sample, lam)])
        ax.plot(curve[:, 0], curve[:, 1], "-", color="0.6", lw=1, label="path")
        turns = np.flatnonzero(path.turning)
        if len(turns):
            ax.plot(poses[turns, 0], poses[turns, 1], "o", mfc="none", color="tab:orange", label="turn on the spot")
    if len(poses):
        step = max(1, len(poses) // 40)
        ax.quiver(poses[::step, 0], poses[::step, 1], np.cos(poses[::step, 2]), np.sin(poses[::step, 2]),
                  angles="xy", scale=25, width=0.004, color="tab:blue")
        ax.plot(poses[:, 0], poses[:, 1], ".", color="tab:blue", ms=3, label=f"{len(poses)} keyframes")
        ax.plot(*poses[0, :2], "g^", ms=9, label="start")
        ax.plot(*poses[-1, :2], "rs", ms=8, label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"taught route: {route.name}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    out = Path(out)
    fig.savefig(out)
    plt.close(fig)
    return out
