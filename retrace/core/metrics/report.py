"""One run's evaluation against the teach ground truth, and aggregation over runs.

``evaluate_run`` wires the metric modules together in the order docs/metrics.md prescribes:
resample (§1) → window start (§1.1) → monotone projection (§3.1) → window end → per-window
statistics (§2–§7). ``aggregate`` summarises runs as §8 asks; the table that presents them (every
"distance error" named by its reading (i), (ii) or (iii)) is ``retrace.demo.table``.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from retrace.core.metrics.command_activity import CommandActivity, command_activity
from retrace.core.metrics.config import MetricsConfig
from retrace.core.metrics.cross_track import (
    AlongTrackStats,
    CrossTrackStats,
    PathHeadingStats,
    along_track_errors,
    along_track_stats,
    cross_track_stats,
    path_heading_stats,
)
from retrace.core.metrics.final import FinalErrors, final_errors
from retrace.core.metrics.keyframes import KeyframeStats, keyframe_errors, keyframe_stats
from retrace.core.metrics.path import project, taught_path, turn_sweep_excess
from retrace.core.metrics.planner_quality import PlannerFrames, PlannerQuality, planner_quality
from retrace.core.metrics.stability import StabilityReport, stability
from retrace.core.metrics.statistics import ErrorStats
from retrace.core.metrics.success import SuccessVerdict, judge_success, wilson_interval
from retrace.core.metrics.tracking import TrackingStats, tracking_errors, tracking_stats
from retrace.core.metrics.trajectory import (
    Commands,
    FloatArray,
    Trajectory,
    interpolate_poses,
    resample,
    speed_and_yaw_rate,
    travelled_m,
)
from retrace.core.metrics.window import END_TIMEOUT, EvaluationWindow, after_first_metres, window_end, window_start

NAN = float("nan")
GOAL_LAST_KEYFRAME = "last teach keyframe"
GOAL_LAST_TEACH_SAMPLE = "last teach ground-truth sample (no keyframes given)"


@dataclasses.dataclass(frozen=True, eq=False)
class RunSeries:
    """Per-sample series of the window, for plots (Figure 4/5 right); not part of to_dict by default."""

    t_s: FloatArray
    s_m: FloatArray
    travelled_m: FloatArray
    cross_track_signed_m: FloatArray
    path_heading_error_rad: FloatArray
    #: Reading (ii) per sample; None without a reference.
    ref_distance_m: FloatArray | None


@dataclasses.dataclass(frozen=True, eq=False)
class RunReport:
    """Everything measured for one repeat run (docs/metrics.md §8), with the settings used."""

    label: str
    seed: int | None
    config: MetricsConfig
    window: EvaluationWindow
    sample_count: int
    path_length_m: float
    travelled_m: float
    #: First |d| above the settling tolerance: S2 applies and L0 is excluded for criterion 2.
    started_off_path: bool
    goal_source: str
    #: Reading (i), all samples of the window.
    cross_track: CrossTrackStats
    #: Reading (i) after excluding the first L0 metres of travel.
    cross_track_after_l0: CrossTrackStats
    path_heading: PathHeadingStats
    #: §2 (reading (ii)); None without a reference.
    tracking: TrackingStats | None
    along_track: AlongTrackStats | None
    #: §4 (reading (iii)); None without keyframes.
    keyframes: KeyframeStats | None
    final: FinalErrors
    success: SuccessVerdict
    stability: StabilityReport
    command_activity: CommandActivity | None
    planner: PlannerQuality | None
    series: RunSeries

    @property
    def succeeded(self) -> bool:
        return self.success.success

    def scalars(self) -> dict[str, float]:
        """The flat per-run numbers that ``aggregate`` summarises (NaN where not measured), derived
        from the sections of :data:`SCALAR_SECTIONS`."""
        out: dict[str, float] = {}
        for path, cls, prefix, unit in SCALAR_SECTIONS:
            section: Any = self
            for name in path.split("."):
                section = None if section is None else getattr(section, name)
            out.update(section_scalars(cls, section, prefix, unit))
        return out

    def to_dict(self, include_series: bool = False) -> dict[str, Any]:
        """A JSON-serialisable dict (NaN → None, arrays → lists)."""
        out = {field.name: getattr(self, field.name) for field in dataclasses.fields(self) if field.name != "series"}
        out["succeeded"] = self.succeeded
        out["stable"] = self.stability.stable
        out["success_reasons"] = list(self.success.reasons)
        if include_series:
            out["series"] = self.series
        return to_jsonable(out)


#: Where a run's scalars come from: (section of the report, its class, name prefix, unit suffix).
#: Every float field of a section is a scalar named prefix + its name (or the field's ``scalar``
#: metadata; None: not a scalar) + the unit suffix; an angle in rad is reported in degrees
#: (``…_rad`` → ``…_deg``). Counts and flags are not scalars. A section that was not measured
#: (no reference, no keyframes) gives NaN for each of its names.
SCALAR_SECTIONS: tuple[tuple[str, type, str, str], ...] = (
    ("tracking", TrackingStats, "", ""),
    ("cross_track.time", ErrorStats, "cross_track_", "_m"),
    ("cross_track.arc", ErrorStats, "cross_track_arc_", "_m"),
    ("cross_track_after_l0.time", ErrorStats, "cross_track_after_l0_", "_m"),
    ("path_heading", PathHeadingStats, "path_heading_", ""),
    ("along_track", AlongTrackStats, "along_track_", ""),
    ("keyframes", KeyframeStats, "keyframe_", ""),
    ("final", FinalErrors, "final_", ""),
    ("window", EvaluationWindow, "", ""),
    ("stability", StabilityReport, "", ""),
    ("command_activity", CommandActivity, "", ""),
    ("planner", PlannerQuality, "planner_", ""),
)


def section_scalars(cls: type, section: Any, prefix: str, unit: str) -> dict[str, float]:
    """The scalars of one section (an instance of ``cls``, or None: NaN for each)."""
    out: dict[str, float] = {}
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        name = field.metadata.get("scalar", field.name)
        if name is None or hints[field.name] is not float:
            continue
        value = NAN if section is None else float(getattr(section, field.name))
        if name.endswith("_rad"):
            name, value = name[:-4] + "_deg", math.degrees(value)
        out[prefix + name + unit] = value
    return out


def to_jsonable(value: Any) -> Any:
    """Dataclasses, numpy values and floats as plain JSON types; non-finite floats become None."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return [to_jsonable(v) for v in value.tolist()]
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value


