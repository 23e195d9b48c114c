"""The paper's Table 2 as Markdown: one row per (method, aggregate), with notes naming each
distance reading and the settings used (docs/metrics.md §8). Presentation of the summaries
``retrace.core.metrics.report.aggregate`` computes."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any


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
