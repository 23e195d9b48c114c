"""Planner-quality metrics against the GT progress (docs/metrics.md §7)."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from retrace.core.metrics.trajectory import FloatArray

NAN = float("nan")


@dataclasses.dataclass(frozen=True, eq=False)
class PlannerFrames:
    """What the planner reported at each camera frame it used.

    ``image_index`` î_img (argmax of the correlations; −1 when none), ``goal_index`` n and
    ``progress`` u between goals n−1 and n; corrections as published (optional, zeros if absent).
    """

    t_s: FloatArray
    image_index: NDArray[np.intp]
    goal_index: NDArray[np.intp]
    progress: FloatArray
    heading_correction_rad: FloatArray | None = None
    along_path_correction_m: FloatArray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", np.asarray(self.t_s, dtype=float))
        object.__setattr__(self, "image_index", np.asarray(self.image_index, dtype=np.intp))
        object.__setattr__(self, "goal_index", np.asarray(self.goal_index, dtype=np.intp))
        object.__setattr__(self, "progress", np.asarray(self.progress, dtype=float))
        n = self.t_s.size
        if not (self.image_index.size == self.goal_index.size == self.progress.size == n):
            raise ValueError("PlannerFrames arrays must have equal lengths")
        for name in ("heading_correction_rad", "along_path_correction_m"):
            value = getattr(self, name)
            if value is not None:
                value = np.asarray(value, dtype=float)
                if value.size != n:
                    raise ValueError(f"{name} must have one value per frame")
                object.__setattr__(self, name, value)

    def between(self, t_start_s: float, t_end_s: float) -> PlannerFrames:
        """The frames with t_start_s ≤ t ≤ t_end_s."""
        keep = (self.t_s >= t_start_s) & (self.t_s <= t_end_s)
        heading, along = self.heading_correction_rad, self.along_path_correction_m
        return PlannerFrames(
            self.t_s[keep],
            self.image_index[keep],
            self.goal_index[keep],
            self.progress[keep],
            None if heading is None else heading[keep],
            None if along is None else along[keep],
        )


def true_keyframe_index(s_m: ArrayLike, keyframe_s_m: ArrayLike) -> NDArray[np.intp]:
    """i*(t): the keyframe whose arc length S_i is nearest to s(t) (S_i non-decreasing)."""
    s = np.asarray(s_m, dtype=float)
    keyframe_s = np.asarray(keyframe_s_m, dtype=float)
    upper = np.clip(np.searchsorted(keyframe_s, s, side="left"), 0, keyframe_s.size - 1)
    lower = np.clip(upper - 1, 0, keyframe_s.size - 1)
    pick_lower = np.abs(s - keyframe_s[lower]) <= np.abs(keyframe_s[upper] - s)
    return np.where(pick_lower, lower, upper).astype(np.intp)


def _bracket(goal_index: NDArray[np.intp], keyframe_count: int) -> NDArray[np.intp]:
    """Goal n clipped so that keyframes n−1 and n both exist."""
    return np.clip(goal_index, 1, keyframe_count - 1)


def belief_index(goal_index: ArrayLike, progress: ArrayLike, keyframe_count: int) -> NDArray[np.intp]:
    """î_bel: n−1 if u < 0.5 else n (the nearer of the two bracketing keyframes)."""
    n = _bracket(np.asarray(goal_index, dtype=np.intp), keyframe_count)
    return np.where(np.asarray(progress, dtype=float) < 0.5, n - 1, n).astype(np.intp)


def belief_arc_length(goal_index: ArrayLike, progress: ArrayLike, keyframe_s_m: ArrayLike) -> FloatArray:
    """ŝ = S_{n−1} + clip(u, 0, 1)·(S_n − S_{n−1})."""
    keyframe_s = np.asarray(keyframe_s_m, dtype=float)
    n = _bracket(np.asarray(goal_index, dtype=np.intp), keyframe_s.size)
    u = np.clip(np.asarray(progress, dtype=float), 0.0, 1.0)
    return keyframe_s[n - 1] + u * (keyframe_s[n] - keyframe_s[n - 1])


@dataclasses.dataclass(frozen=True)
class PlannerQuality:
    """Matched-index accuracy (within ±1 and exact) and along-path localisation error e_loc."""

    image_within_one: float
    image_exact: float
    belief_within_one: float
    belief_exact: float
    #: e_loc = ŝ − s: > 0 means the planner believes it is further along than it is.
    localisation_bias_m: float
    localisation_mean_abs_m: float
    localisation_rms_m: float
    localisation_max_abs_m: float
    #: Whether the first frame's image index is within ±1 of i* (global-localisation start).
    start_within_one: bool
    heading_correction_rad_per_m: float
    along_correction_m_per_m: float
    frame_count: int


def planner_quality(
    frames: PlannerFrames, s_true_m: ArrayLike, keyframe_s_m: ArrayLike, travelled_m: float
) -> PlannerQuality:
    """Per-frame comparison; ``s_true_m`` is the GT progress s(t) at each frame's time."""
    s_true = np.asarray(s_true_m, dtype=float)
    keyframe_s = np.asarray(keyframe_s_m, dtype=float)
    count = frames.t_s.size
    if count == 0 or keyframe_s.size < 2:
        return PlannerQuality(NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, False, NAN, NAN, count)
    i_star = true_keyframe_index(s_true, keyframe_s)
    img_diff = np.abs(frames.image_index - i_star)
    img_valid = frames.image_index >= 0
    bel = belief_index(frames.goal_index, frames.progress, keyframe_s.size)
    bel_diff = np.abs(bel - i_star)
    e_loc = belief_arc_length(frames.goal_index, frames.progress, keyframe_s) - s_true
    per_metre = 1.0 / travelled_m if travelled_m > 0 else NAN
    heading = frames.heading_correction_rad
    along = frames.along_path_correction_m
    return PlannerQuality(
        image_within_one=float(np.mean(img_valid & (img_diff <= 1))),
        image_exact=float(np.mean(img_valid & (img_diff == 0))),
        belief_within_one=float(np.mean(bel_diff <= 1)),
        belief_exact=float(np.mean(bel_diff == 0)),
        localisation_bias_m=float(np.mean(e_loc)),
        localisation_mean_abs_m=float(np.mean(np.abs(e_loc))),
        localisation_rms_m=float(np.sqrt(np.mean(e_loc**2))),
        localisation_max_abs_m=float(np.max(np.abs(e_loc))),
        start_within_one=bool(img_valid[0] and img_diff[0] <= 1),
        heading_correction_rad_per_m=float(np.sum(np.abs(heading)) * per_metre) if heading is not None else NAN,
        along_correction_m_per_m=float(np.sum(np.abs(along)) * per_metre) if along is not None else NAN,
        frame_count=count,
    )