def evaluate_run(
    teach_gt: Trajectory,
    repeat_gt: Trajectory,
    reference: Trajectory | None = None,
    commands: Commands | None = None,
    keyframes: Trajectory | None = None,
    planner_frames: PlannerFrames | None = None,
    finished_s: float | None = None,
    timeout_s: float | None = None,
    intervention: bool = False,
    collision: bool = False,
    fault: bool = False,
    label: str = "",
    seed: int | None = None,
    config: MetricsConfig | None = None,
) -> RunReport:
    """Evaluate one repeat run against the teach GT (same world frame; no alignment applied).

    ``reference`` is r(t) on the repeat's clock (time-indexed metrics, §2); ``commands`` the
    velocity commands sent (window start, chattering); ``keyframes`` the teach keyframes' GT
    poses in order (§4, goal pose, planner metrics); ``planner_frames`` what the planner
    reported per frame (§7). ``finished_s`` is when the planner reported "finished";
    ``timeout_s`` a duration from t_start. ``fault`` covers controller/planner exceptions
    (non-finite poses or commands are already rejected by Trajectory and Commands).
    """
    config = config or MetricsConfig()
    path = taught_path(teach_gt, config)
    reference_start = None if reference is None else float(reference.t_s[0])
    t_start, start_rule = window_start(repeat_gt, reference_start, commands, config)
    if t_start > repeat_gt.t_s[-1]:
        raise ValueError(f"evaluation window starts at {t_start:.3f} s, after the repeat's last sample")
    # The fixed-rate grid begins at t_start (or at the first GT sample if that is later).
    from_start = resample(repeat_gt, config.resample_rate_hz, t_start_s=t_start)
    projection_from_start = project(path, from_start.xy_m, config, initial_s_m=config.initial_arc_length_m)
    t_end, end_rule = window_end(
        from_start, projection_from_start.s_m, path.length_m, t_start, finished_s, timeout_s, config
    )
    in_window = from_start.t_s <= t_end + 1e-9
    if not in_window.any():
        in_window[0] = True
    run = from_start.select(in_window)
    projection = projection_from_start.select(in_window)
    window = EvaluationWindow(t_start, float(min(t_end, run.t_s[-1])), start_rule, end_rule)

    travelled = travelled_m(run.xy_m)
    after_l0 = after_first_metres(travelled, config.exclude_first_m)
    started_off_path = bool(projection.distance_m[0] > config.settling_tolerance_m)
    cross_all = cross_track_stats(projection, run.xy_m)
    cross_l0 = cross_track_stats(projection, run.xy_m, include=after_l0)
    heading, e_psi, turn = path_heading_stats(path, projection, run.yaw_rad, *speed_and_yaw_rate(run), config)

    tracking = along = None
    ref_distance = None
    if reference is not None:
        errors = tracking_errors(run, reference)
        tracking = tracking_stats(errors)
        ref_distance = errors.e_ref_m
        x_d, y_d, _ = interpolate_poses(reference, run.t_s)
        s_d = project(path, np.column_stack((x_d, y_d)), config, initial_s_m=config.initial_arc_length_m).s_m
        along = along_track_stats(along_track_errors(projection.s_m, s_d))

    kf_stats = None
    if keyframes is not None:
        kf_stats = keyframe_stats(keyframe_errors(keyframes, run, config))
        goal = (keyframes.x_m[-1], keyframes.y_m[-1], keyframes.yaw_rad[-1])
        goal_source = GOAL_LAST_KEYFRAME
    else:
        goal = (teach_gt.x_m[-1], teach_gt.y_m[-1], teach_gt.yaw_rad[-1])
        goal_source = GOAL_LAST_TEACH_SAMPLE
    final = final_errors((run.x_m[-1], run.y_m[-1], run.yaw_rad[-1]), goal)

    criterion_2 = cross_l0 if started_off_path else cross_all
    nominal_duration = reference.duration_s if reference is not None else teach_gt.duration_s
    verdict = judge_success(
        final,
        max_cross_track_m=criterion_2.time.max_abs if criterion_2.time.count else NAN,
        duration_s=window.duration_s,
        nominal_duration_s=nominal_duration,
        finished=end_rule != END_TIMEOUT,
        intervention=intervention,
        collision=collision,
        fault=fault,
        thresholds=config.success,
    )
    stab = stability(
        travelled,
        projection.distance_m,
        projection.s_m,
        e_psi,
        turn,
        path.length_m,
        include=after_l0 if started_off_path else None,
        config=config,
        turn_sweep_excess_rad=turn_sweep_excess(path, projection, run.yaw_rad),
    )
    activity = command_activity(commands.between(window.t_start_s, window.t_end_s), config) if commands else None

    planner = None
    if planner_frames is not None and keyframes is not None:
        keyframe_s = project(path, keyframes.xy_m, config, initial_s_m=config.initial_arc_length_m).s_m
        frames = planner_frames.between(window.t_start_s, window.t_end_s)
        s_at_frames = np.interp(frames.t_s, run.t_s, projection.s_m)
        planner = planner_quality(frames, s_at_frames, keyframe_s, float(travelled[-1]))

    series = RunSeries(run.t_s, projection.s_m, travelled, projection.signed_distance_m, e_psi, ref_distance)
    return RunReport(
        label=label,
        seed=seed,
        config=config,
        window=window,
        sample_count=len(run),
        path_length_m=path.length_m,
        travelled_m=float(travelled[-1]),
        started_off_path=started_off_path,
        goal_source=goal_source,
        cross_track=cross_all,
        cross_track_after_l0=cross_l0,
        path_heading=heading,
        tracking=tracking,
        along_track=along,
        keyframes=kf_stats,
        final=final,
        success=verdict,
        stability=stab,
        command_activity=activity,
        planner=planner,
        series=series,
    )


