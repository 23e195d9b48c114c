"""Repeat-mode localiser: a deterministic state machine fed odometry and images with stamps.

State: the transform A (taught frame → odometry frame), the current segment of the taught path
and the reference's progress. On each image the query is matched against the 2·K_s+3
keyframes around the next goal; Dall'Osto et al.'s heading correction rotates the path about the
robot and their along-path correction slides it along its tangent (docs/visual-planner.md §7.5), both as an
update of A, so they persist for the rest of the route. A short sequence of frames, aligned by
odometry, votes for the matched keyframe; when that vote is confident and disagrees with the
belief by more than a keyframe, progress is pulled towards it (relocalisation). Global
localisation against all keyframes picks the start (docs/visual-planner.md §7.2). ``lost`` when images stop
matching, the camera stops, or the robot is too far from the path.
A frame is judged where odometry had the robot at the frame's stamp (interpolated from the last
odometry messages), not at the newest odometry: a camera's latency, or a frame that crosses a
network behind the odometry, would otherwise count the robot's turn since the frame was taken as
heading error (the public code uses the newest pose; ``image_pose_at_capture=False``).
With ``offset_filter`` the heading innovation is split between a heading and a sideways correction
by offset_filter.py, instead of all of it going to heading through K_θ.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

from retrace.core.localisation import corrections, offset_filter
from retrace.core.localisation.odometry_history import OdometryHistory
from retrace.core.localisation.path import TaughtPath
from retrace.core.localisation.reference import ReferenceSample, ReferenceState, advance_reference, hold_sample
from retrace.core.localisation.se2 import Pose, compose, inverse, relative
from retrace.core.planner_config import PlannerConfig
from retrace.core.vision.ncc import PreparedReference, match_window, offset_to_rad

IDLE, REPEATING, LOST, FINISHED = "idle", "repeating", "lost", "finished"
#: Largest keyframe distance one frame's relocalisation pull acts on (keyframes).
RELOCALISATION_SPAN = 2.0


@dataclasses.dataclass(frozen=True)
class CorrectionResult:
    """One camera frame's evidence and the corrections it produced."""

    stamp_ns: int
    heading_correction_rad: float
    along_path_correction_m: float  # > 0: progress moved forward
    matched_keyframe: int
    keyframe_indices: tuple[int, ...]
    offsets_px: tuple[int, ...]
    correlations: tuple[float, ...]
    belief_keyframe: int
    progress: float
    lateral_correction_m: float = 0.0  # > 0: the belief moved left (offset filter)


@dataclasses.dataclass(frozen=True)
class StateChange:
    """The planner entered ``state`` for ``reason``."""

    state: str
    reason: str


