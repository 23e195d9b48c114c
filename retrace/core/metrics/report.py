"""One run's evaluation against the teach ground truth, aggregation over runs, and Table 2.

``evaluate_run`` wires the metric modules together in the order docs/metrics.md prescribes:
resample (§1) → window start (§1.1) → monotone projection (§3.1) → window end → per-window
statistics (§2–§7). ``aggregate`` and ``format_table`` follow the reporting rules of §8:
every "distance error" is named by its reading (i), (ii) or (iii).
"""

from __future__ import annotations

import dataclasses
import math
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
        """The flat per-run numbers that ``aggregate`` summarises (NaN where not measured)."""
        t, c, ca = self.tracking, self.cross_track.time, self.cross_track.arc
        c0 = self.cross_track_after_l0.time
        k, at, ac, pq = self.keyframes, self.along_track, self.command_activity, self.planner
        out = {
            "mae_x_m": t.mae_x_m if t else NAN,
            "mae_y_m": t.mae_y_m if t else NAN,
            "mae_yaw_deg": t.mae_yaw_deg if t else NAN,
            "rms_x_m": t.rms_x_m if t else NAN,
            "rms_y_m": t.rms_y_m if t else NAN,
            "rms_yaw_deg": t.rms_yaw_deg if t else NAN,
            "ref_distance_mean_m": t.ref_distance_mean_m if t else NAN,
            "ref_distance_rms_m": t.ref_distance_rms_m if t else NAN,
            "ref_distance_p95_m": t.ref_distance_p95_m if t else NAN,
            "ref_distance_max_m": t.ref_distance_max_m if t else NAN,
            "ref_along_rms_m": t.along_rms_m if t else NAN,
            "ref_cross_rms_m": t.cross_rms_m if t else NAN,
            "cross_track_mean_m": c.mean_abs,
            "cross_track_rms_m": c.rms,
            "cross_track_p95_m": c.p95,
            "cross_track_max_m": c.max_abs,
            "cross_track_bias_m": c.mean,
            "cross_track_arc_mean_m": ca.mean_abs,
            "cross_track_arc_rms_m": ca.rms,
            "cross_track_arc_p95_m": ca.p95,
            "cross_track_arc_bias_m": ca.mean,
            "cross_track_after_l0_mean_m": c0.mean_abs,
            "cross_track_after_l0_max_m": c0.max_abs,
            "path_heading_mean_abs_deg": self.path_heading.mean_abs_deg,
            "path_heading_rms_deg": self.path_heading.rms_deg,
            "along_track_mean_m": at.mean_m if at else NAN,
            "along_track_rms_m": at.rms_m if at else NAN,
            "keyframe_distance_mean_m": k.distance_mean_m if k else NAN,
            "keyframe_distance_rms_m": k.distance_rms_m if k else NAN,
            "keyframe_rms_lateral_m": k.rms_lateral_m if k else NAN,
            "keyframe_rms_orientation_deg": k.rms_orientation_deg if k else NAN,
            "final_position_m": self.final.position_m,
            "final_along_m": self.final.along_m,
            "final_lateral_m": self.final.lateral_m,
            "final_dx_m": self.final.dx_m,
            "final_dy_m": self.final.dy_m,
            "final_heading_deg": self.final.heading_deg,
            "duration_s": self.window.duration_s,
            "settling_distance_m": self.stability.settling_distance_m,
            "drift_m_per_100m": self.stability.drift_m_per_100m,
            "progress_fraction": self.stability.progress_fraction,
            "tv_speed_mps_per_s": ac.tv_speed_mps_per_s if ac else NAN,
            "tv_yaw_rate_radps_per_s": ac.tv_yaw_rate_radps_per_s if ac else NAN,
            "yaw_rate_sign_changes_per_s": ac.yaw_rate_sign_changes_per_s if ac else NAN,
            "saturated_fraction": ac.saturated_fraction if ac else NAN,
            "planner_image_within_one": pq.image_within_one if pq else NAN,
            "planner_image_exact": pq.image_exact if pq else NAN,
            "planner_belief_within_one": pq.belief_within_one if pq else NAN,
            "planner_belief_exact": pq.belief_exact if pq else NAN,
            "planner_localisation_bias_m": pq.localisation_bias_m if pq else NAN,
            "planner_localisation_mean_abs_m": pq.localisation_mean_abs_m if pq else NAN,
            "planner_localisation_rms_m": pq.localisation_rms_m if pq else NAN,
        }
        return {key: float(value) for key, value in out.items()}

    def to_dict(self, include_series: bool = False) -> dict[str, Any]:
        """A JSON-serialisable dict (NaN → None, arrays → lists)."""
        out = {field.name: getattr(self, field.name) for field in dataclasses.fields(self) if field.name != "series"}
        out["succeeded"] = self.succeeded
        out["stable"] = self.stability.stable
        out["success_reasons"] = list(self.success.reasons)
        if include_series:
            out["series"] = self.series
        return to_jsonable(out)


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


