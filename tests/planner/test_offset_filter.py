"""The offset filter: its algebra, and that driving makes a sideways offset and a heading error
separable although one image cannot tell them apart."""

from __future__ import annotations

import math

import numpy as np
import pytest

from retrace.core.localisation import offset_filter as of

NOISE = of.OffsetNoise(scene_depth_m=4.0, image_rad=math.radians(0.5), lateral_m_per_rt_s=0.015,
                       heading_rad_per_rt_m=math.radians(0.3), heading_per_rt_rad=0.1)
QUIET = of.OffsetNoise(4.0, math.radians(0.5), 0.0, 0.0, 0.0)


def test_driving_couples_the_heading_error_into_the_offset() -> None:
    p = of.OffsetCovariance(0.0, 0.0, 0.01)
    q = of.predict(p, 2.0, 0.0, 0.0, QUIET)
    assert q.lateral_m2 == pytest.approx(4.0 * 0.01)  # s²·σ_θ²
    assert q.cross_mrad == pytest.approx(2.0 * 0.01)
    assert q.heading_rad2 == pytest.approx(0.01)
    grown = of.predict(p, 1.0, math.pi / 2, 3.0, NOISE)
    assert grown.lateral_m2 == pytest.approx(0.01 + 0.015 ** 2 * 3.0)
    assert grown.heading_rad2 == pytest.approx(0.01 + math.radians(0.3) ** 2 + 0.1 ** 2 * math.pi / 2)


def test_with_no_offset_uncertainty_it_is_the_scalar_heading_filter() -> None:
    p = of.OffsetCovariance(0.0, 0.0, math.radians(2.0) ** 2)
    r = QUIET.image_rad ** 2
    est = of.update(p, math.radians(1.0), QUIET)
    gain = p.heading_rad2 / (p.heading_rad2 + r)
    # ν = −e_θ: a positive innovation means the belief is CCW of the truth, so turn it CW
    assert est.heading_rad == pytest.approx(-gain * math.radians(1.0))
    assert est.lateral_m == 0.0
    assert est.covariance.heading_rad2 == pytest.approx((1 - gain) * p.heading_rad2)
    assert est.normalised_innovation == pytest.approx(math.radians(1.0) / math.sqrt(p.heading_rad2 + r))


def test_covariance_stays_symmetric_positive_under_sharp_updates() -> None:
    sharp = of.OffsetNoise(4.0, 1e-6, 0.02, 0.01, 0.1)
    p = of.OffsetCovariance.initial(0.1, 0.2)
    for k in range(500):
        p = of.predict(p, 0.035, 0.3 if k % 50 == 0 else 0.0, 0.1, sharp)
        p = of.update(p, 0.0, sharp).covariance
        assert p.lateral_m2 >= 0.0 and p.heading_rad2 >= 0.0
        assert p.cross_mrad ** 2 <= p.lateral_m2 * p.heading_rad2 * (1 + 1e-6) + 1e-18


def run_truth(e_y: float, e_theta: float, frames: int, seed: int, noise: of.OffsetNoise = NOISE,
              step_m: float = 0.035, heading_only: bool = False) -> tuple[np.ndarray, list[of.OffsetCovariance]]:
    """Drive straight at 0.35 m/s, 10 frames a second, the belief corrected each frame and the
    truth drifting as ``noise`` says; the true errors (truth − belief) after each frame.
    ``heading_only``: take every innovation for a heading error (what K_θ alone does)."""
    rng = np.random.default_rng(seed)
    p = of.OffsetCovariance.initial(0.05, math.radians(3.0))
    errors, covariances = [], []
    for _ in range(frames):
        e_y += step_m * e_theta + noise.lateral_m_per_rt_s * math.sqrt(0.1) * rng.standard_normal()
        e_theta += noise.heading_rad_per_rt_m * math.sqrt(step_m) * rng.standard_normal()
        p = of.predict(p, step_m, 0.0, 0.1, noise)
        if heading_only:
            p = of.OffsetCovariance(0.0, 0.0, p.heading_rad2)
        innovation = -e_y / noise.scene_depth_m - e_theta + noise.image_rad * rng.standard_normal()
        est = of.update(p, innovation, noise)
        p = est.covariance
        e_y -= est.lateral_m  # the belief moves by the estimate: the error left shrinks by it
        e_theta -= est.heading_rad
        errors.append((e_y, e_theta))
        covariances.append(p)
    return np.array(errors), covariances


def test_a_sideways_start_is_seen_as_an_offset_not_as_a_heading_error() -> None:
    """A 5 cm offset looks like 0.7° of heading error in one image. Taken for heading error, it
    is closed only by driving at an angle to the path; the filter moves the belief sideways."""
    steady = of.OffsetNoise(4.0, math.radians(0.5), 0.002, math.radians(0.05), 0.0)
    for seed in range(5):
        errors, _ = run_truth(0.05, 0.0, 300, seed, steady)  # 10.5 m
        assert np.all(np.abs(errors[200:, 0]) < 0.015), seed
        assert np.all(np.degrees(np.abs(errors[200:, 1])) < 0.3), seed
        alone, _ = run_truth(0.05, 0.0, 300, seed, steady, heading_only=True)
        assert np.mean(np.abs(errors[:, 0])) < 0.9 * np.mean(np.abs(alone[:, 0])), seed
        assert np.mean(np.abs(errors[100:, 1])) < 0.7 * np.mean(np.abs(alone[100:, 1])), seed


def test_its_covariance_is_honest() -> None:
    """Over many runs the true errors' spread matches P (normalised errors of about unit variance)."""
    nees = []
    for seed in range(40):
        errors, covariances = run_truth(0.05 * np.random.default_rng(seed).standard_normal(), 0.0, 200, seed)
        for e, p in zip(errors[50::10], covariances[50::10], strict=True):
            cov = np.array([[p.lateral_m2, p.cross_mrad], [p.cross_mrad, p.heading_rad2]])
            nees.append(float(e @ np.linalg.solve(cov, e)))
    assert 1.6 < np.mean(nees) < 2.4  # χ² with 2 degrees of freedom has mean 2


def test_a_capped_gain_takes_a_fraction_of_the_innovation_and_keeps_p_honest() -> None:
    wide = of.OffsetCovariance.initial(0.5, math.radians(20.0))  # after a long turn: gain near 1
    free = of.update(wide, math.radians(4.0), NOISE)
    capped = of.update(wide, math.radians(4.0), NOISE, max_heading_gain=0.1)
    assert abs(free.heading_rad) > 0.5 * math.radians(4.0)
    assert abs(capped.heading_rad) == pytest.approx(0.1 * math.radians(4.0))
    assert abs(capped.lateral_m) <= 0.1 * NOISE.scene_depth_m * math.radians(4.0) + 1e-12
    # a gain below the optimum removes less uncertainty: P after it is larger, never smaller
    assert capped.covariance.heading_rad2 > free.covariance.heading_rad2
    assert capped.covariance.lateral_m2 > free.covariance.lateral_m2


def test_a_robot_standing_still_does_not_skid() -> None:
    assert of.moving_seconds(0.1, 0.0, 0.0) == 0.0
    assert of.moving_seconds(0.1, 0.005, 0.0) == pytest.approx(0.05)  # 0.05 m/s: half the gate
    assert of.moving_seconds(0.1, 0.035, 0.0) == pytest.approx(0.1)
    assert of.moving_seconds(0.0, 0.035, 0.0) == 0.0
    still = of.predict(of.OffsetCovariance.initial(0.01, 0.01), 0.0, 0.0, 0.0, NOISE)
    assert still == of.OffsetCovariance.initial(0.01, 0.01)
