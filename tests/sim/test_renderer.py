"""Renderer checks of docs/ssmr-model-and-sim.md §9.7: yaw scale and sign, parallax, identity,
determinism, and same-pose correlation after an appearance change."""

from __future__ import annotations

import itertools
import math

import cv2
import numpy as np
import pytest

from retrace.sim.appearance import Appearance, FrameAppearance
from retrace.sim.renderer import CameraParams, cast_rays, render
from retrace.sim.world import WorldError, load_world, parse_world

CAM = CameraParams()


@pytest.fixture(scope="module")
def world():
    return load_world()


def patch_normalise(image: np.ndarray, size: int = 9) -> np.ndarray:
    """Each pixel minus its size×size mean over that neighbourhood's std (teach-and-repeat style)."""
    img = image.astype(np.float64)
    mean = cv2.blur(img, (size, size), borderType=cv2.BORDER_REFLECT)
    sq = cv2.blur(img * img, (size, size), borderType=cv2.BORDER_REFLECT)
    return (img - mean) / np.sqrt(np.maximum(sq - mean * mean, 1e-6))


def ncc_at(a: np.ndarray, b: np.ndarray, shift: int) -> float:
    """NCC of b against a with b's content moved ``shift`` columns right (b[:, c+shift] ~ a[:, c])."""
    if shift >= 0:
        x, y = a[:, : a.shape[1] - shift], b[:, shift:]
    else:
        x, y = a[:, -shift:], b[:, : b.shape[1] + shift]
    x, y = x - x.mean(), y - y.mean()
    return float((x * y).sum() / math.sqrt((x * x).sum() * (y * y).sum()))


def best_shift(teach: np.ndarray, query: np.ndarray, max_shift: int = 34) -> tuple[float, float]:
    """(sub-pixel shift of the query's content, peak NCC) after patch normalisation."""
    a, b = patch_normalise(teach), patch_normalise(query)
    shifts = np.arange(-max_shift, max_shift + 1)
    scores = np.array([ncc_at(a, b, int(s)) for s in shifts])
    i = int(np.argmax(scores))
    frac = 0.0
    if 0 < i < len(scores) - 1:  # parabola through the peak
        left, c, right = scores[i - 1], scores[i], scores[i + 1]
        denom = left - 2 * c + right
        frac = 0.5 * (left - right) / denom if denom else 0.0
    return float(shifts[i] + frac), float(scores[i])


POSES = [(1.5, 2.0, 0.1), (6.0, 1.4, -0.05), (12.5, 4.0, 1.6), (8.0, 8.6, 3.1), (1.4, 6.0, -1.5), (10.0, 1.7, 0.3)]


def test_identity_same_pose_gives_ncc_one_at_zero(world) -> None:
    # V3
    shift, peak = best_shift(render(world, POSES[0]), render(world, POSES[0]))
    assert shift == pytest.approx(0.0, abs=1e-9) and peak == pytest.approx(1.0, abs=1e-9)


def test_deterministic_bit_identical_frames(world) -> None:
    # V6
    ap = Appearance.random(5, len(world.textures), world.bounds_m)
    a = render(world, POSES[1], CAM, ap.frame(3, 2.0))
    b = render(world, POSES[1], CAM, ap.frame(3, 2.0))
    c = render(world, POSES[1], CAM, ap.frame(4, 2.0))
    assert a.shape == (44, 115) and a.dtype == np.uint8
    assert np.array_equal(a, b) and not np.array_equal(a, c)  # fresh noise every frame


def test_one_degree_of_yaw_moves_the_image_about_1_53_px(world) -> None:
    # V1: CCW yaw → content moves right by 115/75 px per degree (left columns look left)
    one_deg = [best_shift(render(world, p), render(world, (p[0], p[1], p[2] + math.radians(1.0))))[0]
               for p in POSES]
    assert np.mean(one_deg) == pytest.approx(1.533, abs=0.25)
    scales = []
    for p in POSES:
        for deg in (2.0, 5.0, 10.0, 20.0):
            shift, _ = best_shift(render(world, p), render(world, (p[0], p[1], p[2] + math.radians(deg))))
            scales.append(shift / deg)
    assert min(scales) > 0  # sign: CCW yaw shifts the content right
    assert np.mean(scales) == pytest.approx(1.538, abs=0.06)
    assert 1.4 < np.median(scales) < 1.65


def _wall_world(distance_m: float):
    return parse_world({"texture_seed": 3, "wall": [
        {"points": [[distance_m, -30.0], [distance_m, 30.0]], "texture": "poster"}]})


