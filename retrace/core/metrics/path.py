"""The taught path as a dense polyline, and projection onto it (docs/metrics.md §3.1).

Vertices are every teach ground-truth sample (not only the keyframes: chords cut corners by
Δs²/8R, comparable to the errors measured). Projection is point-to-segment with a monotone
arc-length search window, so a repeat never snaps to the wrong leg of a loop or U-turn.
"""

from __future__ import annotations

import bisect
import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from retrace.core.angles import wrap_angle
from retrace.core.metrics.config import MetricsConfig
from retrace.core.metrics.trajectory import FloatArray, Trajectory

#: Consecutive teach samples closer than this are merged (a stationary robot adds no segment).
DUPLICATE_VERTEX_M = 1e-9


@dataclasses.dataclass(frozen=True, eq=False)
class TaughtPath:
    """Polyline P_0…P_M with cumulative arc length S(j) and per-segment headings."""

    #: (M+1, 2) vertex positions.
    vertices_m: FloatArray
    #: (M+1,) arc length S(j) at each vertex, S(0) = 0.
    s_m: FloatArray
    #: (M+1,) teach GT heading at each vertex.
    vertex_yaw_rad: FloatArray
    #: (M,) heading ψ(j) of segment j (P_j → P_{j+1}).
    segment_heading_rad: FloatArray
    #: (M,) True where segment j lies on a turn on the spot (ψ(j) is undefined there).
    turn_on_spot: NDArray[np.bool_]
    #: (M, 2) segment vectors e_j = P_{j+1} − P_j and (M,) their lengths |e_j|.
    segment_vector_m: FloatArray
    segment_length_m: FloatArray
    #: (M,) segments within ``turn_on_spot_margin_m`` of a turn-on-spot one (None: the turns only).
    turn_on_spot_zone: NDArray[np.bool_] | None = None
    #: (M,) segments within ``turn_in_place_reach_m`` of one (None: no such allowance).
    turn_on_spot_reach: NDArray[np.bool_] | None = None

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    @property
    def segment_count(self) -> int:
        return int(self.s_m.size - 1)


def taught_path(
    teach: Trajectory | FloatArray,
    config: MetricsConfig | None = None,
    yaw_rad: FloatArray | None = None,
) -> TaughtPath:
    """The dense taught polyline from the teach GT (a Trajectory, or an (n, 2) array of points).

    With only points given, the vertex headings are the segment headings.
    """
    config = config or MetricsConfig()
    if isinstance(teach, Trajectory):
        xy = teach.xy_m
        yaw = teach.yaw_rad
    else:
        xy = np.asarray(teach, dtype=float)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise ValueError(f"path points must be an (n, 2) array, got shape {xy.shape}")
        if not np.all(np.isfinite(xy)):
            raise ValueError("path points contain NaN or infinite values")
        yaw = None if yaw_rad is None else np.asarray(yaw_rad, dtype=float)
    steps = np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(0)
    keep = np.concatenate(([True], steps > DUPLICATE_VERTEX_M))
    vertices = xy[keep]
    if len(vertices) < 2:
        raise ValueError("taught path needs at least two distinct positions")
    seg = np.diff(vertices, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    s = np.concatenate(([0.0], np.cumsum(seg_len)))
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    if yaw is None:
        vertex_yaw = np.concatenate((heading, heading[-1:]))
    else:
        # The heading a merged (stationary) vertex keeps is its last sample's: the robot
        # leaves it in that direction.
        last_of_group = np.concatenate((np.flatnonzero(keep)[1:] - 1, [len(xy) - 1]))
        vertex_yaw = yaw[last_of_group]
    # heading turned while standing on each vertex (its merged samples): a −45°/+45° pair on the
    # spot leaves the vertex heading where it was, but turned 90° there
    turned_in_place = np.zeros(len(vertices))
    if yaw is not None and len(yaw) > 1:
        group = np.cumsum(keep) - 1
        same = group[1:] == group[:-1]
        np.add.at(turned_in_place, group[1:][same], np.abs(np.diff(np.unwrap(yaw)))[same])
    turn = _turn_on_spot_segments(vertices, s, vertex_yaw, config, turned_in_place)
    return TaughtPath(vertices, s, vertex_yaw, heading, turn, seg, seg_len,
                      _near(s, turn, config.turn_on_spot_margin_m), _near(s, turn, config.turn_in_place_reach_m))


def _near(s_m: FloatArray, flagged: NDArray[np.bool_], margin_m: float) -> NDArray[np.bool_]:
    """Segments whose arc-length interval is within ``margin_m`` of a flagged segment's."""
    zone = flagged.copy()
    for j in np.flatnonzero(flagged):
        zone |= (s_m[1:] >= s_m[j] - margin_m) & (s_m[:-1] <= s_m[j + 1] + margin_m)
    return zone


def _within_radius(
    vertices_m: FloatArray, s_m: FloatArray, radius_m: float,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """For each vertex j, the contiguous run lo..hi of vertices around it closer than ``radius_m``
    to it (Euclidean: a robot turning in place on wet grass jitters, piling up arc length while
    it stays where it is)."""
    n = len(s_m)
    lo, hi = np.arange(n), np.arange(n)
    # Euclidean ≤ arc length, so the run lies within ±SEARCH of arc length; a run longer than
    # that (a robot circling in place for metres) is cut there, which still flags it a turn.
    search = max(1.0, 10 * radius_m)
    start = np.searchsorted(s_m, s_m - search, side="left")
    stop = np.searchsorted(s_m, s_m + search, side="right")
    for j in range(n):
        near = np.hypot(*(vertices_m[start[j]:stop[j]] - vertices_m[j]).T) < radius_m
        k = j - start[j]
        far_before = np.flatnonzero(~near[:k])
        far_after = np.flatnonzero(~near[k:])
        lo[j] = start[j] + (far_before[-1] + 1 if far_before.size else 0)
        hi[j] = start[j] + k + (far_after[0] - 1 if far_after.size else len(near) - 1 - k)
    return lo, hi


def _turn_on_spot_segments(vertices_m: FloatArray, s_m: FloatArray, vertex_yaw_rad: FloatArray,
                           config: MetricsConfig, turned_in_place_rad: FloatArray) -> NDArray[np.bool_]:
    """Segments whose ends see a heading change > threshold among the path vertices closer than
    r_turn to them (§3.3), counting what the robot turned standing on a vertex.

    The change is the total one (Σ|Δψ|), not the net one: a −45° turn followed on the spot by a
    +45° turn changes the heading by 90° where it stands, though it ends where it began."""
    yaw = np.unwrap(vertex_yaw_rad)
    lo, hi = _within_radius(vertices_m, s_m, config.turn_on_spot_radius_m)
    total = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(yaw)))])
    in_place = np.concatenate([[0.0], np.cumsum(turned_in_place_rad)])
    change = total[hi] - total[lo] + in_place[hi + 1] - in_place[lo]
    vertex_turn = change > config.turn_on_spot_heading_change_rad
    return vertex_turn[:-1] | vertex_turn[1:]


