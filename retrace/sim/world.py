"""The simulated world as data: textured wall segments, boxes, pillars, floor and terrain map.

A world file is TOML a user can edit (see ``retrace/sim/worlds/default.toml``): polyline
``[[wall]]``s, ``[[box]]``es and ``[[pillar]]``s, each with a procedural texture kind, plus the
floor's value-noise cell and contrast and the terrain patches. Loading turns it into flat numpy
arrays of segments (docs/ssmr-model-and-sim.md §9.1) that the renderer intersects in one go, and an
atlas of textures generated deterministically from ``texture_seed`` (no image files needed).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from retrace.sim.terrain import TerrainMap, TerrainPatch

TEXTURE_KINDS = ("brick", "noise", "stripes", "panel", "poster", "wood")
#: Texture size in texels (2 cm each by default: 20.48 m × 2.56 m before it repeats).
TEXTURE_COLUMNS, TEXTURE_ROWS = 1024, 128


class WorldError(ValueError):
    """A world file that cannot be used, with the reason."""


@dataclasses.dataclass(frozen=True)
class World:
    """Segments a→b with per-segment texture, u offset (m along the surface) and height."""

    name: str
    seg_a: np.ndarray          # (S, 2) start points, m
    seg_b: np.ndarray          # (S, 2) end points, m
    seg_u0_m: np.ndarray       # (S,) texture coordinate at a, m along the surface
    seg_height_m: np.ndarray   # (S,)
    seg_texture: np.ndarray    # (S,) index into ``textures``
    textures: np.ndarray       # (T, TEXTURE_ROWS, TEXTURE_COLUMNS) float32 in [0, 1]
    tints_bgr: np.ndarray      # (T, 3) colour of each texture (for bgr8 rendering)
    texel_m: float
    floor: np.ndarray          # (ny, nx) float32 value-noise lattice in [0, 1]
    floor_origin_m: tuple[float, float]
    floor_cell_m: float
    floor_contrast: float
    bounds_m: tuple[float, float, float, float]  # x_min, y_min, x_max, y_max
    terrain: TerrainMap
    route: tuple[tuple[float, float], ...] = ()

    @property
    def segment_count(self) -> int:
        """Number of wall segments."""
        return len(self.seg_a)


def _texture(kind: str, rng: np.random.Generator) -> np.ndarray:
    """A procedural grey texture of ``kind`` (rows bottom-up, values in [0, 1])."""
    rows, cols = TEXTURE_ROWS, TEXTURE_COLUMNS
    v = np.arange(rows)[:, None].astype(np.float64)
    u = np.arange(cols)[None, :].astype(np.float64)
    fine = _value_noise(rng, rows, cols, 4) * 0.5 + _value_noise(rng, rows, cols, 16) * 0.5
    if kind == "brick":
        course = 8 + int(rng.integers(0, 4))
        length = 2 * course + int(rng.integers(2, 10))
        row_i = (v // course).astype(int)
        shift = (row_i % 2) * (length // 2)
        mortar = ((v % course) < 1.5) | (((u + shift) % length) < 1.5)
        brick_tone = rng.uniform(0.35, 0.75, size=(rows // course + 2, cols // length + 3))
        tone = brick_tone[row_i, ((u + shift) // length).astype(int)]
        tex = np.where(mortar, 0.85, tone + 0.15 * (fine - 0.5))
    elif kind == "stripes":
        period = rng.uniform(10, 60)
        tex = 0.5 + 0.3 * np.sign(np.sin(2 * math.pi * u / period + 3 * fine)) * rng.uniform(0.5, 1.0)
        tex = tex + 0.1 * (fine - 0.5) + 0 * v
    elif kind == "panel":
        width = int(rng.integers(40, 90))
        edge = (u % width) < 2
        tone = rng.uniform(0.3, 0.8, size=cols // width + 2)[(u // width).astype(int)]
        tex = np.where(edge, 0.15, tone + 0.1 * (fine - 0.5) + 0 * v)
    elif kind == "poster":
        tex = 0.55 + 0.1 * (fine - 0.5)
        for _ in range(int(cols / 25)):  # rectangles and discs at varied heights
            cu, cv = rng.uniform(0, cols), rng.uniform(20, rows - 10)
            hw, hh = rng.uniform(4, 30), rng.uniform(4, 25)
            val = rng.uniform(0.05, 0.95)
            r0, r1 = int(max(0, cv - hh)), int(min(rows, cv + hh + 1))
            c0, c1 = int(max(0, cu - hw)), int(min(cols, cu + hw + 1))
            vv, uu = v[r0:r1], u[:, c0:c1]
            if rng.random() < 0.5:
                mask = (np.abs(uu - cu) < hw) & (np.abs(vv - cv) < hh)
            else:
                mask = ((uu - cu) / hw) ** 2 + ((vv - cv) / hh) ** 2 < 1
            tex[r0:r1, c0:c1] = np.where(mask, val + 0.05 * fine[r0:r1, c0:c1], tex[r0:r1, c0:c1])
    elif kind == "wood":
        grain = np.sin(2 * math.pi * (v / rng.uniform(6, 14) + 2.5 * _value_noise(rng, rows, cols, 32)))
        tex = 0.5 + 0.2 * grain + 0.15 * (fine - 0.5)
    elif kind == "noise":
        tex = 0.2 + 0.6 * (_value_noise(rng, rows, cols, 8) * 0.6 + _value_noise(rng, rows, cols, 2) * 0.4)
    else:
        raise WorldError(f"unknown texture {kind!r}; known: {', '.join(TEXTURE_KINDS)}")
    gain, offset = rng.uniform(0.7, 1.2), rng.uniform(-0.1, 0.1)
    return np.clip(0.5 + gain * (tex - 0.5) + offset, 0.0, 1.0).astype(np.float32)


def _value_noise(rng: np.random.Generator, rows: int, cols: int, cell: int) -> np.ndarray:
    """Bilinear value noise with lattice spacing ``cell`` texels (OpenCV's linear upsampling)."""
    lattice = rng.random((rows // cell + 1, cols // cell + 1)).astype(np.float32)
    big = cv2.resize(lattice, ((cols // cell + 1) * cell, (rows // cell + 1) * cell), interpolation=cv2.INTER_LINEAR)
    return big[:rows, :cols].astype(np.float64)


def bilinear(lattice: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of ``lattice`` at fractional (row, col), clipped to its edge."""
    rows = np.clip(rows, 0, lattice.shape[0] - 1.001)
    cols = np.clip(cols, 0, lattice.shape[1] - 1.001)
    r0, c0 = rows.astype(np.intp), cols.astype(np.intp)
    fr, fc = rows - r0, cols - c0
    top = lattice[r0, c0] * (1 - fc) + lattice[r0, c0 + 1] * fc
    bottom = lattice[r0 + 1, c0] * (1 - fc) + lattice[r0 + 1, c0 + 1] * fc
    return top * (1 - fr) + bottom * fr


def _pairs(value: Any, what: str) -> list[tuple[float, float]]:
    try:
        points = [(float(p[0]), float(p[1])) for p in value]
    except (TypeError, ValueError, IndexError) as exc:
        raise WorldError(f"{what}: expected a list of [x, y] pairs ({exc})") from None
    return points


def _rectangle(center: tuple[float, float], size: tuple[float, float], yaw_rad: float) -> list[tuple[float, float]]:
    hx, hy = size[0] / 2, size[1] / 2
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return [(center[0] + c * px - s * py, center[1] + s * px + c * py)
            for px, py in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]


def _polygon_circle(center: tuple[float, float], radius: float, sides: int) -> list[tuple[float, float]]:
    return [(center[0] + radius * math.cos(2 * math.pi * k / sides),
             center[1] + radius * math.sin(2 * math.pi * k / sides)) for k in range(sides)]


def parse_world(data: dict[str, Any], name: str = "world") -> World:
    """Build a :class:`World` from the parsed TOML tables (WorldError on anything unusable)."""
    rng = np.random.default_rng(int(data.get("texture_seed", 0)))
    wall_height = float(data.get("wall_height_m", 2.5))
    texel = float(data.get("texel_m", 0.02))
    shapes: list[tuple[list[tuple[float, float]], bool, str, float]] = []
    for i, wall in enumerate(data.get("wall", [])):
        shapes.append((_pairs(wall.get("points"), f"wall {i}"), bool(wall.get("closed", False)),
                       str(wall.get("texture", "brick")), float(wall.get("height_m", wall_height))))
    for i, box in enumerate(data.get("box", [])):
        center = _pairs([box.get("center")], f"box {i} center")[0]
        size = _pairs([box.get("size")], f"box {i} size")[0]
        shapes.append((_rectangle(center, size, math.radians(float(box.get("yaw_deg", 0.0)))), True,
                       str(box.get("texture", "panel")), float(box.get("height_m", 1.0))))
    for i, pillar in enumerate(data.get("pillar", [])):
        center = _pairs([pillar.get("center")], f"pillar {i} center")[0]
        shapes.append((_polygon_circle(center, float(pillar.get("radius_m", 0.15)), int(pillar.get("sides", 8))),
                       True, str(pillar.get("texture", "stripes")), float(pillar.get("height_m", wall_height))))
    if not shapes:
        raise WorldError(f"{name}: no walls, boxes or pillars")
    seg_a, seg_b, u0, heights, tex_idx, textures, tints = [], [], [], [], [], [], []
    for points, closed, kind, height in shapes:
        if len(points) < 2:
            raise WorldError(f"{name}: a shape needs at least two points")
        textures.append(_texture(kind, rng))
        tints.append(rng.uniform(0.55, 1.0, size=3))
        ring = [*points, points[0]] if closed else points
        u = float(rng.uniform(0, TEXTURE_COLUMNS * texel))
        for a, b in itertools.pairwise(ring):
            length = math.hypot(b[0] - a[0], b[1] - a[1])
            if length == 0:
                continue
            seg_a.append(a)
            seg_b.append(b)
            u0.append(u)
            heights.append(height)
            tex_idx.append(len(textures) - 1)
            u += length
    # the occluder texture (passers-by) is always the last one
    textures.append(np.clip(0.25 + 0.15 * _value_noise(rng, TEXTURE_ROWS, TEXTURE_COLUMNS, 8), 0, 1).astype(np.float32))
    tints.append(np.array([0.6, 0.5, 0.8]))
    pts = np.array(seg_a + seg_b)
    x_min, y_min = pts.min(axis=0) - 1.0
    x_max, y_max = pts.max(axis=0) + 1.0
    floor_cell = float(data.get("floor_cell_m", 0.3))
    lattice_shape = (int((y_max - y_min) / floor_cell) + 3, int((x_max - x_min) / floor_cell) + 3)
    floor = rng.random(lattice_shape).astype(np.float32)
    terrain_table = data.get("terrain", {})
    try:
        terrain_map = TerrainMap(
            str(terrain_table.get("default", "indoor")),
            tuple(TerrainPatch(str(p["terrain"]), float(p["x"][0]), float(p["y"][0]),
                               float(p["x"][1]), float(p["y"][1]))
                  for p in terrain_table.get("patch", [])),
        )
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise WorldError(f"{name}: bad terrain table: {exc}") from None
    route = tuple(_pairs(data.get("route", {}).get("points", []), "route"))
    return World(
        name=str(data.get("name", name)),
        seg_a=np.array(seg_a, dtype=np.float64), seg_b=np.array(seg_b, dtype=np.float64),
        seg_u0_m=np.array(u0), seg_height_m=np.array(heights), seg_texture=np.array(tex_idx, dtype=np.intp),
        textures=np.stack(textures), tints_bgr=np.array(tints, dtype=np.float32), texel_m=texel,
        floor=floor, floor_origin_m=(float(x_min), float(y_min)), floor_cell_m=floor_cell,
        floor_contrast=float(data.get("floor_contrast", 0.3)),
        bounds_m=(float(x_min), float(y_min), float(x_max), float(y_max)), terrain=terrain_map, route=route,
    )


def load_world(path: str | Path | None = None) -> World:
    """The world in the TOML file ``path``, or the built-in default world."""
    if path is None:
        text = resources.files("retrace.sim").joinpath("worlds/default.toml").read_text()
        name = "default"
    else:
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise WorldError(f"cannot read world file {path}: {exc}") from None
        name = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise WorldError(f"{name}: not valid TOML: {exc}") from None
    return parse_world(data, name)