def test_nearer_walls_shift_more_under_a_sideways_step() -> None:
    # V2: 0.1 m to the right facing a wall 1 m away ≈ 8.8 px, 7 m away ≈ 1.25 px (content moves left)
    cam = CameraParams(mount_forward_m=0.0)
    shifts = {}
    for d in (1.0, 7.0):
        w = _wall_world(d)
        top = slice(0, 22)  # rows above the horizon: the wall, not the floor
        shifts[d], _ = best_shift(render(w, (0.0, 0.0, 0.0), cam)[top], render(w, (0.0, -0.1, 0.0), cam)[top])
    assert shifts[1.0] < shifts[7.0] < 0
    assert -shifts[1.0] == pytest.approx(math.degrees(math.atan(0.1)) * 115 / 75, abs=2.5)
    assert -shifts[7.0] == pytest.approx(math.degrees(math.atan(0.1 / 7)) * 115 / 75, abs=0.8)


def test_same_pose_correlation_after_appearance_change_is_in_the_reference_range(world) -> None:
    # §9.5: gain/gamma/noise only: median ≈ 0.91 (0.66–0.96); full change + pose noise: median ≈ 0.42
    rng = np.random.default_rng(11)
    light, full = [], []
    for k in range(12):
        p = POSES[k % len(POSES)]
        p = (p[0] + 0.3 * (k // 6), p[1], p[2])
        teach = render(world, p)
        lit = Appearance.random(100 + k, len(world.textures), world.bounds_m, people=0, surface_std=0.0, jitter=False)
        light.append(best_shift(teach, render(world, p, CAM, lit.frame(0, 0.0)))[1])
        every = Appearance.random(200 + k, len(world.textures), world.bounds_m)
        q = (p[0] + 0.02 * rng.standard_normal() * math.sin(p[2]), p[1] - 0.02 * rng.standard_normal() * math.cos(p[2]),
             p[2] + math.radians(0.5) * rng.standard_normal())
        full.append(best_shift(teach, render(world, q, CAM, every.frame(k, 5.0 * k)))[1])
    assert 0.66 <= np.median(light) <= 0.99
    assert min(light) > 0.5
    assert 0.25 <= np.median(full) <= 0.9
    assert np.median(full) < np.median(light)


def test_pinhole_projection_and_colour_render(world) -> None:
    grey = render(world, POSES[0], CameraParams(projection="pinhole"))
    bgr = render(world, POSES[0], CameraParams(width=64, height=48, color=True))
    assert grey.shape == (44, 115) and bgr.shape == (48, 64, 3)
    assert not np.array_equal(grey, render(world, POSES[0]))
    assert np.std(bgr[..., 0].astype(float) - bgr[..., 2]) > 1.0  # surfaces are tinted


def test_passers_by_occlude(world) -> None:
    pose = (1.5, 1.5, 0.0)
    clean = render(world, pose)
    person = FrameAppearance(occluders=((3.0, 1.5, 0.25, 1.75),))
    occluded = render(world, pose, CAM, person)
    middle = slice(50, 65)
    assert np.abs(occluded[:, middle].astype(int) - clean[:, middle]).mean() > 5
    assert np.array_equal(occluded[:, :20], clean[:, :20])


def test_rays_hit_the_nearest_segment() -> None:
    a = np.array([[2.0, -1.0], [5.0, -1.0]])
    b = np.array([[2.0, 1.0], [5.0, 1.0]])
    t, j, u = cast_rays((0.0, 0.0), np.array([0.0, math.pi, math.atan2(0.5, 2.0)]), a, b)
    assert t[0] == pytest.approx(2.0) and j[0] == 0 and u[0] == pytest.approx(0.5)
    assert math.isinf(t[1])
    assert u[2] == pytest.approx(0.75)


def test_bad_world_files_give_clear_errors(tmp_path) -> None:
    bad = tmp_path / "w.toml"
    bad.write_text("wall = 3 [")
    with pytest.raises(WorldError, match="not valid TOML"):
        load_world(bad)
    with pytest.raises(WorldError, match="no walls"):
        parse_world({})
    with pytest.raises(WorldError, match="unknown texture"):
        parse_world({"wall": [{"points": [[0, 0], [1, 0]], "texture": "marble"}]})
    with pytest.raises(ValueError, match="unknown terrain"):
        parse_world({"wall": [{"points": [[0, 0], [1, 0]]}], "terrain": {"default": "ice"}})
    with pytest.raises(WorldError, match="cannot read"):
        load_world(tmp_path / "missing.toml")


def test_default_world_holds_a_40_m_route(world) -> None:
    route = world.route
    length = sum(math.dist(p, q) for p, q in itertools.pairwise(route))
    assert length >= 39.0
    # the route keeps clear of every wall: sample it and cast rays all round
    for p, q in itertools.pairwise(route):
        for f in np.linspace(0, 1, 12):
            x, y = p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])
            t, _, _ = cast_rays((x, y), np.linspace(-math.pi, math.pi, 72, endpoint=False), world.seg_a, world.seg_b)
            assert t.min() > 0.6, (x, y)
