"""The evaluation window [t_start, t_end] of a run, and the optional L0 exclusion (docs/metrics.md §1.1)."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from retrace.core.angles import wrap_angle
from retrace.core.metrics.config import MetricsConfig
from retrace.core.metrics.trajectory import Commands, FloatArray, Trajectory

START_REFERENCE = "reference start"
START_COMMAND = "first non-zero command"
START_GT_MOTION = "first ground-truth motion (no commands given)"
END_FINISHED = "finished reported"
END_STATIONARY = "stationary after 90% of the path"
END_TIMEOUT = "timeout"
END_DATA = "end of data"


@dataclasses.dataclass(frozen=True)
class EvaluationWindow:
    """t_start, t_end and the rule that set each (a table must state them)."""

    t_start_s: float = dataclasses.field(metadata={"scalar": None})  # times, not figures of a run
    t_end_s: float = dataclasses.field(metadata={"scalar": None})
    start_rule: str
    end_rule: str
    duration_s: float = dataclasses.field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "duration_s", self.t_end_s - self.t_start_s)


def _still_intervals(repeat: Trajectory, config: MetricsConfig) -> NDArray[np.bool_]:
    """still[k]: GT |v| and |ω| below the thresholds between samples k and k+1."""
    dt = np.diff(repeat.t_s)
    speed = np.hypot(np.diff(repeat.x_m), np.diff(repeat.y_m)) / dt
    yaw_rate = np.abs(wrap_angle(np.diff(repeat.yaw_rad))) / dt
    return (speed < config.stationary_speed_mps) & (yaw_rate < config.stationary_yaw_rate_radps)


def window_start(
    repeat: Trajectory,
    reference_start_s: float | None = None,
    commands: Commands | None = None,
    config: MetricsConfig | None = None,
) -> tuple[float, str]:
    """t_start: the reference start if given, else the first non-zero command, else first GT motion."""
    config = config or MetricsConfig()
    if reference_start_s is not None:
        return float(reference_start_s), START_REFERENCE
    if commands is not None and len(commands):
        moving = (np.abs(commands.vx_mps) > config.command_motion_threshold) | (
            np.abs(commands.omega_radps) > config.command_motion_threshold
        )
        if moving.any():
            return float(commands.t_s[np.argmax(moving)]), START_COMMAND
    if len(repeat) < 2:
        return float(repeat.t_s[0]), START_GT_MOTION
    moving_interval = ~_still_intervals(repeat, config)
    first = int(np.argmax(moving_interval)) if moving_interval.any() else 0
    return float(repeat.t_s[first]), START_GT_MOTION


def window_end(
    repeat: Trajectory,
    progress_m: FloatArray,
    path_length_m: float,
    t_start_s: float,
    finished_s: float | None = None,
    timeout_s: float | None = None,
    config: MetricsConfig | None = None,
) -> tuple[float, str]:
    """t_end: the earliest of finished, the start of a ≥ 1 s standstill after 90 % coverage, timeout.

    ``repeat`` and ``progress_m`` are the fixed-rate samples from t_start on; ``timeout_s`` is a
    duration counted from t_start. Without any of them the window ends with the data.
    """
    config = config or MetricsConfig()
    candidates: list[tuple[float, str]] = []
    if finished_s is not None:
        candidates.append((float(finished_s), END_FINISHED))
    if timeout_s is not None:
        candidates.append((t_start_s + float(timeout_s), END_TIMEOUT))
    if len(repeat) >= 2:
        still = _still_intervals(repeat, config)
        covered = np.asarray(progress_m, dtype=float)[:-1] >= config.stationary_after_path_fraction * path_length_m
        # Runs of consecutive still intervals: starts where still begins, ends where it stops.
        edges = np.diff(np.concatenate(([0], still.astype(np.int8), [0])))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        for a, b in zip(starts, stops, strict=True):
            long_enough = repeat.t_s[b] - repeat.t_s[a] >= config.stationary_duration_s - 1e-9
            # Coverage is tested at the standstill's start: a still robot makes no progress.
            if long_enough and covered[a]:
                candidates.append((float(repeat.t_s[a]), END_STATIONARY))
                break
    if not candidates:
        return float(repeat.t_s[-1]), END_DATA
    return min(candidates)


def after_first_metres(travelled_m: FloatArray, exclude_first_m: float) -> NDArray[np.bool_]:
    """Samples after the first ``exclude_first_m`` metres of travel (the optional L0 exclusion)."""
    return np.asarray(travelled_m, dtype=float) >= exclude_first_m