def _summary(values: Sequence[float]) -> dict[str, float | int | None]:
    finite = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if finite.size == 0:
        return {"mean": None, "std": None, "min": None, "max": None, "n": 0}
    return {
        "mean": float(finite.mean()),
        "std": float(finite.std(ddof=1)) if finite.size > 1 else 0.0,
        "min": float(finite.min()),
        "max": float(finite.max()),
        "n": int(finite.size),
    }


def _pooled_abs(reports: Sequence[RunReport], axis: str) -> dict[str, float | None]:
    """Mean and std of |e_axis| over all samples of all runs, from per-run (n, mean, std)."""
    parts = [
        (r.tracking.sample_count, getattr(r.tracking, f"mae_{axis}_m"), getattr(r.tracking, f"std_abs_{axis}_m"))
        for r in reports
        if r.tracking is not None and r.tracking.sample_count > 0
    ]
    if not parts:
        return {"mean": None, "std": None, "n_samples": 0}
    n = np.array([p[0] for p in parts], dtype=float)
    mean = np.array([p[1] for p in parts])
    std = np.array([p[2] for p in parts])
    total = n.sum()
    pooled_mean = float(np.sum(n * mean) / total)
    pooled_var = float(np.sum(n * (std**2 + (mean - pooled_mean) ** 2)) / total)
    return {"mean": pooled_mean, "std": math.sqrt(max(pooled_var, 0.0)), "n_samples": int(total)}