def _cell(value: float | None, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _metric(summary: Mapping[str, Any], key: str, stat: str = "mean", digits: int = 3) -> str:
    entry = summary["metrics"].get(key)
    return "—" if entry is None else _cell(entry[stat], digits)


def _pooled_cell(summary: Mapping[str, Any], axis: str) -> str:
    pooled = summary[f"pooled_abs_{axis}_m"]
    if pooled["mean"] is None:
        return "—"
    return f"{pooled['mean']:.3f}±{pooled['std']:.3f}"


TABLE_COLUMNS = (
    "Method",
    "n",
    "MAE x (m)",
    "MAE y (m)",
    "MAE θ (deg)",
    "mean dist. (i) cross-track (m)",
    "mean dist. (ii) ref. (m)",
    "mean dist. (iii) keyframe (m)",
    "max dist. (i) (m)",
    "Success",
    "Stability",
)


def format_table(rows: Sequence[tuple[str, Mapping[str, Any]]]) -> str:
    """A Markdown table in the layout of the paper's Table 2, one row per (method, aggregate(...)).

    Returns the text (the caller prints it), with notes naming each distance reading and the
    settings used.
    """
    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
    for method, summary in rows:
        lo, hi = summary["success_interval_95"]
        success = (
            f"{summary['successes']}/{summary['n_runs']} ({100 * summary['success_rate']:.0f} %, "
            f"95 % CI {_cell(lo, 2)}–{_cell(hi, 2)})"
        )
        unstable = summary["n_runs"] - summary["stable_runs"]
        stability_cell = "Stable" if unstable == 0 else f"Unstable ({unstable}/{summary['n_runs']})"
        cells = [
            method,
            str(summary["n_runs"]),
            _pooled_cell(summary, "x"),
            _pooled_cell(summary, "y"),
            _metric(summary, "mae_yaw_deg", digits=2),
            _metric(summary, "cross_track_mean_m"),
            _metric(summary, "ref_distance_mean_m"),
            _metric(summary, "keyframe_distance_mean_m"),
            _metric(summary, "cross_track_max_m", stat="max"),
            success,
            stability_cell,
        ]
        lines.append("| " + " | ".join(cells) + " |")
    notes = _table_notes(rows)
    return "\n".join([*lines, "", *notes])


def _table_notes(rows: Sequence[tuple[str, Mapping[str, Any]]]) -> list[str]:
    if not rows:
        return []
    settings = rows[0][1]["settings"]
    c = settings["config"]
    s = c["success"]
    return [
        "MAE: mean |e| of the time-indexed error q − r(t) over all samples of all runs; ± is the std of |e| (pooled).",
        "Distance error, three readings (the paper does not state which it used):",
        f"  (i) cross-track: mean |d| to the dense taught polyline (point-to-segment, monotone window "
        f"−{c['window_back_m']}/+{c['window_forward_m']} m), time-averaged; mean over runs.",
        "  max dist. (i): the largest |d| of any run.",
        "  (ii) reference distance: mean |(e_x, e_y)| to the time-indexed reference point (— without a reference);",
        "       r(t) is the reference the run's own planner published, for the baseline too (docs/metrics.md §1 would",
        "       take the SMC run's; against it the baseline, about 1 m behind its pace, reads ~1 m); MAE x, y, θ too.",
        "  (iii) keyframe distance: mean |p_K − p_q| after Hungarian assignment (±20 % window, 30° gate).",
        f"Success: goal ≤ {s['goal_radius_m']} m and ≤ {math.degrees(s['goal_heading_rad']):.0f}°, max |d| ≤ "
        f"{s['max_cross_track_m']} m, duration ≤ {s['duration_factor']}× nominal, no intervention/collision/fault; "
        "Wilson 95 % interval.",
        "Stability: S1 bounded (|d|; |e_ψ| ≤ 45° to the teach heading, on turns on the spot ≤ 45° outside the "
        "turn's sweep), S2 settling for off-path starts, S3 no backtracking > "
        f"{c['max_backtrack_m']} m and ≥ {100 * c['min_progress_fraction']:.0f} % progress.",
        f"Ground truth resampled at {c['resample_rate_hz']} Hz; window start: {', '.join(settings['start_rules'])}; "
        f"end: {', '.join(settings['end_rules'])}; L0 = {c['exclude_first_m']} m (off-path starts only).",
    ]
