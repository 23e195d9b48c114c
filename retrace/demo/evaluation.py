"""Turn a demo run's recordings into the paper-style report: metrics against ground truth,
a Figure-4-style plot and a JSON of every number."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from retrace.bus import keys
from retrace.core.metrics.config import MetricsConfig
from retrace.core.metrics.report import RunReport, aggregate, evaluate_run, to_jsonable
from retrace.core.metrics.trajectory import Trajectory
from retrace.demo.figures import figure_4, odometry_in_world
from retrace.demo.recorded_run import RecordedRun, load_recorded_run
from retrace.demo.table import format_table

#: Runs start at the route's start, and the built-in route passes over its start again at the
#: end: anchor the first projection at arc length 0 instead of a global search.
DEMO_METRICS = MetricsConfig(initial_arc_length_m=0.0)


@dataclasses.dataclass
class DemoResult:
    """Everything the demo prints and writes."""

    report: RunReport
    summary: dict[str, Any]
    table: str
    figure: Path
    teach: RecordedRun
    repeat: RecordedRun


def keyframe_poses(teach: RecordedRun, keyframe_stamps_ns: list[int]) -> Trajectory | None:
    """Ground-truth poses of the teach keyframes, interpolated at their odometry stamps."""
    import numpy as np

    from retrace.core.metrics.trajectory import interpolate_poses

    if not keyframe_stamps_ns:
        return None
    gt = teach.trajectory()
    t = np.array([(s - teach.t0_ns) / 1e9 for s in keyframe_stamps_ns])
    t = np.clip(t, gt.t_s[0], gt.t_s[-1])
    keep = np.concatenate(([True], np.diff(t) > 0))
    x, y, yaw = interpolate_poses(gt, t[keep])
    return Trajectory(t[keep], x, y, yaw)


def reference_in_world(repeat: RecordedRun, keyframes: Trajectory | None) -> Trajectory | None:
    """The planner's references mapped onto the taught path in the world.

    A reference sits at σ = progress·(N − 1) keyframes along the route; its world pose is the
    teach ground truth interpolated between keyframes ⌊σ⌋ and ⌈σ⌉ — the taught path plus the
    planner's timing law (docs/metrics.md §1), free of the repeat's odometry drift.
    """
    import numpy as np

    refs = repeat.streams.get(keys.PLANNER_REFERENCE, [])
    if keyframes is None or len(keyframes) < 2 or not refs:
        return None
    sigma = np.array([m.progress for m in refs]) * (len(keyframes) - 1)  # type: ignore[attr-defined]
    index = np.arange(len(keyframes), dtype=float)
    t = repeat.t_s(keys.PLANNER_REFERENCE)
    keep = np.concatenate(([True], np.diff(t) > 0))
    yaw = np.unwrap(keyframes.yaw_rad)
    return Trajectory(t[keep], np.interp(sigma, index, keyframes.x_m)[keep],
                      np.interp(sigma, index, keyframes.y_m)[keep], np.interp(sigma, index, yaw)[keep])


def evaluate_demo(teach_mcap: Path, repeat_mcap: Path, figure_path: Path, label: str, seed: int,
                  keyframe_stamps_ns: list[int]) -> DemoResult:
    """Evaluate a repeat recording against its teach recording; write the figure; the result."""
    teach = load_recorded_run(teach_mcap)
    repeat = load_recorded_run(repeat_mcap)
    teach_gt = teach.trajectory()
    repeat_gt = repeat.trajectory()
    commands = repeat.commands()
    finished_s = repeat.first_state_time("finished")
    keyframes = keyframe_poses(teach, keyframe_stamps_ns)
    report = evaluate_run(teach_gt, repeat_gt, reference=reference_in_world(repeat, keyframes), commands=commands,
                          keyframes=keyframes,
                          finished_s=finished_s, label=label, seed=seed, config=DEMO_METRICS)
    summary = aggregate([report])
    table = format_table([(label, summary)])
    odom = None
    if teach.streams.get(keys.ODOM):
        odom = odometry_in_world(teach.trajectory(keys.ODOM),
                                 (float(teach_gt.x_m[0]), float(teach_gt.y_m[0]), float(teach_gt.yaw_rad[0])))
    figure = figure_4(figure_path, teach_gt, odom, [(label, repeat_gt, report)], title=label)
    return DemoResult(report, summary, table, figure, teach, repeat)


def write_json(path: Path, result: DemoResult, options: dict[str, Any],
               health: dict[str, Any] | None = None) -> None:
    """Every figure of the table (and the settings and the run's health) as JSON."""
    body = {"options": to_jsonable(options), "summary": result.summary,
            "run": to_jsonable(result.report.scalars()), "health": to_jsonable(health or {}),
            "recording_problems": {"teach": result.teach.problems, "repeat": result.repeat.problems}}
    path.write_text(json.dumps(body, indent=2, default=str))
