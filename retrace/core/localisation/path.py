"""The taught path as a smooth curve through the keyframes, parametrised by λ ∈ [0, N−1].

λ = i + u lies on segment i (keyframe i → i+1). A segment shorter than r_turn is a turn on the
spot (docs/visual-planner.md §7.4): position fixed, yaw interpolated. Other segments are cubic Hermite curves
whose end tangents follow the taught headings (so the desired heading matches the desired
velocity, as a nonholonomic tracking controller needs) with the curvature in closed form.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from retrace.core.angles import wrap_angle
from retrace.core.localisation.se2 import Pose

#: A turn on the spot counts as done within this heading of its end (Dall'Osto et al.'s Jackal
#: goal_theta_tolerance is of this order; docs/visual-planner.md §7.4).
TURN_TOLERANCE_RAD = math.radians(1.0)
#: Samples ``TaughtPath.sample`` keeps (by λ) before starting afresh.
RECENT_SAMPLES = 64


@dataclasses.dataclass(frozen=True, slots=True)
class PathSample:
    """A point of the path: pose, signed curvature (1/m), whether it is a turn on the spot."""

    x_m: float
    y_m: float
    yaw_rad: float
    curvature_1pm: float
    turning: bool
    direction: float  # +1 driven forwards in teach, −1 backwards
    segment: int
    u: float


class TaughtPath:
    """Keyframe poses (N × 3, taught frame) → geometry queries used by the localiser."""

    def __init__(self, poses: np.ndarray, turning_distance_m: float) -> None:
        poses = np.asarray(poses, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != 3 or len(poses) < 2:
            raise ValueError(f"a path needs at least 2 poses (N × 3), got shape {poses.shape}")
        if not np.all(np.isfinite(poses)):
            raise ValueError("path poses must be finite")
        self.poses = poses
        self.count = len(poses)
        self.turning_distance_m = turning_distance_m
        d = np.diff(poses[:, :2], axis=0)
        self.chords = np.hypot(d[:, 0], d[:, 1])
        self.turning = self.chords < turning_distance_m
        self.yaw_spans = np.array([wrap_angle(b - a) for a, b in zip(poses[:-1, 2], poses[1:, 2], strict=True)])
        heading = np.stack([np.cos(poses[:-1, 2]), np.sin(poses[:-1, 2])], axis=1)
        self.directions = np.where(np.sum(d * heading, axis=1) < 0.0, -1.0, 1.0)
        self._pose_list = [tuple(map(float, p)) for p in poses]
        self._chord_list = [float(c) for c in self.chords]
        self._direction_list = [float(v) for v in self.directions]
        self._turning_list = [bool(t) for t in self.turning]
        self._yaw_span_list = [float(v) for v in self.yaw_spans]
        self._coefficients = [self._hermite_coefficients(i) for i in range(self.count - 1)]
        self._recent: dict[float, PathSample] = {}
        self.arc_lengths = np.array([0.0 if self.turning[i] else self._arc_length(i)
                                     for i in range(self.count - 1)])
        self.cumulative_m = np.concatenate([[0.0], np.cumsum(self.arc_lengths)])
        # Python scalars for the per-odometry queries (a numpy scalar costs several times more to
        # index and compute with; the arithmetic, and so every result, is the same).
        self._arc_list = [float(v) for v in self.arc_lengths]
        self._cumulative_list = [float(v) for v in self.cumulative_m]
        self.stop_starts = [i for i in range(self.count - 1) if self.turning[i]]
        # a turn on the spot runs over consecutive turning segments that rotate the same way; the
        # reference stands still where it ends (before driving on, or before turning back)
        self.turn_run_end = list(range(self.count - 1))
        for i in range(self.count - 3, -1, -1):
            if (self.turning[i] and self.turning[i + 1]
                    and np.sign(self.yaw_spans[i]) * np.sign(self.yaw_spans[i + 1]) >= 0):
                self.turn_run_end[i] = self.turn_run_end[i + 1]

    # ------------------------------------------------------------------ geometry
    def _hermite_coefficients(self, i: int) -> tuple[float, ...]:
        """Segment i's cubic Hermite curve as power-basis coefficients in u, x then y:
        P(u) = c0 + c1·u + c2·u² + c3·u³ with c0 = p0, c1 = m0, c2 = 3(p1 − p0) − 2m0 − m1,
        c3 = 2(p0 − p1) + m0 + m1; the end tangents m follow the taught headings."""
        x0, y0, t0 = self._pose_list[i]
        x1, y1, t1 = self._pose_list[i + 1]
        length = self._chord_list[i] * self._direction_list[i]
        mx0, my0 = length * math.cos(t0), length * math.sin(t0)
        mx1, my1 = length * math.cos(t1), length * math.sin(t1)
        return (x0, mx0, 3 * (x1 - x0) - 2 * mx0 - mx1, 2 * (x0 - x1) + mx0 + mx1,
                y0, my0, 3 * (y1 - y0) - 2 * my0 - my1, 2 * (y0 - y1) + my0 + my1)

    def _hermite(self, i: int, u: float) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """Position, first and second derivative (per unit u) of segment i's cubic Hermite curve."""
        ax0, ax1, ax2, ax3, ay0, ay1, ay2, ay3 = self._coefficients[i]
        return ((ax0 + u * (ax1 + u * (ax2 + u * ax3)), ay0 + u * (ay1 + u * (ay2 + u * ay3))),
                (ax1 + u * (2 * ax2 + 3 * u * ax3), ay1 + u * (2 * ay2 + 3 * u * ay3)),
                (2 * ax2 + 6 * u * ax3, 2 * ay2 + 6 * u * ay3))

    def _arc_length(self, i: int) -> float:
        us = np.linspace(0.0, 1.0, 17)
        speeds = [math.hypot(*self._hermite(i, float(u))[1]) for u in us]
        return float(np.trapezoid(speeds, us)) if hasattr(np, "trapezoid") else float(np.trapz(speeds, us))

    def split(self, lam: float) -> tuple[int, float]:
        """λ → (segment, u) with λ clamped to [0, N−1]."""
        last = self.count - 1.0
        lam = 0.0 if lam < 0.0 else (last if lam > last else lam)
        i = int(lam)
        if i > self.count - 2:
            i = self.count - 2
        return i, lam - i

    def sample(self, lam: float) -> PathSample:
        """Pose, curvature and kind of the path at λ (the reference asks for the same λ again
        each odometry step: recent samples are kept)."""
        hit = self._recent.get(lam)
        if hit is None:
            if len(self._recent) >= RECENT_SAMPLES:
                self._recent.clear()
            hit = self._recent[lam] = self._sample(lam)
        return hit

    def _sample(self, lam: float) -> PathSample:
        i, u = self.split(lam)
        if self._turning_list[i]:
            (x0, y0, t0), (x1, y1, _) = self._pose_list[i], self._pose_list[i + 1]
            yaw = wrap_angle(t0 + u * self._yaw_span_list[i])
            return PathSample(x0 + u * (x1 - x0), y0 + u * (y1 - y0), yaw, 0.0, True, 1.0, i, u)
        r, d1, d2 = self._hermite(i, u)
        direction = self._direction_list[i]
        if math.hypot(*d1) < 1e-9:
            yaw = self._pose_list[i][2]
        else:
            yaw = math.atan2(d1[1], d1[0]) + (math.pi if direction < 0 else 0.0)
        return PathSample(r[0], r[1], wrap_angle(yaw), _curvature(d1, d2), False, direction, i, u)

    def curvature_at(self, lam: float) -> float:
        """The signed curvature (1/m) of ``sample(lam)``, without the pose."""
        i, u = self.split(lam)
        if self._turning_list[i]:
            return 0.0
        _, d1, d2 = self._hermite(i, u)
        return _curvature(d1, d2)

    def arc_at(self, lam: float) -> float:
        """Arc length (m) from the start to λ (turns on the spot add none)."""
        i, u = self.split(lam)
        return self._cumulative_list[i] + u * self._arc_list[i]

    def turn_remaining_rad(self, lam: float) -> float:
        """Radians from λ (on a turn on the spot) to where that turn ends or reverses; 0 elsewhere."""
        i, u = self.split(lam)
        if not self.turning[i]:
            return 0.0
        rest = float(np.sum(np.abs(self.yaw_spans[i + 1:self.turn_run_end[i] + 1])))
        return (1.0 - u) * abs(float(self.yaw_spans[i])) + rest

    def distance_to_stop(self, lam: float, loop: bool) -> float:
        """Metres from λ to the next point where the reference must stand still (turn or end)."""
        i, _ = self.split(lam)
        here = self.arc_at(lam)
        for start in self.stop_starts:
            if start >= i:
                return max(0.0, float(self.cumulative_m[start]) - here)
        return math.inf if loop else max(0.0, float(self.cumulative_m[-1]) - here)

    def advance(self, lam: float, metres: float, radians: float, stop_at_turns: bool) -> float:
        """λ after moving ``metres`` along driving segments and ``radians`` through turns."""
        last = self.count - 1.0
        lam = min(max(lam, 0.0), last)
        turning, arcs = self._turning_list, self._arc_list
        for _ in range(self.count + 1):
            if lam >= last:
                return last
            i, u = self.split(lam)
            if turning[i]:
                span = abs(self._yaw_span_list[i])
                if span < 1e-9:
                    lam = i + 1.0
                    continue
                need = (1.0 - u) * span
                if radians < need:
                    return i + u + radians / span
                radians -= need
                lam = i + 1.0
            else:
                length = max(arcs[i], 1e-9)
                need = (1.0 - u) * length
                if metres < need:
                    return i + u + metres / length
                metres -= need
                lam = i + 1.0
                if stop_at_turns and lam < last and turning[int(lam)]:
                    return lam
        return lam

    def retreat(self, lam: float, metres: float) -> float:
        """λ after moving ``metres`` back along driving segments; never back into a turn on the spot."""
        i, u = self.split(lam)
        turning = self._turning_list
        if turning[i] or metres <= 0.0:
            return i + u
        while True:
            length = max(self._arc_list[i], 1e-9)
            if metres <= u * length:
                return i + u - metres / length
            metres -= u * length
            if i == 0 or turning[i - 1]:
                return float(i)
            i, u = i - 1, 1.0

    # ------------------------------------------------------------------ localisation
    def segment_progress(self, i: int, pose: Pose) -> float:
        """u of a pose on segment i: projection on the chord, or yaw fraction for a turn."""
        x0, y0, yaw0 = self._pose_list[i]
        if self._turning_list[i]:
            span = self._yaw_span_list[i]
            if abs(span) < 1e-9:
                return 1.0
            return wrap_angle(pose[2] - yaw0) / span
        x1, y1, _ = self._pose_list[i + 1]
        chord = self._chord_list[i]
        # chord**2 as numpy's scalar power computes it (pow): chord·chord rounds differently for
        # about one chord in a thousand, and a recording's check would find it
        return ((pose[0] - x0) * (x1 - x0) + (pose[1] - y0) * (y1 - y0)) / chord**2

    def left_offset(self, i: int, pose: Pose) -> float:
        """Signed distance (m) of a pose left of segment i's chord (0 on a turn on the spot)."""
        if self.turning[i]:
            return 0.0
        a = self.poses[i, :2]
        ab = self.poses[i + 1, :2] - a
        return float((ab[0] * (pose[1] - a[1]) - ab[1] * (pose[0] - a[0])) / self.chords[i])

    def _reached(self, i: int, u: float) -> bool:
        """Whether segment i is done at u: u ≥ 1, or within TURN_TOLERANCE_RAD of a turn's end
        (a turning goal is reached within a heading tolerance, docs/visual-planner.md §7.4; without it a robot
        that stops 0.2° short of a turn's reversal would never be past it)."""
        if u >= 1.0:
            return True
        if not self._turning_list[i] or self.turn_run_end[i] != i:  # the tolerance is for a turn's end
            return False
        span = abs(self._yaw_span_list[i])
        return span <= 1e-9 or (1.0 - u) * span <= TURN_TOLERANCE_RAD

    def turn_finished(self, lam: float, last: int) -> bool:
        """Whether λ is past the end of the turn whose last segment is ``last``, within the
        tolerance of ``locate`` (so the reference waits exactly as long as the localiser would)."""
        return lam >= last + 1.0 or (lam >= last and self._reached(last, lam - last))

    def locate(self, pose: Pose, segment: int) -> tuple[int, float, float]:
        """From a hint segment, the segment and u of ``pose`` (taught frame) and its distance off path.

        Advances while the segment is done (u ≥ 1, or a turn within its tolerance), steps back
        while u < 0 on driving segments; u is left unclipped so callers see "before"/"past".
        """
        i = min(max(segment, 0), self.count - 2)
        u = self.segment_progress(i, pose)
        turning = self._turning_list
        for _ in range(self.count):
            if self._reached(i, u) and i < self.count - 2:
                i += 1
                u = self.segment_progress(i, pose)
            elif (u < 0.0 and i > 0 and not turning[i] and not turning[i - 1]
                  and self.segment_progress(i - 1, pose) < 1.0):
                i -= 1
                u = self.segment_progress(i, pose)
            else:
                break
        uc = min(max(u, 0.0), 1.0)
        (ax, ay, _), (bx, by, _) = self._pose_list[i], self._pose_list[i + 1]
        off = math.hypot(pose[0] - (ax + uc * (bx - ax)), pose[1] - (ay + uc * (by - ay)))
        return i, u, off


def _curvature(d1: tuple[float, float], d2: tuple[float, float]) -> float:
    """Signed curvature (1/m) from a curve's first and second derivatives; 0 where it stands still."""
    speed = math.hypot(*d1)
    if speed < 1e-9:
        return 0.0
    return float((d1[0] * d2[1] - d1[1] * d2[0]) / speed**3)
