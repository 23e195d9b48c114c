"""Image core against hand-computed values, brute force and the reference's fingerprints (§10)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from retrace.core.vision import (
    area_resize,
    crop_rows,
    match,
    match_many,
    offset_to_rad,
    patch_normalise,
    prepare_query,
    prepare_reference,
    preprocess,
    to_grey,
)
from retrace.core.vision.ncc import best_offsets, correlation_curves, match_window
from tests.planner.reference_impl import match_reference, ncc_sweep_reference, patch_normalise_loop

RNG = np.random.default_rng(1234)


def random_norm(seed: int, shape: tuple[int, int] = (44, 115)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return patch_normalise(rng.integers(0, 256, shape).astype(np.uint8))


# ----------------------------------------------------------------------- preprocessing
def test_patch_normalise_hand_computed_3x3() -> None:
    # 3×3 image, 3×3 patch: centre window is the whole image, corner windows are 2×2.
    img = np.array([[0, 0, 0], [0, 9, 0], [0, 0, 0]], dtype=np.uint8)
    out = patch_normalise(img, 3)
    # centre: μ = 1, σ = sqrt(mean(x²) − μ²) = sqrt(81/9 − 1) = sqrt(8) → (9 − 1)/√8 = 2.83 → clip 1
    assert out[1, 1] == 1.0
    # corner (0,0): window {0,0,0,9}: μ = 2.25, σ = sqrt(81/4 − 2.25²) = 3.8971 → (0 − 2.25)/3.8971
    assert out[0, 0] == pytest.approx(-2.25 / math.sqrt(81 / 4 - 2.25**2), abs=1e-15)
    # edge (0,1): window 2×3 {0,0,0,0,9,0}: μ = 1.5, σ = sqrt(13.5 − 2.25) → −1.5/3.3541
    assert out[0, 1] == pytest.approx(-1.5 / math.sqrt(81 / 6 - 1.5**2), abs=1e-15)


def test_constant_image_normalises_to_zero() -> None:
    out = patch_normalise(np.full((44, 115), 137, np.uint8))
    assert np.all(out == 0.0) and not np.any(np.isnan(out))
    assert np.all(patch_normalise(np.full((44, 115), 0.3)) == 0.0)


def test_saturation_fraction_on_uniform_noise() -> None:
    outs = np.stack([random_norm(seed) for seed in range(40)])
    assert outs.min() >= -1.0 and outs.max() <= 1.0
    assert 0.416 <= float(np.mean(np.abs(outs) == 1.0)) <= 0.422


def test_patch_normalise_equals_brute_force() -> None:
    img = RNG.integers(0, 256, (44, 115)).astype(np.uint8)
    assert np.max(np.abs(patch_normalise(img) - patch_normalise_loop(img))) <= 1e-15
    smooth = cv2.GaussianBlur(img, (7, 7), 2.0)  # low-contrast windows as well
    assert np.max(np.abs(patch_normalise(smooth) - patch_normalise_loop(smooth))) <= 1e-15


def test_quantised_round_trip_error_bound() -> None:
    x = random_norm(3)
    q = (255 * (1 + x) / 2).astype(np.uint8)
    assert np.max(np.abs(-1 + 2 * q.astype(np.float64) / 255 - x)) <= 2 / 255 + 1e-12


def exact_area_average(img: np.ndarray, width: int, height: int) -> np.ndarray:
    def weights(n_in: int, n_out: int) -> np.ndarray:
        scale = n_in / n_out
        w = np.zeros((n_out, n_in))
        for o in range(n_out):
            a, b = o * scale, (o + 1) * scale
            for i in range(int(a), min(n_in, int(np.ceil(b)))):
                w[o, i] = max(0.0, min(b, i + 1) - max(a, i)) / scale
        return w

    return weights(img.shape[0], height) @ img @ weights(img.shape[1], width).T


def test_area_resize_is_exact_area_averaging() -> None:
    img = RNG.random((120, 160)).astype(np.float32)
    ours = area_resize(img, 115, 44)
    assert ours.shape == (44, 115)
    assert np.max(np.abs(ours - exact_area_average(img.astype(np.float64), 115, 44))) < 4e-5


def test_grey_uses_bgr_weights_and_crop_keeps_band() -> None:
    bgr = np.zeros((4, 4, 3), np.uint8)
    bgr[..., 2] = 200  # red
    assert int(to_grey(bgr)[0, 0]) == round(0.299 * 200)
    band = crop_rows(np.arange(100).reshape(100, 1), 0.4, 0.1)
    assert band[0, 0] == 40 and band[-1, 0] == 89
    with pytest.raises(ValueError):
        crop_rows(np.zeros((10, 10)), 0.6, 0.5)
    with pytest.raises(ValueError):
        to_grey(np.zeros((4, 4, 2)))


def test_preprocess_any_camera_size_to_planner_size() -> None:
    for shape in [(120, 160, 3), (480, 640, 3), (44, 115), (240, 320)]:
        out = preprocess(RNG.integers(0, 256, shape).astype(np.uint8))
        assert out.shape == (44, 115) and out.dtype == np.float64


# ----------------------------------------------------------------------- NCC sweep
def test_curve_length_and_self_match() -> None:
    t = random_norm(11)
    r = match(t, t, search_range_px=57)
    assert len(r.curve) == 115 and r.offset_px == 0 and abs(1.0 - r.correlation) < 1e-12
    assert len(match(t[:, :114], t[:, :114], 57).curve) == 115
    assert len(match(t, t).curve) == 151  # Table 1: D = ±75


@pytest.mark.parametrize("shift, expected", [(-5, 5), (10, -10)])
def test_known_shifts_follow_reference_sign(shift: int, expected: int) -> None:
    t = random_norm(12)
    assert match(t, np.roll(t, shift, axis=1)).offset_px == expected


def test_exact_ncc_equals_straightforward_implementation() -> None:
    for seed in range(3):
        ref, query = random_norm(100 + seed), random_norm(200 + seed)
        query = 0.6 * np.roll(ref, 7, axis=1) + 0.4 * query  # a real peak plus noise
        fast = match(ref, query, 30)
        assert np.max(np.abs(fast.curve - ncc_sweep_reference(ref, query, 30))) < 1e-12
        assert (fast.offset_px, pytest.approx(fast.correlation, abs=1e-12)) == match_reference(ref, query, 30)


def test_ties_resolve_to_lowest_offset() -> None:
    ref = np.zeros((44, 115))
    ref[:, 50] = 1.0
    ref[:, 60] = 1.0
    query = np.zeros((44, 115))
    query[:, 55] = 1.0  # matches the column at 50 (offset −5) and at 60 (offset +5) equally
    r = match(ref, query, 20)
    assert r.curve[20 - 5] == pytest.approx(r.curve[20 + 5], abs=1e-12)
    assert r.offset_px == -5


def test_constant_query_is_a_defined_no_match() -> None:
    r = match(random_norm(5), np.zeros((44, 115)))
    assert r.degenerate and r.offset_px == 0 and r.correlation == 0.0
    assert not np.any(np.isnan(r.curve))


def test_bank_matching_equals_single_matching() -> None:
    refs = np.stack([random_norm(300 + i) for i in range(9)])
    query = np.roll(refs[4], -3, axis=1)
    bank = prepare_reference(refs, 75)
    many = match_many(bank, prepare_query(query, bank))
    assert [m.offset_px for m in many][4] == 3
    for i, m in enumerate(many):
        single = match(refs[i], query)
        assert m.offset_px == single.offset_px and m.correlation == pytest.approx(single.correlation, abs=1e-12)
    sub = bank.subset([4, 2])
    assert match_many(sub, prepare_query(query, sub))[0].offset_px == 3
    with pytest.raises(ValueError):
        prepare_query(np.zeros((40, 115)), bank)


def test_pixel_to_angle_conversion() -> None:
    assert offset_to_rad(1, 75.0, 115) == pytest.approx(0.0113826, abs=1e-7)
    assert offset_to_rad(1, 175.2, 115) == pytest.approx(0.0265897, abs=1e-7)


@settings(max_examples=60, deadline=None)
@given(k=st.integers(min_value=-45, max_value=45), seed=st.integers(0, 10_000))
def test_circular_shift_by_k_is_found_as_offset_k(k: int, seed: int) -> None:
    # roll(T, −k) moves content left by k → offset +k (docs/visual-planner.md §5.1). Near |k| = W/2 the wrapped
    # copy overlaps as many columns as the true one, so the range stops where the true one clearly wins.
    t = random_norm(seed)
    assert match(t, np.roll(t, -k, axis=1)).offset_px == k


@settings(max_examples=30, deadline=None)
@given(k=st.integers(min_value=-75, max_value=75), seed=st.integers(0, 10_000))
def test_non_circular_shift_over_full_search_range(k: int, seed: int) -> None:
    # Content moved left by k with fresh content entering: found as +k over all of ±D = ±75.
    rng = np.random.default_rng(seed)
    wide = rng.integers(0, 256, (44, 115 + 160)).astype(np.uint8)
    ref = patch_normalise(wide[:, 80:195])
    query = patch_normalise(wide[:, 80 + k:195 + k])
    assert match(ref, query).offset_px == k


# ----------------------------------------------------------------------- exactness of the fast path
def pearson_curve(ref: np.ndarray, query: np.ndarray, d: int) -> np.ndarray:
    """The straightforward NCC: zero-pad, then Pearson of each window with numpy; 0 where flat."""
    windows = np.lib.stride_tricks.sliding_window_view(np.pad(ref, ((0, 0), (d, d))), query.shape)[0]
    w0 = windows - windows.mean(axis=(1, 2), keepdims=True)  # (2D+1, H, W)
    q0 = query - query.mean()
    numerators = np.einsum("khw,hw->k", w0, q0)
    denominators = np.sqrt(np.einsum("khw,khw->k", w0, w0) * np.sum(q0 * q0))
    return np.divide(numerators, denominators, out=np.zeros(2 * d + 1), where=denominators > 0.0)


def assert_exact(refs: np.ndarray, query: np.ndarray, d: int = 75) -> None:
    """Curves, best offsets and correlations of the fast path equal straightforward Pearson."""
    bank = prepare_reference(refs, d)
    prepared = prepare_query(query, bank)
    curves = correlation_curves(bank, prepared)
    offsets, correlations = best_offsets(bank, prepared)
    for i, ref in enumerate(refs):
        expected = pearson_curve(ref, query, d)
        assert np.max(np.abs(curves[i] - expected)) < 1e-9
        if np.all(expected == 0.0):  # a flat image, or a flat query: no match, offset 0
            assert offsets[i] == 0 and correlations[i] == 0.0
        else:
            assert offsets[i] == int(np.argmax(expected)) - d
            assert abs(correlations[i] - expected.max()) < 1e-9


def test_fast_ncc_equals_pearson_on_random_images() -> None:
    refs = np.stack([random_norm(400 + i) for i in range(9)])
    for j in range(3):
        query = 0.7 * np.roll(refs[2 * j], 4 - 9 * j, axis=1) + 0.3 * random_norm(500 + j)
        assert_exact(refs, query)
    for d in (0, 20, 57):  # other DFT lengths, odd ones included (135 for ±20)
        assert_exact(refs[:3], query, d)
    # the per-frame path on a window of a longer route is the same as matching that window
    bank = prepare_reference(np.concatenate([refs, refs[::-1]]), 75)
    offsets, correlations = match_window(bank, query, 4, 13)
    window = bank.window(4, 13)
    expected_offsets, expected_correlations = best_offsets(window, prepare_query(query, window))
    assert np.array_equal(offsets, expected_offsets) and np.array_equal(correlations, expected_correlations)


def test_fast_ncc_equals_pearson_on_real_images() -> None:
    from tests.planner.corridor import CORRIDOR_CONFIG, load

    refs, queries = load(CORRIDOR_CONFIG)
    for i in (3, 27, 51):
        assert_exact(refs[i - 3:i + 6], queries[i])  # the planner's 9-keyframe window
    uncropped = [preprocess(cv2.imread(str(p))) for p in
                 sorted(Path(__file__).resolve().parents[1].joinpath("data", "corridor", "ref").glob("*.jpg"))[:9]]
    assert_exact(np.stack(uncropped), uncropped[4])


def test_fast_ncc_equals_pearson_with_flat_windows() -> None:
    edge = np.zeros((44, 115))
    edge[:, :20] = random_norm(600)[:, :20]  # windows past offset 19 see only padding: zero variance
    flat = np.full((44, 115), 0.5)  # exactly flat at offset 0, varying where the padding enters
    saturated = np.where(random_norm(601) > 0, 1.0, -1.0)
    saturated[10:30, 30:90] = 1.0  # a flat block inside a textured image
    refs = np.stack([edge, flat, np.zeros((44, 115)), saturated, random_norm(602)])
    assert_exact(refs, random_norm(603))
    assert_exact(refs, np.roll(saturated, 6, axis=1))
    assert_exact(refs, np.zeros((44, 115)))  # a flat query matches nothing
    assert_exact(refs, np.full((44, 115), -1.0))
