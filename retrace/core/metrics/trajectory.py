"""Time-stamped planar pose sequences and their fixed-rate resampling (docs/metrics.md §1)."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from retrace.core.angles import wrap_angle

FloatArray = NDArray[np.float64]


def _as_vector(name: str, values: ArrayLike) -> FloatArray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return array


def _check_times(t_s: FloatArray, what: str) -> None:
    if t_s.size > 1 and not np.all(np.diff(t_s) > 0.0):
        raise ValueError(f"{what}: t_s must be strictly increasing")


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """Planar poses (x, y, yaw) at strictly increasing times, in one world frame."""

    t_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    yaw_rad: FloatArray

    def __post_init__(self) -> None:
        for field in ("t_s", "x_m", "y_m", "yaw_rad"):
            object.__setattr__(self, field, _as_vector(field, getattr(self, field)))
        n = self.t_s.size
        if not (self.x_m.size == self.y_m.size == self.yaw_rad.size == n):
            raise ValueError("Trajectory arrays must have equal lengths")
        if n == 0:
            raise ValueError("Trajectory must hold at least one sample")
        _check_times(self.t_s, "Trajectory")

    def __len__(self) -> int:
        return int(self.t_s.size)

    @property
    def xy_m(self) -> FloatArray:
        """Positions as an (n, 2) array."""
        return np.column_stack((self.x_m, self.y_m))

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    def select(self, mask_or_index: NDArray) -> Trajectory:
        """The samples picked by a boolean mask or an index array."""
        return Trajectory(
            self.t_s[mask_or_index], self.x_m[mask_or_index], self.y_m[mask_or_index], self.yaw_rad[mask_or_index]
        )

    def between(self, t_start_s: float, t_end_s: float) -> Trajectory:
        """The samples with t_start_s ≤ t ≤ t_end_s."""
        return self.select((self.t_s >= t_start_s) & (self.t_s <= t_end_s))


@dataclasses.dataclass(frozen=True, eq=False)
class Commands:
    """Velocity commands actually sent to the robot (body frame), at their stamps."""

    t_s: FloatArray
    vx_mps: FloatArray
    omega_radps: FloatArray

    def __post_init__(self) -> None:
        for field in ("t_s", "vx_mps", "omega_radps"):
            object.__setattr__(self, field, _as_vector(field, getattr(self, field)))
        if not (self.vx_mps.size == self.omega_radps.size == self.t_s.size):
            raise ValueError("Commands arrays must have equal lengths")
        if self.t_s.size > 1 and not np.all(np.diff(self.t_s) >= 0.0):
            raise ValueError("Commands: t_s must be non-decreasing")

    def __len__(self) -> int:
        return int(self.t_s.size)

    def between(self, t_start_s: float, t_end_s: float) -> Commands:
        """The commands with t_start_s ≤ t ≤ t_end_s."""
        keep = (self.t_s >= t_start_s) & (self.t_s <= t_end_s)
        return Commands(self.t_s[keep], self.vx_mps[keep], self.omega_radps[keep])


def interpolate_poses(trajectory: Trajectory, t_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(x, y, yaw) at times t_s: positions linear, headings along the shortest angle.

    Outside the trajectory's time span the first or last pose is held (a reference that has
    finished stays at its goal).
    """
    t = np.asarray(t_s, dtype=float)
    x = np.interp(t, trajectory.t_s, trajectory.x_m)
    y = np.interp(t, trajectory.t_s, trajectory.y_m)
    # Unwrapping makes consecutive headings differ by < π, i.e. the shortest way round.
    yaw = wrap_angle(np.interp(t, trajectory.t_s, np.unwrap(trajectory.yaw_rad)))
    return x, y, yaw


def resample(
    trajectory: Trajectory,
    rate_hz: float = 20.0,
    t_start_s: float | None = None,
    t_end_s: float | None = None,
) -> Trajectory:
    """The trajectory on the fixed grid t_start + k/rate within [t_start, t_end] (docs/metrics.md §1).

    Defaults to the trajectory's own span. The grid never extrapolates beyond the samples.
    """
    if not rate_hz > 0.0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    start = trajectory.t_s[0] if t_start_s is None else max(float(t_start_s), float(trajectory.t_s[0]))
    end = trajectory.t_s[-1] if t_end_s is None else min(float(t_end_s), float(trajectory.t_s[-1]))
    if end < start:
        raise ValueError(f"empty resampling interval [{start}, {end}]")
    count = int(np.floor((end - start) * rate_hz + 1e-9)) + 1
    grid = start + np.arange(count) / rate_hz
    x, y, yaw = interpolate_poses(trajectory, grid)
    return Trajectory(grid, x, y, yaw)


def step_lengths_m(xy_m: FloatArray) -> FloatArray:
    """Distances between consecutive positions (length n − 1)."""
    if len(xy_m) < 2:
        return np.zeros(0)
    return np.hypot(*np.diff(xy_m, axis=0).T)


def travelled_m(xy_m: FloatArray) -> FloatArray:
    """Cumulative distance travelled at each sample, starting at 0."""
    return np.concatenate(([0.0], np.cumsum(step_lengths_m(xy_m))))


def speed_and_yaw_rate(trajectory: Trajectory, window_s: float = 1.0) -> tuple[FloatArray, FloatArray]:
    """Speed (m/s) and yaw rate (rad/s) at each sample: displacement and heading change over
    ``window_s`` centred on it (shorter at the ends), so that millimetre jitter (lateral skid)
    does not read as motion."""
    t = trajectory.t_s
    if t.size < 2:
        return np.zeros(t.size), np.zeros(t.size)
    lo = np.clip(t - window_s / 2, t[0], t[-1])
    hi = np.clip(t + window_s / 2, t[0], t[-1])
    unwrapped = Trajectory(t, trajectory.x_m, trajectory.y_m, np.unwrap(trajectory.yaw_rad))
    x0, y0, yaw0 = interpolate_poses(unwrapped, lo)
    x1, y1, yaw1 = interpolate_poses(unwrapped, hi)
    span = np.maximum(hi - lo, 1e-9)
    return np.hypot(x1 - x0, y1 - y0) / span, (yaw1 - yaw0) / span
