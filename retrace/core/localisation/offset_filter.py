"""A two-state error filter over the robot's sideways offset and heading error, fed by the image.

retrace's own addition (not in the paper nor in Dall'Osto et al.'s code). One frame's image
offset against keyframe j is, for scenery at an effective depth Z (metres; 1/Z is the mean
inverse depth of what the camera sees),

    δ_j ≈ −(θ − θ_j) − y/Z                         (rad; y: offset left of the path, m)

so it cannot tell a heading error from a sideways offset. Motion can: an error e_θ in the
believed heading turns into a sideways error s·e_θ after s metres. The filter keeps the
covariance P of e = (e_y, e_θ) = truth − belief, grows it between frames by that coupling and
by how each drifts (skid: e_y per √s; odometry: e_θ per √m driven and per √rad turned), and
weighs each frame's innovation ν = δ − δ_predicted = −e_y/Z − e_θ + noise by it (a Kalman
update, H = [−1/Z, −1]). The estimate is applied to the belief at once, so the error state
restarts at zero each frame (an error-state filter). Pure functions on floats; no clock.
"""

from __future__ import annotations

import dataclasses
import math

#: A robot slower than this, turning slower than TURN_GATE_RADPS, skids proportionally less; one
#: standing still does not skid (the simulator's motion gate, docs/ssmr-model-and-sim.md §7.2).
SPEED_GATE_MPS = 0.1
TURN_GATE_RADPS = 0.5


@dataclasses.dataclass(frozen=True, slots=True)
class OffsetCovariance:
    """P of (e_y m, e_θ rad): variances and their covariance."""

    lateral_m2: float
    cross_mrad: float
    heading_rad2: float

    @classmethod
    def initial(cls, lateral_std_m: float, heading_std_rad: float) -> OffsetCovariance:
        """Independent errors of the given standard deviations (the start of a repeat)."""
        return cls(lateral_std_m ** 2, 0.0, heading_std_rad ** 2)

    @property
    def lateral_std_m(self) -> float:
        """Standard deviation of the sideways offset's error."""
        return math.sqrt(max(self.lateral_m2, 0.0))

    @property
    def heading_std_rad(self) -> float:
        """Standard deviation of the heading's error."""
        return math.sqrt(max(self.heading_rad2, 0.0))


@dataclasses.dataclass(frozen=True, slots=True)
class OffsetNoise:
    """How the errors grow and how well one frame sees them (standard deviations)."""

    scene_depth_m: float  # Z
    image_rad: float  # one frame's innovation noise (NCC quantisation, blending, appearance)
    lateral_m_per_rt_s: float  # skid: sideways drift per √(second moving)
    heading_rad_per_rt_m: float  # odometry heading drift per √(metre driven)
    heading_per_rt_rad: float  # odometry heading drift per √(radian turned), rad/√rad


@dataclasses.dataclass(frozen=True, slots=True)
class OffsetUpdate:
    """One frame's estimate of the errors (apply to the belief) and the covariance after it."""

    lateral_m: float  # move the belief left by this (m)
    heading_rad: float  # turn the belief CCW by this (rad)
    covariance: OffsetCovariance
    normalised_innovation: float  # ν / √S: beyond ~3 the frame disagrees with the filter


def moving_seconds(dt_s: float, distance_m: float, turned_rad: float) -> float:
    """The part of ``dt_s`` the robot spent moving enough to skid: dt·min(1, |v|/0.1 + |ω|/0.5)."""
    if dt_s <= 0.0:
        return 0.0
    gate = abs(distance_m) / dt_s / SPEED_GATE_MPS + abs(turned_rad) / dt_s / TURN_GATE_RADPS
    return dt_s * min(1.0, gate)


def predict(p: OffsetCovariance, distance_m: float, turned_rad: float, moving_s: float,
            noise: OffsetNoise) -> OffsetCovariance:
    """P after driving ``distance_m`` (signed: < 0 reversing), turning |``turned_rad``| and
    ``moving_s`` seconds of motion: F = [[1, s], [0, 1]] couples the heading error into the
    offset; Q adds each drift (the heading drift's own share of the offset is left out: it is
    second order in s)."""
    s = distance_m
    yy = p.lateral_m2 + 2.0 * s * p.cross_mrad + s * s * p.heading_rad2
    yt = p.cross_mrad + s * p.heading_rad2
    tt = p.heading_rad2
    yy += noise.lateral_m_per_rt_s ** 2 * max(moving_s, 0.0)
    tt += noise.heading_rad_per_rt_m ** 2 * abs(s) + noise.heading_per_rt_rad ** 2 * abs(turned_rad)
    return OffsetCovariance(yy, yt, tt)


def update(p: OffsetCovariance, innovation_rad: float, noise: OffsetNoise,
           max_heading_gain: float = math.inf) -> OffsetUpdate:
    """Kalman update with one frame's innovation ν (rad) = −e_y/Z − e_θ + noise.

    The gains are capped at ``max_heading_gain`` of ν for the heading and ``max_heading_gain``·Z
    for the offset: after a turn or at the start P is large and the Kalman gain near 1, which
    would take a false NCC peak whole. P is updated in Joseph form, exact for any gain, so it
    stays honest (and symmetric, positive) when a gain is capped."""
    h_y, h_t = -1.0 / noise.scene_depth_m, -1.0
    ph_y = p.lateral_m2 * h_y + p.cross_mrad * h_t  # P·Hᵀ
    ph_t = p.cross_mrad * h_y + p.heading_rad2 * h_t
    r = noise.image_rad ** 2
    s = h_y * ph_y + h_t * ph_t + r
    k_y, k_t = ph_y / s, ph_t / s
    cap_y = max_heading_gain * noise.scene_depth_m
    k_y, k_t = min(max(k_y, -cap_y), cap_y), min(max(k_t, -max_heading_gain), max_heading_gain)
    # (I − K H) P (I − K H)ᵀ + K R Kᵀ
    a, b = 1.0 - k_y * h_y, -k_y * h_t
    c, d = -k_t * h_y, 1.0 - k_t * h_t
    yy0, yt0, tt0 = p.lateral_m2, p.cross_mrad, p.heading_rad2
    yy = a * a * yy0 + 2 * a * b * yt0 + b * b * tt0 + k_y * k_y * r
    yt = a * c * yy0 + (a * d + b * c) * yt0 + b * d * tt0 + k_y * k_t * r
    tt = c * c * yy0 + 2 * c * d * yt0 + d * d * tt0 + k_t * k_t * r
    return OffsetUpdate(k_y * innovation_rad, k_t * innovation_rad, OffsetCovariance(yy, yt, tt),
                        innovation_rad / math.sqrt(s))
