"""``retrace plot``: one run drawn for reading at a glance (matplotlib, Agg).

Every panel runs on the same time axis, seconds since the run's first message by its stamp, and
every axis has one unit. Trajectories are in the world frame: the ground truth as recorded, the
odometry and the planner's reference (both in ``odom``) placed where the first ground-truth pose
meets the odometry, so their drift shows; the taught path (the teach run's ground truth) with
its start and end. The cross-track error is the true one, the repeat's ground truth against the
taught path (as the evaluation measures it), with the 0.5 m success bound, the times the planner
was lost (red) and the times the reference turned on the spot (grey). Then the tracking error
against the reference with the same stamp (m and degrees), the planner's corrections per frame,
and the commands of every controller and the selected one. A run without ground truth is drawn
in the odometry frame. Missing streams leave their panel empty with a note.
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from retrace import messages
from retrace.bus import keys
from retrace.core.angles import wrap_angle
from retrace.core.localisation.se2 import Pose, compose, frame_in
from retrace.core.metrics.path import project, taught_path
from retrace.core.metrics.trajectory import Trajectory
from retrace.recording import schemas
from retrace.recording.reader import RecordingReader
from retrace.recording.replay import relative_key

#: The success criterion's bound on the cross-track error (metrics: max |d| ≤ 0.5 m).
CROSS_TRACK_BOUND_M = 0.5
#: Ground truth and odometry this close in stamp align the odometry frame with the world.
ALIGN_MAX_GAP_NS = 50_000_000
#: A reference that moves slower than this and turns faster is a turn on the spot.
STANDING_MPS, TURNING_RADPS = 1e-3, 1e-3


@dataclasses.dataclass
class RunSeries:
    """Time series of one run; times in seconds from its first stamp, poses in ``frame``."""

    frame: str
    poses: dict[str, tuple[list[float], list[float]]]  # stream → (x list, y list)
    taught: tuple[list[float], list[float]] | None  # the taught path in the same frame
    cross_track_t: list[float]
    cross_track_m: list[float]
    lost_spans: list[tuple[float, float]]
    turn_spans: list[tuple[float, float]]
    tracking_t: list[float]
    position_error_m: list[float]
    heading_error_rad: list[float]
    correction_t: list[float]
    heading_correction_rad: list[float]
    along_path_correction_m: list[float]
    lateral_correction_m: list[float]
    command_t: dict[str, list[float]]
    command_vx_mps: dict[str, list[float]]
    duration_s: float
    notes: list[str]


def _decoded(path: str | Path) -> list[tuple[str, messages.Message]]:
    """(stream, message) of every decodable message, in stamp order."""
    out = []
    for m in RecordingReader(path).messages():
        cls = schemas.message_class(m.channel.schema_name)
        if cls is None:
            continue
        try:
            out.append((relative_key(m.topic), messages.decode(cls, m.data)))
        except messages.MessageError:
            continue
    out.sort(key=lambda item: item[1].stamp_ns)
    return out


def world_alignment(items: list[tuple[str, messages.Message]]) -> Pose | None:
    """The ``odom`` frame in ``world``: the first ground truth with odometry within 50 ms of it."""
    last_odom: messages.WheelOdometry | None = None
    for stream, msg in items:
        if stream == keys.ODOM and isinstance(msg, messages.WheelOdometry):
            last_odom = msg
        elif (stream == keys.SIM_GROUND_TRUTH and isinstance(msg, messages.GroundTruth) and last_odom is not None
              and abs(msg.stamp_ns - last_odom.stamp_ns) <= ALIGN_MAX_GAP_NS):
            return frame_in((msg.x_m, msg.y_m, msg.yaw_rad), (last_odom.x_m, last_odom.y_m, last_odom.yaw_rad))
    return None


def _spans(flags: list[tuple[float, bool]]) -> list[tuple[float, float]]:
    """Time spans where the flag is on, from (time, flag) samples in order."""
    spans: list[tuple[float, float]] = []
    start: float | None = None
    for t, on in flags:
        if on and start is None:
            start = t
        elif not on and start is not None:
            spans.append((start, t))
            start = None
    if start is not None and flags:
        spans.append((start, flags[-1][0]))
    return spans


def teach_recording_beside(path: Path) -> Path | None:
    """``teach.mcap`` next to a demo run's ``repeat*.mcap``, if there is one."""
    candidate = path.with_name("teach.mcap")
    return candidate if candidate != path and candidate.exists() else None


