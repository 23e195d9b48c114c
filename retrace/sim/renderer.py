"""Numpy raycaster: the camera image the robot would see from a world pose (docs/ssmr-model-and-sim.md §9).

Each of the ``oversample``·W columns casts one ray that is intersected with every wall
segment at once (rays × segments, §9.3); the nearest hit gives distance t and surface
coordinate u. Each row's elevation then decides wall (0 ≤ z ≤ height), floor (z < 0, sampled
from the world-anchored value noise) or ceiling (a vertical gradient). The supersampled image
is box-filtered (identical to OpenCV INTER_AREA at an integer factor) to W×H.

Conventions: column index increases to the right and bearing is CCW positive, so left columns
look left (§9.2). ``equal-angle`` columns (default) match the planner's linear pixel→angle
conversion, W/HFOV px per degree (115/75 = 1.533 px/°); ``pinhole`` is the realism option.
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from retrace.sim.appearance import FrameAppearance
from retrace.sim.world import TEXTURE_COLUMNS, TEXTURE_ROWS, World

_FLOOR_TINT = np.array([0.75, 0.8, 0.8], dtype=np.float32)
_SKY_TINT = np.array([0.95, 0.92, 0.88], dtype=np.float32)
_OCCLUDER_SIDES = 10


@dataclasses.dataclass(frozen=True)
class CameraParams:
    """Output size, field of view, supersampling and mount of the (simulated) camera."""

    width: int = 115
    height: int = 44
    hfov_deg: float = 75.0          # the Jackal value of QVPR/teach-repeat (§9.2)
    vfov_deg: float = 60.0
    oversample: int = 4
    mount_height_m: float = 0.3
    mount_forward_m: float = 0.1
    projection: str = "equal-angle"  # or "pinhole"
    color: bool = False              # True: H×W×3 BGR, else H×W grey

    def __post_init__(self) -> None:
        if self.projection not in ("equal-angle", "pinhole"):
            raise ValueError(f"projection {self.projection!r}: use 'equal-angle' or 'pinhole'")
        if self.width <= 0 or self.height <= 0 or self.oversample <= 0:
            raise ValueError("camera width, height and oversample must be positive")

    @property
    def px_per_deg(self) -> float:
        """Output pixels per degree of yaw (equal-angle)."""
        return self.width / self.hfov_deg


def _segments(world: World, appearance: FrameAppearance | None) -> tuple[np.ndarray, ...]:
    """World segments plus the passers-by as small polygons (occluder texture = the last one)."""
    a, b, u0, h, tex = world.seg_a, world.seg_b, world.seg_u0_m, world.seg_height_m, world.seg_texture
    if appearance is None or not appearance.occluders:
        return a, b, u0, h, tex
    k = np.arange(_OCCLUDER_SIDES + 1) * (2 * math.pi / _OCCLUDER_SIDES)
    extra_a, extra_b, extra_h = [], [], []
    for x, y, r, height in appearance.occluders:
        ring = np.stack([x + r * np.cos(k), y + r * np.sin(k)], axis=1)
        extra_a.append(ring[:-1])
        extra_b.append(ring[1:])
        extra_h.append(np.full(_OCCLUDER_SIDES, height))
    n = _OCCLUDER_SIDES * len(appearance.occluders)
    side = 2 * math.pi * appearance.occluders[0][2] / _OCCLUDER_SIDES
    return (np.concatenate([a, *extra_a]), np.concatenate([b, *extra_b]),
            np.concatenate([u0, np.arange(n) * side]), np.concatenate([h, *extra_h]),
            np.concatenate([tex, np.full(n, len(world.textures) - 1, dtype=np.intp)]))


def cast_rays(
    origin: tuple[float, float], bearings_rad: np.ndarray, seg_a: np.ndarray, seg_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest hit of each ray: (distance t, segment index, u along it); t = inf for no hit."""
    dx, dy = np.cos(bearings_rad)[:, None], np.sin(bearings_rad)[:, None]
    ex, ey = (seg_b[:, 0] - seg_a[:, 0])[None, :], (seg_b[:, 1] - seg_a[:, 1])[None, :]
    apx, apy = (seg_a[:, 0] - origin[0])[None, :], (seg_a[:, 1] - origin[1])[None, :]
    denom = dx * ey - dy * ex                       # d × e
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (apx * ey - apy * ex) / denom           # (a − p) × e / (d × e)
        u = (apx * dy - apy * dx) / denom           # (a − p) × d / (d × e)
    ok = (np.abs(denom) > 1e-12) & (t > 1e-6) & (u >= 0.0) & (u <= 1.0)
    t = np.where(ok, t, np.inf)
    j = np.argmin(t, axis=1)
    rows = np.arange(len(bearings_rad))
    return t[rows, j], j, u[rows, j]