@dataclasses.dataclass(frozen=True, eq=False)
class PathProjection:
    """Per-sample closest points on the taught path (docs/metrics.md §3.1)."""

    #: Unsigned cross-track distance d_k.
    distance_m: FloatArray
    #: side_k·d_k, positive to the left of the path's direction.
    signed_distance_m: FloatArray
    #: Arc length s_k of the closest point (progress along the path).
    s_m: FloatArray
    #: Index j* of the matched segment.
    segment_index: NDArray[np.intp]

    def select(self, mask_or_index: NDArray) -> PathProjection:
        """The projections of the samples picked by a boolean mask or an index array."""
        return PathProjection(
            self.distance_m[mask_or_index],
            self.signed_distance_m[mask_or_index],
            self.s_m[mask_or_index],
            self.segment_index[mask_or_index],
        )


def _closest_on_segments(
    path: TaughtPath, point_x: float, point_y: float, first: int, last: int
) -> tuple[int, float, float, float]:
    """(j*, d, s, side) over segments first…last inclusive, vectorised over the segments."""
    stop = last + 1
    rel_x = point_x - path.vertices_m[first:stop, 0]
    rel_y = point_y - path.vertices_m[first:stop, 1]
    e_x = path.segment_vector_m[first:stop, 0]
    e_y = path.segment_vector_m[first:stop, 1]
    length = path.segment_length_m[first:stop]
    lam = np.minimum(np.maximum((rel_x * e_x + rel_y * e_y) / (length * length), 0.0), 1.0)
    dist = np.hypot(rel_x - lam * e_x, rel_y - lam * e_y)
    best = int(np.argmin(dist))
    cross = e_x[best] * rel_y[best] - e_y[best] * rel_x[best]
    s = path.s_m[first + best] + lam[best] * length[best]
    return first + best, float(dist[best]), float(s), float(np.sign(cross))


