"""The paper's Table 2 as Markdown: one row per (method, aggregate), with notes naming each
distance reading and the settings used (docs/metrics.md §8). Presentation of the summaries
``retrace.core.metrics.report.aggregate`` computes."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any


def _cell(value: float | None, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _metric(summary: Mapping[str, Any], key: str, stat: str = "mean", digits: int = 3, scale: float = 1.0) -> str:
    entry = summary["metrics"].get(key)
    return "—" if entry is None or entry[stat] is None else _cell(entry[stat] * scale, digits)


def _pooled_cell(summary: Mapping[str, Any], axis: str) -> str:
    pooled = summary[f"pooled_abs_{axis}_m"]
    if pooled["mean"] is None:
        return "—"
    return f"{pooled['mean']:.3f}±{pooled['std']:.3f}"


#: Reading (i), the distance to the taught path, leads: it is what "how far off the path" means
#: and the one reading that applies to the baseline as well (docs/metrics.md §8).
TABLE_COLUMNS = (
    "Method",
    "n",
    "dist. (i) to path, mean (cm)",
    "dist. (i) max (cm)",
    "MAE θ (deg)",
    "MAE x (m)",
    "MAE y (m)",
    "dist. (ii) ref. (m)",
    "dist. (iii) keyframe (m)",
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
            _metric(summary, "cross_track_mean_m", digits=2, scale=100),
            _metric(summary, "cross_track_max_m", stat="max", digits=1, scale=100),
            _metric(summary, "mae_yaw_deg", digits=2),
            _pooled_cell(summary, "x"),
            _pooled_cell(summary, "y"),
            _metric(summary, "ref_distance_mean_m"),
            _metric(summary, "keyframe_distance_mean_m"),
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
        "  dist. (i) max: the largest |d| of any run.",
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


#: The ratios the paper reports SMC against the baseline by (its 0.6× claim: MAE θ and max |d|).
RATIO_METRICS = (("dist. (i) mean", "cross_track_mean_m", "mean"), ("MAE θ", "mae_yaw_deg", "mean"),
                 ("dist. (i) max", "cross_track_max_m", "max"))


def ratio_lines(rows: Sequence[tuple[str, Mapping[str, Any]]]) -> list[str]:
    """SMC ÷ baseline for each case both ran (rows labelled ``group: smc …`` and ``group: baseline …``)."""
    by_label = dict(rows)
    lines = []
    for label, smc in rows:
        group, _, rest = label.partition(": ")
        if not rest.startswith("smc "):
            continue
        baseline = by_label.get(f"{group}: baseline {rest[4:]}")
        if baseline is None:
            continue
        cells = []
        for name, key, stat in RATIO_METRICS:
            a, b = smc["metrics"].get(key), baseline["metrics"].get(key)
            ok = a is not None and b is not None and a[stat] is not None and b[stat]
            cells.append(f"{name} {a[stat] / b[stat]:.2f}×" if ok else f"{name} —")
        lines.append(f"  {group}: {rest[4:]}: " + ", ".join(cells))
    return ["SMC ÷ baseline (the paper: ≤ 0.6× on MAE θ and on the max distance):", *lines] if lines else []
