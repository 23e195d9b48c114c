"""The route folder: ``manifest.json`` + append-only ``keyframes.jsonl`` + ``images/NNNNNN.png``.

Crash safety: the manifest is written to a temporary file, fsynced and renamed; each keyframe's
image is written the same way *before* its index line is appended and fsynced. A killed teach
therefore leaves every keyframe up to the last complete line usable; a torn last line is
reported and ignored by the reader. Each line carries the image's CRC-32, so a damaged image is
detected. The manifest records the planner parameters the route was taught with.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import zlib
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from retrace.core import planner_config
from retrace.core.planner_config import PlannerConfig

FORMAT_NAME = "retrace-route"
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
INDEX = "keyframes.jsonl"
IMAGES = "images"


class RouteError(Exception):
    """A route that cannot be used: the message names the file and what is wrong with it."""


@dataclasses.dataclass(frozen=True)
class Keyframe:
    """One taught keyframe: zeroed odometry pose, stamp, image file and its checksum."""

    index: int
    stamp_ns: int
    x_m: float
    y_m: float
    yaw_rad: float
    image: str
    crc32: int
    width: int
    height: int

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, θ) in the route's (teach-zeroed) frame."""
        return (self.x_m, self.y_m, self.yaw_rad)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


class RouteWriter:
    """Creates a route folder and appends keyframes to it, each one durable when ``append`` returns."""

    def __init__(self, path: str | Path, config: PlannerConfig, name: str = "",
                 created_ns: int = 0, overwrite: bool = False) -> None:
        self.path = Path(path)
        if self.path.exists() and any(self.path.iterdir()) and not overwrite:
            raise RouteError(f"{self.path}: already exists and is not empty (choose another name)")
        (self.path / IMAGES).mkdir(parents=True, exist_ok=True)
        for stale in (self.path / INDEX, self.path / MANIFEST):
            if stale.exists():
                stale.unlink()
        self._manifest = {
            "format": FORMAT_NAME, "version": FORMAT_VERSION, "name": name or self.path.name,
            "created_ns": int(created_ns), "config": config.to_dict(),
        }
        _write_atomic(self.path / MANIFEST, (json.dumps(self._manifest, indent=2) + "\n").encode())
        self._index = open(self.path / INDEX, "ab")  # noqa: SIM115 - held open for the teach run
        _fsync_dir(self.path)
        self.count = 0
        self.config = config

    def set_config(self, config: PlannerConfig) -> None:
        """Record other parameters (the camera's, known at its first frame); before the first keyframe only."""
        if self.count:
            raise RouteError(f"{self.path}: parameters can change only before the first keyframe")
        self._manifest["config"] = config.to_dict()
        _write_atomic(self.path / MANIFEST, (json.dumps(self._manifest, indent=2) + "\n").encode())
        self.config = config

    def append(self, stamp_ns: int, pose: tuple[float, float, float], image: np.ndarray) -> Keyframe:
        """Store one keyframe (image as PNG, grey or BGR as received) and fsync it."""
        if not all(math.isfinite(v) for v in pose):
            raise RouteError(f"keyframe {self.count}: pose {pose} is not finite")
        ok, png = cv2.imencode(".png", image)
        if not ok:
            raise RouteError(f"keyframe {self.count}: image of shape {image.shape} cannot be encoded")
        data = png.tobytes()
        rel = f"{IMAGES}/{self.count:06d}.png"
        _write_atomic(self.path / rel, data)
        keyframe = Keyframe(self.count, int(stamp_ns), float(pose[0]), float(pose[1]), float(pose[2]),
                            rel, zlib.crc32(data), int(image.shape[1]), int(image.shape[0]))
        self._index.write((json.dumps(dataclasses.asdict(keyframe)) + "\n").encode())
        self._index.flush()
        os.fsync(self._index.fileno())
        self.count += 1
        return keyframe

    def close(self) -> None:
        """Close the index (everything appended is already durable)."""
        if not self._index.closed:
            self._index.close()

    def __enter__(self) -> RouteWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclasses.dataclass
