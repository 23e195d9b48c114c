"""The taught route drawn for Foxglove's 3D panel, in the ``route`` frame: the keyframe poses,
the smoothed path, start and end, and every metre a thumbnail of the keyframe's image standing
where the camera saw it (a coloured grid of triangles, as the 3D panel has no image primitive)."""

from __future__ import annotations

import math

import cv2
import foxglove.messages as fm
import numpy as np

from retrace.core.localisation.path import TaughtPath
from retrace.foxglove import topics
from retrace.route.format import Route, RouteError

#: A thumbnail every this many metres of route (and at the start).
THUMBNAIL_SPACING_M = 1.0
#: Thumbnail grid (vertices across, down), its width in metres, its distance ahead of the keyframe.
THUMBNAIL_GRID = (24, 10)
THUMBNAIL_WIDTH_M = 0.6
THUMBNAIL_AHEAD_M = 0.3
THUMBNAIL_BOTTOM_M = 0.25


def pose(x: float, y: float, yaw: float, z: float = 0.0) -> fm.Pose:
    """A Foxglove pose of a planar pose (rotation about z)."""
    return fm.Pose(position=fm.Vector3(x=x, y=y, z=z),
                   orientation=fm.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))


def thumbnail_indices(route: Route, spacing_m: float = THUMBNAIL_SPACING_M) -> list[int]:
    """Keyframes that get a thumbnail: the first, then one each ``spacing_m`` of travel."""
    chosen: list[int] = []
    travelled = math.inf
    previous = None
    for keyframe in route.keyframes:
        if previous is not None:
            travelled += math.hypot(keyframe.x_m - previous.x_m, keyframe.y_m - previous.y_m)
        previous = keyframe
        if travelled >= spacing_m:
            chosen.append(keyframe.index)
            travelled = 0.0
    return chosen


def thumbnail_grid(image: np.ndarray, at: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V × 3, route frame) and RGBA colours (V × 4, 0–1) of one upright thumbnail.

    The grid stands ``THUMBNAIL_AHEAD_M`` in front of the keyframe, facing it, so that from
    behind the robot it reads as the camera saw it: image column 0 on the robot's left.
    """
    cols, rows = THUMBNAIL_GRID
    small = cv2.resize(image, (cols, rows), interpolation=cv2.INTER_AREA)
    rgb = np.repeat(small[..., None], 3, axis=2) if small.ndim == 2 else small[..., ::-1]
    height_m = THUMBNAIL_WIDTH_M * image.shape[0] / image.shape[1]
    left = np.linspace(THUMBNAIL_WIDTH_M / 2, -THUMBNAIL_WIDTH_M / 2, cols)  # body y of each column
    up = np.linspace(THUMBNAIL_BOTTOM_M + height_m, THUMBNAIL_BOTTOM_M, rows)  # z of each row
    yy, zz = np.meshgrid(left, up)
    x, y, yaw = at
    c, s = math.cos(yaw), math.sin(yaw)
    wx = x + c * THUMBNAIL_AHEAD_M - s * yy
    wy = y + s * THUMBNAIL_AHEAD_M + c * yy
    vertices = np.stack([wx.ravel(), wy.ravel(), zz.ravel()], axis=1)
    colours = np.concatenate([rgb.reshape(-1, 3) / 255.0, np.ones((rows * cols, 1))], axis=1)
    return vertices, colours


def grid_triangles(cols: int, rows: int) -> list[int]:
    """Vertex indices of two triangles per grid cell (row-major vertices)."""
    out: list[int] = []
    for r in range(rows - 1):
        for c in range(cols - 1):
            a = r * cols + c
            out += [a, a + 1, a + cols, a + 1, a + cols + 1, a + cols]
    return out


def keyframe_poses(route: Route, timestamp: fm.Timestamp) -> fm.PosesInFrame:
    """``foxglove.PosesInFrame`` of every keyframe, in the ``route`` frame."""
    return fm.PosesInFrame(timestamp=timestamp, frame_id=topics.ROUTE,
                           poses=[pose(k.x_m, k.y_m, k.yaw_rad) for k in route.keyframes])


def route_scene(route: Route, timestamp: fm.Timestamp, thumbnails: bool = True) -> fm.SceneUpdate:
    """``foxglove.SceneUpdate``: path line, start and end markers, thumbnails (unreadable images skipped)."""
    poses = route.poses
    lines, spheres, texts, triangles = [], [], [], []
    if len(poses) >= 2:
        path = TaughtPath(poses, route.config.turning_distance_m)
        lam = np.linspace(0.0, len(poses) - 1.0, max(200, 10 * len(poses)))
        points = [fm.Point3(x=s.x_m, y=s.y_m, z=0.01) for s in map(path.sample, lam)]
        lines.append(fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, thickness=0.03, points=points,
                                      color=fm.Color(r=0.6, g=0.6, b=0.6, a=1.0)))
    ends = (("start", poses[0], (0.1, 0.8, 0.1)), ("end", poses[-1], (0.9, 0.1, 0.1))) if len(poses) else ()
    for label, end, colour in ends:
        r, g, b = colour
        spheres.append(fm.SpherePrimitive(pose=pose(*map(float, end), z=0.05),
                                          size=fm.Vector3(x=0.12, y=0.12, z=0.12), color=fm.Color(r=r, g=g, b=b, a=1)))
        texts.append(fm.TextPrimitive(pose=pose(*map(float, end), z=0.25), billboard=True, font_size=14,
                                      scale_invariant=True, color=fm.Color(r=1, g=1, b=1, a=1), text=label))
    if thumbnails:
        cols, rows = THUMBNAIL_GRID
        indices = grid_triangles(cols, rows)
        for i in thumbnail_indices(route):
            keyframe = route.keyframes[i]
            try:
                image = route.read_image(keyframe)
            except RouteError:
                continue
            vertices, colours = thumbnail_grid(image, keyframe.pose)
            triangles.append(fm.TriangleListPrimitive(
                points=[fm.Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in vertices],
                colors=[fm.Color(r=float(r), g=float(g), b=float(b), a=1.0) for r, g, b, _ in colours],
                indices=indices))
    entity = fm.SceneEntity(timestamp=timestamp, frame_id=topics.ROUTE, id=f"route/{route.name}",
                            lines=lines, spheres=spheres, texts=texts, triangles=triangles)
    return fm.SceneUpdate(entities=[entity])