def render(
    world: World, pose: tuple[float, float, float], camera: CameraParams = CameraParams(),
    appearance: FrameAppearance | None = None,
) -> np.ndarray:
    """The camera image from the robot pose (x, y, yaw): H×W uint8 grey, or H×W×3 BGR."""
    os_ = camera.oversample
    w_r, h_r = camera.width * os_, camera.height * os_
    hfov, vfov = math.radians(camera.hfov_deg), math.radians(camera.vfov_deg)
    x, y, yaw = pose
    cam = (x + camera.mount_forward_m * math.cos(yaw), y + camera.mount_forward_m * math.sin(yaw))
    centres = np.arange(w_r) + 0.5
    if camera.projection == "equal-angle":
        rel = (0.5 - centres / w_r) * hfov
    else:
        rel = np.arctan((w_r / 2 - centres) / ((w_r / 2) / math.tan(hfov / 2)))
    bearing = yaw + rel
    seg_a, seg_b, seg_u0, seg_h, seg_tex = _segments(world, appearance)
    t, j, u = cast_rays(cam, bearing, seg_a, seg_b)
    shift = appearance.row_shift * os_ if appearance is not None else 0
    rows = np.arange(h_r) + 0.5 - shift
    if camera.projection == "equal-angle":
        tan_e = np.tan((0.5 - rows / h_r) * vfov).astype(np.float32)
        t_axis = t
    else:
        tan_e = ((h_r / 2 - rows) / ((h_r / 2) / math.tan(vfov / 2))).astype(np.float32)
        t_axis = t * np.cos(rel)
    h_cam = camera.mount_height_m
    finite = np.isfinite(t_axis)
    t_axis32 = np.where(finite, t_axis, 1e6).astype(np.float32)
    z = h_cam + tan_e[:, None] * t_axis32[None, :]                       # (H, W) ray height at the hit
    wall = (z >= 0) & (z <= seg_h[j].astype(np.float32)[None, :]) & finite[None, :]
    below = z < 0
    # wall texels: column from the distance along the surface, row from the height; one
    # nearest-neighbour cv2.remap into the texture atlas (textures stacked vertically)
    tex = seg_tex[j]
    texel = world.texel_m
    ucol = ((seg_u0[j] + u * np.hypot(*(seg_b[j] - seg_a[j]).T)) / texel) % TEXTURE_COLUMNS
    atlas = world.textures.reshape(-1, TEXTURE_COLUMNS)
    map_x = np.ascontiguousarray(np.broadcast_to(np.floor(ucol).astype(np.float32)[None, :], z.shape))
    map_y = np.clip(np.floor(z / texel), 0, TEXTURE_ROWS - 1) + (tex * TEXTURE_ROWS).astype(np.float32)[None, :]
    image = cv2.remap(atlas, map_x, map_y.astype(np.float32), cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    if appearance is not None and appearance.surface_gain is not None:
        image *= appearance.surface_gain[tex][None, :]
    # floor: rows looking down hit the ground plane at a horizontal distance h / (−tan e)
    sky_value = (0.8 + 0.15 * (rows / h_r - 0.5)).astype(np.float32)       # brighter towards the top
    ground = np.broadcast_to(sky_value[:, None], z.shape).copy()
    down = np.nonzero(tan_e < 0)[0]
    if len(down):
        dist = h_cam / -tan_e[down][:, None]                                # (D, 1)
        if camera.projection == "pinhole":
            dist = dist / np.cos(rel)[None, :].astype(np.float32)
        fx = cam[0] + dist * np.cos(bearing)[None, :].astype(np.float32)
        fy = cam[1] + dist * np.sin(bearing)[None, :].astype(np.float32)
        ox, oy = world.floor_origin_m
        # bilinear lookup of the world-anchored value noise (cv2.remap: bilinear, edge replicated)
        noise = cv2.remap(world.floor, ((fx - ox) / world.floor_cell_m).astype(np.float32),
                          ((fy - oy) / world.floor_cell_m).astype(np.float32), cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE)
        floor_value = 0.5 + np.float32(2 * world.floor_contrast) * (noise - np.float32(0.5))
        ground[down] = np.where(below[down], floor_value, ground[down])
    image = np.where(wall, image, ground)
    floor = ~wall & below
    if camera.color:
        tint = np.where(wall[..., None], world.tints_bgr[tex][None, :, :],
                        np.where(floor[..., None], _FLOOR_TINT, _SKY_TINT))
        image = image[..., None] * tint
    # box filter os×os (INTER_AREA at an integer factor is exactly the block mean)
    small = cv2.resize(image, (camera.width, camera.height), interpolation=cv2.INTER_AREA) if os_ > 1 else image
    return _finish(small, appearance)


def _finish(small: np.ndarray, appearance: FrameAppearance | None) -> np.ndarray:
    """Gain, gamma and fresh sensor noise, then rounding to uint8."""
    if appearance is not None:
        small = appearance.gain * np.power(np.clip(small, 0.0, 1.0), appearance.gamma)
    out = small * 255.0
    if appearance is not None and appearance.noise_std_grey > 0:
        rng = np.random.default_rng(appearance.noise_seed)
        out = out + rng.normal(0.0, appearance.noise_std_grey, size=out.shape)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)