class RepeatLocaliser:
    """Localise along a taught route and produce references; no I/O, time from the stamps only."""

    def __init__(self, poses: np.ndarray, bank: PreparedReference, config: PlannerConfig,
                 near_bank: PreparedReference | None = None) -> None:
        if len(bank) != len(poses):
            raise ValueError(f"{len(poses)} poses but {len(bank)} keyframe images")
        if near_bank is not None and len(near_bank) != len(poses):
            raise ValueError(f"{len(poses)} poses but {len(near_bank)} near-band keyframe images")
        self.near_bank = near_bank if config.offset_filter.enabled else None  # a second depth (offset filter)
        self.config = config
        self.path = TaughtPath(poses, config.turning_distance_m)
        self.bank = bank
        self.count = self.path.count
        self.state = IDLE
        self.reason = "waiting for odometry and a first image"
        self.changes: list[StateChange] = []
        self.transform: Pose = (0.0, 0.0, 0.0)  # A: taught frame → odometry frame
        self.segment = 0
        self.u = 0.0
        self.cross_track_m = 0.0
        self.reference = ReferenceState(0.0)
        self.odom: Pose | None = None
        self.odom_stamp_ns: int | None = None
        self.odom_history = OdometryHistory()  # with the segment then: where a late frame was taken
        self.capture_lag_s = 0.0  # newest odometry stamp minus the last corrected frame's stamp
        self.image_stamp_ns: int | None = None
        self.good_match_stamp_ns: int | None = None
        self.good_streak = 0  # consecutive frames whose best correlation reached lost_correlation
        self.frame_interval_s = 0.0
        self.history: collections.deque[tuple[float, np.ndarray, np.ndarray]] = collections.deque(
            maxlen=config.search.sequence_frames)
        self.recent_headings: collections.deque[float] = collections.deque(maxlen=config.search.sequence_frames)
        self.recent_near: collections.deque[float] = collections.deque(maxlen=config.search.sequence_frames)
        self.rejected: collections.Counter[str] = collections.Counter()
        self.ignored = ""  # why the last frame gave no correction ("" if it did)
        self._held: ReferenceSample | None = None
        of = config.offset_filter
        self.offset_noise = offset_filter.OffsetNoise(
            of.scene_depth_m, math.radians(of.image_noise_deg), of.skid_m_per_rt_s,
            math.radians(of.heading_drift_deg_per_rt_m), of.turn_drift_per_rt_rad)
        self.near_noise = dataclasses.replace(self.offset_noise, scene_depth_m=config.near_band.depth_m,
                                              image_rad=math.radians(config.near_band.noise_deg))
        self.offset_covariance = self._initial_covariance()
        self._filtered_at: tuple[int, Pose] | None = None  # stamp and odometry pose of the last frame

    # ------------------------------------------------------------------ helpers
    @property
    def progress_lambda(self) -> float:
        """The robot's along-path position λ = segment + u (u clipped to [0, 1])."""
        return self.segment + min(max(self.u, 0.0), 1.0)

    @property
    def belief_keyframe(self) -> int:
        """The keyframe nearest the robot's along-path position."""
        return round(self.progress_lambda)

    def _enter(self, state: str, reason: str) -> None:
        if state != self.state or reason != self.reason:
            self.state, self.reason = state, reason
            self.changes.append(StateChange(state, reason))

    def pop_changes(self) -> list[StateChange]:
        """State changes since the last call (for ``planner/state``)."""
        out, self.changes = self.changes, []
        return out

    def _taught_pose(self) -> Pose:
        assert self.odom is not None
        return compose(inverse(self.transform), self.odom)

    def _set_taught_pose(self, taught: Pose) -> None:
        """Choose A so that the robot's current odometry pose is ``taught`` in the taught frame."""
        assert self.odom is not None
        self.transform = compose(self.odom, inverse(taught))

    def _relocate(self) -> None:
        self.segment, self.u, self.cross_track_m = self.path.locate(self._taught_pose(), self.segment)

    def _to_odom(self, sample: ReferenceSample) -> ReferenceSample:
        x, y, yaw = compose(self.transform, (sample.x_m, sample.y_m, sample.yaw_rad))
        return ReferenceSample(x_m=x, y_m=y, yaw_rad=yaw, vx_mps=sample.vx_mps, omega_radps=sample.omega_radps,
                               ax_mps2=sample.ax_mps2, alpha_radps2=sample.alpha_radps2,
                               route_index=sample.route_index, progress=sample.progress,
                               stop=sample.stop)  # replace() costs 5× more

    def _stop_sample(self) -> ReferenceSample:
        if self._held is None:
            if self.state == IDLE and self.odom is not None:
                x, y, yaw = self.odom
                self._held = ReferenceSample(x, y, yaw, 0.0, 0.0, 0.0, 0.0, -1, 0.0, True)
                held, self._held = self._held, None
                return held
            self._held = self._to_odom(hold_sample(self.path, self.reference.sigma))
        return self._held

    def _at_capture(self, stamp_ns: int) -> tuple[int, float, Pose]:
        """Segment, u and taught-frame pose of the robot when the frame stamped ``stamp_ns`` was taken."""
        if not self.config.corrections.image_pose_at_capture:
            return self.segment, self.u, self._taught_pose()
        at = self.odom_history.pose_at(stamp_ns)
        assert at is not None  # a frame is corrected only after odometry
        if at.found == "oldest":
            self.rejected["image_older_than_odometry_kept"] += 1
        taught = compose(inverse(self.transform), at.pose)
        segment, u, _ = self.path.locate(taught, at.tag)
        return segment, u, taught

    def _initial_covariance(self) -> offset_filter.OffsetCovariance:
        return offset_filter.OffsetCovariance.initial(self.config.offset_filter.initial_offset_m,
                                                      math.radians(self.config.offset_filter.initial_heading_deg))

    def _restart_filter(self) -> None:
        self.offset_covariance = self._initial_covariance()
        self._filtered_at = None

    def _predict_offset(self, stamp_ns: int, odom_pose: Pose) -> None:
        """Grow the offset filter's covariance by the odometry motion since the last frame."""
        if self._filtered_at is not None:
            stamp0, pose0 = self._filtered_at
            dt = max(0.0, (stamp_ns - stamp0) * 1e-9)
            forward, _, turned = relative(pose0, odom_pose)  # the motion in the last frame's body frame
            self.offset_covariance = offset_filter.predict(
                self.offset_covariance, forward, turned, offset_filter.moving_seconds(dt, forward, turned),
                self.offset_noise)
        self._filtered_at = (stamp_ns, odom_pose)

    def _match(self, image: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return match_window(self.bank, image, int(indices[0]), int(indices[-1]) + 1)  # always a range

    # ------------------------------------------------------------------ odometry
    def on_odometry(self, stamp_ns: int, pose: Pose) -> ReferenceSample | None:
        """Advance with one odometry message; the reference to publish (None if rejected)."""
        if not all(math.isfinite(v) for v in pose):
            self.rejected["odometry_not_finite"] += 1
            return None
        if self.odom_stamp_ns is not None:
            if stamp_ns <= self.odom_stamp_ns:
                self.rejected["odometry_out_of_order"] += 1
                return None
            assert self.odom is not None
            dt = (stamp_ns - self.odom_stamp_ns) * 1e-9
            jump = math.hypot(pose[0] - self.odom[0], pose[1] - self.odom[1])
            if jump > self.config.states.max_odometry_speed_mps * dt + 0.01:
                self.rejected["odometry_jump"] += 1
                return None
        self.odom, self.odom_stamp_ns = pose, stamp_ns
        self.odom_history.append(stamp_ns, pose, self.segment)
        if self.state != REPEATING:
            return self._stop_sample()
        self._relocate()
        if self.cross_track_m > self.config.states.max_path_deviation_m:
            return self._lose(f"off the route: {self.cross_track_m:.2f} m from the taught path")
        assert self.image_stamp_ns is not None and self.good_match_stamp_ns is not None
        if (stamp_ns - self.image_stamp_ns) * 1e-9 > self.config.states.camera_timeout_s:
            return self._lose(f"camera stopped: no image for {(stamp_ns - self.image_stamp_ns) * 1e-9:.1f} s")
        if (stamp_ns - self.good_match_stamp_ns) * 1e-9 > self.config.states.lost_after_s:
            return self._lose(f"images do not match the route (correlation < {self.config.states.lost_correlation} "
                              f"for {(stamp_ns - self.good_match_stamp_ns) * 1e-9:.1f} s)")
        if self._at_end():
            if self.config.states.loop:
                self._wrap_loop()
            else:
                self._enter(FINISHED, "end of the route reached")
                self._held = None
                self.reference = dataclasses.replace(self.reference, sigma=self.count - 1.0)
                return self._stop_sample()
        self.reference, sample = advance_reference(
            self.path, self.reference, stamp_ns, self.progress_lambda, self.config)
        # Standing at a turn on the spot, the robot is where the reference is: its heading (which
        # the SMC does not regulate at rest) must not hold it a turn behind, nor pin the reference.
        ahead = self.path.split(self.reference.sigma)[0]
        if ahead > self.segment and bool(np.all(self.path.turning[self.segment:ahead])):
            self.segment, self.u = ahead, 0.0
        return self._to_odom(sample)

    def _at_end(self) -> bool:
        if self.segment < self.count - 2:
            return False
        if self.u >= 1.0:
            return True
        end = self.path.poses[-1]
        taught = self._taught_pose()
        return (self.u > 0.5 and math.hypot(taught[0] - end[0], taught[1] - end[1])
                < self.config.states.finish_tolerance_m)

    def _wrap_loop(self) -> None:
        """Loop routes: continue from keyframe 0, assuming the route ends where it started."""
        g0, gl = tuple(self.path.poses[0]), tuple(self.path.poses[-1])
        taught = compose(compose(g0, inverse(gl)), self._taught_pose())  # type: ignore[arg-type]
        self._set_taught_pose(taught)
        self.segment = 0
        self._relocate()
        self.reference = dataclasses.replace(self.reference, sigma=self.progress_lambda)
        self.history.clear()

    def _lose(self, reason: str) -> ReferenceSample:
        self._held = None
        self._enter(LOST, reason)
        return self._stop_sample()

    # ------------------------------------------------------------------ images
    def on_image(self, stamp_ns: int, image: np.ndarray) -> CorrectionResult | None:
        """Use one preprocessed camera frame; the correction made (None if none was possible:
        ``ignored`` then says why)."""
        self.ignored = ""
        if self.image_stamp_ns is not None and stamp_ns <= self.image_stamp_ns:
            self.rejected["image_out_of_order"] += 1
            self.ignored = "out of order"
            return None
        if image.shape != (self.bank.height, self.bank.width) or not np.all(np.isfinite(image)):
            self.rejected["image_bad_shape"] += 1
            self.ignored = "bad shape"
            return None
        self.frame_interval_s = 0.0 if self.image_stamp_ns is None else (stamp_ns - self.image_stamp_ns) * 1e-9
        self.image_stamp_ns = stamp_ns
        if self.odom is None or self.state == FINISHED:
            self.ignored = "no odometry yet" if self.odom is None else "route finished"
            return None
        if self.state == IDLE:
            result = self._start(stamp_ns, image)
            if result is None:
                self.ignored = self.reason
            return result
        if self.state == LOST and not self.reason.startswith(("camera", "images")):
            self.ignored = f"lost: {self.reason}"
            return None
        return self._correct(stamp_ns, image)

    def _start(self, stamp_ns: int, image: np.ndarray) -> CorrectionResult | None:
        """Global localisation (docs/visual-planner.md §7.2) or start at keyframe 0."""
        indices = np.arange(self.count)
        offsets, rhos = self._match(image, indices)
        if self.config.states.global_localisation:
            b = int(np.argmax(rhos))
            if rhos[b] < self.config.states.min_init_correlation:
                self.reason = f"waiting: best correlation {rhos[b]:.3f} < {self.config.states.min_init_correlation}"
                return None
            if b == 0 or (b == 1 and self.count > 2 and rhos[0] > rhos[2]):
                start = 0
            elif b == self.count - 1:
                start = self.count - 3 if self.count > 2 else 0
            else:
                start = b if rhos[b + 1] >= rhos[b - 1] else b - 1
            reason = f"global localisation: keyframe {start} (best match {b}, correlation {rhos[b]:.3f})"
        else:
            start, reason = 0, "started at keyframe 0"
        start = max(0, min(start, self.count - 2))
        self._set_taught_pose(tuple(self.path.poses[start]))  # type: ignore[arg-type]
        self.segment, self.u = start, 0.0
        self._relocate()
        self.reference = ReferenceState(self.progress_lambda, 0.0, self.odom_stamp_ns)
        self.good_match_stamp_ns = stamp_ns
        self.history.clear()
        self.recent_headings.clear()
        self.recent_near.clear()
        self._restart_filter()
        self._held = None
        self._enter(REPEATING, reason)
        lo, hi = max(0, start - 3), min(self.count, start + 4)
        return CorrectionResult(stamp_ns, 0.0, 0.0, int(np.argmax(rhos)), tuple(range(lo, hi)),
                                tuple(int(v) for v in offsets[lo:hi]), tuple(float(v) for v in rhos[lo:hi]),
                                self.belief_keyframe, self.progress_lambda)

    def _sequence_scores(self, indices: np.ndarray, rhos: np.ndarray, lam: float) -> np.ndarray:
        """Each candidate keyframe's correlation averaged over the last frames, each frame's
        correlations shifted by the odometry progress (λ when taken) made since it was taken."""
        self.history.append((lam, indices.astype(np.float64), rhos))
        total = np.zeros(len(indices))
        count = np.zeros(len(indices))
        for lam_h, idx_h, rho_h in self.history:
            where = indices - (lam - lam_h)
            inside = (where >= idx_h[0]) & (where <= idx_h[-1])
            total[inside] += np.interp(where[inside], idx_h, rho_h)
            count[inside] += 1
        return np.where(count > 0, total / np.maximum(count, 1), 0.0)

    def _correct(self, stamp_ns: int, image: np.ndarray) -> CorrectionResult:
        cfg = self.config
        self._relocate()
        # Everything below is judged at the frame's own time: a frame that arrives late was taken
        # where odometry had the robot at its stamp (the correction, a change of A, applies now).
        segment, u, taught = self._at_capture(stamp_ns)
        self.capture_lag_s = max(0.0, (self.odom_stamp_ns - stamp_ns) * 1e-9) if self.odom_stamp_ns else 0.0
        lam = segment + min(max(u, 0.0), 1.0)
        if cfg.offset_filter.enabled:
            self._predict_offset(stamp_ns, compose(self.transform, taught))
        n = min(segment + 1, self.count - 1)
        lo = max(0, n - cfg.search.neighbours - 1)
        hi = min(self.count - 1, n + cfg.search.neighbours + 1)
        indices = np.arange(lo, hi + 1)
        offsets, rhos = self._match(image, indices)
        best = float(np.max(rhos))
        self.good_streak = self.good_streak + 1 if best >= cfg.states.lost_correlation else 0
        if best >= cfg.states.lost_correlation:
            self.good_match_stamp_ns = stamp_ns
            if self.state == LOST and self.good_streak >= cfg.states.recover_frames:
                self._held = None
                self.reference = ReferenceState(self.progress_lambda, 0.0, self.odom_stamp_ns)
                self._restart_filter()
                self._enter(REPEATING, f"images match again (correlation {best:.3f})")
        scores = self._sequence_scores(indices, rhos, lam)
        # The vote is taken over keyframes within ±K_s of the belief, so it has no bias ahead.
        centre = round(lam)
        eligible = np.where(np.abs(indices - centre) <= cfg.search.neighbours, scores, -np.inf)
        matched = int(indices[int(np.argmax(eligible))])
        rc = d_c = pull = lateral = 0.0
        turning = bool(self.path.turning[segment])
        if best < cfg.corrections.min_correlation:
            self.rejected["correction_weak_match"] += 1
        elif self.state == REPEATING and not turning:
            # Gains act per frame (docs/visual-planner.md §7.5); with gain_rate_hz they are per frame at that rate,
            # so a slower camera corrects as fast per second (docs/visual-planner.md §11 item 8).
            rate = 1.0 if cfg.inputs.gain_rate_hz <= 0 else min(3.0, self.frame_interval_s * cfg.inputs.gain_rate_hz)
            by_index = {int(j): float(r) for j, r in zip(indices, rhos, strict=True)}
            k_prev, k_next = n - 1 - lo, n - lo
            delta = self._image_heading(offsets[k_prev], offsets[k_next], rhos[k_prev], rhos[k_next], n, u,
                                        taught)  # Δθ (rad)
            if delta != 0.0 and cfg.offset_filter.enabled:
                # the believed offset's parallax
                delta += self.path.left_offset(segment, taught) / cfg.offset_filter.scene_depth_m
            if delta != 0.0:
                if not corrections.consistent_heading(delta, self.recent_headings, cfg.corrections.heading_gate_deg):
                    self.rejected["heading_outside_gate"] += 1
                elif cfg.offset_filter.enabled:
                    estimate = offset_filter.update(self.offset_covariance, delta, self.offset_noise,
                                                    cfg.corrections.heading_gain * rate)
                    self.offset_covariance = estimate.covariance
                    rc, lateral = -estimate.heading_rad, estimate.lateral_m
                    near = self._near_band(image, n, u, segment, taught, estimate, cfg.corrections.heading_gain * rate)
                    if near is not None:
                        rc, lateral = rc - near.heading_rad, lateral + near.lateral_m
                else:
                    rc = cfg.corrections.heading_gain * rate * delta
                self.recent_headings.append(delta)
            pos = corrections.along_path_position(n, self.count, cfg.search.neighbours, by_index,
                                                  u, cfg.image.correlation_threshold)
            spacing = float(self.path.chords[segment])
            d_c = corrections.along_path_correction(pos, spacing, cfg.corrections.path_gain * rate)
            # Relocalisation: the sequence vote pulls progress towards it when it leads the belief.
            belief = lam
            k_belief = int(np.clip(round(belief), lo, hi)) - lo
            lead = scores[matched - lo] - scores[k_belief]
            if (len(self.history) == self.history.maxlen and lead >= cfg.search.relocalisation_margin
                    and rhos[matched - lo] >= cfg.image.correlation_threshold):
                step = float(np.clip(matched - belief, -RELOCALISATION_SPAN, RELOCALISATION_SPAN))
                pull = cfg.search.relocalisation_gain * rate * step * spacing
            self._apply(rc, -d_c + pull, lateral)
        return CorrectionResult(stamp_ns, rc, -d_c + pull, matched, tuple(int(j) for j in indices),
                                tuple(int(v) for v in offsets), tuple(float(v) for v in rhos),
                                self.belief_keyframe, self.progress_lambda, lateral)

    def _image_heading(self, offset_prev: float, offset_next: float, rho_prev: float, rho_next: float,
                       n: int, u: float, taught: Pose) -> float:
        """Δθ (rad) of one frame from its offsets against keyframes n−1 and n (innovations if asked),
        blended by u; 0 for unrecognised images. Called on driving segments only."""
        cfg = self.config
        fov, width = cfg.image.fov_deg, self.bank.width
        d_prev, d_next = offset_to_rad(offset_prev, fov, width), offset_to_rad(offset_next, fov, width)
        if cfg.corrections.heading_innovation:
            d_prev, d_next = corrections.heading_innovations(d_prev, d_next, taught[2],
                                                             float(self.path.poses[n - 1, 2]),
                                                             float(self.path.poses[n, 2]))
        return corrections.heading_correction(d_prev, d_next, rho_prev, rho_next, u, 1.0,
                                              cfg.image.correlation_threshold, False)

    def _near_band(self, image: np.ndarray, n: int, u: float, segment: int, taught: Pose,
                   first: offset_filter.OffsetUpdate, max_gain: float) -> offset_filter.OffsetUpdate | None:
        """The second update, from the near band's own offsets against keyframes n−1 and n (None
        without a band or a usable band offset): ν' = ν + l₁/Z + h₁ once the first update's (l₁, h₁)
        is counted in the belief."""
        if self.near_bank is None:
            return None
        cfg = self.config
        offsets, rhos = match_window(self.near_bank, image[-cfg.near_band.rows:], n - 1, n + 1)
        if float(np.max(rhos)) < cfg.corrections.min_correlation:
            self.rejected["near_band_weak_match"] += 1
            return None
        delta = self._image_heading(offsets[0], offsets[1], rhos[0], rhos[1], n, u, taught)
        if delta == 0.0:
            return None
        depth = self.near_noise.scene_depth_m
        delta += (self.path.left_offset(segment, taught) + first.lateral_m) / depth + first.heading_rad
        consistent = corrections.consistent_heading(delta, self.recent_near, cfg.corrections.heading_gate_deg)
        self.recent_near.append(delta)
        if not consistent:  # a lone false peak (a real offset is seen by every frame: the median)
            self.rejected["near_band_outside_gate"] += 1
            return None
        second = offset_filter.update(self.offset_covariance, delta, self.near_noise, max_gain)
        self.offset_covariance = second.covariance
        return second

    def _apply(self, rc: float, forward_m: float, left_m: float = 0.0) -> None:
        """Rotate the path about the robot by rc (CCW), slide it back by ``forward_m`` and right by ``left_m``.

        In the taught frame the robot turns by −rc, moves ``forward_m`` along the segment's direction
        of travel (the goal ahead comes nearer, docs/visual-planner.md §7.5 (c)) and ``left_m`` to its left.
        """
        x, y, yaw = self._taught_pose()
        i = self.segment
        a, b = self.path.poses[i, :2], self.path.poses[i + 1, :2]
        t = (b - a) / max(float(self.path.chords[i]), 1e-9)
        self._set_taught_pose((x + forward_m * float(t[0]) - left_m * float(t[1]),
                               y + forward_m * float(t[1]) + left_m * float(t[0]), yaw - rc))
        self._relocate()