class Route:
    """A validated route: manifest, keyframes, the parameters it was taught with, and warnings."""

    path: Path
    name: str
    created_ns: int
    config: PlannerConfig
    keyframes: list[Keyframe]
    warnings: list[str]

    @property
    def digest(self) -> str:
        """SHA-256 of the route as taught: its manifest file (name, creation time, the settings it was
        taught with) and every keyframe (pose, stamp, size and image checksum). Two copies of a
        route give the same digest, whatever version of retrace reads them."""
        h = hashlib.sha256((self.path / MANIFEST).read_bytes())
        for k in self.keyframes:
            h.update(f"{k.index} {k.stamp_ns} {k.x_m!r} {k.y_m!r} {k.yaw_rad!r} {k.width} {k.height} "
                     f"{k.crc32}\n".encode())
        return h.hexdigest()

    @property
    def poses(self) -> np.ndarray:
        """N × 3 array of keyframe poses (x, y, θ)."""
        return np.array([k.pose for k in self.keyframes], dtype=np.float64).reshape(-1, 3)

    @property
    def camera_size(self) -> tuple[int, int] | None:
        """(width, height) of the taught camera frames, None for an empty route."""
        return (self.keyframes[0].width, self.keyframes[0].height) if self.keyframes else None

    def read_image(self, keyframe: Keyframe) -> np.ndarray:
        """The stored camera frame of one keyframe, checked against its CRC and size."""
        file = self.path / keyframe.image
        try:
            data = file.read_bytes()
        except OSError as exc:
            raise RouteError(f"{file}: cannot read keyframe {keyframe.index} image ({exc.strerror})") from None
        if zlib.crc32(data) != keyframe.crc32:
            raise RouteError(f"{file}: keyframe {keyframe.index} image is corrupt (checksum mismatch)")
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise RouteError(f"{file}: keyframe {keyframe.index} image is not a readable PNG")
        if (image.shape[1], image.shape[0]) != (keyframe.width, keyframe.height):
            raise RouteError(f"{file}: keyframe {keyframe.index} image is {image.shape[1]}x{image.shape[0]}, "
                             f"index says {keyframe.width}x{keyframe.height}")
        return image

    def images(self) -> list[np.ndarray]:
        """Every keyframe's camera frame, validated."""
        return [self.read_image(k) for k in self.keyframes]


def _parse_keyframe(line: str, where: str, expected_index: int) -> Keyframe:
    try:
        raw = json.loads(line)
    except json.JSONDecodeError as exc:
        raise RouteError(f"{where}: not JSON ({exc.msg})") from None
    if not isinstance(raw, dict):
        raise RouteError(f"{where}: expected an object")
    fields = {f.name: f.type for f in dataclasses.fields(Keyframe)}
    missing = sorted(set(fields) - set(raw))
    if missing:
        raise RouteError(f"{where}: missing {', '.join(missing)}")
    values: dict[str, Any] = {}
    for name in fields:
        value = raw[name]
        if name in ("x_m", "y_m", "yaw_rad"):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise RouteError(f"{where}: {name} = {value!r} is not a finite number")
            value = float(value)
        elif name == "image":
            if not isinstance(value, str) or not value.startswith(f"{IMAGES}/") or ".." in value:
                raise RouteError(f"{where}: image path {value!r} is not inside {IMAGES}/")
        elif isinstance(value, bool) or not isinstance(value, int):
            raise RouteError(f"{where}: {name} = {value!r} is not an integer")
        values[name] = value
    keyframe = Keyframe(**values)
    if keyframe.index != expected_index:
        raise RouteError(f"{where}: keyframe index {keyframe.index}, expected {expected_index} (out of order)")
    if keyframe.width <= 0 or keyframe.height <= 0:
        raise RouteError(f"{where}: image size {keyframe.width}x{keyframe.height} is invalid")
    return keyframe


def load_route(path: str | Path, check_images: bool = True) -> Route:
    """Read and validate a route folder; RouteError says precisely what is wrong."""
    root = Path(path)
    if not root.is_dir():
        raise RouteError(f"{root}: no such route folder")
    manifest_file = root / MANIFEST
    try:
        manifest = json.loads(manifest_file.read_text())
    except FileNotFoundError:
        raise RouteError(f"{root}: not a retrace route (no {MANIFEST})") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RouteError(f"{manifest_file}: unreadable manifest ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT_NAME:
        raise RouteError(f"{manifest_file}: not a retrace route (format is {manifest.get('format')!r})"
                         if isinstance(manifest, dict) else f"{manifest_file}: not a retrace route")
    if manifest.get("version") != FORMAT_VERSION:
        raise RouteError(f"{manifest_file}: route format version {manifest.get('version')!r}, "
                         f"this build reads {FORMAT_VERSION}")
    config_values = manifest.get("config", {})
    if not isinstance(config_values, dict):
        raise RouteError(f"{manifest_file}: config must be an object")
    try:
        config = planner_config.from_mapping(config_values, ignore_unknown=True)
    except planner_config.ConfigError as exc:
        raise RouteError(f"{manifest_file}: bad taught parameters: {exc}") from None
    warnings: list[str] = []
    index_file = root / INDEX
    try:
        text = index_file.read_bytes().decode("utf-8", errors="replace")
    except FileNotFoundError:
        raise RouteError(f"{root}: no {INDEX} (route never started)") from None
    lines = text.split("\n")
    keyframes: list[Keyframe] = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        last = number == len(lines)  # no newline after it: the write was torn by a crash
        try:
            keyframes.append(_parse_keyframe(line, f"{index_file}:{number}", len(keyframes)))
        except RouteError as exc:
            if last:
                warnings.append(f"ignored a truncated last keyframe line ({exc})")
                break
            raise
    route = Route(root, str(manifest.get("name", root.name)), int(manifest.get("created_ns", 0) or 0),
                  config, keyframes, warnings)
    if keyframes:
        sizes = {(k.width, k.height) for k in keyframes}
        if len(sizes) > 1:
            raise RouteError(f"{index_file}: keyframe images differ in size {sorted(sizes)}")
    if check_images:
        for keyframe in keyframes:
            file = root / keyframe.image
            if not file.is_file():
                raise RouteError(f"{file}: keyframe {keyframe.index} image is missing")
    return route