def aggregate(reports: Sequence[RunReport]) -> dict[str, Any]:
    """Summary over runs of one (controller, scenario): success with Wilson interval, stability,
    mean/std/min/max over runs of every scalar, pooled |e_x|, |e_y| and the settings used.

    Final errors are also summarised over successful runs only (failed runs count as NaN, as in
    Dall'Osto et al.'s protocol), with the failed runs listed, never dropped silently.
    """
    if not reports:
        raise ValueError("aggregate needs at least one run")
    config = reports[0].config
    n = len(reports)
    successes = sum(r.succeeded for r in reports)
    lo, hi = wilson_interval(successes, n, config.wilson_z)
    unstable = [r for r in reports if not r.stability.stable]
    scalars = [r.scalars() for r in reports]
    metrics = {key: _summary([s[key] for s in scalars]) for key in scalars[0]}
    successful = [s for s, r in zip(scalars, reports, strict=True) if r.succeeded]
    for key in ("final_position_m", "final_dx_m", "final_dy_m", "final_heading_deg"):
        metrics[f"{key}_successful"] = _summary([s[key] for s in successful])
    return to_jsonable(
        {
            "n_runs": n,
            "labels": [r.label for r in reports],
            "seeds": [r.seed for r in reports],
            "successes": successes,
            "success_rate": successes / n,
            "success_interval_95": [lo, hi],
            "failed_runs": [
                {"label": r.label, "seed": r.seed, "reasons": list(r.success.reasons)}
                for r in reports
                if not r.succeeded
            ],
            "stable_runs": n - len(unstable),
            "unstable_runs": [r.label for r in unstable],
            "stability": "stable" if not unstable else "unstable",
            "has_reference": all(r.tracking is not None for r in reports),
            "pooled_abs_x_m": _pooled_abs(reports, "x"),
            "pooled_abs_y_m": _pooled_abs(reports, "y"),
            "metrics": metrics,
            "settings": {
                "config": config,
                "start_rules": sorted({r.window.start_rule for r in reports}),
                "end_rules": sorted({r.window.end_rule for r in reports}),
                "goal_sources": sorted({r.goal_source for r in reports}),
                "mixed_configs": any(r.config != config for r in reports),
            },
        }
    )