def collect_series(path: str | Path, teach: str | Path | None = None) -> RunSeries:
    """Read a recording (and the teach run's, for the taught path) into the series the plot draws."""
    items = _decoded(path)
    notes: list[str] = []
    series = RunSeries("world", {}, None, [], [], [], [], [], [], [], [], [], [], [], defaultdict(list),
                       defaultdict(list), 0.0, notes)
    if not items:
        notes.append("no retrace messages in the recording")
        return series
    t0 = items[0][1].stamp_ns

    def rel(ns: int) -> float:
        return (ns - t0) / 1e9

    series.duration_s = rel(items[-1][1].stamp_ns)
    world_odom = world_alignment(items)
    has_truth = any(s == keys.SIM_GROUND_TRUTH for s, _ in items)
    if world_odom is None:
        world_odom = (0.0, 0.0, 0.0)
        if has_truth:
            notes.append("ground truth and odometry never within 50 ms: odometry not aligned")
        else:
            series.frame = "odom"
            notes.append("no ground truth: drawn in the odometry frame")
    poses: dict[str, tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
    odom_by_stamp: dict[int, messages.WheelOdometry] = {}
    truth: list[messages.GroundTruth] = []
    references: list[messages.Reference] = []
    lost: list[tuple[float, bool]] = []
    for stream, msg in items:
        if isinstance(msg, messages.GroundTruth):
            truth.append(msg)
            poses[stream][0].append(msg.x_m)
            poses[stream][1].append(msg.y_m)
        elif isinstance(msg, messages.WheelOdometry | messages.Reference):
            x, y, _ = compose(world_odom, (msg.x_m, msg.y_m, msg.yaw_rad))
            poses[stream][0].append(x)
            poses[stream][1].append(y)
            if isinstance(msg, messages.WheelOdometry):
                odom_by_stamp[msg.stamp_ns] = msg
            else:
                references.append(msg)
        elif isinstance(msg, messages.Correction):
            series.correction_t.append(rel(msg.stamp_ns))
            series.heading_correction_rad.append(msg.heading_correction_rad)
            series.along_path_correction_m.append(msg.along_path_correction_m)
            series.lateral_correction_m.append(msg.lateral_correction_m)
        elif isinstance(msg, messages.VelocityCommand):
            series.command_t[stream].append(rel(msg.stamp_ns))
            series.command_vx_mps[stream].append(msg.vx_mps)
        elif isinstance(msg, messages.PlannerState):
            lost.append((rel(msg.stamp_ns), msg.state == "lost"))
    series.poses = dict(poses)
    series.lost_spans = _spans(lost + ([(series.duration_s, False)] if lost else []))
    series.turn_spans = _spans([(rel(r.stamp_ns), not r.stop and abs(r.vx_mps) < STANDING_MPS
                                 and abs(r.omega_radps) > TURNING_RADPS) for r in references])
    for ref in references:
        odo = odom_by_stamp.get(ref.stamp_ns)
        if odo is None:
            continue
        series.tracking_t.append(rel(ref.stamp_ns))
        series.position_error_m.append(math.hypot(odo.x_m - ref.x_m, odo.y_m - ref.y_m))
        series.heading_error_rad.append(wrap_angle(odo.yaw_rad - ref.yaw_rad))
    teach_truth = [m for s, m in _decoded(teach) if isinstance(m, messages.GroundTruth)] if teach else []
    if len(teach_truth) >= 2:
        xy = np.array([(m.x_m, m.y_m) for m in teach_truth])
        series.taught = (xy[:, 0].tolist(), xy[:, 1].tolist())
        if len(truth) >= 2:
            t = np.array([rel(m.stamp_ns) for m in truth])
            path = taught_path(Trajectory(np.array([(m.stamp_ns - teach_truth[0].stamp_ns) / 1e9 for m in teach_truth]),
                                          xy[:, 0], xy[:, 1], np.unwrap([m.yaw_rad for m in teach_truth])))
            projection = project(path, np.array([(m.x_m, m.y_m) for m in truth]))
            series.cross_track_t, series.cross_track_m = t.tolist(), projection.signed_distance_m.tolist()
    elif teach:
        notes.append(f"{teach}: no ground truth, so no taught path")
    else:
        notes.append("no teach recording (--teach): no taught path or cross-track error")
    return series


def draw(series: RunSeries, output: str | Path, title: str = "") -> Path:
    """Write the figure to ``output`` (PNG, PDF or SVG by suffix)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(17, 9.5))
    ax = axes[0][0]
    if series.taught:
        xs, ys = series.taught
        ax.plot(xs, ys, color="0.75", linewidth=4, label="taught path", zorder=0)
        ax.plot(xs[0], ys[0], "g^", ms=10, label="route start")
        ax.plot(xs[-1], ys[-1], "rs", ms=9, label="route end")
    names = {keys.SIM_GROUND_TRUTH: "ground truth", keys.ODOM: "odometry (aligned at the start)",
             keys.PLANNER_REFERENCE: "reference (aligned at the start)"}
    for key, (xs, ys) in sorted(series.poses.items()):
        ax.plot(xs, ys, label=names.get(key, key), linewidth=1.2)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"trajectories ({series.frame} frame)")
    ax.legend(fontsize=7)

    def shade(ax: object) -> None:
        for i, (a, b) in enumerate(series.turn_spans):
            ax.axvspan(a, b, color="0.85", label="turn on the spot" if i == 0 else None)  # type: ignore[attr-defined]
        for i, (a, b) in enumerate(series.lost_spans):
            ax.axvspan(a, b, color="tab:red", alpha=0.25, label="planner lost" if i == 0 else None)  # type: ignore[attr-defined]

    def empty(ax: object, why: str) -> None:
        ax.text(0.5, 0.5, why, ha="center", va="center", transform=ax.transAxes, fontsize=9, wrap=True)  # type: ignore[attr-defined]

    ax = axes[0][1]
    shade(ax)
    if series.cross_track_t:
        ax.plot(series.cross_track_t, series.cross_track_m, color="tab:blue", label="cross-track d (left +)")
        for bound in (CROSS_TRACK_BOUND_M, -CROSS_TRACK_BOUND_M):
            ax.axhline(bound, color="tab:red", linestyle="--", linewidth=1,
                       label=f"±{CROSS_TRACK_BOUND_M} m bound" if bound > 0 else None)
    else:
        empty(ax, "no taught path: give the teach recording (--teach)")
    ax.set_ylabel("cross-track error [m]")
    ax.set_title("ground truth against the taught path")
    ax = axes[0][2]
    shade(ax)
    ax.plot(series.tracking_t, series.position_error_m, color="tab:orange", label="|odometry − reference|")
    ax.set_ylabel("position error [m]")
    ax.set_title("tracking: odometry against the reference (same stamp)")
    ax = axes[1][0]
    shade(ax)
    ax.plot(series.tracking_t, np.degrees(series.heading_error_rad), color="tab:purple",
            label="heading: odometry − reference")
    ax.set_ylabel("heading error [deg]")
    ax.set_title("tracking: heading")
    ax = axes[1][1]
    ax.plot(series.correction_t, series.along_path_correction_m, ".", ms=3, label="along path")
    ax.plot(series.correction_t, series.lateral_correction_m, ".", ms=3, label="sideways")
    ax.set_ylabel("position correction [m]")
    ax.set_title("planner corrections per camera frame")
    right = ax.twinx()
    right.plot(series.correction_t, np.degrees(series.heading_correction_rad), ".", ms=3, color="tab:green",
               label="heading (right axis)")
    right.set_ylabel("heading correction [deg]")
    right.legend(fontsize=7, loc="lower right")
    ax = axes[1][2]
    for key in sorted(series.command_t):
        ax.plot(series.command_t[key], series.command_vx_mps[key], label=key, linewidth=1.0)
    ax.set_ylabel("commanded vx [m/s]")
    ax.set_title("velocity commands per controller and selected (cmd_vel)")
    for ax in list(axes.flat)[1:]:  # every panel on time but the trajectories
        ax.set_xlabel("time since the start [s]")
        ax.set_xlim(0.0, max(series.duration_s, 1e-3))
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper right")
    fig.suptitle((title or f"{series.duration_s:.1f} s run") + ("" if not series.notes else
                                                               "  (" + "; ".join(series.notes) + ")"), fontsize=10)
    fig.tight_layout()
    output = Path(output)
    fig.savefig(output, dpi=110)
    plt.close(fig)
    return output