def project(
    path: TaughtPath,
    xy_m: FloatArray,
    config: MetricsConfig | None = None,
    monotone: bool = True,
    initial_s_m: float | None = None,
) -> PathProjection:
    """Project each point of an (n, 2) sequence onto the path.

    The first point is searched globally (or around ``initial_s_m`` if given); each later point
    only on segments whose arc-length range meets [s_{k−1} − back, s_{k−1} + forward], both
    margins widened by the point's own motion since the previous sample when that motion
    exceeds the forward margin. ``monotone=False`` searches globally at every sample (the
    failure mode the window prevents; kept for comparison).
    """
    config = config or MetricsConfig()
    xy = np.asarray(xy_m, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"points must be an (n, 2) array, got shape {xy.shape}")
    n = len(xy)
    dist = np.empty(n)
    side = np.empty(n)
    s = np.empty(n)
    seg = np.empty(n, dtype=np.intp)
    last_segment = path.segment_count - 1
    # Plain lists: bisect on Python floats is much cheaper per sample than numpy scalar calls.
    seg_start = path.s_m[:-1].tolist()
    seg_end = path.s_m[1:].tolist()
    xs, ys = xy[:, 0].tolist(), xy[:, 1].tolist()
    motion = np.concatenate(([0.0], np.hypot(*np.diff(xy, axis=0).T))).tolist() if n else []
    back_margin, forward_margin = config.window_back_m, config.window_forward_m
    s_prev = initial_s_m
    for k in range(n):
        if not monotone or s_prev is None:
            first, last = 0, last_segment
        else:
            back, forward = back_margin, forward_margin
            if motion[k] > forward:
                back += motion[k]
                forward += motion[k]
            # Segments j with [S(j), S(j+1)] ∩ [s_prev − back, s_prev + forward] ≠ ∅.
            first = bisect.bisect_left(seg_end, s_prev - back)
            last = bisect.bisect_right(seg_start, s_prev + forward) - 1
            first = min(max(first, 0), last_segment)
            last = min(max(last, first), last_segment)
        seg[k], dist[k], s[k], side[k] = _closest_on_segments(path, xs[k], ys[k], first, last)
        s_prev = s[k]
    return PathProjection(dist, side * dist, s, seg)


def path_heading_errors(path: TaughtPath, projection: PathProjection, yaw_rad: FloatArray) -> FloatArray:
    """e_ψ,k = wrap(θ_k − ψ(s_k)), ψ the teach GT heading interpolated at the sample's arc length
    (docs/metrics.md §3.3's alternative to the matched segment's heading). A segment's direction is
    noise where the taught positions jitter by millimetres (lateral skid on wet grass swings a
    5 mm segment by tens of degrees); the robot's own heading does not. A path given as points
    only has its segment headings as vertex headings, so the two coincide there."""
    path_yaw = np.interp(projection.s_m, path.s_m, np.unwrap(path.vertex_yaw_rad))
    return wrap_angle(np.asarray(yaw_rad, dtype=float) - path_yaw)


def turn_sweep_excess(path: TaughtPath, projection: PathProjection, yaw_rad: FloatArray) -> FloatArray:
    """How far each sample's heading is outside the headings the teach swept through around its
    turn on the spot (0 inside; the run of segments within reach of the turn it is matched to).

    On a turn the path heading is undefined, but the heading is still bounded: a robot turning
    90° may face anywhere from the one leg's heading to the other's, not 56° past the second
    (an overshoot). Samples off every turn's reach get 0.
    """
    zone = path.turn_on_spot_reach if path.turn_on_spot_reach is not None else path.turn_on_spot
    yaw = np.unwrap(path.vertex_yaw_rad)
    excess = np.zeros(projection.segment_index.size)
    edges = np.diff(np.concatenate(([0], zone.astype(np.int8), [0])))
    for first, end in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        swept = yaw[first:end + 1]  # the vertices of segments first … end − 1
        mid, half = (swept.max() + swept.min()) / 2, (swept.max() - swept.min()) / 2
        on = (projection.segment_index >= first) & (projection.segment_index < end)
        off_mid = np.abs(wrap_angle(np.asarray(yaw_rad, dtype=float)[on] - mid))
        excess[on] = np.maximum(0.0, off_mid - half) if half < math.pi else 0.0
    return excess


def on_turn_on_spot(path: TaughtPath, projection: PathProjection, speed_mps: FloatArray | None = None,
                    yaw_rate_radps: FloatArray | None = None, config: MetricsConfig | None = None,
                    ) -> NDArray[np.bool_]:
    """True for samples matched to (or within the margin of) a turn-on-spot segment: their e_ψ
    is reported apart, the path heading being undefined where the robot turns in place. With
    the samples' speeds, also those of a robot turning in place within reach of such a turn:
    slower than ``turn_in_place_speed_mps``, or turning about a point nearer than
    ``turn_in_place_radius_m`` (a skid-steer robot's centre circles its ICR as it turns)."""
    zone = path.turn_on_spot if path.turn_on_spot_zone is None else path.turn_on_spot_zone
    turn = zone[projection.segment_index]
    if speed_mps is not None and path.turn_on_spot_reach is not None:
        config = config or MetricsConfig()
        speed = np.abs(np.asarray(speed_mps, dtype=float))
        in_place = speed < config.turn_in_place_speed_mps
        if yaw_rate_radps is not None:
            in_place |= speed < config.turn_in_place_radius_m * np.abs(np.asarray(yaw_rate_radps, dtype=float))
        turn = turn | (in_place & path.turn_on_spot_reach[projection.segment_index])
    return turn
